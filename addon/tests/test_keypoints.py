"""2D keypoints (core/keypoints.py): the KP.json format, the OpenPose and COCO importers, the
cache key, and the real detector (detector/worker.py in .venv/detect) on real footage."""
import json
import os

import numpy as np
import pytest

from conftest import ROOT
from reenact.core import keypoints as K

VENV_PYTHON = os.path.join(ROOT, ".venv", "detect", "bin", "python")

# Two people in BODY_25 order, in pixels: the first walks right 10 px a frame, the second stands.
BODY25_NAMES = ["Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist",
                "MidHip", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye",
                "REar", "LEar", "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel"]
BODY25_Y = [100, 120, 122, 150, 175, 122, 150, 175, 200, 200, 250, 300, 200, 250, 300, 95, 95,
            98, 98, 310, 310, 305, 310, 310, 305]
BODY25_DX = [0, 0, -15, -18, -20, 15, 18, 20, 0, -10, -11, -12, 10, 11, 12, -4, 4, -8, 8, 18, 22,
             12, -18, -22, -12]


def body25(x0, conf=0.9, missing=()):
    pts = []
    for i, (y, dx) in enumerate(zip(BODY25_Y, BODY25_DX)):
        pts += [0.0, 0.0, 0.0] if i in missing else [float(x0 + dx), float(y), conf]
    return pts


def write_openpose(folder, frames):
    os.makedirs(folder, exist_ok=True)
    for i, people in enumerate(frames):
        with open(os.path.join(folder, f"clip_{i:012d}_keypoints.json"), "w") as f:
            json.dump({"version": 1.3, "people": [
                {"person_id": [-1], "pose_keypoints_2d": p, "face_keypoints_2d": []} for p in people]}, f)


def test_openpose_body25_maps_joints_and_follows_one_person(tmp_path):
    # frame 1: the walker (x=100) is the more confident one; the bystander stands at x=400.
    frames = [[body25(400, conf=0.6), body25(100, conf=0.9, missing=(13,))]]
    frames += [[body25(400, conf=0.95), body25(100 + 10 * i)] for i in range(1, 4)]
    write_openpose(str(tmp_path / "op"), frames)
    kp = K.import_openpose(str(tmp_path / "op"))
    assert sorted(kp["frames"]) == [1, 2, 3, 4]          # file 000000000000 is frame 1
    assert kp["detector"]["name"] == "openpose-body_25"
    f1 = kp["frames"][1]
    assert "left_knee" not in f1                          # (0, 0, 0) = not found, left out
    assert f1["right_knee"] == [89.0, 250.0, 0.9]         # BODY_25 10 = RKnee
    assert f1["left_ankle"] == [112.0, 300.0, 0.9]        # 14 = LAnkle
    assert f1["left_toe"] == [118.0, 310.0, 0.9]          # 19 = LBigToe
    assert f1["head"] == [100.0, 98.0, 0.9]               # mid(ears)
    for f in (2, 3, 4):                                   # the walker, not the more confident bystander
        assert kp["frames"][f]["neck"][0] == pytest.approx(100 + 10 * (f - 1))
        assert kp["frames"][f]["left_knee"] == [100 + 10 * (f - 1) + 11.0, 250.0, 0.9]


def test_openpose_coco18_and_roi_choice(tmp_path):
    # COCO-18 order: Nose Neck RSho RElb RWr LSho LElb LWr RHip RKnee RAnk LHip LKnee LAnk REye LEye REar LEar
    def coco18(x0):
        body = body25(x0)
        keep = [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18]
        return [v for i in keep for v in body[3 * i:3 * i + 3]]
    write_openpose(str(tmp_path / "op"), [[coco18(100), coco18(400)], [coco18(405), coco18(105)]])
    kp = K.import_openpose(str(tmp_path / "op"), roi=(350, 50, 100, 300))
    assert kp["detector"]["name"] == "openpose-coco-18"
    assert kp["frames"][1]["left_knee"] == [411.0, 250.0, 0.9]   # COCO-18 12 = LKnee, the roi's person
    assert kp["frames"][2]["pelvis"] == [405.0, 200.0, 0.9]      # mid(hips) followed into frame 2
    assert "left_toe" not in kp["frames"][1]                     # COCO-18 has no toes


