"""The robot model on a Blender armature: an armature whose bones are the segments (built by
`create_robot_armature`) or an existing rig mapped onto it (`joints_from_rig`), and the glue that
reads and writes model poses and tracked Actions on such an armature (ops/, jobs/, the demo).

Stored on the armature object (`obj.reenact`, blender/props.py): `model_json` = the model
description (segments in armature space, landmarks; core.trackjob.describe), `bone_map` =
segment -> bone. Solid sizes live as custom properties on the pose bones (`solid_type`,
`solid_length`, `solid_radii_base`, `solid_radii_tip`) so tracking uses what the artist sees;
Update Solids rebuilds the display mesh after editing them.
"""
import json

import bpy
import numpy as np

from ..core import posecurve, rig, solids
from . import prefs
from ..core.errors import ReenactError
from . import actions, compat
from mathutils import Matrix

SOLIDS_SUFFIX = " Solids"
RESIDUAL_PROP = "reenact_residual"


class RigError(ReenactError):
    pass


# -- model description on the armature --------------------------------------------------------

def _desc(obj):
    if not obj.reenact.model_json:
        raise RigError(f"armature '{obj.name}' is not a robot model (Add Robot Model or Map Rig)")
    return json.loads(obj.reenact.model_json)


def bone_of(obj):
    return {m.name: m.bone for m in obj.reenact.bone_map if m.bone}


def model_description(obj):
    """The model (core.trackjob format) with the solids as currently set on the pose bones."""
    desc = _desc(obj)
    bones = bone_of(obj)
    for s in desc["segments"]:
        s["bone"] = bones.get(s["name"])
        pb = obj.pose.bones.get(s["bone"]) if s["bone"] else None
        if pb is not None and "solid_length" in pb:
            solid = s["solid"]
            solid["type"] = str(pb.get("solid_type", solid["type"]))
            solid["length"] = float(pb["solid_length"])
            solid["radii_base"] = [float(x) for x in pb.get("solid_radii_base", solid["radii_base"])]
            solid["radii_tip"] = [float(x) for x in pb.get("solid_radii_tip", solid["radii_tip"])]
    return desc


def segment_names(obj):
    try:
        return [s["name"] for s in _desc(obj)["segments"]]
    except RigError:
        return []


def landmark_names(obj):
    try:
        return [l["name"] for l in _desc(obj)["landmarks"]]
    except RigError:
        return []


def _rig_map(obj, desc=None):
    desc = desc or model_description(obj)
    bones = [(b.name, b.parent.name if b.parent else None, np.array(b.matrix_local)) for b in obj.data.bones]
    try:
        return posecurve.RigMap(desc["segments"], bones)
    except ValueError as exc:
        raise RigError(f"armature '{obj.name}': {exc}") from None


def read_pose(obj):
    """The armature's current pose as a model pose dict."""
    bpy.context.view_layer.update()
    mats = {pb.name: np.array(pb.matrix) for pb in obj.pose.bones}
    return _rig_map(obj).model_pose(mats)


def apply_pose(obj, pose):
    """Set the pose bones from a model pose dict."""
    basis = _rig_map(obj).bone_pose(pose)
    for name, (q, loc) in basis.items():
        pb = obj.pose.bones[name]
        if name not in set(bone_of(obj).values()):
            continue
        pb.rotation_mode = 'QUATERNION'
        pb.rotation_quaternion = [float(x) for x in q]
        if pb.parent is None or not pb.bone.use_connect:
            if np.any(np.abs(loc) > 0) or pb.parent is None:
                pb.location = [float(x) for x in loc]
    bpy.context.view_layer.update()


def key_pose(obj, frame):
    """Insert keys for the mapped bones at a frame (so scrubbing shows the aligned pose)."""
    root = _root_bone(obj)
    for bone in bone_of(obj).values():
        pb = obj.pose.bones.get(bone)
        if pb is None:
            continue
        pb.keyframe_insert("rotation_quaternion", frame=frame, group=bone)
        if bone == root:
            pb.keyframe_insert("location", frame=frame, group=bone)


def _root_bone(obj):
    desc = _desc(obj)
    root = next(s for s in desc["segments"] if s["parent"] < 0)
    return bone_of(obj).get(root["name"])


def segment_world(obj, pose=None):
    """{segment: 4x4 world (scene) matrix} at a pose (default: the current one)."""
    rm = _rig_map(obj)
    pose = pose or read_pose(obj)
    world_from_arm = np.array(obj.matrix_world)
    return {s["name"]: world_from_arm @ m for s, m in zip(rm.segments, rm.world_from_segments(pose))}


