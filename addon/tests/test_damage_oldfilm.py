"""The damage detector on the real old film (../shared/data/video/oldfilm_street_climb.mp4):
duplicates at the rate a ~13 fps original stretched to 18 fps leaves, no false alarms over
stretches checked by eye, and a jitter added to real frames found and measured."""
import os

import numpy as np
import pytest

from reenact import native
from reenact.core import damage

cv2 = pytest.importorskip("cv2")

# Video frames (0-based) looked at frame by frame on contact sheets: a street, a wall, the
# gendarme walking and the man climbing; no blank frame, no cut, no visible jump of the wall.
CHECKED_BY_EYE = [(300, 339), (480, 519)]


@pytest.fixture(scope="module")
def film():
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                        "..", "shared", "data", "video", "oldfilm_street_climb.mp4")
    if not os.path.exists(path):
        pytest.skip(f"../shared/data not found ({path}): the old-film damage tests need it")
    return os.path.normpath(path)


@pytest.fixture(scope="module")
def late_report(film):
    clip = native.require().Clip(film)
    return damage.analyse(clip, 127, 520)


def test_duplicate_rate_matches_13_to_18_fps(late_report):
    dups = int(np.sum(late_report["duplicate_of"] >= 0))
    rate = dups / len(late_report["frame"])
    # 13 of every 18 frames are originals: 5/18 = 0.28 repeats
    assert 0.2 <= rate <= 0.36, f"{dups} duplicates in {len(late_report['frame'])} frames"
    # a duplicate repeats the frame just before it (or the first of a run of repeats)
    for f, d in zip(late_report["frame"], late_report["duplicate_of"]):
        if d >= 0:
            assert f - 3 <= d < f


def test_no_false_alarms_on_frames_checked_by_eye(late_report):
    frames = late_report["frame"]
    for a, b in CHECKED_BY_EYE:
        sel = (frames >= a) & (frames <= b)
        for kind in ("blank", "splice", "foreign", "ghost"):
            assert not late_report[kind][sel].any(), f"{kind} at {frames[sel][late_report[kind][sel]]}"
        assert np.abs(late_report["offset_px"][sel]).max() < 1.5  # the annotator's bound for the wall
    p = damage.plan(late_report)
    assert not any("jitter" in m or "splice" in m or "blank" in m for m in p["messages"]), p["messages"]


def _write(frames, d):
    os.makedirs(d, exist_ok=True)
    for i, f in enumerate(frames):
        cv2.imwrite(os.path.join(d, f"f_{i:04d}.png"), f)
    return os.path.join(d, "f_%04d.png")


def test_injected_jitter_found_and_measured(film, tmp_path):
    cap = cv2.VideoCapture(film)
    cap.set(cv2.CAP_PROP_POS_FRAMES, 200)
    frames = []
    for _ in range(40):
        ok, f = cap.read()
        assert ok
        frames.append(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY))
    shifts = {12: (3.6, -2.2), 13: (3.6, -2.2), 27: (-4.3, 2.7)}  # a gate slip of two frames, one of one
    damaged = [f.copy() for f in frames]
    for k, (dx, dy) in shifts.items():
        m = np.float32([[1, 0, dx], [0, 1, dy]])
        damaged[k] = cv2.warpAffine(frames[k], m, (f.shape[1], f.shape[0]), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_REFLECT)
    n = native.require()
    clean = damage.analyse(n.Clip(_write(frames, str(tmp_path / "clean"))))
    hit = damage.analyse(n.Clip(_write(damaged, str(tmp_path / "damaged"))))
    added = hit["offset_px"] - clean["offset_px"]
    for k, d in shifts.items():
        assert np.allclose(added[k], d, atol=0.5), (k, added[k], d)
    others = [k for k in range(40) if k not in shifts]
    assert np.abs(added[others]).max() < 0.5
    msgs = damage.plan(hit)["messages"]
    assert any(m.startswith("frames 13-14: jitter up to") for m in msgs), msgs
    assert any(m.startswith("frame 28: jitter up to") for m in msgs), msgs
    # the film's own duplicates are the same in both copies (the shifted ones excepted)
    same = [k for k in others if k - 1 not in shifts]
    assert (hit["duplicate_of"][same] == clean["duplicate_of"][same]).all()
