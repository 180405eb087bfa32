"""The demo's human body (demo/body.py through jobs/demo_blender.dress): the MakeHuman base mesh
fitted to a 1.65 m robot rig and skinned to its bones follows the bones when the rig moves, stands
on the floor at rest, and leaves the solids as the (render-hidden) collision solids."""
import os
import sys
import unittest

import bpy
import numpy as np
from mathutils import Quaternion, Vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

LOOK = {"color": [0.6, 0.1, 0.15], "bulk": 0.9, "body": "human", "skin": [0.55, 0.32, 0.22],
        "trousers": [0.06, 0.07, 0.12], "hair": [0.06, 0.03, 0.015]}


def _world_vertices(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    me = ev.to_mesh()
    v = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", v)
    ev.to_mesh_clear()
    M = np.array(obj.matrix_world)
    return v.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]


class DemoHumanBody(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        from demo import body as demo_body
        if not demo_body.available():
            raise unittest.SkipTest(f"{demo_body.ZAE} absent (Debian package assimp-testmodels)")
        from reenact.blender import armature
        from jobs import demo_blender
        from reenact.core import trackjob

        bpy.ops.wm.read_factory_settings(use_empty=True)
        ctx = bpy.context
        cls.rig = armature.create_robot_armature(ctx, trackjob.standard_model(1.65), "heroine",
                                                  location=(1.0, 2.0, 0.0))
        cls.rig.rotation_euler = (0.0, 0.0, 0.7)  # placed and turned: the body must follow
        cls.solids = demo_blender.apply_look(cls.rig, LOOK)
        cls.body = demo_blender.dress(cls.rig, LOOK)
        ctx.view_layer.update()

    def test_a_skinned_mesh_bound_to_the_rig(self):
        body, rig = self.body, self.rig
        self.assertIsNotNone(body)
        self.assertEqual(body.type, 'MESH')
        self.assertGreater(len(body.data.vertices), 10000)  # the MakeHuman mesh, not solids
        mods = [m for m in body.modifiers if m.type == 'ARMATURE']
        self.assertEqual(len(mods), 1)
        self.assertIs(mods[0].object, rig)
        groups = {g.name for g in body.vertex_groups}
        self.assertTrue({"hand.L", "forearm.R", "head", "foot.L", "pelvis"} <= groups, groups)
        self.assertTrue(groups <= {b.name for b in rig.data.bones}, groups)
        self.assertFalse(body.hide_render)
        # the solids stay (the interference check's bodies) but do not render
        self.assertTrue(self.solids.hide_render)
        from reenact.blender import interference
        self.assertTrue(interference._is_body_mesh(body))  # never taken for a prop

    def test_stands_on_the_floor_at_rest(self):
        self.rig.animation_data_clear()
        for pb in self.rig.pose.bones:
            pb.rotation_quaternion = (1, 0, 0, 0)
        bpy.context.view_layer.update()
        v = _world_vertices(self.body)
        self.assertLess(abs(v[:, 2].min()), 0.01, f"lowest point {v[:, 2].min():.3f} m")
        self.assertLess(abs(v[:, 2].max() - 1.65), 0.05, f"top {v[:, 2].max():.3f} m")
        # the pelvis inside the hips: the waist's box centred on the rig's pelvis joint
        M = np.linalg.inv(np.array(self.rig.matrix_world))
        local = v @ M[:3, :3].T + M[:3, 3]
        waist = local[np.abs(local[:, 2] - 0.95) < 0.05]
        centre = (waist.min(axis=0) + waist.max(axis=0))[:2] / 2
        self.assertLess(np.linalg.norm(centre), 0.03, f"waist centre {centre} (rig space)")

    def test_hand_follows_the_hand_bone_between_frames(self):
        rig, body = self.rig, self.body
        scene = bpy.context.scene
        g = body.vertex_groups["hand.L"].index
        full = [vx.index for vx in body.data.vertices
                if any(e.group == g and e.weight > 0.999 for e in vx.groups)]
        self.assertGreater(len(full), 50, "no vertices held by the left hand alone")
        for pb in rig.pose.bones:
            pb.rotation_quaternion = (1, 0, 0, 0)
            pb.keyframe_insert("rotation_quaternion", frame=1)
        # frame 10: the arm raised forward and the wrist bent
        rig.pose.bones["upper_arm.L"].rotation_quaternion = Quaternion(Vector((1, 0, 0)), 1.2)
        rig.pose.bones["hand.L"].rotation_quaternion = Quaternion(Vector((0, 0, 1)), 0.6)
        for name in ("upper_arm.L", "hand.L"):
            rig.pose.bones[name].keyframe_insert("rotation_quaternion", frame=10)
        scene.frame_set(1)
        a = _world_vertices(body)[full]
        hand1 = (rig.matrix_world @ rig.pose.bones["hand.L"].matrix).copy()
        scene.frame_set(10)
        b = _world_vertices(body)[full]
        hand10 = rig.matrix_world @ rig.pose.bones["hand.L"].matrix
        moved = np.linalg.norm(b - a, axis=1)
        self.assertGreater(moved.min(), 0.1, f"hand vertices moved only {moved.min():.3f} m")
        # each moved rigidly with the bone: p10 = hand10 @ hand1^-1 @ p1
        T = np.array(hand10 @ hand1.inverted())
        expect = a @ T[:3, :3].T + T[:3, 3]
        err = float(np.abs(expect - b).max())
        self.assertLess(err, 1e-3, f"hand vertices {err * 1000:.2f} mm off the hand bone")
        # and the foot did not move with it
        gf = body.vertex_groups["foot.R"].index
        foot = [vx.index for vx in body.data.vertices if any(e.group == gf and e.weight > 0.999 for e in vx.groups)]
        scene.frame_set(1)
        f1 = _world_vertices(body)[foot]
        scene.frame_set(10)
        self.assertLess(float(np.abs(_world_vertices(body)[foot] - f1).max()), 1e-5)


class GroundToFloor(unittest.TestCase):
    """demo_blender.ground_to_floor: a crouch lifts the feet off the floor (the pelvis keyed at
    its standing height); grounding lowers the whole character until the soles touch, on the
    rig's sole line and then on the dressed mesh itself."""

    def test_soles_touch_the_floor_in_every_frame(self):
        from demo import body as demo_body
        from jobs import demo_blender
        from reenact.blender import armature
        from reenact.core import trackjob

        ctx = bpy.context  # (the scene of the class above: another rig stands elsewhere)
        rig = armature.create_robot_armature(ctx, trackjob.standard_model(1.75), "walker", location=(5.0, 0.0, 0.0))
        frames = list(range(1, 13))
        for f in frames:
            bend = 0.6 * (f - 1) / (len(frames) - 1)  # knees bend more and more, the pelvis stays up
            for side in ("L", "R"):
                rig.pose.bones[f"thigh.{side}"].rotation_quaternion = Quaternion(Vector((1, 0, 0)), bend)
                rig.pose.bones[f"shin.{side}"].rotation_quaternion = Quaternion(Vector((1, 0, 0)), -2 * bend)
                for b in (f"thigh.{side}", f"shin.{side}"):
                    rig.pose.bones[b].keyframe_insert("rotation_quaternion", frame=f)
        before, after = demo_blender.ground_to_floor(ctx, rig, frames,
                                                     lambda fs: demo_blender.sole_heights(ctx, rig, fs), smooth=0)
        self.assertLess(abs(before[0]), 0.005, before)         # standing: on the floor already
        self.assertGreater(before[-1], 0.08, before)           # crouched: the feet in the air
        self.assertLess(float(np.abs(after).max()), 0.005, after)
        if not demo_body.available():
            self.skipTest(f"{demo_body.ZAE} absent (Debian package assimp-testmodels): mesh pass not checked")
        body = demo_blender.dress(rig, LOOK)
        _, after_mesh = demo_blender.ground_to_floor(
            ctx, rig, frames, lambda fs: demo_blender.mesh_sole_heights(ctx, rig, body, fs), smooth=0)
        self.assertLess(float(np.abs(after_mesh).max()), 0.005, after_mesh)
        ctx.scene.frame_set(frames[-1])
        self.assertLess(abs(float(_world_vertices(body)[:, 2].min())), 0.005)


if __name__ == "__main__":
    _harness.run()
