"""The tracking workflow in Blender, end to end on a clip this test renders from a known motion:
set up the scene from the clip, add the robot model, align from 2D joint markers, add a floor
constraint, track, and compare the Action's curves with the known motion; cancelling; re-tracking
a sub-range; mapping a non-robot armature."""
import json
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402
import _shotclip  # noqa: E402

import bpy  # noqa: E402
from reenact.blender import actions as action_api  # noqa: E402
import numpy as np  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402

OPERATORS = ("add_robot_model", "map_rig", "setup_from_clip", "mark_keyframe", "align_from_markers",
             "jump_to_keyframe", "remove_keyframe", "add_joint_marker", "add_scene_constraint",
             "remove_scene_constraint", "track_actor", "update_solids")
ALIGN_JOINTS = ("pelvis", "chest", "neck", "head_top", "left_shoulder", "right_shoulder", "left_elbow",
                "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
                "right_knee", "left_ankle", "right_ankle", "left_toe", "right_toe")


def fresh_scene():
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    for coll in (bpy.data.actions, bpy.data.armatures, bpy.data.meshes, bpy.data.cameras,
                 bpy.data.movieclips, bpy.data.materials):
        for item in list(coll):
            coll.remove(item)
    for c in list(bpy.data.collections):
        bpy.data.collections.remove(c)
    scene = bpy.context.scene
    scene.frame_set(1)
    return scene


def native_tracker():
    from reenact import native

    return native.available() and hasattr(native.require(), "track")


class Shot:
    """The shot built once per run (the clip is cached on disk between runs)."""
    path = truth = None


def build_shot():
    """Model + rendered clip, then the artist's setup: clip loaded, scene from the clip, the
    armature back at a wrong pose."""
    from reenact.blender import armature

    fresh_scene()
    assert bpy.ops.reenact.add_robot_model(height=1.75) == {'FINISHED'}
    robot = bpy.context.active_object
    if Shot.path is None:
        Shot.path, Shot.truth = _shotclip.make_clip(robot)
    scene = bpy.context.scene
    _shotclip.place_camera(scene)
    robot.animation_data_clear()
    armature.apply_pose(robot, {"root_translation": [0, 0, armature.read_pose(robot)["root_translation"][2]],
                                 "rotations": {}})
    clip = bpy.data.movieclips.load(Shot.path)
    # the artist types the known lens into the Clip Editor's camera data
    clip.tracking.camera.sensor_width = _shotclip.SENSOR_MM
    clip.tracking.camera.focal_length = _shotclip.LENS_MM
    scene.active_clip = clip
    assert bpy.ops.reenact.setup_from_clip() == {'FINISHED'}
    return robot, clip


def place_joint_markers(robot, clip, frame, noise_px=0.0, seed=0):
    """Clip Editor tracks named after joints at the truth's projections (as an artist clicks
    them), projected by Blender's own camera code (an independent check of our conversion)."""
    from reenact.blender import armature

    scene = bpy.context.scene
    keep = armature.read_pose(robot)
    armature.apply_pose(robot, Shot.truth[frame])
    rng = np.random.default_rng(seed + frame)
    w, h = clip.size
    world = {k: robot.matrix_world @ __import__("mathutils").Vector(v)
             for k, v in armature.landmarks_armature(robot).items()}
    for name in ALIGN_JOINTS:
        co = world_to_camera_view(scene, scene.camera, world[name])
        track = clip.tracking.tracks.get(name) or clip.tracking.tracks.new(name=name, frame=frame)
        dx, dy = rng.normal(0, noise_px, 2)
        track.markers.insert_frame(frame, co=(co.x + dx / w, co.y + dy / h))
    armature.apply_pose(robot, keep)


def rough_pose(pose, seed=0, angle=0.15, offset=0.05):
    """The artist's rough posing over the clip before refining with markers: every rotation off
    by ~angle radians, the root by ~offset metres."""
    from reenact.core import quat

    rng = np.random.default_rng(seed)
    from reenact.blender import armature  # noqa: F401

    names = [s for s in ("pelvis", "abdomen", "chest", "neck", "head", "upper_arm.L", "forearm.L", "hand.L",
                         "upper_arm.R", "forearm.R", "hand.R", "thigh.L", "shin.L", "foot.L", "thigh.R",
                         "shin.R", "foot.R")]
    rots = {k: [float(x) for x in quat.mul(pose["rotations"].get(k, [1, 0, 0, 0]),
                                             quat.exp(rng.normal(0, angle, 3)))] for k in names}
    root = [float(x) for x in np.add(pose["root_translation"], rng.normal(0, offset, 3))]
    return {"root_translation": root, "rotations": rots}


