"""Motion modification operators in Blender on a real BVH walk: warp, potential field, foot
contact; each writes a new action and leaves the original untouched."""
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

import bpy  # noqa: E402
from reenact.blender import actions as action_api  # noqa: E402
import numpy as np  # noqa: E402

WALK = _harness.shared_path("data", "mocap", "bandai_dataset-1_walk_normal_001.bvh")


def _load_walk():
    from reenact.core import bvh
    from reenact.core.motion import from_bvh

    m = from_bvh(bvh.load(WALK), unit="cm")
    m.frame_start = 1
    return m


def _armature(name, motion, action_name):
    """An armature built from the BVH skeleton, each bone pointing at its (first) child as an
    artist's rig does, and an action playing `motion` on it (rebased onto the bones' rest)."""
    from reenact.ops import modify as ops_modify
    from reenact.core.motion import forward_kinematics, rebase

    skel = motion.skeleton
    ident = np.tile([1.0, 0, 0, 0], (1, len(skel), 1))
    _, rest = forward_kinematics(skel, ident, np.zeros((1, 3)))
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    bones = []
    for k, n in enumerate(skel.names):
        b = data.edit_bones.new(n)
        b.head = rest[0, k]
        kids = skel.children(k)
        if kids:
            tip = rest[0, kids[0]]
        else:
            p = skel.parents[k]
            d = rest[0, k] - rest[0, p] if p >= 0 else np.array([0.0, 0.0, 0.1])
            tip = rest[0, k] + 0.5 * d
        if np.linalg.norm(tip - rest[0, k]) < 1e-3:
            tip = rest[0, k] + np.array([0.0, 0.0, 0.05])
        b.tail = tip
        b.roll = 0.0
        if skel.parents[k] >= 0:
            b.parent = bones[skel.parents[k]]
        bones.append(b)
    bpy.ops.object.mode_set(mode='OBJECT')
    for pb in obj.pose.bones:
        pb.rotation_mode = 'QUATERNION'
    played = rebase(motion, ops_modify.skeleton_from_armature(obj))
    src = action_api.new_action(action_name + ".tmp")
    act = ops_modify.write_action(obj, src, played, "x")
    act.name = action_name
    bpy.data.actions.remove(src)
    act.pop("reenact_modified_from", None)
    return obj, act


def _world_heads(obj, bone, frames):
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(int(f))
        out.append(np.array(obj.matrix_world @ obj.pose.bones[bone].head))
    return np.array(out)


def _curves(action):
    return {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points] for fc in action_api.curves(action)}


