"""Actions to and from BVH (issue 7) through core/bvh.py: a robot-model action exported and
imported back gives the same joint positions; a real Bandai Namco mocap BVH (../shared) is
retargeted onto the robot model; a truncated BVH fails with file:line."""
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from reenact.blender import action_bvh, library
from reenact.blender import actions as action_api  # noqa: E402
from reenact.blender import armature  # noqa: E402
from reenact.core import bvh as B  # noqa: E402
from reenact.core import trackjob  # noqa: E402

SAMPLE_LIB = os.path.join(_harness.ROOT, "sample_scenes", "two_walkers", "actions.blend")
OUT = os.path.join(_harness.OUT, "bvh_exchange")


def _joints(obj, action, frames):
    action_api.assign_action(obj, action)
    out = []
    for f in frames:
        bpy.context.scene.frame_set(f)
        out.append([np.array(obj.matrix_world @ pb.tail) for pb in obj.pose.bones] +
                   [np.array(obj.matrix_world @ pb.head) for pb in obj.pose.bones])
    return np.array(out)


class BvhExchange(unittest.TestCase):
    def setUp(self):
        os.makedirs(OUT, exist_ok=True)
        bpy.ops.wm.read_homefile(use_empty=True)
        self.robot = armature.create_robot_armature(bpy.context, trackjob.standard_model(1.75), "Robot")

    def test_round_trip(self):
        acts = library.load_actions(SAMPLE_LIB, ["walk", "hit"])
        for name, act in acts.items():
            path = os.path.join(OUT, f"{name}.bvh")
            n = action_bvh.export_bvh(self.robot, act, path)
            data = B.load(path)
            self.assertEqual(data.n_frames, n)
            self.assertIn("UpperLeg_L", data.names)
            back = action_bvh.import_bvh(self.robot, path, name=f"{name}_back",
                                         frame_start=int(act.frame_range[0]))
            self.assertEqual(back["reenact"]["import"], "direct")
            frames = range(int(act.frame_range[0]), int(act.frame_range[1]) + 1)
            orig = _joints(self.robot, act, frames)
            err = np.abs(orig - _joints(self.robot, back, frames)).max()
            self.assertGreater(np.abs(orig - orig[0]).max(), 0.3)  # the action does move
            print(f"reenact: BVH round trip of '{name}' ({n} frames): largest joint error {err * 1000:.2f} mm")
            self.assertLess(err, 0.002)

    def test_import_into_the_panels_library(self):
        # "Save to Library" stores into the library the Action Library panel shows
        path = os.path.join(OUT, "walk_for_library.bvh")
        action_bvh.export_bvh(self.robot, library.load_actions(SAMPLE_LIB, ["walk"])["walk"], path)
        lib = os.path.join(OUT, "imported_library.blend")
        if os.path.exists(lib):
            os.remove(lib)
        bpy.context.scene.reenact_library.path = lib
        bpy.context.view_layer.objects.active = self.robot
        self.assertEqual(bpy.ops.reenact.import_bvh(filepath=path, name="walk_in", to_library=True), {'FINISHED'})
        self.assertEqual(library.library_names(lib), ["walk_in"])

    def test_retarget_real_mocap(self):
        path = _harness.shared_path("data", "mocap", "bandai_dataset-1_walk_normal_001.bvh")
        if path is None:
            self.skipTest("../shared/data/mocap absent")
        act = action_bvh.import_bvh(self.robot, path)
        self.assertEqual(act["reenact"]["import"], "retarget")
        n = act["reenact"]["frames"]
        self.assertGreater(n, 30)
        pos = _joints(self.robot, act, [1, n])
        travel = np.linalg.norm((pos[1] - pos[0])[:, :2], axis=1).mean()
        print(f"reenact: Bandai walk retargeted: {n} frames, pelvis travels {travel:.2f} m")
        self.assertGreater(travel, 0.5)
        # feet stay near the floor over the walk (height of the lowest joint per frame)
        low = _joints(self.robot, act, range(1, n + 1, 5))[:, :, 2].min(axis=1)
        self.assertLess(np.abs(low - np.median(low)).max(), 0.25)

    def test_truncated_bvh_and_operator_errors(self):
        path = os.path.join(OUT, "walk.bvh")
        acts = library.load_actions(SAMPLE_LIB, ["walk"])
        action_bvh.export_bvh(self.robot, acts["walk"], path)
        text = open(path).read()
        bad = os.path.join(OUT, "truncated.bvh")
        with open(bad, "w") as f:
            f.write(text[: len(text) // 2])
        with self.assertRaises(B.BvhError) as err:
            action_bvh.import_bvh(self.robot, bad)
        self.assertIn("truncated.bvh:", str(err.exception))
        before = len(bpy.data.actions)
        bpy.context.view_layer.objects.active = self.robot
        with self.assertRaises(RuntimeError) as op_err:
            bpy.ops.reenact.import_bvh(filepath=bad)
        self.assertIn("truncated.bvh:", str(op_err.exception))
        self.assertEqual(len(bpy.data.actions), before)
        self.assertEqual(bpy.ops.reenact.import_bvh(filepath=path, name="walk_in"), {'FINISHED'})
        self.assertEqual(bpy.ops.reenact.export_bvh(filepath=os.path.join(OUT, "again.bvh")), {'FINISHED'})


if __name__ == "__main__":
    _harness.run()
