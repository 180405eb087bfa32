"""Issue 17 in Blender: Import Keypoints and Detect Joints write one Clip Editor track per joint
(markers at the detected frames, muted below the confidence threshold, confidence kept per frame
in the clip's "reenact_detected" property), and the shot Track Actor builds from the scene takes
them as shot["keypoints"], not as markers, until the artist moves one. Real clip, real Blender,
and (test_detect_joints_for_real) the real detector in its venv."""
import json
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

import bpy  # noqa: E402

from reenact.blender import clip_tracks, prefs  # noqa: E402
from reenact.ops import track as ops_track  # noqa: E402

DIR = os.path.join(_harness.OUT, "detect_joints")
VIDEO = _harness.shared_path("data", "video", "mmhuman3d_single_person_demo.mp4")
DETECT_PY = os.path.join(_harness.ROOT, ".venv", "detect", "bin", "python")
JOINTS = ["pelvis", "neck", "head", "left_knee", "right_knee", "left_ankle"]


def fresh_clip():
    bpy.ops.wm.read_homefile(use_empty=True)
    clip = bpy.data.movieclips.load(VIDEO)
    bpy.context.scene.active_clip = clip
    return clip


def write_kp(path, size):
    """Three frames: every joint confident at 1 and 3, left_knee unsure (0.2) at 2."""
    frames = {}
    for f in (1, 2, 3):
        frames[str(f)] = {j: [100.0 + 10 * i + f, 200.0 + 5 * i, 0.2 if (f == 2 and j == "left_knee") else 0.9]
                          for i, j in enumerate(JOINTS)}
    data = {"reenact_keypoints": 1, "video": VIDEO, "resolution": list(size), "fps": None,
            "frame_count": None, "detector": {"name": "test", "version": "1"},
            "settings": {}, "cache_key": None, "frames": frames}
    with open(path, "w") as f:
        json.dump(data, f)
    return data