def test_coco_results_image_id_to_frame(tmp_path):
    def coco17(x0, y0):
        pts = np.zeros((17, 3))
        pts[:, 0], pts[:, 1], pts[:, 2] = x0 + np.arange(17), y0 + 10 * np.arange(17), 0.8
        return pts.ravel().tolist()
    dets = [{"image_id": i, "category_id": 1, "keypoints": coco17(50 + 5 * i, 20), "score": 0.9}
            for i in range(3)]
    dets.append({"image_id": 1, "category_id": 1, "keypoints": coco17(600, 20), "score": 0.99})
    path = tmp_path / "results.json"
    path.write_text(json.dumps(dets))
    kp = K.import_coco(str(path))
    assert sorted(kp["frames"]) == [1, 2, 3]                  # image_id 0 -> frame 1
    assert kp["frames"][2]["left_knee"] == [55.0 + 13, 20.0 + 130, 0.8]    # 13 = left_knee
    assert kp["frames"][3]["right_wrist"] == [60.0 + 10, 20.0 + 100, 0.8]  # 10 = right_wrist
    assert kp["frames"][1]["neck"] == [50 + 5.5, 20 + 55.0, 0.8]           # mid(5, 6)


def test_coco_first_image_id(tmp_path):
    pts = [1.0, 2.0, 1.0] * 17
    path = tmp_path / "r.json"
    path.write_text(json.dumps([{"image_id": 1, "category_id": 1, "keypoints": pts}]))
    assert sorted(K.import_coco(str(path), first_image_id=1)["frames"]) == [1]
    assert sorted(K.import_coco(str(path))["frames"]) == [2]
    with pytest.raises(K.KeypointError, match=r"r\.json: \[0\] frame 0: image_id 1 is before"):
        K.import_coco(str(path), first_image_id=2)


@pytest.mark.parametrize("content, where", [
    ({"people": [{"pose_keypoints_2d": [1.0] * 60}]}, r"clip_000000000001_keypoints\.json: frame 2: .*60 numbers"),
    ({"people": [{"pose_keypoints_2d": [1.0] * 74 + ["x"]}]}, r"frame 2: people\[0\]\.pose_keypoints_2d"),
    ({"persons": []}, r"frame 2: not an OpenPose file"),
    ({"people": [{"pose_keypoints_2d": [1.0] * 54}]}, r"frame 2: people\[0\] is COCO-18, earlier files are BODY_25"),
])
def test_openpose_bad_input_names_file_and_frame(tmp_path, content, where):
    write_openpose(str(tmp_path), [[body25(100)]])
    (tmp_path / "clip_000000000001_keypoints.json").write_text(json.dumps(content))
    with pytest.raises(K.KeypointError, match=where) as e:
        K.import_openpose(str(tmp_path))
    assert "\n" not in str(e.value)


def test_openpose_not_json_and_empty_folder(tmp_path):
    with pytest.raises(K.KeypointError, match="no OpenPose"):
        K.import_openpose(str(tmp_path))
    (tmp_path / "a_000000000004_keypoints.json").write_text("{oops")
    with pytest.raises(K.KeypointError, match=r"a_000000000004_keypoints\.json: frame 5: not JSON"):
        K.import_openpose(str(tmp_path))


