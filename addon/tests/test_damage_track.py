"""Old-film damage through the one tracker path (trackjob.track -> run_tracker) on the real old
film (../shared/data/video/oldfilm_street_climb.mp4): an interval over Blender frames 1-19 with its
duplicated frames (annotated in bench/footage/oldfilm_man.truth.json) is tracked to its end, the
duplicates are reported by frame and bridged (each takes the pose of the frame it repeats), and
the tracker saw only distinct frames."""
import json
import os

import numpy as np
import pytest

from reenact.core import shot as SH
from reenact.core import trackjob as TJ

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
TRUTH = os.path.join(ROOT, "bench", "footage", "oldfilm_man.truth.json")
LIMBS = {"neck", "left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist",
         "left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle"}


def joints(truth, frame):
    return {j: [float(v[0]), float(v[1])] for j, v in truth["frames"][str(frame)].items() if j in LIMBS}


@pytest.fixture(scope="module")
def film_shot():
    with open(TRUTH) as f:
        truth = json.load(f)
    video = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "video", "oldfilm_street_climb.mp4"))
    if not os.path.exists(video):
        pytest.skip(f"../shared/data not found ({video}): the old-film tracking test needs it")
    keys = [1, 19]
    pts = np.array([xy for k in keys for xy in joints(truth, k).values()])
    (x0, y0), (x1, y1) = pts.min(0), pts.max(0)
    h = y1 - y0
    x0, y0 = max(0, int(x0 - 0.5 * h)), max(0, int(y0 - 0.25 * h))
    x1, y1 = min(640, int(x1 + 0.5 * h)), min(480, int(y1 + 0.25 * h))
    data = {"reenact_shot": 1, "clip": video, "frame_range": [1, 19], "fps": 18.0, "model": {"height": 1.70},
            "markers": [{"frame": k, "joints": joints(truth, k)} for k in keys],
            "crop": {"rect": [x0, y0, x1 - x0, y1 - y0], "scale": 2.0}}
    duplicates = {int(k): int(v.split("Blender frame ")[1].split()[0]) for k, v in truth["damage"].items()
                  if v.startswith("duplicate") and int(k) <= 19}
    return SH.validate(data, src=TRUTH), duplicates


def test_duplicates_bridged_and_reported_interval_tracked_to_its_end(film_shot):
    shot, duplicates = film_shot
    assert duplicates == {6: 5, 10: 9, 13: 12, 17: 16}  # the annotator's
    seen = set()

    def progress(fraction, message):
        if message.startswith("frame "):  # "frame N, residual r" per solved frame
            seen.add(int(message.split()[1].rstrip(",")))
        return True

    res = TJ.track(shot, (1, 19), progress=progress)
    assert res["status"] == "ok", res["error"]
    by_frame = {f["frame"]: f for f in res["frames"]}
    assert sorted(by_frame) == list(range(1, 20))  # nothing lost: the interval ran to its end
    for dup, src in duplicates.items():
        assert f"frame {dup}: duplicate of frame {src} (bridged)" in res["damage"]
        assert by_frame[dup]["bridged"] and not by_frame[src]["bridged"]
        a, b = by_frame[dup], by_frame[src]
        assert np.allclose(a["root_translation"], b["root_translation"])
        for seg, q in a["rotations"].items():
            assert np.allclose(q, b["rotations"][seg])
    assert not any(by_frame[f]["bridged"] for f in by_frame if f not in duplicates)
    # the tracker was shown the distinct frames only (progress names the frames it solved)
    assert seen and not seen & set(duplicates), sorted(seen)


def test_without_the_check_the_duplicates_are_tracked_as_frames(film_shot):
    shot, duplicates = film_shot
    off = dict(shot, settings=dict(shot["settings"], damage=False))
    res = TJ.track(off, (1, 19))
    assert res["damage"] == []
    assert not any(f["bridged"] for f in res["frames"])


def test_damage_added_to_the_film_is_reported_and_a_splice_ends_the_interval_cleanly(film_shot, tmp_path):
    """Video frames 0-19 of the film with a gate jitter (3), a blank frame (8) and a ghost (14)
    added, then a cut to vtest.avi from 20 on; keyframes at Blender 1 and 19."""
    cv2 = pytest.importorskip("cv2")
    shot, _ = film_shot
    vtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"  # Debian's opencv-doc
    if not os.path.exists(vtest):
        pytest.skip(f"{vtest} not found (Debian package opencv-doc)")
    cap = cv2.VideoCapture(shot["clip"])
    film = [cap.read()[1] for _ in range(20)]
    cap = cv2.VideoCapture(vtest)
    other = [cv2.resize(cap.read()[1], (640, 480), interpolation=cv2.INTER_AREA) for _ in range(10)]
    frames = [f.copy() for f in film] + other
    frames[3] = cv2.warpAffine(film[3], np.float32([[1, 0, 4.0], [0, 1, -3.0]]), (640, 480),
                               borderMode=cv2.BORDER_REFLECT)
    frames[8] = np.full_like(film[8], 20)
    frames[14] = (0.5 * film[13].astype(float) + 0.5 * film[15]).astype(np.uint8)
    for i, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"f_{i:04d}.png"), f)
    damaged = dict(shot, clip=str(tmp_path / "f_0000.png"), frame_range=[1, 30])
    res = TJ.track(damaged, (1, 30))
    msgs = res["damage"]
    assert "frame 9: blank (bridged)" in msgs, msgs
    assert any(m.startswith("frame 15: ghosted") for m in msgs), msgs
    jit = [float(m.split("up to ")[1].split()[0]) for m in msgs if m.startswith("frame 4: jitter up to")]
    assert jit and abs(jit[0] - 5.0) < 0.5, msgs  # the added shift is 5 px
    assert "frame 21: splice, a new shot starts (the interval is split here)" in msgs, msgs
    assert any(m.startswith("frames 21-30: no keyframe in this run") for m in msgs), msgs
    solved = {f["frame"]: f for f in res["frames"]}
    assert sorted(solved) == list(range(1, 21))  # the frames before the cut all kept
    assert res["status"] == "ok", res["error"]
    assert solved[9]["bridged"] and solved[15]["bridged"] and not solved[4]["bridged"]
