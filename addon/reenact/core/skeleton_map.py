"""Mapping a mocap skeleton's joints onto the robot model's standard human, and moving its motion
across (rotation transfer through rest frames). numpy only, no bpy.

Robot joints are the names of `reenact::HumanJoints` (native/include/reenact/body.hpp):
pelvis, abdomen, chest, neck, head_top, {left,right}_{shoulder,elbow,wrist,hand_tip,hip,knee,
ankle,toe}.

Naming schemes recognised automatically: CMU (bvh11 conversion: LeftHip, LeftKnee, Chest2 ...),
Bandai Namco (UpperLeg_L ...), Mixamo (`mixamorig:LeftUpLeg`, any `prefix:`), and DAZ (lThigh,
lShldr, abdomen ...). Others give a mapping file, one entry a line:

    # robot joint = BVH joint [:end]      (':end' = that joint's End Site)
    pelvis     = Hips
    head_top   = Head:end
    left_wrist = Hand_L

(or the same as JSON: {"pelvis": "Hips", "head_top": "Head:end", ...}). Missing optional
joints (abdomen, head_top, hand tips, toes) are synthesised from their neighbours; a missing End
Site, or one of zero length, is extended along its joint's bone by a typical proportion.
"""
import json
import os
import re
from dataclasses import dataclass

import numpy as np

from . import bvh as B
from . import quat as Q

SIDES = ("left", "right")
LIMB_JOINTS = ("shoulder", "elbow", "wrist", "hand_tip", "hip", "knee", "ankle", "toe")
ROBOT_JOINTS = ("pelvis", "abdomen", "chest", "neck", "head", "head_top") + tuple(
    f"{s}_{j}" for s in SIDES for j in LIMB_JOINTS)
OPTIONAL = {"abdomen", "head", "head_top", "left_hand_tip", "right_hand_tip", "left_toe", "right_toe"}
# The joints the benchmark scores (issue 5: hips, knees, ankles, shoulders, elbows, wrists,
# neck, head).
SCORED_JOINTS = tuple(f"{s}_{j}" for s in SIDES for j in ("hip", "knee", "ankle", "shoulder",
                                                               "elbow", "wrist")) + ("neck", "head")

# Parent of each robot joint in the joint tree (for building rest positions).
JOINT_PARENT = {
    "pelvis": None, "abdomen": "pelvis", "chest": "abdomen", "neck": "chest", "head": "neck",
    "head_top": "head",
}
for _s in SIDES:
    JOINT_PARENT.update({
        f"{_s}_shoulder": "chest", f"{_s}_elbow": f"{_s}_shoulder", f"{_s}_wrist": f"{_s}_elbow",
        f"{_s}_hand_tip": f"{_s}_wrist", f"{_s}_hip": "pelvis", f"{_s}_knee": f"{_s}_hip",
        f"{_s}_ankle": f"{_s}_knee", f"{_s}_toe": f"{_s}_ankle"})

# The standard human's segments as the native model has them (native/src/body.cpp):
# (name, parent segment, origin joint, tip joint, joints on its side that fix its orientation,
# rest-frame Z hint: +Z is the hint made orthogonal to the bone).
_FWD, _BACK, _DOWN = (0.0, -1.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)
SEGMENTS = [
    ("pelvis", None, "pelvis", "abdomen", ("left_hip", "right_hip"), _FWD),
    ("abdomen", "pelvis", "abdomen", "chest", (), _FWD),
    ("chest", "abdomen", "chest", "neck", ("left_shoulder", "right_shoulder"), _FWD),
    ("neck", "chest", "neck", "head", (), _FWD),
    ("head", "neck", "head", "head_top", (), _FWD),
]
for _s, _c in (("left", "L"), ("right", "R")):
    SEGMENTS += [
        (f"upper_arm.{_c}", "chest", f"{_s}_shoulder", f"{_s}_elbow", (), _FWD),
        (f"forearm.{_c}", f"upper_arm.{_c}", f"{_s}_elbow", f"{_s}_wrist", (), _FWD),
        (f"hand.{_c}", f"forearm.{_c}", f"{_s}_wrist", f"{_s}_hand_tip", (), _FWD),
    ]
