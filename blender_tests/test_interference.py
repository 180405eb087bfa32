"""Interference check (issue 7): a body running into another body and into a prop is found at
the frame geometry predicts, with the pair; a clear scene reports nothing."""
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _characters as C  # noqa: E402
import _harness  # noqa: E402

import bpy  # noqa: E402
from reenact.blender import actions as action_api  # noqa: E402

from reenact.blender import interference  # noqa: E402

SPEED = 0.05  # metres a frame


def _glide(obj, frames, name):
    """An action moving the character straight ahead (-Y in its own frame) at SPEED."""
    act = action_api.new_action(name)
    for f in (1, frames + 1):
        C.key_root(act, f, (0, -SPEED * (f - 1), 0), 0.0)
    action_api.assign_action(obj, act)
    return act


class Interference(unittest.TestCase):
    def setUp(self):
        C.reset_file()
        scene = bpy.context.scene
        scene.frame_start, scene.frame_end = 1, 30

    def test_body_against_body_at_known_frame(self):
        # The hero starts 1 m in front of the standing monster (both skeletons at y = 0 in their
        # own frames) and closes at SPEED: the solids (radius r) touch when the gap is 2r,
        # i.e. after (1 - 2r) / SPEED frames.
        hero = C.make_character("hero", (0, 1.0, 0), 0)
        C.make_character("monster", (0, 0, 0), 0)
        _glide(hero, 29, "glide")
        found = interference.check(bpy.context.scene)
        self.assertEqual(len(found), 1, [r.describe() for r in found])
        r = found[0]
        expect = 1 + math.floor((1.0 - 2 * C.RADIUS) / SPEED + 1e-9) + 1
        self.assertEqual(r.first_frame, expect)
        self.assertEqual({r.a, r.b}, {"hero", "monster"})
        self.assertIn(r.segment_a, C.BONES)
        self.assertGreater(r.depth, 0.0)
        # The native solid distance decided (when built); the sphere chains alone agree.
        from reenact import native
        self.assertTrue(native.available() and hasattr(native.require(), "solid_distance"))
        chains = interference.check(bpy.context.scene, use_native=False)
        self.assertEqual([c.first_frame for c in chains], [expect])
        print(f"reenact: interference hero/monster first at frame {r.first_frame} "
              f"(predicted {expect}): {r.describe()}")

    def test_scaled_characters(self):
        # Both rigs at object scale 2 (an imported rig is often scaled): solids, root motion and
        # the gap scale with it, so contact comes when the 1 m gap is 2 * (2r), after
        # (1 - 4r) / (2 SPEED) frames. The native distance must get rigid transforms and the
        # solids scaled, not fail on the scaled matrices.
        hero = C.make_character("hero", (0, 1.0, 0), 0)
        monster = C.make_character("monster", (0, 0, 0), 0)
        hero.scale = monster.scale = (2.0, 2.0, 2.0)
        _glide(hero, 29, "glide")
        expect = 1 + math.floor((1.0 - 4 * C.RADIUS) / (2 * SPEED) + 1e-9) + 1
        found = interference.check(bpy.context.scene)
        self.assertEqual([(r.first_frame, {r.a, r.b}) for r in found], [(expect, {"hero", "monster"})])
        chains = interference.check(bpy.context.scene, use_native=False)
        self.assertEqual([c.first_frame for c in chains], [expect])

    def test_body_against_prop_and_operator(self):
        # A 0.4 m box whose near face is 0.8 m ahead of the hero's shins (radius r):
        # contact after (0.8 - r) / SPEED frames.
        hero = C.make_character("hero", (0, 0, 0), 0)
        _glide(hero, 29, "glide")
        bpy.ops.mesh.primitive_cube_add(size=0.4, location=(0, -1.0, 0.2))
        bpy.context.active_object.name = "crate"
        bpy.context.view_layer.objects.active = hero
        found = interference.check(bpy.context.scene)
        self.assertEqual([(r.a, r.b) for r in found], [("hero", "crate")])
        expect = 1 + math.floor((0.8 - C.RADIUS) / SPEED + 1e-9) + 1
        self.assertEqual(found[0].first_frame, expect)
        self.assertIn(found[0].segment_a, ("left_shin", "right_shin"))
        print(f"reenact: interference hero/crate first at frame {found[0].first_frame} "
              f"(predicted {expect})")
        self.assertEqual(bpy.ops.reenact.check_interference(), {'FINISHED'})
        self.assertTrue(bpy.context.scene["reenact_interference"][0].startswith(f"frame {expect}:"))

    def test_moving_prop(self):
        # A standing hero and a 0.4 m box sliding toward him along +Y from 1.5 m at SPEED (an
        # animated prop): its near face (0.2 m ahead of its centre) reaches his shins (radius r,
        # at y = 0) after (1.5 - 0.2 - r) / SPEED frames; a tree built once would never see it.
        C.make_character("hero", (0, 0, 0), 0)
        bpy.ops.mesh.primitive_cube_add(size=0.4, location=(0, -1.5, 0.2))
        box = bpy.context.active_object
        box.name = "cart"
        box.keyframe_insert("location", frame=1)
        box.location.y = -1.5 + SPEED * 29
        box.keyframe_insert("location", frame=30)
        for fc in action_api.curves(box.animation_data.action):
            for k in fc.keyframe_points:
                k.interpolation = 'LINEAR'
        found = interference.check(bpy.context.scene)
        self.assertEqual([(r.a, r.b) for r in found], [("hero", "cart")])
        expect = 1 + math.floor((1.5 - 0.2 - C.RADIUS) / SPEED + 1e-9) + 1
        self.assertEqual(found[0].first_frame, expect)

    def test_collection_instance_prop(self):
        # The crate of test_body_against_prop, but placed as a collection instance (an empty
        # instancing a collection that is not in the scene itself, as a linked asset is)
        hero = C.make_character("hero", (0, 0, 0), 0)
        _glide(hero, 29, "glide")
        assets = bpy.data.collections.new("Props")
        mesh = bpy.data.meshes.new("crate_mesh")
        import bmesh
        bm = bmesh.new()
        bmesh.ops.create_cube(bm, size=0.4)
        bm.to_mesh(mesh)
        bm.free()
        assets.objects.link(bpy.data.objects.new("crate", mesh))
        empty = bpy.data.objects.new("crate_instance", None)
        empty.instance_type = 'COLLECTION'
        empty.instance_collection = assets
        empty.location = (0, -1.0, 0.2)
        bpy.context.scene.collection.objects.link(empty)
        found = interference.check(bpy.context.scene)
        self.assertEqual([(r.a, r.b) for r in found], [("hero", "crate_instance/crate")])
        expect = 1 + math.floor((0.8 - C.RADIUS) / SPEED + 1e-9) + 1
        self.assertEqual(found[0].first_frame, expect)

    def test_self_collision(self):
        # A robot model crossing its legs (thighs swung toward each other from rest at frame 1
        # to frame 10): its own thighs interpenetrate on the way; at rest they are apart, and
        # the solids that touch at rest (pelvis and thighs, the neck in the chest) never count.
        from mathutils import Quaternion, Vector
        from reenact.blender import armature
        from reenact.core import trackjob

        rig = armature.create_robot_armature(bpy.context, trackjob.standard_model(1.75), "crosser")
        for f, a in ((1, 0.0), (10, 0.4)):
            rig.pose.bones["thigh.L"].rotation_quaternion = Quaternion(Vector((0, 0, 1)), a)
            rig.pose.bones["thigh.R"].rotation_quaternion = Quaternion(Vector((0, 0, 1)), -a)
            for b in ("thigh.L", "thigh.R"):
                rig.pose.bones[b].keyframe_insert("rotation_quaternion", frame=f)
        scene = bpy.context.scene
        found = interference.check(scene, frames=range(1, 11), characters=[rig], props=[], self_collision=True)
        self.assertEqual([(r.a, r.b) for r in found], [("crosser", "crosser")])
        legs = {f"{p}.{s}" for p in ("thigh", "shin", "foot") for s in "LR"}
        pair = {found[0].segment_a, found[0].segment_b}
        self.assertTrue(pair <= legs and {p[-1] for p in pair} == {"L", "R"}, pair)  # one leg into the other
        self.assertGreater(found[0].first_frame, 1)
        self.assertGreater(found[0].depth, 0.05)
        self.assertIn("crosser.", found[0].describe())
        self.assertEqual(interference.check(scene, frames=range(1, 11), characters=[rig], props=[]), [])  # off by default

    def test_placement_check(self):
        """The check the viewport runs after a move (debounced; here called directly, since the
        depsgraph handler only acts with a screen)."""
        from reenact.ops import schedule as ops_schedule

        hero = C.make_character("hero", (0, 1.0, 0), 0)
        C.make_character("monster", (0, 0, 0), 0)
        _glide(hero, 29, "glide")
        scene = bpy.context.scene
        scene.reenact_check_on_placement = True
        ops_schedule._pending["scene"] = scene
        ops_schedule._placement_check()
        self.assertEqual(len(scene["reenact_interference"]), 1)
        hero.location.x = 3.0  # moved clear
        ops_schedule._pending["scene"] = scene
        ops_schedule._placement_check()
        self.assertEqual(list(scene["reenact_interference"]), [])

    def test_clear_scene(self):
        hero = C.make_character("hero", (0, 2.0, 0), 0)
        C.make_character("monster", (0, 0, 0), 0)
        _glide(hero, 29, "glide")  # stops at y = 0.55: 0.55 > 2r
        bpy.ops.mesh.primitive_cube_add(size=0.4, location=(2.0, 0, 0.2))
        bpy.ops.mesh.primitive_plane_add(size=20)
        bpy.context.active_object.name = "floor"
        self.assertEqual(interference.check(bpy.context.scene), [])
        self.assertEqual(bpy.ops.reenact.check_interference(), {'FINISHED'})
        self.assertEqual(list(bpy.context.scene["reenact_interference"]), [])


if __name__ == "__main__":
    _harness.run()