def joint_error_mm(robot, pose, truth_pose):
    from reenact.blender import armature

    a = armature.landmarks_armature(robot, pose)
    b = armature.landmarks_armature(robot, truth_pose)
    return 1000 * float(np.mean([np.linalg.norm(a[k] - b[k]) for k in a]))


class WorkflowBasics(unittest.TestCase):
    def test_operators_exist(self):
        for name in OPERATORS:
            self.assertTrue(hasattr(bpy.types, "REENACT_OT_" + name), name)
            self.assertIn(name, dir(bpy.ops.reenact))

    def test_setup_from_clip(self):
        robot, clip = build_shot()
        scene = bpy.context.scene
        self.assertEqual((scene.frame_start, scene.frame_end), (1, _shotclip.FRAMES))
        self.assertEqual((scene.render.resolution_x, scene.render.resolution_y), _shotclip.SIZE)
        self.assertAlmostEqual(scene.render.fps / scene.render.fps_base, clip.fps, places=3)
        cam = scene.camera.data
        self.assertAlmostEqual(cam.lens, _shotclip.LENS_MM, places=4)
        self.assertTrue(cam.show_background_images)
        self.assertEqual(cam.background_images[0].clip, clip)
        self.assertEqual(robot.reenact.clip, clip)

    def test_setup_from_missing_file_reports(self):
        fresh_scene()
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.reenact.setup_from_clip(filepath="/nonexistent/clip.mp4")
        self.assertIn("/nonexistent/clip.mp4", str(cm.exception))
        self.assertNotIn("Traceback", str(cm.exception))

    def test_model_solids_and_custom_properties(self):
        fresh_scene()
        bpy.ops.reenact.add_robot_model(height=1.6)
        robot = bpy.context.active_object
        self.assertEqual(len(robot.data.bones), 17)
        pb = robot.pose.bones["thigh.L"]
        self.assertGreater(pb["solid_length"], 0.3)
        solids = bpy.data.objects[robot.name + " Solids"]
        self.assertEqual(solids.modifiers[0].object, robot)
        zmax = max(v.co.z for v in solids.data.vertices)
        self.assertAlmostEqual(zmax, 1.6, delta=0.08)
        # the artist thickens a thigh: the tracker's model uses it
        pb["solid_radii_base"] = [0.2, 0.2]
        from reenact.blender import armature
        from reenact.core import trackjob

        model = trackjob.native_model(trackjob.model_spec(armature.model_description(robot)))
        self.assertAlmostEqual(float(model.solid("thigh.L")["radii_base"][0]), 0.2)
        self.assertEqual(bpy.ops.reenact.update_solids(), {'FINISHED'})

    def test_measurements(self):
        fresh_scene()
        bpy.ops.reenact.add_robot_model(height=1.75, shoulder_width=0.5, leg_length=0.9)
        robot = bpy.context.active_object
        from reenact.blender import armature

        lm = armature.landmarks_armature(robot)
        self.assertAlmostEqual(np.linalg.norm(lm["left_shoulder"] - lm["right_shoulder"]), 0.5, delta=1e-3)
        leg = np.linalg.norm(lm["left_knee"] - lm["left_hip"]) + np.linalg.norm(lm["left_ankle"] - lm["left_knee"])
        self.assertAlmostEqual(leg, 0.9, delta=1e-3)

    def test_keyframe_mark_jump_remove(self):
        from reenact.blender import armature

        robot, clip = build_shot()
        scene = bpy.context.scene
        for f in (1, 12):
            scene.frame_set(f)
            armature.apply_pose(robot, Shot.truth[f])
            self.assertEqual(bpy.ops.reenact.mark_keyframe(), {'FINISHED'})
        self.assertEqual([k.frame for k in robot.reenact.keyframes], [1, 12])
        armature.apply_pose(robot, Shot.truth[5])
        bpy.ops.reenact.jump_to_keyframe(index=0)
        self.assertEqual(scene.frame_current, 1)
        self.assertLess(joint_error_mm(robot, armature.read_pose(robot), Shot.truth[1]), 0.5)
        bpy.ops.reenact.remove_keyframe(index=1)
        self.assertEqual([k.frame for k in robot.reenact.keyframes], [1])
        bpy.ops.ed.undo_push(message="test")

    def test_align_from_markers(self):
        from reenact.blender import armature

        robot, clip = build_shot()
        for frame in (1, _shotclip.FRAMES):
            bpy.context.scene.frame_set(frame)
            place_joint_markers(robot, clip, frame, noise_px=0.3)
            armature.apply_pose(robot, rough_pose(Shot.truth[frame], seed=frame))
            self.assertEqual(bpy.ops.reenact.align_from_markers(), {'FINISHED'})
            kf = next(k for k in robot.reenact.keyframes if k.frame == frame)
            err = joint_error_mm(robot, json.loads(kf.pose_json), Shot.truth[frame])
            print(f"reenact: align frame {frame}: reprojection {kf.error_px:.2f} px, 3D joint error {err:.1f} mm")
            self.assertEqual(kf.source, 'MARKERS')
            self.assertLess(kf.error_px, 2.0)
            self.assertLess(err, 90.0)

    def test_align_needs_markers(self):
        robot, clip = build_shot()
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.reenact.align_from_markers()
        self.assertIn("joint markers", str(cm.exception))
        self.assertEqual(len(robot.reenact.keyframes), 0)

    def test_joint_marker_picker_places_projection(self):
        from reenact.blender import armature

        robot, clip = build_shot()
        self.assertEqual(bpy.ops.reenact.add_joint_marker(joint="left_knee"), {'FINISHED'})
        track = clip.tracking.tracks["left_knee"]
        co = track.markers.find_frame(1).co
        scene = bpy.context.scene
        import mathutils

        p = robot.matrix_world @ mathutils.Vector(armature.landmarks_armature(robot)["left_knee"])
        ref = world_to_camera_view(scene, scene.camera, p)
        self.assertAlmostEqual(co[0], ref.x, delta=1e-3)
        self.assertAlmostEqual(co[1], ref.y, delta=1e-3)

    def test_scene_constraints_in_shot(self):
        from reenact.ops import track as ops_track

        robot, clip = build_shot()
        bpy.context.scene.frame_set(1)
        bpy.ops.reenact.mark_keyframe()
        self.assertEqual(bpy.ops.reenact.add_scene_constraint(kind='FLOOR_CONTACT', segment="foot.L",
                                                              frame_start=1, frame_end=8), {'FINISHED'})
        bpy.ops.reenact.add_scene_constraint(kind='STRAIGHT_WALK', frame_start=1, frame_end=24)
        bpy.ops.reenact.add_scene_constraint(kind='CONSTANT_SPEED', frame_start=1, frame_end=24)
        self.assertIn("Floor", bpy.data.objects)
        self.assertIn("Reenact Scene Constraints", bpy.data.collections)
        shot = ops_track.shot_from_scene(bpy.context, robot)
        kinds = [c["type"] for c in shot["constraints"]]
        self.assertEqual(kinds, ["floor_contact", "straight_walk", "constant_speed"])
        self.assertEqual(shot["constraints"][0]["plane"]["normal"], [0.0, 0.0, 1.0])
        with self.assertRaises(RuntimeError):
            bpy.ops.reenact.add_scene_constraint(kind='FLOOR_CONTACT', segment="tail")