for _s, _c in (("left", "L"), ("right", "R")):
    SEGMENTS += [
        (f"thigh.{_c}", "pelvis", f"{_s}_hip", f"{_s}_knee", (), _BACK),
        (f"shin.{_c}", f"thigh.{_c}", f"{_s}_knee", f"{_s}_ankle", (), _BACK),
        (f"foot.{_c}", f"shin.{_c}", f"{_s}_ankle", f"{_s}_toe", (), _DOWN),
    ]

# Rest joints of the filmed body (the MakeHuman base mesh of assimp-testmodels, 1.66 m, facing
# -Y, measured from its vertices): the robot model's rest takes these directions with the mocap
# skeleton's lengths, so the mesh fits it with little stretch.
MESH_JOINTS = {
    "pelvis": (0.0, -0.02, 0.93), "abdomen": (0.0, -0.02, 1.05), "chest": (0.0, -0.01, 1.20),
    "neck": (0.0, -0.03, 1.43), "head": (0.0, -0.04, 1.52), "head_top": (0.0, -0.06, 1.66),
    "left_shoulder": (0.17, -0.01, 1.36), "left_elbow": (0.30, -0.04, 1.08),
    "left_wrist": (0.43, -0.18, 1.00), "left_hand_tip": (0.515, -0.29, 0.90),
    "left_hip": (0.09, -0.02, 0.88), "left_knee": (0.15, -0.02, 0.47),
    "left_ankle": (0.185, -0.03, 0.09), "left_toe": (0.19, -0.15, 0.03),
}
for _k, _v in list(MESH_JOINTS.items()):
    if _k.startswith("left_"):
        MESH_JOINTS["right_" + _k[5:]] = (-_v[0], _v[1], _v[2])



def _straightened(joints):
    """The mesh's joints with each limb made straight (elbow/wrist/hand tip on the upper arm's
    line, knee/ankle on the thigh's): the native model's elbows and knees are hinges about their
    rest X axis, which only stays square to the limb when the limb is straight at rest."""
    out = {k: np.asarray(v, float) for k, v in joints.items()}
    for s in SIDES:
        for chain in (("shoulder", "elbow", "wrist", "hand_tip"), ("hip", "knee", "ankle")):
            names = [f"{s}_{c}" for c in chain]
            d = out[names[1]] - out[names[0]]
            d /= np.linalg.norm(d)
            for a, b in zip(names[1:], names[2:]):
                length = np.linalg.norm(np.asarray(joints[b]) - np.asarray(joints[a]))
                out[b] = out[a] + d * length
        # the foot keeps its direction from the (moved) ankle
        toe, ankle = f"{s}_toe", f"{s}_ankle"
        out[toe] = out[ankle] + (np.asarray(joints[toe]) - np.asarray(joints[ankle]))
    return {k: tuple(v) for k, v in out.items()}


# The rest pose the robot model and the filmed body share (directions; lengths come from the mocap).
REST_TEMPLATE = _straightened(MESH_JOINTS)

# Length of a synthesised end (file units) as a fraction of the thigh + shin length.
END_LENGTH = {"head_top": 0.25, "hand_tip": 0.19, "toe": 0.17}


@dataclass(frozen=True)
class Source:
    joint: str          # BVH joint name
    end: bool = False   # its End Site rather than the joint itself

    def __str__(self):
        return self.joint + (":end" if self.end else "")


def _side_table(**kw):
    """Expand '{L}'/'{l}'/'{Left}' templates for both sides."""
    out = {}
    for key, alts in kw.items():
        if key.startswith("side_"):
            for s, L, l, Left in (("left", "L", "l", "Left"), ("right", "R", "r", "Right")):
                out[f"{s}_{key[5:]}"] = [a.format(L=L, l=l, Left=Left) for a in alts]
        else:
            out[key] = alts
    return out


