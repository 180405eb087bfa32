"""The version adapter (issue 16): through reenact.blender.compat alone, write two Actions with
per-bone quaternion + location curves on an armature, read them back, play them directly and as
two NLA strips, and check the evaluated poses against the keys we wrote (within 1e-6). Runs
unchanged in `blender -b` (3.4, legacy actions) and under PyPI's bpy 4.5 / 5.0 (slotted)."""
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402  (first: under a venv's python it starts bpy)

import bpy  # noqa: E402

from reenact.blender import compat  # noqa: E402

TOL = 1e-6
BONES = {"root": ((0, 0, 1.0), (0, 0, 1.2), None),
         "spine": ((0, 0, 1.2), (0, 0, 1.6), "root"),
         "arm": ((0.1, 0, 1.5), (0.5, 0, 1.5), "spine")}
FRAMES = (1, 6, 11, 16, 21)  # keyed frames of each action (linear between)


def _quat(angle, axis):
    n = math.sqrt(sum(a * a for a in axis))
    s = math.sin(angle / 2) / n
    return (math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s)


def _keys(seed):
    """{(bone, channel): {frame: values}}: distinct, non-trivial values per action."""
    out = {}
    for b, bone in enumerate(BONES):
        for f in FRAMES:
            t = (f - 1) / 20.0
            out.setdefault((bone, "rotation_quaternion"), {})[f] = _quat(
                seed * (0.3 + b) * math.sin(3 * t + b), (1.0, 0.5 * b - seed, 0.25 + t))
            out.setdefault((bone, "location"), {})[f] = (
                0.1 * seed * t, 0.05 * b * math.cos(2 * t), 0.02 * (f % 7) - 0.01 * seed)
    return out


def _lerp(keys, frame):
    """What Blender's linear F-curves give at `frame` (each channel on its own, held at the ends)."""
    fs = sorted(keys)
    frame = min(max(frame, fs[0]), fs[-1])
    for a, b in zip(fs, fs[1:]):
        if a <= frame <= b:
            u = (frame - a) / (b - a)
            return tuple(x + u * (y - x) for x, y in zip(keys[a], keys[b]))
    return keys[fs[-1]]


def _make_rig():
    arm = bpy.data.armatures.new("rig")
    obj = bpy.data.objects.new("rig", arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    for name, (head, tail, parent) in BONES.items():
        eb = arm.edit_bones.new(name)
        eb.head, eb.tail = head, tail
        if parent:
            eb.parent = arm.edit_bones[parent]
    bpy.ops.object.mode_set(mode='OBJECT')
    for pb in obj.pose.bones:
        pb.rotation_mode = 'QUATERNION'
    return obj


def _write_action(name, keys, owner):
    act = compat.new_action(name, 'OBJECT')
    for (bone, channel), by_frame in keys.items():
        path = f'pose.bones["{bone}"].{channel}'
        for i in range(len(next(iter(by_frame.values())))):
            fc = compat.ensure_fcurve(act, path, i, group=bone, owner=owner)
            for f, v in by_frame.items():
                kp = fc.keyframe_points.insert(f, v[i])
                kp.interpolation = 'LINEAR'
    return act


def _read_action(act):
    """{(bone, channel): {frame: values}} from the Action's F-curves, through compat only."""
    chans = {}
    for fc in compat.action_fcurves(act):
        bone = fc.data_path.split('"')[1]
        channel = fc.data_path.rsplit(".", 1)[1]
        for kp in fc.keyframe_points:
            chans.setdefault((bone, channel), {}).setdefault(int(round(kp.co[0])), {})[fc.array_index] = kp.co[1]
    return {k: {f: tuple(v[i] for i in sorted(v)) for f, v in by_f.items()} for k, by_f in chans.items()}


class CompatTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        bpy.ops.wm.read_homefile(use_empty=True)
        cls.rig = _make_rig()
        cls.keys = {"walk": _keys(1.0), "wave": _keys(-0.7)}
        cls.acts = {n: _write_action(n, k, cls.rig) for n, k in cls.keys.items()}
        print("compat:", compat.describe())

    def assertClose(self, got, want, what):
        self.assertEqual(len(got), len(want), what)
        for g, w in zip(got, want):
            self.assertLess(abs(g - w), TOL, f"{what}: {tuple(got)} != {tuple(want)}")

    def assertPose(self, keys, action_frame, what):
        for (bone, channel), by_frame in keys.items():
            got = tuple(getattr(self.rig.pose.bones[bone], channel))
            self.assertClose(got, _lerp(by_frame, action_frame), f"{what} {bone}.{channel}")

    def test_curves_read_back(self):
        for name, act in self.acts.items():
            self.assertEqual(compat.action_id_type(act), 'OBJECT')
            got = _read_action(act)
            self.assertEqual(sorted(got), sorted(self.keys[name]))
            for k, by_frame in self.keys[name].items():
                self.assertEqual(sorted(got[k]), list(FRAMES), k)
                for f, v in by_frame.items():
                    self.assertClose(got[k][f], v, f"{name} {k} frame {f}")
            self.assertEqual(sorted(g.name for g in compat.fcurve_groups(act)), sorted(BONES))
            self.assertEqual(len(compat.action_fcurves(act)), 7 * len(BONES))
            fc = compat.find_fcurve(act, 'pose.bones["arm"].location', 2)
            self.assertIsNotNone(fc)
            self.assertEqual(fc.group.name, "arm")
            self.assertIs(compat.find_fcurve(act, 'pose.bones["arm"].scale', 0), None)

    def test_remove_fcurve(self):
        act = _write_action("scratch", {("arm", "location"): {1: (0, 0, 0), 5: (1, 2, 3)}}, self.rig)
        fc = compat.find_fcurve(act, 'pose.bones["arm"].location', 1)
        compat.remove_fcurve(act, fc)
        self.assertEqual(sorted(c.array_index for c in compat.action_fcurves(act)), [0, 2])
        bpy.data.actions.remove(act)

    def test_action_plays(self):
        scene = bpy.context.scene
        for name, act in self.acts.items():
            ad = compat.assign_action(self.rig, act)
            self.assertEqual(ad.action, act)
            for f in (1, 4, 11, 20):
                scene.frame_set(f)
                self.assertPose(self.keys[name], f, f"{name} at {f}")
            scene.frame_set(8, subframe=0.5)
            self.assertPose(self.keys[name], 8.5, f"{name} at 8.5")
        compat.assign_action(self.rig, None)
        self.assertIsNone(self.rig.animation_data.action)

    def test_nla_two_strips(self):
        scene = bpy.context.scene
        ad = compat.assign_action(self.rig, None)
        track = ad.nla_tracks.new()
        try:
            walk = compat.new_nla_strip(track, "walk", 1, self.acts["walk"])
            wave = compat.new_nla_strip(track, "wave", 40, self.acts["wave"])
            self.assertEqual([s.name for s in track.strips], ["walk", "wave"])
            self.assertEqual((walk.frame_start, walk.frame_end), (1.0, 21.0))
            self.assertEqual((wave.frame_start, wave.frame_end), (40.0, 60.0))
            self.assertEqual(wave.action, self.acts["wave"])
            for f in (1, 9, 21):
                scene.frame_set(f)
                self.assertPose(self.keys["walk"], f, f"strip walk at {f}")
            for f in (40, 47, 55, 60):
                scene.frame_set(f)
                self.assertPose(self.keys["wave"], f - 39, f"strip wave at {f}")
        finally:
            ad.nla_tracks.remove(track)


if __name__ == "__main__":
    _harness.run()