class MapRig(unittest.TestCase):
    """A Mixamo-named armature (not made by us) mapped onto the robot model."""

    def _mixamo(self):
        from reenact.core import trackjob

        fresh_scene()
        joints = trackjob.standard_joints(1.7)
        arm = bpy.data.armatures.new("mixamo")
        obj = bpy.data.objects.new("Mixamo Rig", arm)
        bpy.context.scene.collection.objects.link(obj)
        bpy.context.view_layer.objects.active = obj
        bpy.ops.object.mode_set(mode='EDIT')
        chain = [("Hips", None, "pelvis", "abdomen"), ("Spine", "Hips", "abdomen", "chest"),
                 ("Spine2", "Spine", "chest", "neck"), ("Neck", "Spine2", "neck", "head"),
                 ("Head", "Neck", "head", "head_top")]
        for side, s in (("Left", "left"), ("Right", "right")):
            chain += [(f"{side}Shoulder", "Spine2", "neck", f"{s}_shoulder"),
                      (f"{side}Arm", f"{side}Shoulder", f"{s}_shoulder", f"{s}_elbow"),
                      (f"{side}ForeArm", f"{side}Arm", f"{s}_elbow", f"{s}_wrist"),
                      (f"{side}Hand", f"{side}ForeArm", f"{s}_wrist", f"{s}_hand_tip"),
                      (f"{side}UpLeg", "Hips", f"{s}_hip", f"{s}_knee"),
                      (f"{side}Leg", f"{side}UpLeg", f"{s}_knee", f"{s}_ankle"),
                      (f"{side}Foot", f"{side}Leg", f"{s}_ankle", f"{s}_toe")]
        for name, parent, a, b in chain:
            eb = arm.edit_bones.new("mixamorig:" + name)
            eb.head, eb.tail = joints[a], joints[b]
            eb.roll = 0.4  # not the robot model's rolls
            if parent:
                eb.parent = arm.edit_bones["mixamorig:" + parent]
        bpy.ops.object.mode_set(mode='OBJECT')
        return obj

    def test_map_and_pose(self):
        from reenact.blender import armature

        rig = self._mixamo()
        self.assertEqual(bpy.ops.reenact.map_rig(), {'FINISHED'})
        mapping = armature.bone_of(rig)
        self.assertEqual(mapping["thigh.L"], "mixamorig:LeftUpLeg")
        self.assertEqual(mapping["forearm.R"], "mixamorig:RightForeArm")
        self.assertEqual(mapping["pelvis"], "mixamorig:Hips")
        pose = _shotclip.truth_pose(7, armature.read_pose(rig)["root_translation"][2])
        armature.apply_pose(rig, pose)
        back = armature.read_pose(rig)
        self.assertLess(joint_error_mm(rig, back, pose), 0.5)
        # the rig's own bones follow: the left knee bone's head is where the model's knee is
        knee = armature.landmarks_armature(rig, pose)["left_knee"]
        head = np.array(rig.pose.bones["mixamorig:LeftLeg"].head)
        self.assertLess(np.linalg.norm(knee - head) * 1000, 1.0)

    def test_unmappable_rig_reports(self):
        fresh_scene()
        arm = bpy.data.armatures.new("blob")
        obj = bpy.data.objects.new("Blob", arm)
        bpy.context.scene.collection.objects.link(obj)
        bpy.context.view_layer.objects.active = obj
        bpy.ops.object.mode_set(mode='EDIT')
        arm.edit_bones.new("Bone").tail = (0, 0, 1)
        bpy.ops.object.mode_set(mode='OBJECT')
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.reenact.map_rig()
        self.assertIn("no bone found for pelvis", str(cm.exception))