SCHEMES = {
    "cmu": _side_table(
        pelvis=["Hips"], abdomen=["Chest"], chest=["Chest2"], neck=["Neck"], head=["Head"],
        head_top=["Head:end"],
        side_shoulder=["{Left}Shoulder"], side_elbow=["{Left}Elbow"], side_wrist=["{Left}Wrist"],
        side_hand_tip=["{L}Fingers:end", "{l}hand:end"],
        side_hip=["{Left}Hip"], side_knee=["{Left}Knee"], side_ankle=["{Left}Ankle"],
        side_toe=["{Left}Toe"]),
    "bandai": _side_table(
        pelvis=["Hips"], abdomen=["Spine"], chest=["Chest"], neck=["Neck"], head=["Head"],
        head_top=["Head:end"],
        side_shoulder=["UpperArm_{L}"], side_elbow=["LowerArm_{L}"], side_wrist=["Hand_{L}"],
        side_hand_tip=["Hand_{L}:end"],
        side_hip=["UpperLeg_{L}"], side_knee=["LowerLeg_{L}"], side_ankle=["Foot_{L}"],
        side_toe=["Toes_{L}"]),
    "mixamo": _side_table(
        pelvis=["Hips"], abdomen=["Spine"], chest=["Spine2", "Spine1"], neck=["Neck"], head=["Head"],
        head_top=["HeadTop_End", "Head:end"],
        side_shoulder=["{Left}Arm"], side_elbow=["{Left}ForeArm"], side_wrist=["{Left}Hand"],
        side_hand_tip=["{Left}HandMiddle4", "{Left}HandMiddle1:end", "{Left}Hand:end"],
        side_hip=["{Left}UpLeg"], side_knee=["{Left}Leg"], side_ankle=["{Left}Foot"],
        side_toe=["{Left}ToeBase", "{Left}Toe_End"]),
    "daz": _side_table(
        pelvis=["hip"], abdomen=["abdomenLower", "abdomen"], chest=["chestUpper", "chest"],
        neck=["neckLower", "neck"], head=["head"], head_top=["head:end"],
        side_shoulder=["{l}ShldrBend", "{l}Shldr"], side_elbow=["{l}ForearmBend", "{l}ForeArm"],
        side_wrist=["{l}Hand"], side_hand_tip=["{l}Mid3:end", "{l}Hand:end"],
        side_hip=["{l}ThighBend", "{l}Thigh"], side_knee=["{l}Shin"], side_ankle=["{l}Foot"],
        side_toe=["{l}Toe"]),
}


def _strip(name):
    """'mixamorig:LeftArm' -> 'leftarm' (namespace prefixes dropped, case folded)."""
    return name.rsplit(":", 1)[-1].lower()


def auto_map(names):
    """{robot joint: Source} for the best-matching naming scheme. Raises ValueError naming the
    missing joints when no scheme covers the required ones."""
    by_key = {}
    for n in names:
        by_key.setdefault(_strip(n), n)
    best = None
    for scheme, table in SCHEMES.items():
        found = {}
        for robot, alts in table.items():
            for alt in alts:
                joint, _, end = alt.partition(":")
                if joint.lower() in by_key:
                    found[robot] = Source(by_key[joint.lower()], end == "end")
                    break
        score = len(found)
        if best is None or score > best[0]:
            best = (score, scheme, found)
    score, scheme, found = best
    missing = [j for j in ROBOT_JOINTS if j not in found and j not in OPTIONAL]
    if missing:
        raise ValueError(f"joint names match no known scheme (best: {scheme}); missing "
                         f"{', '.join(missing)} - give a mapping file")
    return found


def load_mapping(path):
    """Read a mapping file (text 'robot = bvh[:end]' lines, or JSON). Errors name file:line."""
    try:
        text = open(path, encoding="utf-8").read()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read mapping: {exc.strerror}") from None
    entries = []
    if path.lower().endswith(".json"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}:{exc.lineno}: bad JSON: {exc.msg}") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path}:1: expected an object {{robot joint: bvh joint}}")
        entries = [(1, k, str(v)) for k, v in data.items()]
    else:
        for n, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            if "=" not in line:
                raise ValueError(f"{path}:{n}: expected 'robot_joint = bvh_joint[:end]'")
            k, v = (x.strip() for x in line.split("=", 1))
            entries.append((n, k, v))
    mapping = {}
    for n, k, v in entries:
        if k not in ROBOT_JOINTS:
            raise ValueError(f"{path}:{n}: unknown robot joint {k!r} (one of: {', '.join(ROBOT_JOINTS)})")
        joint, end = (v[:-4], True) if v.endswith(":end") else (v, False)
        if not joint:
            raise ValueError(f"{path}:{n}: empty BVH joint name for {k}")
        mapping[k] = Source(joint, end)
    return mapping


