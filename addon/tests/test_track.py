"""The tracker through Python: Clip, track (progress, cancel, errors), align_2d, interpolate_keyframes.

Clips are rendered here: the robot model's own z-buffer (render_labels with the surface point per
pixel) textured in numpy, moved by a known motion, written as PNG frames."""
import os
import threading
import time

import numpy as np
import pytest

from reenact import native

from _camera import cam_from_world_looking_at

cv2 = pytest.importorskip("cv2")
N = native.require() if native.available() else None
pytestmark = pytest.mark.skipif(N is None, reason="native module not built")

W, H = 160, 120


def look_at(eye, target, f=170.0, w=W, h=H):
    return N.Camera(f, 0.5 * w - 0.5, 0.5 * h - 0.5, w, h, cam_from_world_looking_at(eye, target))


def texture(label, surf):
    """Smooth 'clothing' in segment coordinates; a low-contrast wall behind."""
    k = 2 * np.pi / 0.09
    seg = label.astype(float)
    p = np.nan_to_num(surf)
    v = (0.42 + 0.04 * (seg % 5) + 0.16 * np.sin(k * p[..., 0] + 1.3 * seg) * np.cos(0.8 * k * p[..., 1] + 0.7 * seg)
         + 0.13 * np.sin(1.3 * k * p[..., 2] + 0.45 * k * p[..., 1] + seg))
    yy, xx = np.mgrid[0:label.shape[0], 0:label.shape[1]]
    wall = 0.22 + 0.04 * np.sin(xx / 4.5) * np.cos(yy / 6.5)
    return np.where(label >= 0, v, wall)


def render(model, pose, cam, ss=2):
    big = N.Camera(cam.f * ss, cam.cx * ss + 0.5 * (ss - 1), cam.cy * ss + 0.5 * (ss - 1), cam.width * ss,
                   cam.height * ss, cam.cam_from_world)
    label, _, surf = N.render_labels(model, pose, big, with_surface=True)
    img = texture(label, surf)
    return img.reshape(cam.height, ss, cam.width, ss).mean(axis=(1, 3))


def motion(model, t):
    """Right arm raising, elbow bending, body drifting sideways."""
    p = N.Pose(model)
    rot = p.rotations
    p.root_translation = p.root_translation + np.array([0.01 * t, 0.0, 0.0])
    for name, w in (("upper_arm.R", [0.08 * t, 0, -0.03 * t]), ("forearm.R", [0.05 * t, 0, 0])):
        k = model.segment_index(name)
        a = np.linalg.norm(w)
        rot[k] = [np.cos(a / 2), *(np.sin(a / 2) * np.asarray(w) / a)] if a > 0 else [1, 0, 0, 0]
    p.rotations = rot
    return p


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    model = N.standard_human(1.75)
    cam = look_at([0.5, -3.6, 1.1], [0, 0, 0.95])
    d = tmp_path_factory.mktemp("track_clip")
    truth = [motion(model, t) for t in range(10)]
    for t, p in enumerate(truth):
        cv2.imwrite(str(d / f"frame_{t:04d}.png"), np.clip(render(model, p, cam) * 255, 0, 255).astype(np.uint8))
    return model, cam, str(d / "frame_%04d.png"), truth


def px_error(model, cam, a, b):
    _, pa = N.joint_positions(model, a)
    _, pb = N.joint_positions(model, b)
    return float(np.linalg.norm(cam.project(pa)[0] - cam.project(pb)[0], axis=1).mean())


SETTINGS = {"points_per_pixel": 1.0, "pyramid_levels": 3}


