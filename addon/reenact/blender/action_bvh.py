"""Actions to and from BVH (seed §5.1's exchange with other tools), through core/bvh.py (the one
BVH reader/writer, shared with the benchmark).

Export writes the armature's skeleton as BVH joints (a joint per bone, at the bone's head,
rest pose = the armature's rest, identity rest rotations), robot-model segments under the
common names (Hips, Spine, Chest, UpperArm_L, LowerLeg_R, ...), Y up, centimetres, one frame per
action frame. Import goes back exactly when the BVH's joints are the armature's bones (our own
exports); any other skeleton (CMU, Bandai, Mixamo, DAZ names, or a mapping file) is retargeted
onto a robot-model armature by core/skeleton_map's rotation transfer.
"""
import os

import bpy
import numpy as np

from ..core import bvh as B
from ..core import quat as Q
from ..core import skeleton_map as sm
from ..core.errors import ReenactError
from . import actions
from ..blender import armature

# Robot-model segment -> BVH joint name (a BVH joint is the segment that starts there).
EXPORT_NAMES = {
    "pelvis": "Hips", "abdomen": "Spine", "chest": "Chest", "neck": "Neck", "head": "Head",
    "upper_arm.L": "UpperArm_L", "forearm.L": "LowerArm_L", "hand.L": "Hand_L",
    "upper_arm.R": "UpperArm_R", "forearm.R": "LowerArm_R", "hand.R": "Hand_R",
    "thigh.L": "UpperLeg_L", "shin.L": "LowerLeg_L", "foot.L": "Foot_L",
    "thigh.R": "UpperLeg_R", "shin.R": "LowerLeg_R", "foot.R": "Foot_R",
}
CM = 100.0
_C = B.Z_UP_FROM_BVH  # z_up = C @ bvh


class BvhExchangeError(ReenactError):
    pass


def _bones_depth_first(arm):
    out = []

    def visit(b):
        out.append(b)
        for c in b.children:
            visit(c)
    for b in arm.bones:
        if b.parent is None:
            visit(b)
    return out


def _rest_rot(bone):
    return np.array(bone.matrix_local.to_3x3(), float)


def export_bvh(obj, action, path, fps=None):
    """Write `action` played on armature `obj` as a BVH file; returns the number of frames."""
    if obj is None or obj.type != 'ARMATURE':
        raise BvhExchangeError("BVH export needs an armature (a character)")
    bones = _bones_depth_first(obj.data)
    index = {b.name: i for i, b in enumerate(bones)}
    names = [EXPORT_NAMES.get(b.name, b.name) if all(x.name in EXPORT_NAMES for x in bones) else b.name
             for b in bones]
    joints = []
    for i, b in enumerate(bones):
        head = np.array(b.head_local, float)
        offset = head if b.parent is None else head - np.array(b.parent.head_local, float)
        end = None
        if not b.children:
            end = _C.T @ (np.array(b.tail_local, float) - head) * CM
        joints.append(B.Joint(names[i], -1 if b.parent is None else index[b.parent.name],
                              _C.T @ offset * CM, (), 0, end))
    scene = bpy.context.scene
    fps = fps or scene.render.fps / scene.render.fps_base
    f0, f1 = int(round(action.frame_range[0])), int(round(action.frame_range[1]))
    ad = obj.animation_data or obj.animation_data_create()
    saved = (ad.action, ad.use_nla, scene.frame_current)
    rest = [_rest_rot(b) for b in bones]
    quats, roots = [], []
    try:
        actions.assign_action(obj, action)
        ad.use_nla = False
        for f in range(f0, f1 + 1):
            scene.frame_set(f)
            D = [np.array(obj.pose.bones[b.name].matrix.to_3x3(), float) @ rest[i].T
                 for i, b in enumerate(bones)]
            local = [D[i] if b.parent is None else D[index[b.parent.name]].T @ D[i]
                     for i, b in enumerate(bones)]
            quats.append(Q.quat_from_matrix(np.array([_C.T @ L @ _C for L in local])))
            roots.append(_C.T @ np.array(obj.pose.bones[bones[0].name].head, float) * CM)
    finally:
        actions.assign_action(obj, saved[0])
        ad.use_nla = saved[1]
        scene.frame_set(saved[2])
    data = B.Bvh.from_rotations(joints, np.array(quats), np.array(roots), 1.0 / fps)
    B.dump(data, path)
    return f1 - f0 + 1


