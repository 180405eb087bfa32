# Writes this sample's tiny action library of hand-keyed actions on the robot model:
#   blender -b --factory-startup --addons reenact --python make_library.py -- [OUT.blend]
# (default: actions.blend beside this file). walk (1 m in 24 frames), turn (90 deg left in 20),
# stand (10), hit (a right-arm swing in 12). Keys are set through the bones' rest frames, so the
# same script works for any armature whose bones are the robot model's segments.
import math
import os
import sys

import bpy
from mathutils import Matrix, Quaternion, Vector

HERE = os.path.dirname(os.path.abspath(__file__))


def _key(action, bone, channel, frame, values):
    path = f'pose.bones["{bone}"].{channel}'
    for i, v in enumerate(values):
        fc = action.fcurves.find(path, index=i) or action.fcurves.new(path, index=i, action_group=bone)
        fc.keyframe_points.insert(frame, v).interpolation = 'BEZIER'


def key_root(action, obj, frame, offset, yaw):
    """Root segment moved by `offset` (armature space) and turned `yaw` about +Z."""
    root = next(b for b in obj.data.bones if b.parent is None)
    r = root.matrix_local.to_3x3()
    _key(action, root.name, "location", frame, r.inverted() @ Vector(offset))
    _key(action, root.name, "rotation_quaternion", frame,
         (r.inverted() @ Matrix.Rotation(yaw, 3, 'Z') @ r).to_quaternion())


def key_bend(action, bone, frame, angle, axis=(1, 0, 0)):
    """A rotation about the segment's own axis (+X: the flexion hinge of knees and elbows)."""
    _key(action, bone, "rotation_quaternion", frame, Quaternion(axis, angle))


def make_actions(obj):
    acts = {}
    walk = bpy.data.actions.new("walk")
    for f in range(1, 26, 2):
        u = (f - 1) / 24.0
        s = math.sin(2 * math.pi * u)
        key_root(walk, obj, f, (0, -u, 0.025 * math.cos(4 * math.pi * u)), 0.0)
        key_bend(walk, "thigh.L", f, -0.45 * s)
        key_bend(walk, "thigh.R", f, 0.45 * s)
        key_bend(walk, "shin.L", f, 0.7 * max(0.0, s))
        key_bend(walk, "shin.R", f, 0.7 * max(0.0, -s))
        key_bend(walk, "upper_arm.L", f, 0.35 * s)
        key_bend(walk, "upper_arm.R", f, -0.35 * s)
    acts["walk"] = walk
    turn = bpy.data.actions.new("turn")
    for f in range(1, 22, 4):
        u = (f - 1) / 20.0
        key_root(turn, obj, f, (0, 0, 0), math.radians(90) * (3 * u * u - 2 * u ** 3))
        key_bend(turn, "thigh.L", f, -0.2 * math.sin(math.pi * u))
        key_bend(turn, "shin.L", f, 0.4 * math.sin(math.pi * u))
    acts["turn"] = turn
    stand = bpy.data.actions.new("stand")
    for f in (1, 6, 11):
        key_root(stand, obj, f, (0, 0, -0.01 * math.sin(math.pi * (f - 1) / 10)), 0.0)
        key_bend(stand, "head", f, 0.1 * math.sin(math.pi * (f - 1) / 10))
    acts["stand"] = stand
    hit = bpy.data.actions.new("hit")
    for f, arm, elbow in ((1, 0.0, 0.0), (5, 1.2, 1.2), (8, 1.5, 0.1), (13, 0.0, 0.0)):
        key_root(hit, obj, f, (0, -0.1 * (f - 1) / 12, 0), 0.0)
        key_bend(hit, "upper_arm.R", f, arm)
        key_bend(hit, "forearm.R", f, elbow)
        key_bend(hit, "chest", f, 0.15 * arm / 1.5, axis=(0, 1, 0))
    acts["hit"] = hit
    return acts


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    out = os.path.abspath(argv[0]) if argv else os.path.join(HERE, "actions.blend")
    from reenact.blender import library
    from reenact.blender import armature
    from reenact.core import trackjob

    obj = armature.create_robot_armature(bpy.context, trackjob.standard_model(1.75), "Robot")
    if os.path.exists(out):
        os.remove(out)
    for name, act in make_actions(obj).items():
        stored = library.save_action(act, out, {"source": "hand-keyed (sample_scenes/two_walkers)",
                                                "frame_range": list(act.frame_range), "fps": 24,
                                                "model": "standard_human"},
                                     tags=("hand-keyed", name))
        print(f"reenact: stored '{stored}' in {out}")


main()