@unittest.skipIf(VIDEO is None, "needs ../shared/data/video/mmhuman3d_single_person_demo.mp4")
class ImportKeypoints(unittest.TestCase):
    def setUp(self):
        os.makedirs(DIR, exist_ok=True)
        self.clip = fresh_clip()
        self.w, self.h = self.clip.size
        self.kp = os.path.join(DIR, "kp.json")
        self.data = write_kp(self.kp, (self.w, self.h))

    def test_tracks_markers_mute(self):
        r = bpy.ops.reenact.import_keypoints(filepath=self.kp, threshold=0.5)
        self.assertEqual(r, {'FINISHED'})
        tracks = self.clip.tracking.tracks
        self.assertEqual(sorted(t.name for t in tracks), sorted(JOINTS))
        for i, j in enumerate(JOINTS):
            t = tracks[j]
            self.assertEqual([m.frame for m in t.markers], [1, 2, 3], j)
            for m in t.markers:
                x, y, c = self.data["frames"][str(m.frame)][j]
                self.assertAlmostEqual(m.co[0] * self.w, x, places=2)
                self.assertAlmostEqual((1 - m.co[1]) * self.h, y, places=2)
                self.assertEqual(m.mute, c < 0.5, f"{j} frame {m.frame}")
        stored = clip_tracks.detections(self.clip)
        self.assertAlmostEqual(stored["tracks"]["left_knee"][2][2], 0.2)
        self.assertAlmostEqual(stored["tracks"]["neck"][3][2], 0.9)

    def test_shot_takes_detections_as_keypoints_until_moved(self):
        bpy.ops.reenact.import_keypoints(filepath=self.kp)
        names = JOINTS + ["right_ankle"]
        self.assertEqual(ops_track.all_joint_markers(self.clip, names), [])
        kp = clip_tracks.shot_keypoints(self.clip, names)
        self.assertEqual(sorted(kp["frames"]), [1, 2, 3])
        self.assertNotIn("left_knee", kp["frames"][2])          # muted: left out
        self.assertAlmostEqual(kp["frames"][3]["neck"][0], self.data["frames"]["3"]["neck"][0], places=2)
        # the artist moves the neck at frame 3: a trusted marker now, no longer a detection
        m = self.clip.tracking.tracks["neck"].markers.find_frame(3, exact=True)
        m.co = (m.co[0] + 0.01, m.co[1])
        markers = ops_track.all_joint_markers(self.clip, names)
        self.assertEqual([(mk["frame"], sorted(mk["joints"])) for mk in markers], [(3, ["neck"])])
        self.assertNotIn("neck", clip_tracks.shot_keypoints(self.clip, names)["frames"][3])
        # a second import keeps the artist's marker where they put it
        bpy.ops.reenact.import_keypoints(filepath=self.kp)
        m = self.clip.tracking.tracks["neck"].markers.find_frame(3, exact=True)
        self.assertAlmostEqual(m.co[0] * self.w, self.data["frames"]["3"]["neck"][0] + 0.01 * self.w, places=2)

    def test_openpose_folder(self):
        folder = os.path.join(DIR, "openpose")
        os.makedirs(folder, exist_ok=True)
        for n in os.listdir(folder):
            os.remove(os.path.join(folder, n))
        for f0 in (0, 1):      # BODY_25, frames 1 and 2; point 1 = Neck, 13 = LKnee
            pts = [0.0] * 75
            pts[3:6] = [300.0 + f0, 150.0, 0.8]
            pts[39:42] = [310.0, 400.0 + f0, 0.3]
            with open(os.path.join(folder, f"clip_{f0:012d}_keypoints.json"), "w") as fh:
                json.dump({"people": [{"pose_keypoints_2d": pts}]}, fh)
        r = bpy.ops.reenact.import_keypoints(filepath=folder + os.sep, directory=folder + os.sep)
        self.assertEqual(r, {'FINISHED'})
        t = self.clip.tracking.tracks
        self.assertEqual(sorted(x.name for x in t), ["left_knee", "neck"])
        self.assertEqual([m.mute for m in t["left_knee"].markers], [True, True])
        self.assertEqual([m.mute for m in t["neck"].markers], [False, False])
        self.assertAlmostEqual(t["neck"].markers[1].co[0] * self.w, 301.0, places=2)

    def test_bad_file_one_line(self):
        bad = os.path.join(DIR, "bad.json")
        with open(bad, "w") as f:
            f.write('{"reenact_keypoints": 1, "frames": {"0": {}}}')
        with self.assertRaises(RuntimeError) as e:
            bpy.ops.reenact.import_keypoints(filepath=bad)
        self.assertIn("bad.json: frame 0: frame numbers are integers from 1", str(e.exception))
        self.assertEqual(len(self.clip.tracking.tracks), 0)

    def test_detect_without_python_says_what_to_run(self):
        prefs.get().detector_python = ""
        with self.assertRaises(RuntimeError) as e:
            bpy.ops.reenact.detect_joints(frame_start=1, frame_end=2)
        self.assertIn("requirements/ensure_venv.sh detect", str(e.exception))


@unittest.skipIf(VIDEO is None, "needs ../shared/data/video/mmhuman3d_single_person_demo.mp4")
class DetectJoints(unittest.TestCase):
    def test_detect_joints_for_real(self):
        if not os.path.isfile(DETECT_PY):
            self.skipTest(f"no detector venv ({DETECT_PY}): run requirements/ensure_venv.sh detect")
        clip = fresh_clip()
        prefs.get().detector_python = DETECT_PY
        r = bpy.ops.reenact.detect_joints(frame_start=2, frame_end=4, threshold=0.5)
        self.assertEqual(r, {'FINISHED'})
        tracks = {t.name: t for t in clip.tracking.tracks}
        for j in ("left_shoulder", "right_hip", "left_knee", "neck", "pelvis"):
            self.assertIn(j, tracks)
            self.assertEqual([m.frame for m in tracks[j].markers], [2, 3, 4], j)
        stored = clip_tracks.detections(clip)
        w, h = clip.size
        for j, t in tracks.items():
            for m in t.markers:
                x, y, c = stored["tracks"][j][m.frame]
                self.assertEqual(m.mute, c < 0.5)
                self.assertTrue(0 <= m.co[0] <= 1 and 0 <= m.co[1] <= 1)
        # the person is found: the shoulders are above the hips (y up in Blender's markers)
        sh = tracks["left_shoulder"].markers.find_frame(3, exact=True).co[1]
        hip = tracks["left_hip"].markers.find_frame(3, exact=True).co[1]
        self.assertGreater(sh, hip)
        self.assertEqual(sorted(clip_tracks.shot_keypoints(clip, list(tracks))["frames"]), [2, 3, 4])


if __name__ == "__main__":
    _harness.run()