def dump_mapping(mapping):
    return "".join(f"{k:14s} = {mapping[k]}\n" for k in ROBOT_JOINTS if k in mapping)


def check_mapping(mapping, bvh, where="mapping"):
    names = set(bvh.names)
    for k, src in mapping.items():
        if src.joint not in names:
            raise ValueError(f"{where}: {k} = {src}: {bvh.path} has no joint {src.joint!r}")
    missing = [j for j in ROBOT_JOINTS if j not in mapping and j not in OPTIONAL]
    if missing:
        raise ValueError(f"{where}: robot joints not mapped: {', '.join(missing)}")


# --- positions ----------------------------------------------------------------------------------
class MappedSkeleton:
    """A BVH seen through a mapping: robot-joint positions per frame (robot world: Z up, metres),
    the rest joint positions for `human_from_joints`, and poses for the standard segments."""

    def __init__(self, bvh, mapping=None, unit=None):
        self.bvh = bvh
        if mapping is None:
            try:
                mapping = auto_map(bvh.names)
            except ValueError as exc:  # name the file the joint names came from
                raise ValueError(f"{bvh.path}: {exc}") from None
        self.mapping = dict(mapping)
        check_mapping(self.mapping, bvh)
        self.unit = detect_unit(bvh) if unit is None else (unit, B.UNITS[unit])
        self.scale = self.unit[1]
        self._leg = None
        P, _, R, _ = B.world_positions(bvh, self.scale)
        self.joint_world_rot = R                      # (n, J, 3, 3) in Z-up
        self.joint_world_pos = P                      # (n, J, 3) metres
        self.positions = self._robot_positions(P, R)  # {robot joint: (n, 3)}

    @property
    def n_frames(self):
        return self.bvh.n_frames

    def leg_length(self):
        """Mean of left/right thigh + shin (metres) at the BVH rest."""
        if self._leg is None:
            P = self.bvh.rest_positions() * self.scale
            ls = []
            for s in SIDES:
                h, k, a = (P[self.bvh.joint_index(self.mapping[f"{s}_{j}"].joint)]
                           for j in ("hip", "knee", "ankle"))
                ls.append(np.linalg.norm(k - h) + np.linalg.norm(a - k))
            self._leg = float(np.mean(ls))
        return self._leg

    def _end_offset(self, k, robot):
        """End Site offset of BVH joint k (file units, joint frame); synthesised along the
        incoming bone when absent or of zero length."""
        j = self.bvh.joints[k]
        if j.end_site is not None and np.linalg.norm(j.end_site) > 1e-9:
            return j.end_site
        d = j.offset
        if np.linalg.norm(d) < 1e-9:
            raise ValueError(f"{self.bvh.path}: cannot extend {j.name} for {robot}: zero bone")
        kind = robot.split("_", 1)[1] if robot.startswith(SIDES) else robot
        length = END_LENGTH.get(kind, 0.15) * self.leg_length() / self.scale
        return d / np.linalg.norm(d) * length

    def _robot_positions(self, P, R):
        C = B.Z_UP_FROM_BVH
        out = {}
        for robot, src in self.mapping.items():
            k = self.bvh.joint_index(src.joint)
            if src.end:
                off = C @ self._end_offset(k, robot) * self.scale
                out[robot] = P[:, k] + np.einsum("nij,j->ni", R[:, k], off)
            else:
                out[robot] = P[:, k].copy()
        # synthesise optional joints that are absent
        if "abdomen" not in out:
            out["abdomen"] = 0.55 * out["pelvis"] + 0.45 * out["chest"]
        for s in SIDES:
            if f"{s}_hand_tip" not in out:
                w, e = out[f"{s}_wrist"], out[f"{s}_elbow"]
                out[f"{s}_hand_tip"] = w + 0.6 * (w - e) / np.linalg.norm(w - e, axis=1, keepdims=True) * 0.3
            if f"{s}_toe" not in out:
                a = out[f"{s}_ankle"]
                out[f"{s}_toe"] = a + np.array([0.0, -0.13, -0.06]) * self.leg_length() / 0.8
        n, c = out["neck"], out["chest"]
        d = (n - c) / np.linalg.norm(n - c, axis=1, keepdims=True)
        if "head" not in out:
            out["head"] = n + d * 0.1 * self.leg_length()
        if "head_top" not in out:
            out["head_top"] = out["head"] + d * 0.25 * self.leg_length()
        return out

    def bone_lengths(self):
        """Distance of each robot joint from its parent joint (metres), from frame medians
        (constant for single-bone chains; the median absorbs collar and spine play)."""
        L = {}
        for j, p in JOINT_PARENT.items():
            if p is not None:
                L[j] = float(np.median(np.linalg.norm(self.positions[j] - self.positions[p], axis=1)))
        return L

    def rest_joints(self, template=None):
        """Rest positions {robot joint: (3,)} for `human_from_joints`: the template's directions
        (default: the filmed mesh's A-pose with straight limbs, facing -Y) with this skeleton's bone lengths; the
        pelvis at the template's height scaled by the leg length. The joints on the pelvis
        (abdomen, hips) and on the chest (neck, shoulders) keep the skeleton's own layout (median
        over frames in the origin joint's frame), turned as a whole to fit the template, so
        those segments stay rigid."""
        template = REST_TEMPLATE if template is None else template
        L = self.bone_lengths()
        t = {k: np.asarray(v, float) for k, v in template.items()}
        leg_t = np.mean([np.linalg.norm(t[f"{s}_knee"] - t[f"{s}_hip"]) +
                         np.linalg.norm(t[f"{s}_ankle"] - t[f"{s}_knee"]) for s in SIDES])
        leg = np.mean([L[f"{s}_knee"] + L[f"{s}_ankle"] for s in SIDES])
        rest = {"pelvis": np.array([t["pelvis"][0], t["pelvis"][1], t["pelvis"][2] * leg / leg_t])}
        fixed = {}
        for origin, kids in (("pelvis", ("abdomen", "left_hip", "right_hip")),
                             ("chest", ("neck", "left_shoulder", "right_shoulder"))):
            u = self._local_layout(origin, kids)
            dst = np.array([(t[c] - t[origin]) / np.linalg.norm(t[c] - t[origin]) * np.linalg.norm(u[i])
                            for i, c in enumerate(kids)])
            R = _kabsch(u, dst)
            for i, c in enumerate(kids):
                fixed[c] = R @ u[i]
        for j in _joint_order()[1:]:
            p = JOINT_PARENT[j]
            if j in fixed:
                rest[j] = rest[p] + fixed[j]
            else:
                d = t[j] - t[p]
                rest[j] = rest[p] + d / np.linalg.norm(d) * L[j]
        return rest

    def _local_layout(self, origin, kids):
        """Median vectors origin -> kids in the origin's BVH joint frame (metres, Z-up axes)."""
        P = self.positions
        if origin in self.mapping and not self.mapping[origin].end:
            R = self.joint_world_rot[:, self.bvh.joint_index(self.mapping[origin].joint)]
        else:
            R = np.broadcast_to(np.eye(3), (self.n_frames, 3, 3))
        return np.array([np.median(np.einsum("nji,nj->ni", R, P[c] - P[origin]), axis=0)
                         for c in kids])


