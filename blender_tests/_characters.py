"""Test characters for the schedule / library / interference / render tests: a small symmetric
armature built like the robot model (bones == segments, facing -Y, Z up, pelvis root) and a few
hand-keyed actions with root motion. Until the robot-model operator lands, tests use these."""
import math

import bpy
from mathutils import Matrix, Vector
import _harness  # noqa: F401 (first: it puts the add-on on the path, and starts bpy as Blender)
from reenact.blender import actions as action_api

# name: (head, tail, parent) in armature space, metres; left is +X (the character faces -Y).
BONES = {
    "pelvis": ((0, 0, 1.0), (0, 0, 1.15), None),
    "chest": ((0, 0, 1.15), (0, 0, 1.5), "pelvis"),
    "head": ((0, 0, 1.5), (0, 0, 1.75), "chest"),
    "left_upper_arm": ((0.2, 0, 1.45), (0.42, 0, 1.22), "chest"),
    "left_forearm": ((0.42, 0, 1.22), (0.6, 0, 1.0), "left_upper_arm"),
    "right_upper_arm": ((-0.2, 0, 1.45), (-0.42, 0, 1.22), "chest"),
    "right_forearm": ((-0.42, 0, 1.22), (-0.6, 0, 1.0), "right_upper_arm"),
    "left_thigh": ((0.1, 0, 1.0), (0.1, 0, 0.55), "pelvis"),
    "left_shin": ((0.1, 0, 0.55), (0.1, 0, 0.08), "left_thigh"),
    "right_thigh": ((-0.1, 0, 1.0), (-0.1, 0, 0.55), "pelvis"),
    "right_shin": ((-0.1, 0, 0.55), (-0.1, 0, 0.08), "right_thigh"),
}
RADIUS = 0.08  # capsule radius given to every test segment


def make_character(name, location=(0, 0, 0), heading_deg=0.0):
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(obj)
    obj.location = location
    obj.rotation_euler = (0, 0, math.radians(heading_deg))
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    for bname, (head, tail, parent) in BONES.items():
        eb = arm.edit_bones.new(bname)
        eb.head, eb.tail, eb.roll = head, tail, 0.0
        if parent:
            eb.parent = arm.edit_bones[parent]
            eb.use_connect = False
    bpy.ops.object.mode_set(mode='OBJECT')
    for pb in obj.pose.bones:
        pb.rotation_mode = 'QUATERNION'
        # Solids as the robot model stores them (armature._set_solid_props).
        pb["solid_type"] = "capsule"
        pb["solid_length"] = pb.bone.length
        pb["solid_radii_base"] = [RADIUS, RADIUS]
        pb["solid_radii_tip"] = [RADIUS, RADIUS]
    return obj


def _key(action, bone, channel, frame, values):
    path = f'pose.bones["{bone}"].{channel}'
    for i, v in enumerate(values):
        fc = action_api.ensure_fcurve(action, path, i, bone)
        kp = fc.keyframe_points.insert(frame, v)
        kp.interpolation = 'LINEAR'


def key_root(action, frame, world_offset, yaw_rad):
    """Key the pelvis so its head moves by `world_offset` and it turns `yaw_rad` about +Z."""
    head, tail, _ = BONES["pelvis"]
    rest = Matrix.Translation(head) @ _bone_rotation(head, tail)
    r = rest.to_3x3()
    loc = r.inverted() @ Vector(world_offset)
    q = (r.inverted() @ Matrix.Rotation(yaw_rad, 3, 'Z') @ r).to_quaternion()
    _key(action, "pelvis", "location", frame, loc)
    _key(action, "pelvis", "rotation_quaternion", frame, q)


def _bone_rotation(head, tail):
    # A vertical bone (+Y along +Z, roll 0) as Blender builds it: X stays +X.
    y = (Vector(tail) - Vector(head)).normalized()
    x = Vector((1, 0, 0))
    z = x.cross(y)
    return Matrix((x, y, z)).transposed().to_4x4()


def key_bend(action, bone, frame, angle_rad, axis='X'):
    from mathutils import Quaternion

    ax = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}[axis]
    _key(action, bone, "rotation_quaternion", frame, Quaternion(ax, angle_rad))


def make_actions():
    """walk (1..25, 1 m forward), turn (1..21, +90 deg in place), stand (1..11), hit (1..13)."""
    acts = {}
    walk = action_api.new_action("walk")
    for f in range(1, 26, 4):
        u = (f - 1) / 24.0
        key_root(walk, f, (0, -1.0 * u, 0.02 * math.sin(u * 4 * math.pi)), 0.0)
        swing = 0.4 * math.sin(u * 2 * math.pi)
        key_bend(walk, "left_thigh", f, swing)
        key_bend(walk, "right_thigh", f, -swing)
    key_root(walk, 25, (0, -1.0, 0), 0.0)
    acts["walk"] = walk
    turn = action_api.new_action("turn")
    for f in range(1, 22, 5):
        u = (f - 1) / 20.0
        key_root(turn, f, (0, 0, 0), math.radians(90) * u)
    acts["turn"] = turn
    stand = action_api.new_action("stand")
    for f in (1, 11):
        key_root(stand, f, (0, 0, 0), 0.0)
        key_bend(stand, "left_upper_arm", f, 0.1 * (f - 1) / 10)
    acts["stand"] = stand
    hit = action_api.new_action("hit")
    for f, a in ((1, 0.0), (7, -1.4), (13, 0.0)):
        key_root(hit, f, (0, -0.05 * (f - 1) / 12, 0), 0.0)
        key_bend(hit, "right_upper_arm", f, a)
    acts["hit"] = hit
    for a in acts.values():
        a.use_fake_user = True
    return acts


def root_world(obj, frame):
    """World position of the character's root joint at `frame`."""
    bpy.context.scene.frame_set(frame)
    pb = obj.pose.bones["pelvis"]
    return obj.matrix_world @ pb.head


def reset_file():
    """An empty file, add-on still enabled (read_factory_settings would unload it)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    for coll in (bpy.data.objects, bpy.data.actions, bpy.data.armatures, bpy.data.meshes,
                 bpy.data.cameras, bpy.data.lights, bpy.data.materials):
        for block in list(coll):
            coll.remove(block)
