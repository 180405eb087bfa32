"""The footage benchmark's own parts (bench/footage): the truth's frames by role, the tuning
sweep's intervals (only those holding a tuning frame), foot plants from the detections alone."""
import json
import os

from bench.footage import run as R
from bench.footage import scoring, tune

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_tuning_intervals_hold_a_tuning_frame_and_never_a_judged_one_alone():
    keys = [1, 19, 37, 55, 73]
    assert tune.tuning_intervals(keys, [25, 67]) == [(19, 37), (55, 73)]
    assert tune.tuning_intervals(keys, [19]) == []  # a keyframe chooses nothing


def test_every_truth_names_tuning_frames_apart_from_keyframes_and_judged_frames():
    for c in R.load_table():
        with open(c["truth_path"]) as f:
            t = json.load(f)
        tuning, judged = scoring.truth_frames(t, "tuning"), scoring.truth_frames(t, "judge")
        assert tuning and judged, c["name"]
        assert not set(tuning) & set(judged)
        assert not set(tuning) & {int(k) for k in t["keyframes"]}


def test_markers_from_a_truth_leave_out_the_occluded_list():
    truth = {"frames": {"1": {"left_hip": [1, 2], "right_hip": [3, 4], "occluded": ["left_hip", "right_hip"]}}}
    assert R.joints_at(truth, 1) == {"left_hip": [1.0, 2.0], "right_hip": [3.0, 4.0]}


def test_foot_plants_come_from_an_ankle_the_detector_sees_still():
    # left ankle still over frames 3-7 (within 2 % of a 100 px person), moving elsewhere;
    # the right one always moving; one unsure detection breaks a run
    frames = {}
    for f in range(1, 13):
        left = [50.0 + (0.5 * f if 3 <= f <= 7 else 10.0 * f), 200.0, 0.9]
        right = [80.0 + 6.0 * f, 200.0, 0.9]
        frames[str(f)] = {"left_ankle": left, "right_ankle": right}
    frames["10"]["left_ankle"][2] = 0.1
    plants = R.contacts_from_detections({"frames": frames}, 1, 12, 100.0)
    assert plants == [{"type": "foot_plant", "segment": "foot.L", "frames": [3, 7]}]
