"""Issue 10 inside Blender: every operator given bad input reports one error line through
self.report (in a script: a RuntimeError holding that message, not a Python traceback) and
returns CANCELLED; the scene, the session's actions and the action library file are exactly
as before. Also a real full disk under library.save_action (RLIMIT_FSIZE in this process)."""
import hashlib
import os
import random
import resource
import shutil
import signal
import stat
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _characters as C  # noqa: E402
import _harness  # noqa: E402

import bpy  # noqa: E402
from reenact.blender import actions as action_api  # noqa: E402

from reenact.blender import library  # noqa: E402
from reenact.core.library import LibraryError, LibraryLock  # noqa: E402

DIR = os.path.join(_harness.OUT, "faults")

BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0
0 90 1 0 5 0 10 0 0
"""


def _digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


class Faults(unittest.TestCase):
    def setUp(self):
        shutil.rmtree(DIR, ignore_errors=True)
        os.makedirs(DIR)
        C.reset_file()
        self.actions = C.make_actions()
        self.lib = os.path.join(DIR, "actions.blend")
        for name in ("walk", "stand", "turn"):
            library.save_action(self.actions[name], self.lib)
        self.hero = C.make_character("hero")
        self.hero.animation_data_create()
        action_api.assign_action(self.hero, self.actions["walk"])
        bpy.context.view_layer.objects.active = self.hero
        self.hero.select_set(True)

    def tearDown(self):
        for root, dirs, files in os.walk(DIR):
            for p in dirs + files:
                os.chmod(os.path.join(root, p), 0o755)

    def write(self, name, data):
        path = os.path.join(DIR, name)
        with open(path, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)
        return path

    def state(self):
        """Everything a failed operator must leave alone."""
        objs = sorted((o.name, o.type, tuple(round(x, 9) for x in o.location),
                       o.animation_data.action.name if o.animation_data and o.animation_data.action else None,
                       len(o.animation_data.nla_tracks) if o.animation_data else 0)
                      for o in bpy.data.objects)
        acts = sorted((a.name, sum(len(fc.keyframe_points) for fc in action_api.curves(a))) for a in bpy.data.actions)
        return objs, acts, sorted(c.name for c in bpy.data.movieclips), _digest(self.lib), sorted(os.listdir(DIR))

    def assertCancelled(self, call, *needles):
        before = self.state()
        with self.assertRaises(RuntimeError) as err:
            call()
        msg = str(err.exception)
        self.assertNotIn("Traceback", msg, "an operator raised instead of reporting")
        self.assertTrue(msg.startswith("Error: "), msg)
        self.assertLessEqual(len(msg.strip().splitlines()), 1, msg)
        for n in needles:
            self.assertIn(n, msg)
        self.assertEqual(self.state(), before, "a failed operator changed the scene or the library")
        return msg

    # -- schedules ---------------------------------------------------------------------------

    def test_import_schedule_bad_files(self):
        op = bpy.ops.reenact.import_schedule
        missing = os.path.join(DIR, "absent.schedule")
        self.assertCancelled(lambda: op(filepath=missing, library=self.lib), "absent.schedule")
        for name, text, where in (
                ("syntax.schedule", "1 walk\n20 turn blend=x\n", "syntax.schedule:2:"),
                ("speed.schedule", "1 walk 0\n", "speed.schedule:1:8"),
                ("overlap.schedule", "1 walk\n30 turn\n10 stand\n", "overlap.schedule:3:"),
                ("unknown.schedule", "1 walk\n20 moonwalk\n", "unknown.schedule:2:"),
        ):
            path = self.write(name, text)
            self.assertCancelled(lambda: op(filepath=path, library=self.lib), where)
        path = self.write("bytes.schedule", b"1 w\xffalk\n")
        self.assertCancelled(lambda: op(filepath=path, library=self.lib), "bytes.schedule:1:4", "UTF-8")
        good = self.write("good.schedule", "1 walk\n20 stand hold\n")
        self.assertCancelled(lambda: op(filepath=good, library=os.path.join(DIR, "nolib.blend")), "nolib.blend")
        corrupt = self.write("corrupt.blend", random.Random(1).randbytes(3000))
        self.assertCancelled(lambda: op(filepath=good, library=corrupt), "corrupt.blend")
        self.assertCancelled(lambda: op(filepath=good, library=self.lib, character="Nobody"), "character")

    # -- BVH ---------------------------------------------------------------------------------

    def test_import_bvh_bad_files(self):
        op = bpy.ops.reenact.import_bvh
        cases = {
            "missing.bvh": None,
            "truncated.bvh": BVH[: BVH.index("MOTION") + 20],
            "channels.bvh": BVH.replace("CHANNELS 3 Zrotation", "CHANNELS 5 Zrotation"),
            "row.bvh": BVH.replace("0 90 1 0 5 0 10 0 0", "0 90 1 0 5"),
            "nan.bvh": BVH.replace("0 90 1 0 5", "0 90 nan 0 5"),
            "noise.bvh": random.Random(2).randbytes(4000),
        }
        for name, data in cases.items():
            path = os.path.join(DIR, name) if data is None else self.write(name, data)
            self.assertCancelled(lambda: op(filepath=path), name)

    def test_export_bvh_to_a_missing_folder(self):
        target = os.path.join(DIR, "no_such_dir", "walk.bvh")
        self.assertCancelled(lambda: bpy.ops.reenact.export_bvh(filepath=target), "walk.bvh")

    # -- the action library ------------------------------------------------------------------

    def test_library_operators_on_bad_libraries(self):
        self.assertCancelled(lambda: bpy.ops.reenact.library_load(library=os.path.join(DIR, "gone.blend"), name="walk"),
                             "gone.blend")
        self.assertCancelled(lambda: bpy.ops.reenact.library_load(library=self.lib, name="moonwalk"), "moonwalk")
        corrupt = self.write("corrupt.blend", random.Random(3).randbytes(3000))
        self.assertCancelled(lambda: bpy.ops.reenact.library_refresh(library=corrupt), "corrupt.blend")
        self.assertCancelled(lambda: bpy.ops.reenact.library_rename(library=self.lib, name="walk", new_name="stand"),
                             "stand")
        os.chmod(self.lib, 0o444)
        try:
            self.assertCancelled(lambda: bpy.ops.reenact.library_save(library=self.lib), "read-only")
        finally:
            os.chmod(self.lib, 0o644)
        with LibraryLock(self.lib):
            self.assertCancelled(lambda: bpy.ops.reenact.library_save(library=self.lib), "locked")

    def test_library_save_on_a_full_disk(self):
        """A real failing write: this Blender may write at most 64 KB per file meanwhile, with
        SIGXFSZ ignored so the write fails (EFBIG) as on a full disk instead of killing Blender."""
        before = _digest(self.lib)
        self.assertGreater(os.path.getsize(self.lib), 0)
        soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        # Make the new library larger than the limit: many keys on a copy of walk.
        big = self.actions["walk"].copy()
        big.name = "long_walk"
        fc = action_api.curves(big)[0]
        fc.keyframe_points.add(20000)
        for i, kp in enumerate(fc.keyframe_points):
            kp.co = (i, (i * 7919 % 1000) / 1000.0)
        action_api.assign_action(self.hero, big)
        listing = sorted(os.listdir(DIR))
        resource.setrlimit(resource.RLIMIT_FSIZE, (max(os.path.getsize(self.lib) + 4096, 65536), hard))
        try:
            with self.assertRaises(RuntimeError) as err:
                bpy.ops.reenact.library_save(library=self.lib)
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
            signal.signal(signal.SIGXFSZ, old)
        msg = str(err.exception)
        self.assertNotIn("Traceback", msg)
        self.assertIn("actions.blend", msg)
        self.assertEqual(_digest(self.lib), before, "the previous library changed")
        self.assertEqual(sorted(os.listdir(DIR)), listing, "a temporary file was left behind")
        self.assertEqual(sorted(library.library_names(self.lib)), ["stand", "turn", "walk"])
        # And with room again the same save works.
        self.assertEqual(bpy.ops.reenact.library_save(library=self.lib), {'FINISHED'})
        self.assertIn("long_walk", library.library_names(self.lib))

    # -- clips and tracking ------------------------------------------------------------------

    def test_clip_setup_and_tracking_without_input(self):
        self.assertCancelled(lambda: bpy.ops.reenact.setup_from_clip(filepath=os.path.join(DIR, "absent.mp4")),
                             "absent.mp4")
        noise = self.write("noise.mp4", random.Random(4).randbytes(20000))
        self.assertCancelled(lambda: bpy.ops.reenact.setup_from_clip(filepath=noise), "noise.mp4")
        # Track Actor on an armature that is no robot model, without clip or keyframes.
        self.assertCancelled(lambda: bpy.ops.reenact.track_actor())
        self.assertCancelled(lambda: bpy.ops.reenact.align_from_markers())

    # -- motion modification -----------------------------------------------------------------

    def test_modify_operators_bad_input(self):
        self.assertCancelled(lambda: bpy.ops.reenact.warp_motion(anchors="1, x"))
        self.assertCancelled(lambda: bpy.ops.reenact.warp_motion(time_warp="a:b"))
        self.assertCancelled(lambda: bpy.ops.reenact.potential_field(mode='CHASE', target="Nobody"), "Nobody")
        self.assertCancelled(lambda: bpy.ops.reenact.potential_field(frame_start=500, frame_end=900), "500")
        self.assertCancelled(lambda: bpy.ops.reenact.join_action(action="nothing_like_it"), "nothing_like_it")
        action_api.assign_action(self.hero, None)
        self.assertCancelled(lambda: bpy.ops.reenact.fix_foot_contact())
        self.assertCancelled(lambda: bpy.ops.reenact.add_warp_key())
        self.assertCancelled(lambda: bpy.ops.reenact.check_interference(frame_start=10, frame_end=2))


if __name__ == "__main__":
    _harness.run()
