"""Issue 16's must-show, through the add-on's own adapters (blender/armature.py writes and reads
the tracked Action via blender/actions.py; blender/nla.py lays the schedule out as NLA strips):
on a robot model, write a tracked Action from per-frame model poses, read it back, play it, lay
out a two-line schedule of it in NLA and play that; every pose read back equals the pose written
within 1e-6, on every Blender (3.4 legacy actions; bpy 4.5 / 5.0 slotted). The poses read back
go to out/tests/blender-<version>/roundtrip.json, and when another Blender's file is there the
two must agree within 1e-6 as well."""
import glob
import json
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402  (first: under a venv's python it starts bpy)

import bpy  # noqa: E402

from reenact.blender import actions as action_api  # noqa: E402
from reenact.blender import armature, compat, nla  # noqa: E402
from reenact.core import trackjob  # noqa: E402

TOL = 1e-6
FRAMES = range(1, 25)   # tracked frames
SECOND = 40             # the schedule's second line starts here
OUT = os.path.join(_harness.OUT, "roundtrip")


def _quat(angle, axis):
    n = math.sqrt(sum(a * a for a in axis))
    s = math.sin(angle / 2) / n
    return [math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s]


def _tracked_poses(rest):
    """{frame: model pose}: every segment turning on its own curve, the root walking forward;
    at frame 1 the root stands at rest (the schedule's first line then plays it unchanged)."""
    segs = sorted(rest["rotations"])
    poses = {}
    for f in FRAMES:
        t = (f - 1) / (len(FRAMES) - 1)
        rot = {s: _quat(0.4 * math.sin(3 * t + k) * (k % 3 + 1) / 3 * (f > 1), (1.0, 0.3 * (k % 4) - 0.5, 0.2 + t))
               for k, s in enumerate(segs)}
        root = list(rest["root_translation"])
        root = [root[0] + 0.02 * math.sin(4 * t) * (f > 1), root[1] - 1.2 * t, root[2] + 0.03 * t]
        poses[f] = {"root_translation": root, "rotations": rot}
    return poses


def _qdiff(a, b):
    return min(max(abs(x - y) for x, y in zip(a, b)), max(abs(x + y) for x, y in zip(a, b)))


def _pose_diff(a, b, root=None):
    """Largest difference of two model poses; with `root` (the root segment's name) the root's
    placement is left out (a later schedule line carries it on: position and heading)."""
    d = max(_qdiff(a["rotations"][s], b["rotations"][s]) for s in a["rotations"] if s != root)
    if root is None:
        d = max(d, max(abs(x - y) for x, y in zip(a["root_translation"], b["root_translation"])))
    return d


class RoundTrip(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        bpy.ops.wm.read_homefile(use_empty=True)
        os.makedirs(OUT, exist_ok=True)
        cls.obj = armature.create_robot_armature(bpy.context, trackjob.standard_model(1.75), "actor")
        cls.rest = armature.read_pose(cls.obj)
        cls.poses = _tracked_poses(cls.rest)
        samples = {f: {"pose": p, "residual": 0.001 * f} for f, p in cls.poses.items()}
        cls.action = armature.action_from_samples(cls.obj, samples, "tracked")
        cls.action.use_fake_user = True
        cls.got = {"blender": bpy.app.version_string, "actions": compat.describe()}
        print("roundtrip:", compat.describe())

    @classmethod
    def tearDownClass(cls):
        with open(os.path.join(OUT, "roundtrip.json"), "w") as f:
            json.dump(cls.got, f, indent=1)

    def test_1_action_reads_back(self):
        self.assertGreater(len(action_api.curves(self.action)), 4 * len(self.rest["rotations"]))
        back = armature.action_samples(self.obj, self.action)
        self.assertEqual(sorted(back), list(FRAMES))
        for f in FRAMES:
            self.assertLess(_pose_diff(back[f]["pose"], self.poses[f]), TOL, f"frame {f}")
            self.assertAlmostEqual(back[f]["residual"], 0.001 * f, delta=TOL)
        self.got["read_back"] = {f: back[f]["pose"] for f in FRAMES}

    def test_2_action_plays(self):
        action_api.assign_action(self.obj, self.action)
        played = {}
        for f in FRAMES:
            bpy.context.scene.frame_set(f)
            played[f] = armature.read_pose(self.obj)
            self.assertLess(_pose_diff(played[f], self.poses[f]), TOL, f"frame {f}")
        self.got["played"] = played
        action_api.assign_action(self.obj, None)

    def test_3_schedule_in_nla(self):
        path = os.path.join(OUT, "actor.schedule")
        with open(path, "w") as f:
            f.write(f"1 tracked\n{SECOND} tracked\n")
        tracks = nla.import_schedule(self.obj, path)
        self.assertEqual(len(tracks), 2)
        # read the NLA back: strips where the schedule put them, derived Actions of the right length
        strips = [t.strips[0] for t in tracks]
        self.assertEqual([s.frame_start for s in strips], [1.0, float(SECOND)])
        for s in strips:
            keyed = {round(k.co[0]) for fc in action_api.curves(s.action) for k in fc.keyframe_points}
            self.assertEqual(len(keyed), len(FRAMES), s.name)
        self.assertIsNone(self.obj.animation_data.action)
        root = next(sg["name"] for sg in armature.model_description(self.obj)["segments"] if sg["parent"] < 0)
        played = {}
        for f in FRAMES:  # line 1: the root starts at rest, so the whole pose plays unchanged
            bpy.context.scene.frame_set(f)
            played[f] = armature.read_pose(self.obj)
            self.assertLess(_pose_diff(played[f], self.poses[f]), TOL, f"line 1, frame {f}")
        for f in FRAMES:  # line 2: the root carried on from where line 1 left it; the body the same
            bpy.context.scene.frame_set(SECOND + f - 1)
            p = armature.read_pose(self.obj)
            played[SECOND + f - 1] = p
            self.assertLess(_pose_diff(p, self.poses[f], root=root), TOL, f"line 2, frame {SECOND + f - 1}")
        # the root goes on from where line 1 ended (turned by line 1's heading): same step lengths
        # and heights as the tracked ones
        for f in (1, 8, 20):
            a, b = played[SECOND + f - 1]["root_translation"], played[SECOND + f]["root_translation"]
            x, y = self.poses[f]["root_translation"], self.poses[f + 1]["root_translation"]
            self.assertAlmostEqual(math.dist(a[:2], b[:2]), math.dist(x[:2], y[:2]), delta=TOL)
            self.assertAlmostEqual(b[2] - a[2], y[2] - x[2], delta=TOL)
        self.got["nla"] = played

    def test_4_same_on_other_blenders(self):
        mine = self.got
        others = [p for p in glob.glob(os.path.join(_harness.ROOT, "out", "tests", "blender-*", "roundtrip", "roundtrip.json"))
                  if os.path.dirname(os.path.dirname(p)) != os.path.dirname(OUT.rstrip("/"))]
        for p in others:
            with open(p) as f:
                other = json.load(f)
            for key in ("read_back", "played", "nla"):
                if key not in other or key not in mine:
                    continue
                for frame, pose in mine[key].items():
                    self.assertLess(_pose_diff(pose, other[key][str(frame)]), TOL,
                                    f"{key} frame {frame}: Blender {mine['blender']} vs {other['blender']}")
        print(f"roundtrip: compared with {len(others)} other Blender(s): {[os.path.basename(os.path.dirname(os.path.dirname(p))) for p in others]}")


if __name__ == "__main__":
    _harness.run()