def test_kp_json_round_trip_and_validation(tmp_path):
    frames = {1: {"left_knee": [10.0, 20.0, 0.5]}, 3: {}}
    data = K.make_keypoints("/v.mp4", (640, 480), frames, {"name": "x", "version": "1"},
                            {"range": [1, 3]}, fps=12, frame_count=3)
    path = str(tmp_path / "kp.json")
    K.write_atomic(path, data)
    assert os.listdir(tmp_path) == ["kp.json"]               # no temporary file left
    back = K.read_keypoints(path)
    assert back["frames"] == frames and back["resolution"] == [640, 480]
    bad = [({**data, "frames": {"0": {}}}, r"frame 0: frame numbers are integers from 1"),
           ({**data, "frames": {"7": {"left_knee": [1, 2, 1.5]}}}, r"frame 7: left_knee: confidence 1.5"),
           ({**data, "frames": {"2": {"left_knea": [1, 2, 0.5]}}}, r"frame 2: unknown joint 'left_knea'"),
           ({**data, "frames": {"4": {"neck": [1, 2]}}}, r"frame 4: neck: expected \[x, y, confidence\]"),
           ({**data, "reenact_keypoints": 9}, r"reenact_keypoints: version 9 is not supported"),
           ({"frames": {}}, r"not a reenact keypoints file")]
    for content, msg in bad:
        with open(path, "w") as f:
            json.dump(content, f)
        with pytest.raises(K.KeypointError, match=r"kp\.json: " + msg):
            K.read_keypoints(path)
    (tmp_path / "kp.json").write_text("[1,")
    with pytest.raises(K.KeypointError, match=r"kp\.json: not JSON"):
        K.read_keypoints(path)


def test_joint_tracks_for_the_clip_editor():
    data = {"resolution": [200, 100], "frames": {
        1: {"left_knee": [50.0, 25.0, 0.9], "nose": [1.0, 1.0, 1.0]},
        2: {"left_knee": [100.0, 50.0, 0.2]}, 3: {}}}
    tracks = K.joint_tracks(data, threshold=0.5)
    assert list(tracks) == ["left_knee"]                      # extras and unseen joints: no track
    assert tracks["left_knee"] == [(1, 0.25, 0.75, 0.9, True), (2, 0.5, 0.5, 0.2, False)]


def test_blazepose_mapping():
    pts = np.zeros((33, 3))
    pts[:, 2] = 0.9
    pts[:, 0] = np.arange(33) * 2.0
    pts[:, 1] = 100.0
    pts[2, 1] = pts[5, 1] = 50.0                 # eyes
    pts[9, 1] = pts[10, 1] = 60.0                # mouth, 10 px below the eyes
    pts[11, 2] = 0.7                             # a less sure left shoulder
    j = K.map_blazepose(pts)
    assert j["neck"] == [23.0, 100.0, 0.7]       # mid(11, 12), the lower confidence
    assert j["left_toe"] == [62.0, 100.0, 0.9] and j["right_ankle"] == [56.0, 100.0, 0.9]
    assert j["head_top"][1] == pytest.approx(50 - 1.6 * 10)    # above the eyes, away from the mouth
    assert j["head_top"][2] == pytest.approx(0.9 * K.HEAD_TOP_CONF)
    assert set(j) <= set(K.KNOWN_JOINTS) and set(K.PROJECT_JOINTS) <= set(j)


def test_cache_key_follows_content_and_settings(tmp_path):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    a.write_bytes(b"clip one" * 100)
    b.write_bytes(b"clip one" * 100)
    det = {"name": "d", "version": "1"}
    s = K._settings((1, 10), None, 1)
    assert K.cache_key(str(a), det, s) == K.cache_key(str(b), det, s)     # content, not the name
    b.write_bytes(b"clip two" * 100)
    assert K.cache_key(str(a), det, s) != K.cache_key(str(b), det, s)
    assert K.cache_key(str(a), det, s) != K.cache_key(str(a), det, K._settings((1, 10), (1, 2, 3, 4), 1))
    assert K.cache_key(str(a), det, s) != K.cache_key(str(a), {"name": "d", "version": "2"}, s)


# ------------------------------------------------------------------------------------------
# The real detector.

