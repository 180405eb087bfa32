"""Schedules -> NLA strips (issue 7): two characters from two schedule files; strips, speeds and
blends match the files; root motion carries over (largest jump at a strip boundary printed); a bad
schedule fails with file:line and changes nothing."""
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _characters as C  # noqa: E402
import _harness  # noqa: E402

import bpy  # noqa: E402

from reenact.blender import nla as schedule_nla  # noqa: E402
from reenact.core import schedule as sch  # noqa: E402
from reenact.blender import compat  # noqa: E402

HERO = """# No.  Data   Option
0      walk
24     turn
44     walk   1.5  blend=4
70     stand  hold
"""
MONSTER = """# No.  Data   Option
0      walk   0.8  repeat=2
60     hit    blend=3 mirror
80     walk   1.2
"""


def _write(name, text):
    d = os.path.join(_harness.OUT, "schedule_nla")
    os.makedirs(d, exist_ok=True)
    p = os.path.join(d, name)
    with open(p, "w") as f:
        f.write(text)
    return p


def _snapshot():
    """Everything a schedule import could touch: tracks, strips, actions."""
    out = {"actions": sorted(a.name for a in bpy.data.actions)}
    for o in bpy.data.objects:
        ad = o.animation_data
        out[o.name] = None if ad is None else [
            (t.name, [(s.name, s.frame_start, s.frame_end, s.scale, s.blend_in) for s in t.strips])
            for t in ad.nla_tracks]
    return out


