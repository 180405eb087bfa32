"""The demo's steps outside Blender (demo/steps.py) on the sample scene's own files: the vtest
alignment from the 2D joint markers, floor placement, resampling, retargeting, keyframed actions."""
import json
import os

import numpy as np
import pytest

from reenact import native

pytestmark = pytest.mark.skipif(not native.available(), reason="native module not built")

VTEST = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"


def _steps():
    from demo import steps as D
    return D


def _joints(model, pose):
    from reenact.core import trackjob as TJ
    N = TJ._n()
    names, P = N.joint_positions(model, TJ.to_native_pose(model, pose))
    return dict(zip(names, np.asarray(P)))


@pytest.mark.skipif(not os.path.exists(VTEST), reason="vtest.avi absent (Debian opencv-doc)")
def test_vtest_markers_align_onto_the_floor_facing_the_walk():
    D = _steps()
    from reenact.core import trackjob as TJ
    S = D.SCENE_DIR
    shot = D.walk_shot(os.path.join(S, "vtest_walk.align.json"), os.path.join(S, "vtest_walk.constraints.json"))
    assert [k["frame"] for k in shot["keyframes"]] == [1, 4, 8, 11, 15, 18, 22]
    model = TJ.native_model(shot["model"])
    cam = TJ.native_camera(shot["camera"], shot["camera"]["cam_from_world"])
    with open(os.path.join(S, "vtest_walk.align.json")) as f:
        markers = {m["frame"]: m["joints"] for m in json.load(f)["markers"]}
    for k in shot["keyframes"]:
        assert k["aligned_error_px"] < 2.0
        px = TJ.project_joints(model, cam, TJ.to_native_pose(model, k))
        err = [np.hypot(*(np.asarray(px[j]) - xy)) for j, xy in markers[k["frame"]].items()]
        assert np.median(err) < 4.0, (k["frame"], err)   # the floor slide keeps the fit close
        J = _joints(model, k)
        lowest = min(J["left_toe"][2], J["right_toe"][2], J["left_ankle"][2] - 0.06, J["right_ankle"][2] - 0.06)
        assert abs(lowest) < 1e-6
        assert 1.55 < J["head_top"][2] < 1.85          # upright, not lying along the view ray
    # he walks right to left in the image = -X in this camera's world; the straight-walk
    # constraint got that direction
    xs = [k["root_translation"][0] for k in shot["keyframes"]]
    assert all(b < a for a, b in zip(xs, xs[1:]))
    walk = next(c for c in shot["constraints"] if c["type"] == "straight_walk")
    assert walk["direction"][0] < -0.95


@pytest.mark.skipif(not os.path.exists(VTEST), reason="vtest.avi absent (Debian opencv-doc)")
def test_vtest_walk_is_tracked_every_frame_and_holds_to_held_out_markers():
    """The demo's walk on real footage: every frame tracked (none diverged, none rejected by the
    plausibility gate) and, against 2D markers placed by eye at frames the tracker never saw,
    close to the footage: a lost track lands 15-40 px off (the man is ~80 px tall)."""
    D = _steps()
    S = D.SCENE_DIR
    shot = D.walk_shot(os.path.join(S, "vtest_walk.align.json"), os.path.join(S, "vtest_walk.constraints.json"))
    frames, status, error = D.native_track(shot, *shot["frame_range"])
    assert status == "ok", error
    assert all(fr["solved"] for fr in frames), [fr["frame"] for fr in frames if not fr["solved"]]
    check = D.check_markers(shot, frames, os.path.join(S, "vtest_walk.check.json"))
    assert len(check["frames"]) >= 3
    print("held-out markers:", check["mean"])
    assert check["mean"]["tracked"] < 8.0, check
    # and closer to the footage than interpolating the same keyframes, also on the frames the demo's
    # settings were not chosen on (they did choose the interval start and outline term: a seen clip)
    assert check["mean"]["tracked"] < check["mean"]["interpolated"], check
    other = check["split"]["other_choices"]
    assert other["tracked"] < other["interpolated"], check["split"]
    assert check["seen_clip"] and "never_chose" not in check["split"], check["split"]


def test_resample_keeps_the_ends_and_counts_frames():
    D = _steps()
    frames = [{"root_translation": [float(i), 0, 1], "rotations": {"pelvis": [1, 0, 0, 0]}} for i in range(22)]
    out = D.resample(frames, 10.0, 24.0)
    assert len(out) == 51                         # 2.1 s at 24 fps
    assert out[0]["root_translation"][0] == 0.0
    assert abs(out[24]["root_translation"][0] - 10.0) < 1e-9


def test_retarget_keeps_world_directions_and_scales_the_root():
    D = _steps()
    from reenact.core import trackjob as TJ
    N = TJ._n()
    fall, _ = D.keyframed(os.path.join(D.SCENE_DIR, "fall.keyframes.json"), 1.78)
    big = D.retarget(fall, None, 1.78, 2.1)
    m_src, m_dst = N.standard_human(1.78), N.standard_human(2.1)
    for i in (0, 20, 40):
        a, b = _joints(m_src, fall[i]), _joints(m_dst, big[i])
        for j0, j1 in (("left_hip", "left_knee"), ("neck", "head_top"), ("right_shoulder", "right_elbow")):
            u = (a[j1] - a[j0]) / np.linalg.norm(a[j1] - a[j0])
            v = (b[j1] - b[j0]) / np.linalg.norm(b[j1] - b[j0])
            assert u @ v > 0.999
        assert abs(b["pelvis"][2] / a["pelvis"][2] - 2.1 / 1.78) < 0.05