def _joint_order():
    order, todo = [], list(ROBOT_JOINTS)
    while todo:
        for j in list(todo):
            if JOINT_PARENT[j] is None or JOINT_PARENT[j] in order:
                order.append(j)
                todo.remove(j)
    return order


# --- the standard segments at rest and in motion -----------------------------------------------
def _rot_between(u, v):
    """Smallest rotation matrices taking directions u onto v (broadcast over leading axes)."""
    return Q.to_matrix(Q.between(u, v))


def _kabsch(src, dst):
    """Rotation R minimising sum |R src_i - dst_i|^2 (rows are vectors, no translation)."""
    H = np.asarray(src, float).T @ np.asarray(dst, float)
    U, _, Vt = np.linalg.svd(H)
    d = 1.0 if np.linalg.det(Vt.T @ U.T) >= 0 else -1.0
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


def segment_frame(origin, tip, hint):
    """Rest rotation (3x3, columns = segment axes in world) as the native model builds it: +Y
    from origin to tip, +Z the hint made orthogonal to Y, X = Y x Z."""
    y = np.asarray(tip, float) - np.asarray(origin, float)
    y /= np.linalg.norm(y)
    h = np.asarray(hint, float)
    z = h - h.dot(y) * y
    if np.linalg.norm(z) < 1e-3:
        alt = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        z = alt - alt.dot(y) * y
    z /= np.linalg.norm(z)
    return np.column_stack([np.cross(y, z), y, z])