class TwoCharacters(unittest.TestCase):
    def setUp(self):
        C.reset_file()
        self.actions = C.make_actions()
        self.hero = C.make_character("hero", (0, 0, 0), 0)
        self.monster = C.make_character("monster", (3, 0, 0), 180)
        self.paths = {"hero": _write("hero.schedule", HERO), "monster": _write("monster.schedule", MONSTER)}
        for obj in (self.hero, self.monster):
            bpy.context.view_layer.objects.active = obj
            r = bpy.ops.reenact.import_schedule(filepath=self.paths[obj.name], character=obj.name)
            self.assertEqual(r, {'FINISHED'})
        bpy.context.scene.frame_start, bpy.context.scene.frame_end = 0, 110

    def test_strips_match_the_files(self):
        for obj in (self.hero, self.monster):
            schedule = sch.parse_file(self.paths[obj.name])
            tracks = [t for t in obj.animation_data.nla_tracks if t.name.startswith("reenact ")]
            self.assertEqual(len(tracks), len(schedule.lines))
            for line, track in zip(schedule.lines, tracks):
                self.assertEqual(len(track.strips), 1)
                strip = track.strips[0]
                act = strip.action
                src = self.actions[line.action]
                length = src.frame_range[1] - src.frame_range[0]
                self.assertEqual(act["reenact_source_action"], line.action)
                self.assertEqual(strip.frame_start, line.start)
                self.assertAlmostEqual(strip.scale, 1.0 / line.speed, places=5)
                self.assertAlmostEqual(strip.blend_in, line.blend)
                self.assertEqual(act["reenact_repeat"], line.repeat)
                self.assertEqual(bool(act["reenact_mirror"]), line.mirror)
                self.assertAlmostEqual(strip.frame_end - strip.frame_start,
                                       length * line.repeat / line.speed, places=3)
                self.assertEqual(strip.blend_type, 'REPLACE')
                self.assertIn(strip.extrapolation, ('HOLD', 'HOLD_FORWARD'))
            # The source actions are untouched: still one walk of 1 m.
            self.assertAlmostEqual(self.actions["walk"].frame_range[1], 25.0)

    def test_root_motion_carries_over(self):
        scene = bpy.context.scene
        worst, worst_cut = 0.0, 0.0
        for obj in (self.hero, self.monster):
            schedule = sch.parse_file(self.paths[obj.name])
            pos = {f: C.root_world(obj, f).copy() for f in range(scene.frame_start, scene.frame_end + 1)}
            steps = {f: (pos[f] - pos[f - 1]).length for f in range(scene.frame_start + 1, scene.frame_end + 1)}
            max_speed = max(ln.speed for ln in schedule.lines) / 24.0  # walk: 1 m per 24 frames
            for ln in schedule.lines[1:]:
                for f in range(ln.start, ln.start + max(ln.blend, 1) + 1):
                    worst = max(worst, steps[f])
                    if ln.blend == 0:
                        worst_cut = max(worst_cut, steps[f])
                    self.assertLess(steps[f], 2.0 * max_speed + 0.005,
                                    f"{obj.name}: root jumps {steps[f]:.3f} m at frame {f} (line {ln.line})")
        print(f"reenact: largest root step at a strip boundary: {worst_cut * 100:.1f} cm at cuts, "
              f"{worst * 100:.1f} cm inside cross-fades (walking steps: 3.3-6.3 cm a frame)")
        # Carry-over, not restart: the hero walked 1 m along -Y, turned left 90 deg, then walked
        # 1 m along +X (a restart at the origin would end near (0, -1)).
        end = C.root_world(self.hero, 100)
        self.assertAlmostEqual(end.x, 1.0, delta=0.02)
        self.assertAlmostEqual(end.y, -1.0, delta=0.02)
        # The monster faces +Y (heading 180) from x=3: two repeats of walk at 0.8 carry 2 m.
        p60 = C.root_world(self.monster, 60)
        self.assertAlmostEqual(p60.y, 2.0, delta=0.03)
        self.assertAlmostEqual(p60.x, 3.0, delta=0.02)
        # Frames inside a repeat boundary (frame 30 = end of the first repeat) do not snap back.
        self.assertGreater(C.root_world(self.monster, 40).y, C.root_world(self.monster, 29).y)

    def test_gap_holds_last_pose(self):
        # The hero's second walk ends at 44 + 24/1.5 = 60; until 70 the pose holds.
        a, b = C.root_world(self.hero, 61), C.root_world(self.hero, 69)
        self.assertLess((a - b).length, 1e-4)

    def test_mirror_swaps_sides(self):
        # The monster's hit is mirrored: its LEFT arm moves, the right one stays at rest.
        bpy.context.scene.frame_set(66)
        left = self.monster.pose.bones["left_upper_arm"].matrix_basis.to_quaternion()
        right = self.monster.pose.bones["right_upper_arm"].matrix_basis.to_quaternion()
        self.assertGreater(abs(left.angle), 0.5)
        self.assertLess(abs(right.angle), 0.05)

    def test_bake_reproduces_the_strips(self):
        before = {f: C.root_world(self.monster, f).copy() for f in range(0, 101, 7)}
        arm_before = {f: (C.root_world(self.monster, f), self.monster.pose.bones["left_upper_arm"].matrix.copy())
                      for f in (55, 66)}
        act = schedule_nla.bake(self.monster)
        self.assertTrue(all(t.mute for t in self.monster.animation_data.nla_tracks))
        self.assertIs(self.monster.animation_data.action, act)
        err = max((C.root_world(self.monster, f) - p).length for f, p in before.items())
        self.assertLess(err, 1e-4)
        for f, (_, m) in arm_before.items():
            bpy.context.scene.frame_set(f)
            m2 = self.monster.pose.bones["left_upper_arm"].matrix
            self.assertLess(max(abs(m2[i][j] - m[i][j]) for i in range(4) for j in range(4)), 1e-4)

    def test_reimport_replaces(self):
        before = len(self.hero.animation_data.nla_tracks)
        r = bpy.ops.reenact.import_schedule(filepath=self.paths["hero"], character="hero")
        self.assertEqual(r, {'FINISHED'})
        self.assertEqual(len(self.hero.animation_data.nla_tracks), before)
        self.assertEqual(len([a for a in bpy.data.actions if a.name.startswith("hero.")]), before)


class CyclicAndInPlace(unittest.TestCase):
    def setUp(self):
        C.reset_file()
        self.actions = C.make_actions()
        self.hero = C.make_character("hero")

    def _build(self, text):
        schedule_nla.build(self.hero, sch.parse_text(text, "t.schedule"), self.actions)
        return [t.strips[0] for t in self.hero.animation_data.nla_tracks]

    def test_cyclic_fills_the_gap_unless_hold(self):
        self.actions["walk"]["reenact_cyclic"] = True
        strips = self._build("0 walk\n60 stand\n")
        self.assertEqual(strips[0].action["reenact_repeat"], 3)  # ceil(60 / 24)
        self.assertAlmostEqual(C.root_world(self.hero, 59).y, -59 / 24, delta=0.02)
        strips = self._build("0 walk hold\n60 stand\n")
        self.assertEqual(strips[0].action["reenact_repeat"], 1)
        self.assertAlmostEqual(C.root_world(self.hero, 59).y, -1.0, delta=0.02)

    def test_inplace_drops_travel_keeps_turn(self):
        self._build("0 walk inplace\n24 turn\n44 walk\n")
        self.assertAlmostEqual(C.root_world(self.hero, 20).y, 0.0, delta=0.01)  # no travel
        end = C.root_world(self.hero, 68)
        self.assertAlmostEqual(end.x, 1.0, delta=0.02)  # turned left, then walked along +X
        self.assertAlmostEqual(end.y, 0.0, delta=0.02)