@unittest.skipIf(WALK is None, "../shared/data/mocap/bandai_dataset-1_walk_normal_001.bvh absent")
class Modify(unittest.TestCase):
    def setUp(self):
        # a clean scene (read_factory_settings would also switch the add-on off)
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        for coll in (bpy.data.armatures, bpy.data.actions):
            for x in list(coll):
                coll.remove(x)
        bpy.context.scene.render.fps = 30
        self.motion = _load_walk()

    def _select(self, obj):
        for o in bpy.context.scene.objects:
            o.select_set(False)
        obj.select_set(True)
        bpy.context.view_layer.objects.active = obj

    def test_action_round_trip(self):
        from reenact.ops import modify as ops_modify

        obj, act = _armature("walker", self.motion, "walk")
        back = ops_modify.motion_from_action(obj, act)
        self.assertGreater(np.abs(back.skeleton.rest_rotations[1:, 1:]).max(), 0.1)  # real bone frames
        _, p0 = self.motion.fk()
        _, p1 = back.fk()
        self.assertLess(np.abs(p0 - p1).max(), 1e-5)
        # Blender's own evaluation agrees with the numpy FK
        foot = self.motion.skeleton.index("Foot_L")
        heads = _world_heads(obj, "Foot_L", [1, 50, 120])
        self.assertLess(np.abs(heads - p0[[0, 49, 119], foot]).max(), 1e-4)

    def test_fix_foot_contact_new_action_planted_feet(self):
        from reenact.core.foot_contact import detect_contacts, inject_sliding

        slid = inject_sliding(self.motion, speed_gain=1.10, wobble=0.02)
        obj, act = _armature("walker", slid, "walk_slid")
        before = _curves(act)
        self._select(obj)
        self.assertEqual(bpy.ops.reenact.fix_foot_contact(), {'FINISHED'})
        new = obj.animation_data.action
        self.assertEqual(new.name, "walk_slid.feet")
        self.assertEqual(_curves(bpy.data.actions["walk_slid"]), before)  # original untouched
        self.assertTrue(bpy.data.actions["walk_slid"].use_fake_user)
        phases = [p for p in detect_contacts(slid) if p.joint == "ankle"]
        bone = {0: "Foot_L", 1: "Foot_R"}
        worst_before = worst_after = 0.0
        for ph in phases[:6]:
            frames = np.arange(ph.start, ph.end + 1) + 1
            action_api.assign_action(obj, new)
            p = _world_heads(obj, bone[ph.leg], frames)
            action_api.assign_action(obj, act)
            q = _world_heads(obj, bone[ph.leg], frames)
            worst_after = max(worst_after, np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1).sum())
            worst_before = max(worst_before, np.linalg.norm(np.diff(q[:, :2], axis=0), axis=1).sum())
        self.assertGreater(worst_before, 0.03)
        self.assertLess(worst_after, 0.01)

    def test_contacts_from_scene_constraints(self):
        from reenact.core.foot_contact import detect_contacts, inject_sliding

        slid = inject_sliding(self.motion, speed_gain=1.10, wobble=0.02)
        obj, act = _armature("walker", slid, "walk_slid")
        ph = [p for p in detect_contacts(slid) if p.leg == 0 and p.joint == "ankle"][2]
        c = obj.reenact.constraints.add()
        c.kind, c.segment, c.frame_start, c.frame_end = 'FLOOR_CONTACT', "Foot_L", ph.start + 1, ph.end + 1
        self._select(obj)
        self.assertEqual(bpy.ops.reenact.fix_foot_contact(use_scene_constraints=True), {'FINISHED'})
        frames = np.arange(ph.start, ph.end + 1) + 1
        p = _world_heads(obj, "Foot_L", frames)
        self.assertLess(np.linalg.norm(p[:, :2] - p[0, :2], axis=1).max(), 1e-4)
        # the right foot had no constraint: untouched far from the left one's phase
        action_api.assign_action(obj, act)
        far = [f for f in range(1, slid.n_frames + 1) if abs(f - frames[0]) > 40 and abs(f - frames[-1]) > 40]
        q = _world_heads(obj, "Foot_R", far[:20])
        action_api.assign_action(obj, bpy.data.actions["walk_slid.feet"])
        r = _world_heads(obj, "Foot_R", far[:20])
        self.assertLess(np.abs(q - r).max(), 1e-4)

    def test_warp_motion_meets_the_keyframe(self):
        obj, act = _armature("walker", self.motion, "walk")
        self._select(obj)
        scene = bpy.context.scene
        scene.frame_set(60)
        pb = obj.pose.bones["UpperArm_R"]
        from mathutils import Quaternion
        pb.rotation_quaternion = Quaternion((1, 0, 0), 0.9) @ pb.rotation_quaternion
        goal = np.array(pb.rotation_quaternion)
        self.assertEqual(bpy.ops.reenact.add_warp_key(), {'FINISHED'})
        self.assertIn("walk.edits", bpy.data.actions)
        self.assertEqual(bpy.ops.reenact.warp_motion(anchors="1, 190"), {'FINISHED'})
        new = obj.animation_data.action
        self.assertEqual(new.name, "walk.warp")
        scene.frame_set(60)
        got = np.array(obj.pose.bones["UpperArm_R"].rotation_quaternion)
        self.assertGreater(abs(np.dot(got, goal)), 1 - 1e-6)
        scene.frame_set(1)
        orig = action_api.find_fcurve(bpy.data.actions["walk"], 'pose.bones["UpperArm_R"].rotation_quaternion', 1)
        self.assertAlmostEqual(obj.pose.bones["UpperArm_R"].rotation_quaternion[1], orig.evaluate(1), places=5)
        # a second keyframe added while the warp result plays joins the first one
        scene.frame_set(120)
        pb = obj.pose.bones["Forearm_L"] if "Forearm_L" in obj.pose.bones else obj.pose.bones["UpperArm_L"]
        pb.rotation_quaternion = Quaternion((0, 1, 0), 0.7) @ pb.rotation_quaternion
        goal2 = np.array(pb.rotation_quaternion)
        self.assertEqual(bpy.ops.reenact.add_warp_key(), {'FINISHED'})
        self.assertNotIn("walk.warp.edits", bpy.data.actions)
        self.assertEqual(bpy.ops.reenact.warp_motion(anchors="1, 190"), {'FINISHED'})
        self.assertEqual(obj.animation_data.action.name, "walk.warp.001")
        scene.frame_set(120)
        self.assertGreater(abs(np.dot(np.array(pb.rotation_quaternion), goal2)), 1 - 1e-6)
        scene.frame_set(60)
        got = np.array(obj.pose.bones["UpperArm_R"].rotation_quaternion)
        self.assertGreater(abs(np.dot(got, goal)), 1 - 1e-6)

    def test_potential_field_avoids_the_other_walker(self):
        from reenact.core.motion import heading
        from reenact.core.warp import align_to

        m = self.motion
        a, _ = _armature("A", m, "walkA")
        # B: the same walk turned round, starting where A ends: head-on
        b_motion = align_to(m, 0, m.root_translation[-1] + [0.05, 0, 0], heading(m)[0] + np.pi)
        b, _ = _armature("B", b_motion, "walkB")
        frames = np.arange(1, m.n_frames + 1)
        pa, pb = _world_heads(a, "Hips", frames), _world_heads(b, "Hips", frames)
        self.assertLess(np.linalg.norm(pa[:, :2] - pb[:, :2], axis=1).min(), 0.3)
        self._select(a)
        self.assertEqual(bpy.ops.reenact.potential_field(mode='AVOID', radius=0.3), {'FINISHED'})
        self.assertEqual(a.animation_data.action.name, "walkA.avoid")
        pa = _world_heads(a, "Hips", frames)
        self.assertGreater(np.linalg.norm(pa[:, :2] - pb[:, :2], axis=1).min(), 0.6)

    def test_potential_field_goes_round_a_prop(self):
        m = self.motion
        a, _ = _armature("A", m, "walkA")
        mid = 0.5 * (m.root_translation[0] + m.root_translation[-1])
        bpy.ops.mesh.primitive_cylinder_add(radius=0.3, depth=1.0, location=(mid[0] + 0.05, mid[1], 0.5))
        post = bpy.context.active_object
        self._select(a)
        post.select_set(True)
        self.assertEqual(bpy.ops.reenact.potential_field(mode='AVOID', radius=0.3, prop_radius=0.3), {'FINISHED'})
        frames = np.arange(1, a.animation_data.action.frame_range[1] + 1)
        p = _world_heads(a, "Hips", frames)
        d = np.linalg.norm(p[:, :2] - np.array(post.location)[:2], axis=1)
        self.assertGreater(d.min(), 0.6)
        self.assertLess(np.linalg.norm(p[-1, :2] - m.root_translation[-1, :2]), 0.1)  # still arrives

    def test_join_a_keyframed_fall(self):
        from reenact.ops import modify as ops_modify
        from reenact.core import quat
        from reenact.core.warp import motion_from_keyframes

        m = self.motion
        obj, walk = _armature("walker", m, "walk")
        q0, r0 = m.rotations[0], m.root_translation[0]
        pitch = quat.from_axis_angle([1.0, 0.0, 0.0], -1.4)
        fall = motion_from_keyframes(m.skeleton, [(1, q0, r0), (16, q0, r0 + [0, -0.3, -0.25]),
                                                  (36, quat.mul(pitch[None], q0), r0 + [0, -0.8, -0.75])], fps=30)
        from reenact.core.motion import rebase
        fall = rebase(fall, ops_modify.skeleton_from_armature(obj))
        src = action_api.new_action("tmp")
        fall_action = ops_modify.write_action(obj, src, fall, "x")
        fall_action.name = "fall"
        action_api.assign_action(obj, walk)
        self._select(obj)
        self.assertEqual(bpy.ops.reenact.join_action(action="fall", frame=100, blend=10), {'FINISHED'})
        new = obj.animation_data.action
        self.assertEqual(new.name, "walk.join")
        self.assertEqual(int(new.frame_range[1]), 100 + 35)
        hips = _world_heads(obj, "Hips", [99, 100, 101, 135])
        self.assertLess(np.linalg.norm(hips[2] - hips[1]), 0.1)           # no jump at the join
        self.assertLess(hips[3][2], hips[1][2] - 0.6)                     # it ends fallen
        with self.assertRaises(RuntimeError):
            bpy.ops.reenact.join_action(action="no such action", frame=100)

    def test_fix_foot_contact_on_a_scheduled_character(self):
        from reenact.blender import nla as schedule_nla
        from reenact.core import schedule as sch
        from reenact.core.foot_contact import inject_sliding

        slid = inject_sliding(self.motion, speed_gain=1.10, wobble=0.02)
        obj, act = _armature("walker", slid, "walk")
        action_api.assign_action(obj, None)
        schedule_nla.build(obj, sch.parse_text("1 walk\n"), {"walk": act})
        self._select(obj)
        self.assertEqual(bpy.ops.reenact.fix_foot_contact(), {'FINISHED'})
        new = obj.animation_data.action
        self.assertTrue(new.name.endswith(".feet"), new.name)
        self.assertTrue(new["reenact_modified_from"].startswith("walker.baked"))
        self.assertLess(new["reenact_foot_slide_cm"][1], 1.0)
        self.assertGreater(new["reenact_foot_slide_cm"][0], 3.0)

    def test_move_to_floor_on_a_moved_scaled_rig(self):
        # The rig stands 0.5 m up at scale 2: the floor the artist types is a world height, so
        # the planted feet's ground comes out there in world space, not in armature units.
        from reenact.ops import modify as ops_modify
        from reenact.core.foot_contact import ground_height

        obj, act = _armature("walker", self.motion, "walk")
        obj.location = (0.0, 0.0, 0.5)
        obj.scale = (2.0, 2.0, 2.0)
        self._select(obj)
        self.assertEqual(bpy.ops.reenact.fix_foot_contact(use_floor=True, floor_height=0.2), {'FINISHED'})
        out = ops_modify.motion_from_action(obj, obj.animation_data.action)
        world_ground = 0.5 + 2.0 * ground_height(out)
        self.assertAlmostEqual(world_ground, 0.2, delta=0.01)

    def test_errors_are_reported_not_raised(self):
        data = bpy.data.armatures.new("empty")
        obj = bpy.data.objects.new("empty", data)
        bpy.context.scene.collection.objects.link(obj)
        self._select(obj)
        for op in (bpy.ops.reenact.fix_foot_contact, bpy.ops.reenact.warp_motion, bpy.ops.reenact.potential_field):
            with self.assertRaises(RuntimeError) as ctx:
                op()
            self.assertIn("no active action", str(ctx.exception))