def test_fall_keyframes_hit_the_keys_and_keep_the_feet_near_the_floor():
    D = _steps()
    from reenact.core import trackjob as TJ
    N = TJ._n()
    poses, spec = D.keyframed(os.path.join(D.SCENE_DIR, "fall.keyframes.json"), 2.1)
    assert len(poses) == spec["keys"][-1]["frame"] + 1
    m = N.standard_human(2.1)
    lows = []
    for p in poses:
        J = _joints(m, p)
        lows.append(min(J["left_toe"][2], J["right_toe"][2], J["left_ankle"][2], J["right_ankle"][2]))
    assert min(lows) > -0.15            # the foot-contact pass plants what is left
    J = _joints(m, poses[24])           # sitting on the floor
    assert J["pelvis"][2] < 0.35


def test_bad_keyframe_file_names_the_segment(tmp_path):
    D = _steps()
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"keys": [{"frame": 0}, {"frame": 5, "rotations": {"tail": [0, 0, 10]}}]}))
    with pytest.raises(Exception) as e:
        D.keyframed(str(bad), 1.75)
    assert "tail" in str(e.value) and "bad.json" in str(e.value)


def test_unsolved_frames_are_labelled_interpolated_or_held_never_tracked():
    """The walk's labels: a frame the tracker did not solve is 'interpolated' between solved ones,
    'held' outside them, its residual missing (NaN), never 0; keyframes are 'keyframe'."""
    D = _steps()
    rots = {"pelvis": [1.0, 0.0, 0.0, 0.0]}
    solved = [{"frame": f, "root_translation": [0.1 * f, 0, 1], "rotations": rots, "residual": 2.0 + f,
               "points": 10} for f in (3, 4, 7)]
    frames = D.fill_unsolved(solved, 1, 9)
    result = {"frames": frames, "keyframes": [3, 7]}
    labels = D.frame_labels(result)
    assert labels == {1: "held", 2: "held", 3: "keyframe", 4: "tracked", 5: "interpolated",
                      6: "interpolated", 7: "keyframe", 8: "held", 9: "held"}
    assert D.label_counts(labels) == {"keyframe": 2, "tracked": 1, "interpolated": 2, "held": 4}
    assert all(np.isnan(fr["residual"]) for fr in frames if labels[fr["frame"]] in ("interpolated", "held"))
    np.testing.assert_allclose(frames[4]["root_translation"][0], 0.5)  # slerped between 4 and 7
    # the action's residual curve at the scene's rate keeps the gap (None), not 0
    from cli.cmd_demo import _residuals
    res = _residuals({"frames": frames}, 9, 24.0, 24.0)
    assert res[0] is None and res[4] is None and res[3] == 6.0


def _oldfilm_or_skip():
    D = _steps()
    path = os.path.join(D.SCENE_DIR, "oldfilm_walk.shot.json")
    with open(path) as f:
        clip = os.path.normpath(os.path.join(D.SCENE_DIR, json.load(f)["clip"]))
    if not os.path.exists(clip):
        pytest.skip(f"the old film {clip} is absent (../shared/data/video)")
    return D, path


def test_oldfilm_walk_keyframes_are_the_truths_and_a_second_apart():
    """The default walk's shot: its markers are the truth file's joints at the truth's keyframe
    frames (so no judged or tuning frame is given to the tracker), fewer keyframes than the vtest
    walk (which needs one every 0.3-0.4 s), aligned with the camera estimated from them."""
    D, path = _oldfilm_or_skip()
    raw = json.load(open(path))
    truth = json.load(open(os.path.normpath(os.path.join(D.SCENE_DIR, raw["truth"]))))
    frames = [m["frame"] for m in raw["markers"]]
    assert set(frames) <= set(truth["keyframes"])
    for m in raw["markers"]:
        t = truth["frames"][str(m["frame"])]
        assert m["joints"] == {j: v for j, v in t.items() if j not in ("occluded", "nose")}
    gaps = np.diff(frames) / raw["fps"]
    assert gaps.min() >= 0.95, gaps
    shot, info = D.oldfilm_shot(path, detect=False)
    assert [k["frame"] for k in shot["keyframes"]] == frames
    assert info["camera"]["focal_px"] > 0 and 0.5 < info["camera"]["height_m"] < 20
    assert "keypoints" not in shot


def test_oldfilm_walk_is_labelled_and_judged_on_judged_frames_only():
    """The old-film walk through the one tracker path with the detector: every frame labelled,
    the check only on the truth's judged frames (never a keyframe, never a tuning frame), the
    interpolated frames not counted as tracked, and the walk close to the footage."""
    D, path = _oldfilm_or_skip()
    try:
        shot, info = D.oldfilm_shot(path)
    except D.ReenactError as exc:
        pytest.skip(f"the keypoint detector is not available here: {exc}")
    a, b = shot["frame_range"]
    frames, status, error = D.native_track(shot, a, b)
    result = {"frames": frames, "keyframes": [k["frame"] for k in shot["keyframes"]], "method": "tracker"}
    check = D.check_truth(shot, result, info["truth"], info["detector"])
    truth = json.load(open(info["truth"]))
    judged = set(check["judged_frames"])
    assert judged and not judged & set(truth["keyframes"]) and not judged & set(truth["tuning_frames"])
    assert check["excluded"]["tuning_frames"] == [257]
    counts = check["labels"]
    assert sum(counts.values()) == b - a + 1 and counts["keyframe"] == len(result["keyframes"])
    for f, row in check["frames"].items():  # a judged frame is never a keyframe
        assert row["label"] == frames[f - a]["label"] and row["label"] != "keyframe"
    print("old-film walk check:", {m: (v.get("px_mean"), v.get("px_median")) for m, v in check["methods"].items()},
          counts)
    # the gendarme is ~130 px tall: a lost track lands 20+ px off
    assert check["methods"]["walk"]["px_median"] < 12.0, check["methods"]