def _write_curves(action, bone, channel, frames, values):
    path = f'pose.bones["{bone}"].{channel}'
    for j in range(values.shape[1]):
        fc = actions.new_fcurve(action, path, j, bone)
        fc.keyframe_points.add(len(frames))
        co = np.empty(2 * len(frames))
        co[0::2], co[1::2] = frames, values[:, j]
        fc.keyframe_points.foreach_set("co", co.tolist())
        fc.keyframe_points.foreach_set("interpolation", [1] * len(frames))  # LINEAR
        fc.update()


def import_bvh(obj, path, name=None, mapping_path=None, frame_start=1):
    """A new Action on armature `obj` from a BVH file (one key per BVH frame from frame_start);
    metadata (source, fps, frames) in action["reenact"]. Raises BvhError / BvhExchangeError."""
    if obj is None or obj.type != 'ARMATURE':
        raise BvhExchangeError("BVH import needs an armature (a character)")
    data = B.load(path)
    bones = _bones_depth_first(obj.data)
    by_export = {EXPORT_NAMES.get(b.name, b.name): b for b in bones}
    by_bone = {b.name: b for b in bones}
    direct = all(j.name in by_export or j.name in by_bone for j in data.joints) and len(data.joints) == len(bones)
    n = data.n_frames
    frames = np.arange(n, dtype=float) + frame_start
    action = actions.new_action(name or os.path.splitext(os.path.basename(path))[0])
    root = bones[0]
    try:
        if direct:
            local, root_pos = _direct(data)
            for k, j in enumerate(data.joints):
                b = by_export.get(j.name) or by_bone[j.name]
                R = _rest_rot(b)
                L = np.einsum("ij,njk,kl->nil", _C, local[:, k], _C.T)   # BVH -> Z-up
                basis = np.einsum("ji,njk,kl->nil", R, L, R)            # R^T L R
                q = Q.make_continuous(Q.quat_from_matrix(basis), axis=0)
                _write_curves(action, b.name, "rotation_quaternion", frames, q)
                if j.parent < 0:
                    p = (root_pos @ _C.T) * sm.detect_unit(data)[1]  # file units -> metres
                    loc = (p - np.array(b.head_local, float)) @ R  # R^T (p - head)
                    _write_curves(action, b.name, "location", frames, loc)
        else:
            _retarget(obj, data, action, frames, mapping_path)
    except BaseException:
        bpy.data.actions.remove(action)
        raise
    for b in bones:
        obj.pose.bones[b.name].rotation_mode = 'QUATERNION'
    action["reenact"] = {"source": os.path.abspath(path), "fps": float(data.fps), "frames": n,
                         "import": "direct" if direct else "retarget"}
    return action


def _direct(data):
    """Per-frame local rotation matrices (n, J, 3, 3) and root positions (file units)."""
    return data.local_rotations(), np.asarray(data.local_translations()[:, 0], float)


def _retarget(obj, data, action, frames, mapping_path):
    try:
        desc = armature.model_description(obj)
    except armature.RigError as exc:
        raise BvhExchangeError(f"{data.path}: its skeleton is not this armature's; retargeting "
                               f"needs a robot-model armature ({exc})") from None
    mapping = sm.load_mapping(mapping_path) if mapping_path else None
    skel = sm.MappedSkeleton(data, mapping)
    bone_of = armature.bone_of(obj)
    rest_rot = []
    for seg in sm.SEGMENTS:
        b = obj.data.bones.get(bone_of.get(seg[0], seg[0]))
        if b is None:
            raise BvhExchangeError(f"armature '{obj.name}' has no bone for segment {seg[0]}")
        rest_rot.append(_rest_rot(b))
    rm = sm.RestModel(desc["joints"], rest_rot)
    D, root = sm.transfer(skel, rm)
    quats = rm.local_from_deltas(D)
    for k, seg in enumerate(sm.SEGMENTS):
        b = obj.data.bones[bone_of.get(seg[0], seg[0])]
        _write_curves(action, b.name, "rotation_quaternion", frames, Q.make_continuous(quats[:, k], axis=0))
        if k == 0:
            R = _rest_rot(b)
            _write_curves(action, b.name, "location", frames, (root - np.array(b.head_local, float)) @ R)
