"""The scene-constraint overlay's geometry (overlay.constraint_overlay; the GUI test checks that
the 3D view draws it): rings on the constrained points, bright inside the frame range, a pin on
a foot plant, the straight-walk line through the walker along its direction object."""
import os
import sys
import unittest

import bpy
import numpy as np
from mathutils import Quaternion, Vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402


class ConstraintOverlay(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        from reenact.blender import armature
        from reenact.core import trackjob

        cls.rig = armature.create_robot_armature(bpy.context, trackjob.standard_model(1.75), "overlay_actor",
                                                  location=(1.0, 2.0, 0.0))
        for o in bpy.context.scene.objects:
            o.select_set(False)
        cls.rig.select_set(True)
        bpy.context.view_layer.objects.active = cls.rig
        for kind, seg, a, b in (('FLOOR_CONTACT', "foot.L", 5, 10), ('FOOT_PLANT', "foot.R", 1, 3),
                                ('STRAIGHT_WALK', "pelvis", 1, 20)):
            assert bpy.ops.reenact.add_scene_constraint(kind=kind, segment=seg, frame_start=a,
                                                        frame_end=b) == {'FINISHED'}

    def items(self, frame):
        from reenact.ui import overlay
        return {it["kind"]: it for it in overlay.constraint_overlay(self.rig, frame)}

    def test_rings_on_the_contact_points_lit_in_range(self):
        from reenact.ui import overlay
        got = self.items(7)
        self.assertEqual(set(got), {'FLOOR_CONTACT', 'FOOT_PLANT', 'STRAIGHT_WALK'})
        floor, plant = got['FLOOR_CONTACT'], got['FOOT_PLANT']
        self.assertTrue(floor["active"])
        self.assertFalse(plant["active"])  # frame 7 is outside 1-3
        self.assertEqual(plant["color"], overlay.INACTIVE)
        # at rest the contact point is on the floor under the left foot (between its ankle and
        # toe: the lowest points of its solid), not under the right one
        foot = self.rig.pose.bones["foot.L"]
        heel, toe = (np.array(self.rig.matrix_world @ v)[:2] for v in (foot.head, foot.tail))
        right = np.array(self.rig.matrix_world @ self.rig.pose.bones["foot.R"].head)[:2]
        p = np.array(floor["point"])
        self.assertLess(abs(p[2]), 0.02, p)
        t = float(np.clip((p[:2] - heel) @ (toe - heel) / ((toe - heel) @ (toe - heel)), 0, 1))
        self.assertLess(np.linalg.norm(p[:2] - (heel + t * (toe - heel))), 0.03)
        self.assertLess(np.linalg.norm(p[:2] - heel), np.linalg.norm(p[:2] - right))
        ring = np.array(floor["lines"])
        self.assertLess(np.abs(np.linalg.norm(ring[:, :2] - p[:2], axis=1) - 0.06).max(), 1e-6)
        self.assertGreater(len(plant["lines"]), len(floor["lines"]))  # the pin

    def test_walk_line_through_the_walker_along_its_direction(self):
        walk = self.items(7)['STRAIGHT_WALK']
        a, b = (np.array(x) for x in walk["lines"])
        d = (b - a) / np.linalg.norm(b - a)
        c = bpy.data.objects[self.rig.reenact.constraints[2].target.name]
        want = np.array(c.matrix_world)[:3, :3] @ np.array([0, 0, 1.0])
        want[2] = 0
        self.assertGreater(abs(d @ (want / np.linalg.norm(want))), 0.999)
        pelvis = np.array(self.rig.matrix_world @ self.rig.pose.bones["pelvis"].head)
        mid = (a + b) / 2
        self.assertLess(np.linalg.norm(mid[:2] - pelvis[:2]), 1e-6)

    def test_contact_point_follows_the_leg(self):
        before = np.array(self.items(7)['FLOOR_CONTACT']["point"])
        pb = self.rig.pose.bones["thigh.L"]
        pb.rotation_quaternion = Quaternion(Vector((1, 0, 0)), 0.6)
        bpy.context.view_layer.update()
        try:
            after = np.array(self.items(7)['FLOOR_CONTACT']["point"])
        finally:
            pb.rotation_quaternion = (1, 0, 0, 0)
            bpy.context.view_layer.update()
        self.assertGreater(np.linalg.norm(after - before), 0.1)

    def test_nothing_for_disabled_or_non_robot(self):
        from reenact.ui import overlay
        c = self.rig.reenact.constraints[0]
        c.enabled = False
        try:
            self.assertNotIn('FLOOR_CONTACT', self.items(7))
        finally:
            c.enabled = True
        empty = bpy.data.objects.new("not_a_rig", bpy.data.armatures.new("not_a_rig"))
        self.assertEqual(overlay.constraint_overlay(empty, 1), [])


if __name__ == "__main__":
    _harness.run()