class MoveToFloorRobot(unittest.TestCase):
    """Move to Floor on a robot model puts the SOLES on the floor: the robot rig has no toe
    joint, and its ankles stand a foot's height over the sole."""

    def test_soles_not_ankles_on_the_floor(self):
        from reenact.blender import armature
        from reenact.ops import modify as ops_modify
        from reenact.core import trackjob

        rig = armature.create_robot_armature(bpy.context, trackjob.standard_model(1.75), "robot_walker")
        for o in bpy.context.scene.objects:
            o.select_set(False)
        rig.select_set(True)
        bpy.context.view_layer.objects.active = rig
        for f in (1, 30):  # standing still: both feet planted the whole time
            for pb in rig.pose.bones:
                pb.rotation_quaternion = (1, 0, 0, 0)
                pb.keyframe_insert("rotation_quaternion", frame=f)
        motion = ops_modify.motion_from_action(rig, rig.animation_data.action)
        offset = ops_modify.sole_offset(rig, motion)
        ankle_rest = rig.data.bones["foot.L"].head_local.z
        self.assertGreater(offset, 0.04)                  # the ankle is well above the sole...
        self.assertLess(abs(offset - ankle_rest), 0.02)   # ...by about its rest height
        self.assertEqual(bpy.ops.reenact.fix_foot_contact(use_floor=True, floor_height=-0.2,
                                                          use_scene_constraints=False), {'FINISHED'})
        bpy.context.scene.frame_set(15)
        ankle = (rig.matrix_world @ rig.pose.bones["foot.L"].head).z
        self.assertAlmostEqual(ankle, -0.2 + offset, delta=0.005)


if __name__ == "__main__":
    _harness.run()