@unittest.skipUnless(native_tracker(), "native tracker (reenact._native.track) not built yet")
class TrackActor(unittest.TestCase):
    def _aligned_shot(self):
        from reenact.blender import armature

        robot, clip = build_shot()
        scene = bpy.context.scene
        for frame in (1, _shotclip.FRAMES):
            scene.frame_set(frame)
            place_joint_markers(robot, clip, frame, noise_px=0.0)
            armature.apply_pose(robot, rough_pose(Shot.truth[frame], seed=frame))
            self.assertEqual(bpy.ops.reenact.align_from_markers(), {'FINISHED'})
        bpy.ops.reenact.add_scene_constraint(kind='FLOOR_CONTACT', segment="foot.L", frame_start=1,
                                             frame_end=4)
        return robot, clip

    def _curve_errors(self, robot, action):
        """Mean 3D joint error (mm) and root error (mm) of the Action against the known motion."""
        from reenact.blender import armature

        samples = armature.action_samples(robot, action)
        joints = [joint_error_mm(robot, samples[f]["pose"], Shot.truth[f]) for f in sorted(samples)]
        root = [1000 * np.linalg.norm(np.subtract(samples[f]["pose"]["root_translation"],
                                                  Shot.truth[f]["root_translation"])) for f in sorted(samples)]
        return float(np.mean(joints)), float(np.max(joints)), float(np.mean(root))

    def test_track_against_known_motion(self):
        from reenact.blender import armature
        from reenact.core import trackjob

        robot, clip = self._aligned_shot()
        lib = os.path.join(_shotclip.OUT, "test_library.blend")
        if os.path.exists(lib):
            os.remove(lib)
        self.assertEqual(bpy.ops.reenact.track_actor(library_path=lib), {'FINISHED'})
        action = robot.animation_data.action
        meta = action["reenact"]
        self.assertEqual(list(meta["frame_range"]), [1, _shotclip.FRAMES])
        self.assertEqual(len(meta["residuals"]), _shotclip.FRAMES)
        self.assertIn("floor_contact:foot.L", list(meta["constraints"]))
        paths = {c.data_path for c in action_api.curves(action)}
        self.assertIn('pose.bones["thigh.L"].rotation_quaternion', paths)
        self.assertIn('pose.bones["pelvis"].location', paths)
        mean, worst, root = self._curve_errors(robot, action)
        # the baseline: the same aligned keyframe poses interpolated, scored on the same frames
        frames = sorted(armature.action_samples(robot, action))
        keys = [dict(json.loads(k.pose_json), frame=k.frame) for k in robot.reenact.keyframes]
        interp = trackjob.interpolate_keyframes(keys, frames[0], frames[-1])
        interp_joints = [joint_error_mm(robot, p, Shot.truth[p["frame"]]) for p in interp]
        interp_mean, interp_worst = float(np.mean(interp_joints)), float(np.max(interp_joints))
        print(f"reenact: Track Actor vs known motion: mean joint error {mean:.1f} mm, worst frame "
              f"{worst:.1f} mm, root {root:.1f} mm over {_shotclip.FRAMES} frames; interpolating the "
              f"same keyframes: mean {interp_mean:.1f} mm, worst frame {interp_worst:.1f} mm")
        _harness.write_figures("workflow.json", {
            "test": "blender_tests/test_workflow.py::TrackActor::test_track_against_known_motion",
            "frames": [frames[0], frames[-1]], "keyframes": sorted(k["frame"] for k in keys),
            "tracked_mean_joint_mm": mean, "tracked_worst_joint_mm": worst, "tracked_root_mm": root,
            "interp_mean_joint_mm": interp_mean, "interp_worst_joint_mm": interp_worst})
        self.assertLess(mean, interp_mean)
        self.assertLess(mean, 60.0)
        self.assertLess(root, 40.0)
        self.assertTrue(os.path.exists(lib))
        self.assertTrue(robot.reenact.last_library_name)

    def test_cancel_keeps_nothing_or_frames_done(self):
        robot, clip = self._aligned_shot()
        before = robot.animation_data.action.name if robot.animation_data and robot.animation_data.action else None
        n_actions = len(bpy.data.actions)
        r = bpy.ops.reenact.track_actor(save_library=False, on_cancel='DISCARD', stop_after_frames=5)
        self.assertEqual(r, {'CANCELLED'})
        now = robot.animation_data.action.name if robot.animation_data and robot.animation_data.action else None
        self.assertEqual(now, before)
        self.assertEqual(len(bpy.data.actions), n_actions)
        r = bpy.ops.reenact.track_actor(save_library=False, on_cancel='KEEP', stop_after_frames=5)
        self.assertEqual(r, {'FINISHED'})
        # the frames done (and the keyframe poses), not the whole range
        keyed = {int(k.co[0]) for c in action_api.curves(robot.animation_data.action) for k in c.keyframe_points}
        self.assertGreater(len(keyed), 2)
        self.assertLess(len(keyed), _shotclip.FRAMES)

    def test_retrack_subrange_replaces_only_it(self):
        from reenact.blender import armature

        robot, clip = self._aligned_shot()
        bpy.ops.reenact.track_actor(save_library=False)
        first = armature.action_samples(robot, robot.animation_data.action)
        bpy.ops.reenact.track_actor(save_library=False, frame_start=8, frame_end=16)
        second = armature.action_samples(robot, robot.animation_data.action)
        self.assertEqual(sorted(first), sorted(second))
        for f in (1, 5, 7, 17, 24):
            self.assertLess(joint_error_mm(robot, first[f]["pose"], second[f]["pose"]), 1e-3, f)