def landmarks_armature(obj, pose=None):
    """{landmark: armature-space position} at a pose."""
    desc = model_description(obj)
    rm = _rig_map(obj, desc)
    world = rm.world_from_segments(pose or read_pose(obj))
    out = {}
    for l in desc["landmarks"]:
        m = world[l["segment"]]
        out[l["name"]] = m[:3, :3] @ np.asarray(l["p_segment"], float) + m[:3, 3]
    return out


def project_landmarks(obj, camera, cam_from_world):
    """{landmark: [x, y] pixels} of the current pose through a shot camera (armature space)."""
    cfw = np.asarray(cam_from_world, float)
    f = camera["focal_px"]
    cx, cy = camera.get("principal", [camera["size"][0] / 2, camera["size"][1] / 2])
    out = {}
    for name, p in landmarks_armature(obj).items():
        c = cfw[:3, :3] @ p + cfw[:3, 3]
        if c[2] > 1e-6:
            out[name] = [f * c[0] / c[2] + cx, f * c[1] / c[2] + cy]
    return out


def segment_head(obj, segment):
    m = segment_world(obj)[segment]
    return tuple(float(x) for x in m[:3, 3])


def walking_direction(obj):
    """World direction of travel between the first and last keyframes, else the model's front."""
    kfs = list(obj.reenact.keyframes)
    if len(kfs) >= 2:
        a = np.array(json.loads(kfs[0].pose_json)["root_translation"])
        b = np.array(json.loads(kfs[-1].pose_json)["root_translation"])
        d = np.array(obj.matrix_world)[:3, :3] @ (b - a)
        d[2] = 0
        if np.linalg.norm(d) > 0.05:
            return tuple(d / np.linalg.norm(d))
    d = np.array(obj.matrix_world)[:3, :3] @ np.array([0, -1.0, 0])
    return tuple(d / np.linalg.norm(d))


def plane_in_armature_space(obj, plane_obj):
    """{point, normal} of a plane object (local Z is the normal) in the armature's space."""
    arm_from_world = np.linalg.inv(np.array(obj.matrix_world))
    m = arm_from_world @ np.array(plane_obj.matrix_world)
    n = np.linalg.inv(m[:3, :3]).T @ np.array([0, 0, 1.0])
    return {"point": [float(x) for x in m[:3, 3]], "normal": [float(x) for x in n / np.linalg.norm(n)]}


def direction_in_armature_space(obj, empty):
    arm_from_world = np.linalg.inv(np.array(obj.matrix_world))
    d = (arm_from_world @ np.array(empty.matrix_world))[:3, :3] @ np.array([0, 0, 1.0])
    return [float(x) for x in d / np.linalg.norm(d)]


def contact_point(obj, segment):
    """The point of a segment's solid that touches the floor at rest (segment frame): the lowest
    vertex of its display mesh, so contact uses the shape the artist sees."""
    desc = model_description(obj)
    s = next(x for x in desc["segments"] if x["name"] == segment)
    so = s["solid"]
    verts, _ = solids.solid_mesh(so["type"], so["length"], so["radii_base"], so["radii_tip"])
    rest = np.asarray(s["world_from_segment_rest"], float)
    world_z = [(rest[:3, :3] @ np.asarray(v))[2] for v in verts]
    low = [v for v, z in zip(verts, world_z) if z <= min(world_z) + 0.01]
    return [float(x) for x in np.mean(np.asarray(low), axis=0)]


# -- Actions -------------------------------------------------------------------------------------

def action_samples(obj, action):
    """{frame: {"pose", "residual"}} read back from a tracked Action (for sub-range re-tracks)."""
    rm = _rig_map(obj)
    root_bone = _root_bone(obj)
    fc = {(c.data_path, c.array_index): c for c in actions.curves(action)}
    frames = set()
    for c in actions.curves(action):
        frames.update(int(round(k.co[0])) for k in c.keyframe_points)
    out = {}
    for f in sorted(frames):
        basis = {}
        for seg, bone in rm.bone_of.items():
            if not bone:
                continue
            path = f'pose.bones["{bone}"].rotation_quaternion'
            q = [fc[(path, i)].evaluate(f) if (path, i) in fc else (1.0 if i == 0 else 0.0) for i in range(4)]
            lpath = f'pose.bones["{bone}"].location'
            loc = [fc[(lpath, i)].evaluate(f) if (lpath, i) in fc else 0.0 for i in range(3)]
            basis[bone] = (q, loc if bone == root_bone else [0, 0, 0])
        pose = rm.model_pose(_pose_matrices(rm, basis))
        res = fc.get((f'["{RESIDUAL_PROP}"]', 0))
        out[f] = {"pose": pose, "residual": res.evaluate(f) if res else 0.0}
    return out