class BadSchedules(unittest.TestCase):
    def setUp(self):
        C.reset_file()
        C.make_actions()
        self.hero = C.make_character("hero")
        bpy.ops.reenact.import_schedule(filepath=_write("good.schedule", HERO), character="hero")

    def _fails_cleanly(self, text, expect):
        path = _write("bad.schedule", text)
        before = _snapshot()
        with self.assertRaises(sch.ScheduleError) as err:
            schedule_nla.import_schedule(self.hero, path)
        self.assertTrue(str(err.exception).startswith(f"{path}:{expect}:"), str(err.exception))
        self.assertEqual(_snapshot(), before)
        # The operator reports the same line and cancels (a reported error reaches a Python
        # caller as RuntimeError; the GUI shows the line in the status bar).
        with self.assertRaises(RuntimeError) as op_err:
            bpy.ops.reenact.import_schedule(filepath=path, character="hero")
        self.assertIn(f"{path}:{expect}:", str(op_err.exception))
        self.assertEqual(_snapshot(), before)
        return str(err.exception)

    def test_unknown_action(self):
        msg = self._fails_cleanly("0 walk\n30 moonwalk 1.0\n", "2:4")
        self.assertIn("unknown action 'moonwalk'", msg)

    def test_bad_line(self):
        msg = self._fails_cleanly("0 walk\n30 turn fast\n", "2:9")
        self.assertIn("expected a speed", msg)

    def test_overlap_and_zero_speed(self):
        self._fails_cleanly("0 walk\n30 turn\n20 walk\n", "3:1")
        self._fails_cleanly("0 walk 0\n", "1:8")

    def test_start_beyond_blenders_frame_range(self):
        # was Blender's raw "NlaStrips.new(): ... not in 'int' range" (issue 16)
        msg = self._fails_cleanly("0 walk\n99999999999 walk\n", "2:1")
        self.assertIn("within Blender's frame range -1048574..1048574, found 99999999999", msg)
        self._fails_cleanly("-2000000 walk\n", "1:1")

    def test_line_ending_past_the_last_frame(self):
        # START is in range, but START + the action's 24 frames / 0.5 is not
        msg = self._fails_cleanly("0 walk\n   1048560 walk 0.5\n", "2:4")
        self.assertIn("ends at frame 1048608", msg)
        self.assertIn("past Blender's last frame 1048574", msg)

    def test_line_at_the_end_of_the_range_builds(self):
        tracks = schedule_nla.import_schedule(self.hero, _write("late.schedule", "0 walk\n1048500 walk\n"))
        strip = tracks[-1].strips[0]
        self.assertEqual(strip.frame_start, 1048500.0)
        self.assertLessEqual(strip.frame_end, sch.FRAME_MAX)

    def test_action_name_longer_than_blender_allows(self):
        limit = compat.id_name_max_bytes()
        self.assertEqual(limit, 255 if bpy.app.version >= (5, 0, 0) else 63)  # jobs/probe_limits.py
        self.assertEqual(compat.nla_name_max_bytes(), 63)
        msg = self._fails_cleanly(f"0 walk\n30 {'a' * (limit + 1)}\n", "2:4")
        self.assertIn(f"{limit + 1} bytes long; Blender's Action names hold at most {limit} bytes", msg)

    def test_not_a_character(self):
        bpy.ops.mesh.primitive_cube_add()
        cube = bpy.context.active_object
        with self.assertRaises(RuntimeError) as err:
            bpy.ops.reenact.import_schedule(filepath=_write("ok.schedule", "0 walk\n"), character=cube.name)
        self.assertIn("select a character", str(err.exception))


if __name__ == "__main__":
    _harness.run()
