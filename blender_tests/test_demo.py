"""The demo's Blender side (jobs/demo_blender.py) on the monster_and_heroine sample, cheaply: the
walk from the sample's vtest markers (keyframes interpolated: no tracking, no hit film), the
keyframed fall and turn, then libraries -> compose -> looks -> bake -> potential-field chase ->
foot contact -> interference -> saved .blend. No rendering (the full demo is `./reenact demo`)."""
import os
import sys
import unittest

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

VTEST = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"


def _scene_copy(scene_dir, out):
    """The sample's scene file with its libraries, schedules and frames redirected into this
    test's folder: the demo's own libraries (out/demo/library) need not exist on a clean clone."""
    with open(os.path.join(scene_dir, "scene.toml")) as f:
        text = f.read()
    text = text.replace('"../../out/demo/library/', '"' + os.path.join(out, "library") + "/")
    text = text.replace('"../../out/demo/frames"', '"' + os.path.join(out, "frames") + '"')
    for name in ("monster.schedule", "heroine.schedule"):
        text = text.replace(f'"{name}"', '"' + os.path.join(scene_dir, name) + '"')
    path = os.path.join(out, "scene.toml")
    with open(path, "w") as f:
        f.write(text)
    return path


def _job(out):
    from demo import steps as D
    S = D.SCENE_DIR
    shot = D.walk_shot(os.path.join(S, "vtest_walk.align.json"), os.path.join(S, "vtest_walk.constraints.json"))
    walk = D.resample(D.interpolate(shot, 1, 22), 10.0)
    fall, _ = D.keyframed(os.path.join(S, "fall.keyframes.json"), 2.1)
    turn, _ = D.keyframed(os.path.join(S, "turn.keyframes.json"), 1.65)
    stand = D.retarget(fall[:1], None, 2.1, 1.65)
    act = lambda poses, tags: {"poses": poses, "residuals": [0.0] * len(poses), "metadata": {"source": "test"},
                               "tags": tags, "description": ""}
    # the heroine's walk with residuals only at every 4th frame, as an interpolated walk has:
    # the library's residual curve must be keyed there only (a gap, not zeros)
    hw = D.retarget(walk, None, 1.78, 1.65)
    heroine_walk = dict(act(hw, ["walk"]), residuals=[1.5 if i % 4 == 0 else None for i in range(len(hw))])
    return {
        "scene": _scene_copy(S, out),
        "blend": os.path.join(out, "demo_test.blend"),
        "characters": {
            "monster": {"height": 2.1, "library": os.path.join(out, "library", "monster.blend"),
                        "look": {"color": [0.05, 0.15, 0.05], "bulk": 1.4},
                        "actions": {"walk": act(D.retarget(walk, None, 1.78, 2.1), ["walk"]),
                                    "fall": act(fall, ["fall"])}},
            "heroine": {"height": 1.65, "library": os.path.join(out, "library", "heroine.blend"),
                        "look": {"color": [0.6, 0.1, 0.15], "bulk": 0.9},
                        "actions": {"walk": heroine_walk,
                                    "hit": act(stand * 40, ["hit"]), "stand": act(stand * 24, ["stand"]),
                                    "turn": act(turn, ["turn"])}}},
        "modify": [{"op": "chase", "character": "monster", "target": "heroine", "frames": [1, 126]},
                   {"op": "chase", "character": "monster", "target": "heroine", "frames": [189, 300]},
                   {"op": "feet", "character": "monster", "keep": [[132, 188]]}, {"op": "feet", "character": "heroine", "ankle_floor": 0.08 * 1.65 / 1.75}],
        "render": {"resolution": [160, 90], "samples": 1, "frame_step": 3, "out": os.path.join(out, "frames")},
        "interference_step": 6,
    }


class DemoPipeline(unittest.TestCase):
    def test_libraries_compose_chase_feet(self):
        if not os.path.exists(VTEST):
            self.skipTest("vtest.avi absent (Debian opencv-doc)")
        from reenact.blender import actions, library
        from jobs import demo_blender
        out = os.path.join(_harness.OUT, "demo")
        os.makedirs(out, exist_ok=True)
        job = _job(out)
        report = demo_blender.run_job(job)
        # the libraries hold the actions under the schedules' names
        names = {a.name for a in library.list_actions(job["characters"]["heroine"]["library"])}
        self.assertEqual(names, {"walk", "hit", "stand", "turn"})
        # an untracked frame's residual is missing in the action, never keyed as 0
        walk = library.load_actions(job["characters"]["heroine"]["library"], ["walk"])["walk"]
        curve = next(c for c in actions.curves(walk) if c.data_path == '["reenact_residual"]')
        n = len(job["characters"]["heroine"]["actions"]["walk"]["poses"])
        self.assertEqual([int(k.co[0]) for k in curve.keyframe_points], list(range(1, n + 1, 4)))
        self.assertTrue(all(k.co[1] == 1.5 for k in curve.keyframe_points))
        self.assertEqual(report["compose"]["characters"], {"monster": 5, "heroine": 6})  # schedule lines
        # the chase was bent and the feet fixed: the active actions say so
        self.assertTrue(bpy.data.objects["monster"].animation_data.action.name.endswith(".chase.chase.feet.kept"))
        self.assertTrue(bpy.data.objects["heroine"].animation_data.action.name.endswith(".feet"))
        self.assertEqual(len([m for m in report["modifications"] if m.startswith("chase")]), 2)
        # the monster reaches the heroine (fist range at the hit) without walking through her
        d = report["distance"]
        self.assertLess(d["min"], 1.3)
        self.assertGreater(d["min"], 0.4)
        self.assertGreater(d["per_second"][0], 8.0)   # it starts far away
        # feet on the floor: the median lowest toe within 5 cm of z = 0 for both (the keyframed
        # fall, kept as keyed, dips the monster's toes; its lowest point is reported, not bounded)
        for name, (lowest, median) in report["lowest_toe_min_median"].items():
            self.assertLess(abs(median), 0.05, name)
        # the quick render settings and the saved file
        self.assertTrue(os.path.exists(job["blend"]))
        self.assertEqual(report["frames"], [1, 100])
        self.assertEqual(bpy.context.scene.render.frame_map_old, 3)


_harness.run()
