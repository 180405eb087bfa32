"""A keypoint network's detections fused with the tracker, through trackjob (issue 17 part 2):
shots with keypoints and no keyframe, the frame named when the detector found nobody, and on a
real clip with the real detector, fused beating the tracker alone on the truth's tuning frames."""
import json
import os

import numpy as np
import pytest

from reenact.core import shot as SH
from reenact.core import trackjob as TJ

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
VTEST = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"


def _kp(frames, video=VTEST):
    return {"reenact_keypoints": 1, "video": video, "resolution": [768, 576], "fps": 10.0,
            "frame_count": None, "detector": {}, "settings": {}, "cache_key": None, "frames": frames}


def _truth(name):
    with open(os.path.join(ROOT, "bench", "footage", f"{name}.truth.json")) as f:
        return json.load(f)


def _camera():
    return {"focal_px": 700.0, "size": [768, 576], "principal": [384.0, 288.0],
            "cam_from_world": np.linalg.inv(np.array([[1, 0, 0, 0], [0, 0, 1, -6.0], [0, -1, 0, 1.5],
                                                      [0, 0, 0, 1.0]])).tolist(),
            "cam_from_world_per_frame": {}}


def test_shot_with_only_keypoints_is_valid_and_nobody_at_the_first_frame_names_it():
    if not os.path.isfile(VTEST):
        pytest.skip(f"{VTEST} not found (Debian package opencv-doc)")
    shot = SH.validate({"reenact_shot": 1, "clip": VTEST, "frame_range": [12, 14], "camera": _camera(),
                        "model": {"height": 1.75}, "keypoints": _kp({"12": {}, "13": {}})})
    with pytest.raises(ValueError, match=r"^frame 12: the detector found nobody; at least 6 confident joints"):
        TJ.track(shot)
    # no camera either: estimated from the detections, which there are none of
    shot = SH.validate({"reenact_shot": 1, "clip": VTEST, "frame_range": [12, 14], "model": {"height": 1.75},
                        "keypoints": _kp({"12": {"neck": [1.0, 2.0, 0.9]}})})
    with pytest.raises(ValueError, match=r"frames 12-14: the detector found nobody with at least 6"):
        TJ.track(shot)


def test_shot_with_keypoints_and_no_keyframe_tracks_from_the_detections(shared_data):
    """Truth joints (hand-annotated, vtest_coat) as a perfect detector's output, no keyframe and
    no camera: the first frame aligned from them, the camera estimated, every frame solved."""
    truth = _truth("vtest_coat")
    if not os.path.isfile(truth["video"]):
        pytest.skip(f"{truth['video']} not found")
    frames = sorted(int(f) for f in truth["frames"])
    a, b = frames[0], min(frames[0] + 6, frames[-1])
    kp = {str(f): {j: [v[0], v[1], 0.9] for j, v in truth["frames"][str(f)].items()
                   if isinstance(v, list) and len(v) == 2} for f in frames if a <= f <= b}
    shot = SH.validate({"reenact_shot": 1, "clip": truth["video"], "frame_range": [a, b], "model": {"height": 1.78},
                        "keypoints": _kp(kp, truth["video"])})
    out = TJ.track(shot)
    assert out["status"] == "ok", out["error"]
    assert [f["frame"] for f in out["frames"]] == list(range(a, b + 1))
    assert out["camera_estimate"]["from_detections"]


def test_fused_beats_tracker_alone_on_tuning_frames_with_the_real_detector(shared_data):
    """bench/footage on one clip (vtest_coat, 10 fps) with the real detector in .venv/detect."""
    venv = os.path.join(ROOT, ".venv", "detect", "bin", "python")
    if not os.path.isfile(venv):
        pytest.skip(f"{venv} not found: make it with requirements/ensure_venv.sh detect")
    from bench.footage import run as R
    clip = next(c for c in R.load_table() if c["name"] == "vtest_coat")
    if not os.path.isfile(_truth("vtest_coat")["video"]):
        pytest.skip("vtest.avi not found (Debian package opencv-doc)")
    out = os.path.join(ROOT, "out", "test_fusion")
    os.makedirs(out, exist_ok=True)
    row = R.run_clip(clip, out, venv, say=lambda *_: None)
    assert row["fused_tuning_px_median"] < row["tracker_tuning_px_median"], row