def _pose_matrices(rm, basis):
    mats = {}
    for name, parent, rest in rm.bones:
        q, loc = basis.get(name, ([1, 0, 0, 0], [0, 0, 0]))
        b = posecurve.rigid(posecurve.quat_to_matrix(q), loc)
        mats[name] = (mats[parent] @ posecurve.inv_rigid(rm.bone_rest[parent]) @ rest if parent else rest) @ b
    return mats


def action_from_samples(obj, samples, name):
    """A new Action with one key per frame: per mapped bone rotation_quaternion, the root bone's
    location, and the per-frame residual as an animated custom property (Graph Editor curve)."""
    rm = _rig_map(obj)
    root_bone = _root_bone(obj)
    frames = sorted(samples)
    action = actions.new_action(name)
    per_bone = {}
    for f in frames:
        for bone, (q, loc) in rm.bone_pose(samples[f]["pose"]).items():
            if bone in rm.segment_of_bone:
                per_bone.setdefault(bone, ([], []))
                per_bone[bone][0].append(q)
                per_bone[bone][1].append(loc)
    for bone, (qs, locs) in per_bone.items():
        qs = posecurve.make_continuous(qs)
        _curves(action, f'pose.bones["{bone}"].rotation_quaternion', bone, frames, np.asarray(qs))
        if bone == root_bone:
            _curves(action, f'pose.bones["{bone}"].location', bone, frames, np.asarray(locs))
    # keyed only where the tracker measured one: an interpolated frame has no residual, not 0
    measured = [f for f in frames if samples[f].get("residual") is not None
                and np.isfinite(samples[f]["residual"])]
    if measured:
        _curves(action, f'["{RESIDUAL_PROP}"]', "Reenact", measured,
                np.asarray([[samples[f]["residual"]] for f in measured], float))
    for bone in per_bone:
        obj.pose.bones[bone].rotation_mode = 'QUATERNION'
    if RESIDUAL_PROP not in obj:
        obj[RESIDUAL_PROP] = 0.0
    return action


def _curves(action, path, group, frames, values):
    for i in range(values.shape[1]):
        c = actions.new_fcurve(action, path, i, group)
        c.keyframe_points.add(len(frames))
        co = np.empty(2 * len(frames))
        co[0::2] = frames
        co[1::2] = values[:, i]
        c.keyframe_points.foreach_set("co", co.tolist())
        c.keyframe_points.foreach_set("interpolation", [1] * len(frames))  # LINEAR
        c.update()


# -- building the armature ---------------------------------------------------------------------

def _solid_material():
    mat = bpy.data.materials.get("Reenact Solids")
    if mat is not None:
        return mat
    mat = bpy.data.materials.new("Reenact Solids")
    mat.diffuse_color = (0.85, 0.55, 0.3, 0.6)  # viewport: see-through over the clip
    compat.set_blend_transparent(mat)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = nodes.get("Principled BSDF")
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 12.0
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.25, 0.12, 0.05, 1)
    ramp.color_ramp.elements[1].color = (0.95, 0.8, 0.6, 1)
    links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    if bsdf is not None:
        links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def build_solids_mesh(obj, desc=None):
    """(Re)build the display mesh of the solids, skinned rigidly to the bones playing the segments."""
    desc = desc or model_description(obj)
    name = obj.name + SOLIDS_SUFFIX
    verts, faces, groups = [], [], []
    for s in desc["segments"]:
        bone = s.get("bone")
        if not bone:
            continue
        so = s["solid"]
        v, f = solids.solid_mesh(so["type"], so["length"], so["radii_base"], so["radii_tip"])
        rest = np.asarray(s["world_from_segment_rest"], float)
        base = len(verts)
        verts += [tuple(rest[:3, :3] @ np.asarray(p) + rest[:3, 3]) for p in v]
        faces += [tuple(base + i for i in face) for face in f]
        groups.append((bone, range(base, len(verts))))
    mesh_obj = bpy.data.objects.get(name)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    mesh.materials.append(_solid_material())
    if mesh_obj is None:
        mesh_obj = bpy.data.objects.new(name, mesh)
        for coll in obj.users_collection:
            coll.objects.link(mesh_obj)
    else:
        old = mesh_obj.data
        mesh_obj.data = mesh
        if old.users == 0:
            bpy.data.meshes.remove(old)
        mesh_obj.vertex_groups.clear()
    # Not parented: the Armature modifier alone carries it with the armature (parent plus
    # modifier was not drawn by Blender 3.4's viewport here, though it rendered).
    mesh_obj.parent = obj
    mesh_obj.matrix_parent_inverse.identity()
    mesh_obj.matrix_basis.identity()
    for bone, idx in groups:
        vg = mesh_obj.vertex_groups.new(name=bone)
        vg.add(list(idx), 1.0, 'REPLACE')
    mod = next((m for m in mesh_obj.modifiers if m.type == 'ARMATURE'), None) or \
        mesh_obj.modifiers.new("Armature", 'ARMATURE')
    mod.object = obj
    mesh_obj.hide_select = True  # pose the armature, not the mesh
    mesh_obj.show_transparent = True
    return mesh_obj