@unittest.skipUnless(native_tracker(), "native tracker (reenact._native.track) not built yet")
class CommandLine(unittest.TestCase):
    """`./reenact track` on a saved shot and on a shot described by files."""

    def _shot(self):
        robot, clip = TrackActor._aligned_shot(self)
        return robot, clip

    def test_track_saved_blend(self):
        robot, clip = self._shot()
        path = os.path.join(_shotclip.OUT, "cli_shot.blend")
        lib = os.path.join(_shotclip.OUT, "cli_library.blend")
        for p in (path, lib):
            if os.path.exists(p):
                os.remove(p)
        bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
        rc, out, err = _harness.reenact_cli("track", path, "--library", lib)
        self.assertEqual(rc, 0, err)
        self.assertIn("tracked 24 frames", err + out)
        with bpy.data.libraries.load(path, link=False) as (src, dst):
            dst.actions = [n for n in src.actions if n.startswith("track_")]
        action = dst.actions[0]
        mean, worst, root = TrackActor._curve_errors(self, robot, action)
        print(f"reenact: ./reenact track SHOT.blend vs known motion: mean joint error {mean:.1f} mm, "
              f"worst frame {worst:.1f} mm, root {root:.1f} mm")
        self.assertLess(mean, 60.0)
        self.assertTrue(os.path.exists(lib))

    def test_track_files_json(self):
        from reenact.ops import track as ops_track
        from reenact.core import shot as shotfmt

        robot, clip = self._shot()
        shot = ops_track.shot_from_scene(bpy.context, robot)
        align = os.path.join(_shotclip.OUT, "cli_align.json")
        out_json = os.path.join(_shotclip.OUT, "cli_track.json")
        data = dict(shot)
        data.pop("clip")
        data["camera"] = dict(data["camera"], cam_from_world_per_frame={})
        shotfmt.save(align, data)
        rc, out, err = _harness.reenact_cli("track", "--clip", Shot.path, "--alignment", align,
                                            "--json", out_json)
        self.assertEqual(rc, 0, err)
        with open(out_json) as f:
            result = json.load(f)
        self.assertEqual([fr["frame"] for fr in result["frames"]], list(range(1, _shotclip.FRAMES + 1)))
        errs = [joint_error_mm(robot, fr, Shot.truth[fr["frame"]]) for fr in result["frames"]]
        print(f"reenact: ./reenact track --clip --alignment: mean joint error {np.mean(errs):.1f} mm")
        self.assertLess(float(np.mean(errs)), 60.0)
        self.assertIn("left_knee", result["frames"][5]["joints_2d"])

        # bad inputs: one line naming the file, non-zero exit, no traceback
        rc, out, err = _harness.reenact_cli("track", "--clip", "/nonexistent/film.mp4", "--alignment", align)
        self.assertNotEqual(rc, 0)
        self.assertIn("/nonexistent/film.mp4", err)
        self.assertNotIn("Traceback", err)
        corrupt = os.path.join(_shotclip.OUT, "corrupt.mp4")
        with open(corrupt, "wb") as f:
            f.write(np.random.default_rng(0).bytes(4096))
        rc, out, err = _harness.reenact_cli("track", "--clip", corrupt,
                                            "--alignment", "/nonexistent/align.json")
        self.assertNotEqual(rc, 0)
        self.assertIn("corrupt.mp4", err.strip().splitlines()[-1])
        self.assertNotIn("Traceback", err)
        bad = os.path.join(_shotclip.OUT, "bad_align.json")
        with open(bad, "w") as f:
            f.write('{"camera": {"focal_px": 500,}}')
        rc, out, err = _harness.reenact_cli("track", "--clip", Shot.path, "--alignment", bad)
        self.assertNotEqual(rc, 0)
        self.assertIn("bad_align.json:1:", err)


if __name__ == "__main__":
    _harness.run()