@pytest.fixture
def detector_python():
    if not os.path.isfile(VENV_PYTHON):
        pytest.skip(f"{VENV_PYTHON} not found: make it with requirements/ensure_venv.sh detect")
    return VENV_PYTHON


def test_real_detector_on_real_footage_and_cache(shared_data, detector_python, tmp_path):
    video = os.path.join(shared_data, "video", "mmhuman3d_single_person_demo.mp4")
    seen = []
    out = str(tmp_path / "kp.json")
    kp = K.run_detector(video, out, (1, 10), python=detector_python,
                        progress=lambda n, m: seen.append((n, m)), cache_dir=str(tmp_path / "cache"))
    assert not kp["cached"] and seen == [(n, 10) for n in range(1, 11)]
    assert K.read_keypoints(out)["frames"] == kp["frames"]
    assert sorted(kp["frames"]) == list(range(1, 11))
    w, h = kp["resolution"]
    assert (w, h) == (1080, 1920)
    for f, j in kp["frames"].items():
        for name in K.PROJECT_JOINTS:
            x, y, c = j[name]
            assert 0 <= x < w and 0 <= y < h, (f, name)
        for s in K.SIDES:           # standing upright: ankles below knees below hips below shoulders
            assert j[f"{s}_ankle"][1] > j[f"{s}_knee"][1] > j[f"{s}_hip"][1] > j[f"{s}_shoulder"][1] > j["head_top"][1]
        height = max(j[f"{s}_ankle"][1] for s in K.SIDES) - j["head_top"][1]
        assert 0.35 * h < height < 0.8 * h, f                 # he fills about half the frame's height
    # He shows his left side to the camera: its joints are sure in every frame; the right side's
    # are partly hidden behind it, and BlazePose's visibility says so.
    near = [f"left_{n}" for n in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")]
    assert K.confident_frames(kp, joints=near, threshold=0.9) == list(range(1, 11))
    far = [kp["frames"][f][f"right_{n}"][2] for f in kp["frames"] for n in ("elbow", "knee")]
    assert np.median(far) < 0.7
    seen.clear()
    out2 = str(tmp_path / "kp2.json")
    again = K.run_detector(video, out2, (1, 10), python=detector_python,
                           progress=lambda n, m: seen.append((n, m)), cache_dir=str(tmp_path / "cache"))
    assert again["cached"] and seen == [] and again["frames"] == kp["frames"]
    assert K.read_keypoints(out2)["frames"] == kp["frames"]


def test_real_detector_cancel_and_bad_roi(shared_data, detector_python, tmp_path):
    video = os.path.join(shared_data, "video", "mmhuman3d_single_person_demo.mp4")
    out = str(tmp_path / "kp.json")
    seen = []
    with pytest.raises(K.DetectCancelled):
        K.run_detector(video, out, (1, 20), python=detector_python, progress=lambda n, m: seen.append(n),
                       cancel=lambda: len(seen) >= 2, cache_dir=str(tmp_path / "cache"))
    assert not os.path.exists(out) and os.listdir(tmp_path / "cache") == []
    with pytest.raises(K.KeypointError, match=r"--roi 10,10,5000,20: must be a box inside the 1080x1920 frame"):
        K.run_detector(video, out, (1, 2), roi=(10, 10, 5000, 20), python=detector_python,
                       cache_dir=str(tmp_path / "cache"))


def test_detector_python_without_mediapipe_is_one_line(tmp_path):
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"not looked at")
    with pytest.raises(K.KeypointError, match=r"worker\.py: --version failed: .*mediapipe is not installed") as e:
        K.run_detector(str(video), str(tmp_path / "kp.json"), python="/usr/bin/python3",
                       cache_dir=str(tmp_path / "cache"))
    assert "\n" not in str(e.value) and not (tmp_path / "kp.json").exists()
    with pytest.raises(K.KeypointError, match=r"no detector python given"):
        K.run_detector(str(video), str(tmp_path / "kp.json"), python=None)