def _set_solid_props(obj, desc):
    for s in desc["segments"]:
        pb = obj.pose.bones.get(s.get("bone") or "")
        if pb is None:
            continue
        so = s["solid"]
        pb["solid_type"] = so["type"]
        pb["solid_length"] = float(so["length"])
        pb["solid_radii_base"] = [float(x) for x in so["radii_base"]]
        pb["solid_radii_tip"] = [float(x) for x in so["radii_tip"]]
        for key, desc_text in (("solid_length", "Solid length along the bone (m)"),
                               ("solid_radii_base", "Solid half-axes (x, z) at the joint (m)"),
                               ("solid_radii_tip", "Solid half-axes (x, z) at the tip (m)")):
            try:
                pb.id_properties_ui(key).update(description=desc_text, min=0.0, soft_max=1.0)
            except (AttributeError, TypeError):
                pass


def _copy_settings_from_prefs(obj, context):
    p = prefs.get(context)
    if p is None:
        return
    a = obj.reenact
    a.mode, a.pyramid_levels, a.points_per_pixel, a.iterations = \
        p.tracker_mode, p.pyramid_levels, p.points_per_pixel, p.iterations


def create_robot_armature(context, desc, name="Robot", location=(0, 0, 0)):
    arm = bpy.data.armatures.new(name)
    arm.display_type = 'STICK'
    obj = bpy.data.objects.new(name, arm)
    obj.location = location
    context.scene.collection.objects.link(obj)
    # not show_in_front: Blender 3.4 then hides the solids drawn at the same place
    view_layer = context.view_layer
    for o in compat.view_layer_objects(view_layer):
        o.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        ebs = []
        for s in desc["segments"]:
            eb = arm.edit_bones.new(s["name"])
            eb.head = (0, 0, 0)
            eb.tail = (0, max(s["solid"]["length"], 0.02), 0)
            eb.matrix = Matrix(s["world_from_segment_rest"])
            eb.length = max(s["solid"]["length"], 0.02)
            if s["parent"] >= 0:
                eb.parent = ebs[s["parent"]]
            ebs.append(eb)
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')
    # Blender stores bone matrices in float32: RigMap's segment->bone offset absorbs the noise
    for s in desc["segments"]:
        s["bone"] = s["name"]
    a = obj.reenact
    a.is_robot_model = True
    for s in desc["segments"]:
        m = a.bone_map.add()
        m.name, m.bone = s["name"], s["name"]
    for pb in obj.pose.bones:
        pb.rotation_mode = 'QUATERNION'
    _store_desc(obj, desc)
    _set_solid_props(obj, desc)
    _copy_settings_from_prefs(obj, context)
    build_solids_mesh(obj, desc)
    return obj


def _store_desc(obj, desc):
    keep = {k: v for k, v in desc.items()}
    keep["segments"] = [{k: v for k, v in s.items() if k != "bone"} for s in desc["segments"]]
    obj.reenact.model_json = json.dumps(keep)


def joints_from_rig(obj, mapping):
    """Rest joint positions (armature space) of a rig: a segment starts at its bone's head; tips
    (head_top, hand_tip, toe) are the end bones' tails."""
    bones = obj.data.bones
    roles = rig.guess_roles(list(mapping.keys()))
    by_role = {role: mapping[seg] for role, seg in roles.items()}
    starts = {"pelvis": "pelvis", "abdomen": "abdomen", "chest": "chest", "neck": "neck", "head": "head"}
    joints = {}
    for role, joint in starts.items():
        if role in by_role:
            joints[joint] = bones[by_role[role]].head_local
    if "head" in by_role:
        joints["head_top"] = bones[by_role["head"]].tail_local
    for side in rig.SIDES:
        for role, joint in (("upper_arm", "shoulder"), ("forearm", "elbow"), ("hand", "wrist"),
                            ("thigh", "hip"), ("shin", "knee"), ("foot", "ankle")):
            b = by_role.get(f"{side}_{role}")
            if b:
                joints[f"{side}_{joint}"] = bones[b].head_local
        if f"{side}_hand" in by_role:
            joints[f"{side}_hand_tip"] = bones[by_role[f"{side}_hand"]].tail_local
        toe = by_role.get(f"{side}_toe")
        if toe:
            joints[f"{side}_toe"] = bones[toe].tail_local
        elif f"{side}_foot" in by_role:
            joints[f"{side}_toe"] = bones[by_role[f"{side}_foot"]].tail_local
    return {k: [float(x) for x in v] for k, v in joints.items()}
