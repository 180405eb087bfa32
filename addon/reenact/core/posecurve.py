"""Robot-model poses <-> an armature's pose bones <-> Action curves (pure Python + numpy).

A robot-model Pose (body.hpp): per segment a unit quaternion [w, x, y, z] relative to its rest
frame, and the root translation in world (= armature space). A segment is played by one bone
(`bone`); for the robot model's own armature each bone's rest matrix is the segment's rest frame,
for a mapped rig (Rigify, Mixamo, BVH) they differ by a constant offset, and unmapped bones in
between just follow their parents. Everything here works with 4x4 armature-space matrices, as
Blender's `bone.matrix_local` and `pose_bone.matrix`.
"""
import numpy as np

from . import quat


# Quaternions are [w, x, y, z]; the maths is core.quat's (the project's one set of helpers).

def quat_to_matrix(q):
    return quat.to_matrix(q)


def matrix_to_quat(m):
    return quat.from_matrix(np.asarray(m, float)[:3, :3])


def quat_angle(a, b):
    """Angle (radians) of the rotation between two unit quaternions."""
    d = abs(float(np.dot(quat.normalize(a), quat.normalize(b))))
    return 2.0 * np.arccos(min(1.0, d))


def make_continuous(quats, previous=None):
    """Flip signs so consecutive quaternions lie in one hemisphere (curves then interpolate
    the short way). `previous` is the key before the first one, when re-tracking a sub-range."""
    qs = np.asarray(quats, float).reshape(-1, 4)
    if previous is not None:
        return list(quat.make_continuous(np.vstack([previous, qs]))[1:])
    return list(quat.make_continuous(qs))


def rigid(rotation, translation):
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def inv_rigid(m):
    m = np.asarray(m, float)
    r = m[:3, :3].T
    return rigid(r, -r @ m[:3, 3])


# -- the rig map -------------------------------------------------------------------------------

class RigMap:
    """segments: list of dicts {name, parent (index or -1), world_from_segment_rest (4x4), bone}
    in the model's depth-first order. bones: list of (name, parent name or None, matrix_local)
    parents first, as in `armature.bones`. Mapping a segment to None leaves it unplayed."""

    def __init__(self, segments, bones):
        self.segments = segments
        self.bones = [(n, p, np.asarray(m, float)) for n, p, m in bones]
        self.bone_rest = {n: m for n, _, m in self.bones}
        self.bone_of = {s["name"]: s.get("bone") for s in segments}
        self.segment_of_bone = {b: s for s, b in self.bone_of.items() if b}
        self.rest = [np.asarray(s["world_from_segment_rest"], float) for s in segments]
        # bone_from_segment_rest: constant offset between a segment and the bone playing it
        self.offset = {}
        for s, rest in zip(segments, self.rest):
            b = s.get("bone")
            if b:
                if b not in self.bone_rest:
                    raise ValueError(f"segment '{s['name']}' is mapped to missing bone '{b}'")
                self.offset[s["name"]] = inv_rigid(self.bone_rest[b]) @ rest

    def world_from_segments(self, pose):
        """Forward kinematics of the model (4x4 per segment) for a pose dict."""
        rots = pose.get("rotations", {})
        out = []
        for k, s in enumerate(self.segments):
            q = rots.get(s["name"], (1, 0, 0, 0))
            local = rigid(quat_to_matrix(q), np.zeros(3))
            if s["parent"] < 0:
                w = self.rest[k] @ local
                w[:3, 3] = pose.get("root_translation", self.rest[k][:3, 3])
            else:
                p = s["parent"]
                w = out[p] @ (inv_rigid(self.rest[p]) @ self.rest[k]) @ local
            out.append(w)
        return out

    def bone_pose(self, pose):
        """{bone: (quaternion basis, location basis)} for every bone, from a model pose: bones
        playing a segment take its orientation (and the root its position); other bones keep
        their rest relation to the parent."""
        world = dict(zip((s["name"] for s in self.segments), self.world_from_segments(pose)))
        desired, out = {}, {}
        for name, parent, rest in self.bones:
            parent_rest = self.bone_rest[parent] if parent else np.eye(4)
            parent_pose = desired[parent] if parent else np.eye(4)
            follow = parent_pose @ inv_rigid(parent_rest) @ rest  # the bone at identity basis
            seg = self.segment_of_bone.get(name)
            if seg is None:
                desired[name] = follow
                out[name] = (np.array([1.0, 0, 0, 0]), np.zeros(3))
                continue
            want = world[seg] @ inv_rigid(self.offset[seg])
            basis = inv_rigid(follow) @ want
            is_root = self.segments[self._index(seg)]["parent"] < 0
            location = basis[:3, 3] if is_root else np.zeros(3)
            basis = rigid(basis[:3, :3], location)
            desired[name] = follow @ basis
            out[name] = (matrix_to_quat(basis), location)
        return out

    def model_pose(self, bone_matrices):
        """A model pose dict from armature-space pose bone matrices {bone: 4x4}."""
        world = []
        rots = {}
        root_translation = None
        for k, s in enumerate(self.segments):
            b = s.get("bone")
            if b and b in bone_matrices:
                w = np.asarray(bone_matrices[b], float) @ self.offset[s["name"]]
            elif s["parent"] < 0:
                w = self.rest[k]
            else:  # unplayed segment: rigid with its parent
                p = s["parent"]
                w = world[p] @ inv_rigid(self.rest[p]) @ self.rest[k]
            if s["parent"] < 0:
                base = self.rest[k]
                root_translation = w[:3, 3]
            else:
                p = s["parent"]
                base = world[p] @ inv_rigid(self.rest[p]) @ self.rest[k]
            rel = inv_rigid(base) @ w
            rots[s["name"]] = [float(x) for x in matrix_to_quat(rel[:3, :3])]
            world.append(w)
        return {"root_translation": [float(x) for x in root_translation], "rotations": rots}

    def _index(self, seg):
        for i, s in enumerate(self.segments):
            if s["name"] == seg:
                return i
        raise KeyError(seg)


# -- curves ----------------------------------------------------------------------------------

def replace_range(existing, new, first, last):
    """Per-frame values {frame: value}: drop the existing keys in [first, last], add the new
    ones (re-tracking a sub-range replaces only that range)."""
    kept = {f: v for f, v in existing.items() if not first <= f <= last}
    kept.update({f: v for f, v in new.items() if first <= f <= last})
    return dict(sorted(kept.items()))