class RestModel:
    """Rest frames of the standard segments from rest joint positions (Python stand-in for the
    native model's rest `world_from_segment`; `rest_rotations` can be replaced by the native
    model's so poses come out in its segment frames)."""

    def __init__(self, rest_joints, rest_rotations=None):
        self.rest_joints = {k: np.asarray(v, float) for k, v in rest_joints.items()}
        self.names = [s[0] for s in SEGMENTS]
        self.parent = [None if s[1] is None else self.names.index(s[1]) for s in SEGMENTS]
        self.origin = [s[2] for s in SEGMENTS]
        self.tip = [s[3] for s in SEGMENTS]
        self.extra = [s[4] for s in SEGMENTS]
        if rest_rotations is None:
            rest_rotations = [segment_frame(self.rest_joints[s[2]], self.rest_joints[s[3]], s[5])
                              for s in SEGMENTS]
        self.rest_rot = [np.asarray(r, float) for r in rest_rotations]

    def joint_positions(self, deltas, root):
        """Joint positions {robot joint: (n, 3)} from per-segment world delta rotations
        (n, S, 3, 3) (world_from_segment(t) = delta @ rest) and root positions (n, 3)."""
        out = {"pelvis": np.asarray(root, float)}
        seg_of_origin = {o: k for k, o in enumerate(self.origin)}
        for j in _joint_order()[1:]:
            p = JOINT_PARENT[j]
            k = seg_of_origin[p]  # every inner joint is the origin of the segment carrying it
            d = self.rest_joints[j] - self.rest_joints[p]
            out[j] = out[p] + np.einsum("nij,j->ni", deltas[:, k], d)
        return out

    def local_from_deltas(self, deltas):
        """Pose rotations relative to rest (n, S, 4) (w, x, y, z), as pose bones take them."""
        n, S = deltas.shape[:2]
        L = np.empty((n, S, 3, 3))
        for k in range(S):
            Rr = self.rest_rot[k]
            Dp = np.broadcast_to(np.eye(3), (n, 3, 3)) if self.parent[k] is None else deltas[:, self.parent[k]]
            L[:, k] = Rr.T @ np.swapaxes(Dp, 1, 2) @ deltas[:, k] @ Rr
        return Q.quat_from_matrix(L)

    def deltas_from_local(self, quats):
        n, S = quats.shape[:2]
        L = Q.matrix_from_quat(quats)
        D = np.empty((n, S, 3, 3))
        for k in range(S):
            Rr = self.rest_rot[k]
            Dp = np.broadcast_to(np.eye(3), (n, 3, 3)) if self.parent[k] is None else D[:, self.parent[k]]
            D[:, k] = Dp @ Rr @ L[:, k] @ Rr.T
        return D