def test_clip_reads_frames_and_reports_bad_paths(scene, tmp_path):
    _, _, pattern, _ = scene
    clip = N.Clip(pattern)
    assert (clip.frame_count, clip.width, clip.height) == (10, W, H)
    g = clip.grey(3)
    assert g.shape == (H, W) and g.dtype == np.float32
    assert abs(g.mean() - 0.45) < 1e-3 and abs(g.std() - 0.2) < 1e-3  # flicker normalisation
    raw = N.Clip(pattern, normalize=False).grey(3)
    assert 0 <= raw.min() and raw.max() <= 1
    lvl = clip.level(3, 1)
    assert lvl.shape == (H // 2, W // 2, 3)
    assert clip.decode_all() == 10
    with pytest.raises(RuntimeError, match="nothing_here.mp4"):
        N.Clip(str(tmp_path / "nothing_here.mp4"))
    with pytest.raises(IndexError, match="past the end"):
        clip.grey(10)
    with pytest.raises(ValueError, match="crop"):
        N.Clip(pattern, crop=(0, 0, 5))


def test_track_recovers_the_motion_with_progress(scene):
    model, cam, pattern, truth = scene
    seen = []
    r = N.track(model, N.Clip(pattern), cam, {0: truth[0]}, settings=SETTINGS, last_frame=9,
                progress=lambda f, res: seen.append((f, res)))
    assert r["status"] == "ok", r["error"]
    assert r["poses"].shape == (10, 3 + 4 * len(model))
    assert r["solved"].all() and r["frames_done"] == 10
    assert [f for f, _ in seen] == list(range(1, 10))
    assert np.isfinite(r["residual"]).all() and (r["points"][1:] > 30).all()
    errors = [px_error(model, cam, N.Pose.from_array(r["poses"][t]), truth[t]) for t in range(10)]
    still = px_error(model, cam, truth[0], truth[9])
    assert max(errors) < 0.15 * still, (errors, still)


def test_full_mode_lands_on_keyframes_exactly(scene):
    model, cam, pattern, truth = scene
    keys = {0: truth[0], 9: truth[9].to_array()}
    for mode in ("full", "paper"):
        r = N.track(model, N.Clip(pattern), cam, keys, settings=dict(SETTINGS, mode=mode))
        assert r["status"] == "ok", r["error"]
        np.testing.assert_allclose(r["poses"][9], truth[9].to_array(), atol=1e-9)
        np.testing.assert_allclose(r["poses"][0], truth[0].to_array(), atol=1e-9)


def test_cancel_from_progress_returns_frames_done(scene):
    model, cam, pattern, truth = scene
    calls = []
    r = N.track(model, N.Clip(pattern), cam, {0: truth[0]}, settings=SETTINGS, last_frame=9,
                progress=lambda f, res: calls.append(f) or len(calls) < 4)
    assert r["status"] == "cancelled"
    assert len(calls) == 4 and r["frames_done"] == 5
    assert r["solved"].tolist() == [True] * 5 + [False] * 5


@pytest.mark.parametrize("start", ["interpolate", "auto"])
def test_interval_solve_reports_progress_and_cancels(scene, start):
    # an interval solved from its keyframes' interpolation: no frame-to-frame pass polls, the
    # joint solve itself must (progress bar, Esc)
    model, cam, pattern, truth = scene
    seen = []
    keys = {0: truth[0], 9: truth[9]}
    settings = dict(SETTINGS, interval_start=start)
    r = N.track(model, N.Clip(pattern), cam, keys, settings=settings, progress=lambda f, res: seen.append(f) or True)
    assert r["status"] == "ok", r["error"]
    assert set(range(1, 10)) <= set(seen)
    calls = []
    r = N.track(model, N.Clip(pattern), cam, keys, settings=settings,
                progress=lambda f, res: calls.append(f) or len(calls) < 3)
    assert r["status"] == "cancelled"
    assert r["solved"][0] and r["solved"][9]  # the keyframes stay
    if start == "interpolate":  # nothing half-solved in between (auto may keep its tracked frames done)
        assert not r["solved"][1:9].any()


def test_exception_in_progress_stops_and_is_raised(scene):
    model, cam, pattern, truth = scene

    def boom(frame, residual):
        raise KeyError("artist pressed Esc")

    with pytest.raises(KeyError, match="Esc"):
        N.track(model, N.Clip(pattern), cam, {0: truth[0]}, settings=SETTINGS, last_frame=9, progress=boom)


def python_progress_during(call, margin=0.1):
    """Runs call() on a second thread, timing it just before and after, while this thread counts
    loop ticks. Returns (the call's window in s, the largest gap between ticks inside its inner
    part [start + margin*window, end - margin*window]). A native call that keeps the GIL leaves
    the inner part without a tick (gap ~ 0.8 window); one that releases it leaves ticks all through."""
    t = {}

    def run():
        t["start"] = time.perf_counter()
        t["result"] = call()
        t["end"] = time.perf_counter()

    ticks = []
    th = threading.Thread(target=run)
    th.start()
    while th.is_alive():
        ticks.append(time.perf_counter())
    th.join()
    window = t["end"] - t["start"]
    lo, hi = t["start"] + margin * window, t["end"] - margin * window
    inner = [lo] + [x for x in ticks if lo <= x <= hi] + [hi]
    return window, float(np.max(np.diff(inner))), t["result"]


def gil_released(window, gap):
    """'Released' when the other thread never waited more than a quarter of the window (the OS
    may still park it for a time slice on a loaded machine)."""
    return gap < 0.25 * window


def test_gil_probe_tells_a_held_gil_from_a_released_one():
    # the measurement itself, on C++ busy loops that keep / release the GIL (test support bindings)
    window, gap, _ = python_progress_during(lambda: N._spin_holding_gil(0.6))
    assert window >= 0.5 and not gil_released(window, gap), (window, gap)
    window, gap, _ = python_progress_during(lambda: N._spin_releasing_gil(0.6))
    assert window >= 0.5 and gil_released(window, gap), (window, gap)


def test_gil_is_released_while_tracking(scene):
    model, cam, pattern, truth = scene
    clip = N.Clip(pattern)
    clip.decode_all()  # decoded before: the window is the tracking itself
    # a denser solve than SETTINGS, so the call lasts long enough to judge
    settings = dict(SETTINGS, points_per_pixel=4.0)
    window, gap, r = python_progress_during(
        lambda: N.track(model, clip, cam, {0: truth[0], 9: truth[9]}, settings=settings))
    assert r["status"] == "ok", r["error"]
    assert window >= 0.3, f"track() took {window:.3f} s: too short to judge the GIL"
    assert gil_released(window, gap), f"no Python progress for {gap:.3f} s of track()'s {window:.3f} s"


def test_bad_arguments_raise_value_error_naming_them(scene):
    model, cam, pattern, truth = scene
    clip = N.Clip(pattern)
    with pytest.raises(ValueError, match=r"keyframes\[0\]"):
        N.track(model, clip, cam, {0: np.zeros(7)})
    with pytest.raises(ValueError, match="keyframes"):
        N.track(model, clip, cam, {})
    bad = truth[0].to_array()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        N.track(model, clip, cam, {0: bad})
    with pytest.raises(ValueError, match="unknown key 'iteratons'"):
        N.track(model, clip, cam, {0: truth[0]}, settings={"iteratons": 3})
    with pytest.raises(ValueError, match="cameras"):
        N.track(model, clip, [cam, cam], {0: truth[0]})
    with pytest.raises(ValueError, match=r"scene_constraints\[0\]"):
        N.track(model, clip, cam, {0: truth[0]}, scene_constraints=[{"point": "left_ankle", "normal": [0, 0, 0]}])
    with pytest.raises(ValueError, match="no landmark or segment named 'left_big_toe'"):
        N.track(model, clip, cam, {0: truth[0]}, scene_constraints=[{"point": "left_big_toe"}])
    with pytest.raises(ValueError, match=r"joint_tracks\[0\]\['pixels'\]"):
        N.track(model, clip, cam, {0: truth[0]},
                joint_tracks=[{"point": "right_wrist", "frames": [1, 2], "pixels": np.zeros((3, 2))}])


def test_scene_constraint_and_joint_track_are_accepted(scene):
    model, cam, pattern, truth = scene
    _, p0 = N.joint_positions(model, truth[0])
    names = list(model.landmark_names)
    ankle_z = p0[names.index("left_ankle"), 2]
    wrist = [cam.project(N.joint_positions(model, truth[t])[1])[0][names.index("right_wrist")] for t in range(10)]
    r = N.track(model, N.Clip(pattern), cam, {0: truth[0]}, settings=SETTINGS, last_frame=9,
                scene_constraints=[{"name": "floor", "point": "left_ankle", "quantity": "position",
                                    "normal": [0, 0, 1], "offset": ankle_z}],
                joint_tracks=[{"point": "right_wrist", "frames": list(range(10)), "pixels": np.array(wrist)}])
    assert r["status"] == "ok", r["error"]
    for t in range(10):
        _, p = N.joint_positions(model, N.Pose.from_array(r["poses"][t]))
        assert abs(p[names.index("left_ankle"), 2] - ankle_z) < 1e-3


def test_align_2d_recovers_a_projected_pose(scene):
    model, cam, _, truth = scene
    cam = look_at([0.5, -3.6, 1.1], [0, 0, 0.95], f=800, w=640, h=480)
    names, P = N.joint_positions(model, truth[9])
    px, _ = cam.project(P)
    start = truth[9].to_array()
    start[0] += 0.05  # the artist's model sits 5 cm off and with the arm half raised
    start_pose = N.Pose.from_array(start)
    start_pose = N.Pose.from_array(np.asarray(N.interpolate_keyframes(model, {0: truth[0], 2: start_pose})[1]))
    r = N.align_2d(model, cam, start_pose, {n: px[i] for i, n in enumerate(names)})
    assert r["rms_px"] < 1.0
    assert px_error(model, cam, r["pose"], truth[9]) < 1.0 < px_error(model, cam, start_pose, truth[9])
    with pytest.raises(ValueError, match="no joint named 'elbow'"):
        N.align_2d(model, cam, start_pose, {"elbow": (1, 2)})


def test_interpolate_keyframes_hits_keys_and_holds_outside(scene):
    model, _, _, truth = scene
    out = N.interpolate_keyframes(model, {2: truth[2], 6: truth[6]}, 0, 8)
    assert out.shape == (9, 3 + 4 * len(model))
    np.testing.assert_allclose(out[2], truth[2].to_array(), atol=1e-12)
    np.testing.assert_allclose(out[6], truth[6].to_array(), atol=1e-12)
    np.testing.assert_allclose(out[0], out[2])
    np.testing.assert_allclose(out[8], out[6])
    mid = N.Pose.from_array(out[4]).root_translation
    np.testing.assert_allclose(mid, 0.5 * (truth[2].root_translation + truth[6].root_translation), atol=1e-12)


def test_foot_plant_holds_the_foot_where_the_image_would_move_it(scene):
    """A `foot_plant` scene constraint (shot format) becomes three zero-velocity rows: the foot
    stays put even where the footage moves the whole body (here it drifts 1 cm a frame)."""
    from reenact.core import shot as shotfmt, trackjob

    model, cam, pattern, truth = scene
    spec = shotfmt.validate({"camera": {"focal_px": 170.0, "cam_from_world": np.eye(4).tolist()},
                             "keyframes": [{"frame": 1, "root_translation": [0, 0, 1], "rotations": {}}],
                             "constraints": [{"type": "foot_plant", "segment": "foot.L", "frames": [1, 10]}]})
    rows = trackjob.native_constraints(spec, spec["keyframes"])
    assert [(r["quantity"], r["normal"]) for r in rows] == [
        ("velocity", (1.0, 0.0, 0.0)), ("velocity", (0.0, 1.0, 0.0)), ("velocity", (0.0, 0.0, 1.0))]
    ankle = list(model.landmark_names).index("left_ankle")

    def ankle_path(constraints):
        r = N.track(model, N.Clip(pattern), cam, {0: truth[0]}, settings=SETTINGS, last_frame=9,
                    scene_constraints=constraints)
        assert r["status"] == "ok", r["error"]
        return np.array([N.joint_positions(model, N.Pose.from_array(p))[1][ankle] for p in r["poses"]])

    free, planted = ankle_path([]), ankle_path(rows)
    assert np.linalg.norm(free[-1] - free[0]) > 0.06          # the image moves it ~9 cm
    assert np.abs(planted - planted[0]).max() < 2e-3, planted - planted[0]


def test_shot_settings_reach_the_native_tracker():
    from reenact.core import shot as shotfmt, trackjob

    spec = shotfmt.validate({"camera": {"focal_px": 170.0, "cam_from_world": np.eye(4).tolist()},
                             "keyframes": [{"frame": 1, "root_translation": [0, 0, 1], "rotations": {}}],
                             "settings": {"interval_start": "INTERPOLATE", "tracker": {"smoothness": 0.05}}})
    s = trackjob.native_settings(spec["settings"])
    assert s["interval_start"] == "interpolate" and s["smoothness"] == 0.05
    assert N.default_track_settings()["interval_start"] == "track"
    spec["settings"]["tracker"] = {"smoothnes": 1.0}
    with pytest.raises(ValueError, match="unknown tracker setting 'smoothnes'"):
        trackjob.native_settings(spec["settings"])

def test_interval_start_setting_is_checked(scene):
    model, cam, pattern, truth = scene
    with pytest.raises(ValueError, match="interval_start"):
        N.track(model, N.Clip(pattern), cam, {0: truth[0], 9: truth[9]}, settings={"interval_start": "guess"})


@pytest.mark.parametrize("key,value", [("raster_width", 0), ("full_iterations", -1), ("smoothness", -1.0),
                                       ("robust_scale", 0.0)])
def test_settings_out_of_range_are_refused_by_name(scene, key, value):
    model, cam, pattern, truth = scene
    with pytest.raises(ValueError, match=key):
        N.track(model, N.Clip(pattern), cam, {0: truth[0]}, settings={key: value}, last_frame=3)


def test_foreground_clip_and_silhouette_argument(scene, tmp_path):
    model, cam, pattern, truth = scene
    fg = N.Clip(pattern, foreground=True, plate_frames=10)
    plate = fg.plate()
    assert plate.shape == (H, W) and plate.dtype == np.float32
    g = fg.grey(0)
    assert 0.0 <= g.min() and g.max() <= 1.0
    with pytest.raises(ValueError, match="foreground=True"):
        N.Clip(pattern).plate()
    with pytest.raises(ValueError, match="plate_frames"):
        N.Clip(pattern, foreground=True, plate_frames=2)
    keys = {0: truth[0], 9: truth[9]}
    r = N.track(model, N.Clip(pattern), cam, keys, settings=SETTINGS, silhouette=fg)
    assert r["status"] == "ok", r["error"]
    with pytest.raises(ValueError, match="foreground mode"):
        N.track(model, N.Clip(pattern), cam, keys, settings=SETTINGS, silhouette=N.Clip(pattern))
    small = N.Clip(pattern, scale=0.5, foreground=True, plate_frames=10)
    with pytest.raises(ValueError, match="must match the clip"):
        N.track(model, N.Clip(pattern), cam, keys, settings=SETTINGS, silhouette=small)