def transfer(skel, rest_model, reference_frame=0):
    """World delta rotations (n, S, 3, 3) of the standard segments that move the rest model
    like the mocap skeleton: each segment turns with its origin joint's BVH rotation
    (rotation transfer: delta(t) = R_bvh(t) A, with A fixed at `reference_frame` as the
    smallest turn from rest), then the remaining swing is taken out so its tip joint lies on
    the mocap one's direction. Segments with side joints (pelvis, chest) are fitted to all their
    joints (Kabsch). Returns (deltas, root positions (n, 3))."""
    P = skel.positions
    n = skel.n_frames
    S = len(rest_model.names)
    D = np.empty((n, S, 3, 3))
    rj = rest_model.rest_joints
    for k in range(S):
        o, tip, extra = rest_model.origin[k], rest_model.tip[k], rest_model.extra[k]
        targets = (tip,) + tuple(extra)
        src = np.array([rj[t] - rj[o] for t in targets])
        if extra:
            for f in range(n):
                dst = np.array([P[t][f] - P[o][f] for t in targets])
                D[f, k] = _kabsch(src, dst)
            continue
        bj = skel.bvh.joint_index(skel.mapping[o].joint) if o in skel.mapping else None
        d_rest = src[0]
        if bj is None:
            D[:, k] = _rot_between(np.broadcast_to(d_rest, (n, 3)), P[tip] - P[o])
            continue
        Rb = skel.joint_world_rot[:, bj]
        f0 = reference_frame
        A = Rb[f0].T @ _rot_between(d_rest, P[tip][f0] - P[o][f0])
        Rt = Rb @ A
        D[:, k] = _rot_between(Rt @ d_rest, P[tip] - P[o]) @ Rt
    return D, P["pelvis"].copy()


# Segments the native model moves about one axis only (their rest-frame X): elbows and knees.
HINGES = ("forearm.L", "forearm.R", "shin.L", "shin.R")


def _rot_y(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_x(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def hinge_project(rest_model, deltas, hinge_range=(-0.1, 2.7)):
    """Make elbows and knees true hinges (rotation about their rest X only) without moving any
    joint: the upper segment turns about its own bone (which leaves the elbow/knee in place) until
    the hinge plane holds the wrist/ankle, then the hinge angle points the lower segment at it.
    The hand/foot keeps its world rotation. Returns new deltas (n, S, 3, 3)."""
    D = np.array(deltas, dtype=float)
    names = rest_model.names
    Rr = rest_model.rest_rot
    for c_name in HINGES:
        if c_name not in names:
            continue
        c = names.index(c_name)
        k = rest_model.parent[c]
        P_c = Rr[k].T @ Rr[c]                       # child rest frame in the parent's frame
        m = P_c[:, 0]                               # hinge axis in the parent's frame
        lower = np.linalg.norm(rest_model.rest_joints[rest_model.tip[c]] - rest_model.rest_joints[rest_model.origin[c]])
        for f in range(D.shape[0]):
            Wk = D[f, k] @ Rr[k]
            Wc = D[f, c] @ Rr[c]
            v = Wc[:, 1]                            # lower bone direction to keep
            vk = Wk.T @ v
            A = m[0] * vk[0] + m[2] * vk[2]
            B = m[2] * vk[0] - m[0] * vk[2]
            C = m[1] * vk[1]
            r = np.hypot(A, B)
            base = np.arctan2(B, A)
            if r < 1e-12:
                phis = [0.0]
            elif abs(C) <= r:
                delta = np.arccos(np.clip(-C / r, -1.0, 1.0))
                phis = [base + delta, base - delta]
            else:
                phis = [base + (np.pi if C > 0 else 0.0)]
            best = None
            for phi in phis:
                phi = (phi + np.pi) % (2 * np.pi) - np.pi
                Wk2 = Wk @ _rot_y(phi)
                dc = (Wk2 @ P_c).T @ v
                theta = np.arctan2(dc[2], dc[1])
                inside = hinge_range[0] <= theta <= hinge_range[1]
                cost = (0 if inside else 10) + abs(phi)
                if best is None or cost < best[0]:
                    best = (cost, Wk2, theta)
            _, Wk2, theta = best
            D[f, k] = Wk2 @ Rr[k].T
            D[f, c] = Wk2 @ P_c @ _rot_x(theta) @ Rr[c].T
        del lower
    return D


def leg_length(bvh):
    """Thigh + shin length in file units from the automatic joint mapping, or None."""
    try:
        m = auto_map(bvh.names)
    except ValueError:
        return None
    for side in ("left", "right"):
        names = [m.get(f"{side}_{j}") for j in ("hip", "knee", "ankle")]
        if all(n is not None and n.end is False for n in names):
            P = bvh.rest_positions()
            hip, knee, ankle = (P[bvh.joint_index(n.joint)] for n in names)
            return float(np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee))
    return None


def detect_unit(bvh):
    """(unit name, metres per unit) of a BVH from its leg, found by joint names (Bvh.detect_unit)."""
    return bvh.detect_unit(leg_length(bvh))
