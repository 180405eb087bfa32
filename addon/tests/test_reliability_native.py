"""Issue 10 at the native boundary: every binding rejects NaN/Inf and wrong shapes with a
ValueError naming the argument; C++ exceptions arrive as Python exceptions carrying their
message; nothing aborts or segfaults (risky calls run in a child process, so a crash fails the
test instead of killing pytest); the tracker stops a diverging interval naming the frame and
keeps the frames it solved; cancel works at any frame; degenerate keyframes and alignments end
in a result or a clear error.

The clips are made here: the robot model rendered by the native z-buffer with a texture on
its surface (a body that the tracker can follow), 160x120, a few frames.
"""
import os
import random
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from reenact import native

n = native.require()

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = os.path.dirname(HERE)
W, H = 160, 120


def camera():
    # At y = -4 looking along +Y (OpenCV: x right, y down, z forward).
    cam_from_world = np.array([[1, 0, 0, 0], [0, 0, -1, 1.0], [0, 1, 0, 4.0], [0, 0, 0, 1.0]])
    return n.Camera(300, W / 2, H / 2, W, H, cam_from_world)


def pose_at(model, t):
    p = n.Pose(model)
    p.root_translation = [0.02 * t, 0.0, 0.0]
    return p


def write_clip(path, frames=8, noise_from=None):
    """The model walking sideways 2 cm a frame; from `noise_from` on, frames of pure noise."""
    import cv2

    model, cam = n.standard_human(), camera()
    rng = np.random.default_rng(0)
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (W, H))
    for t in range(frames):
        label, _depth, ps = n.render_labels(model, pose_at(model, t), cam, with_surface=True)
        img = np.full(label.shape, 0.3)
        fg = label >= 0
        q = ps[fg]
        img[fg] = 0.5 + 0.25 * np.sin(40 * q[:, 0]) * np.cos(37 * q[:, 1]) + 0.2 * np.sin(23 * q[:, 2] + label[fg])
        if noise_from is not None and t >= noise_from:
            img = rng.random(label.shape)
        out.write(cv2.cvtColor((np.clip(img, 0, 1) * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR))
    out.release()
    return path


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    d = tmp_path_factory.mktemp("clips")
    good = write_clip(d / "walk.avi")
    noisy = write_clip(d / "noise_from_4.avi", noise_from=4)
    data = good.read_bytes()
    truncated = d / "truncated.avi"
    truncated.write_bytes(data[: int(len(data) * 0.6)])
    return {"good": str(good), "noisy": str(noisy), "truncated": str(truncated), "dir": d}


@pytest.fixture(scope="module")
def model():
    return n.standard_human()


def run_child(code, timeout=60):
    """Run `code` in a fresh Python; returns (returncode, stdout, stderr). A negative return
    code is a signal (segfault, abort): the crash the tests must never see."""
    env = dict(os.environ, PYTHONPATH=ADDON, PYTHONDONTWRITEBYTECODE="1")
    prelude = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {HERE!r})
        from reenact import native
        n = native.require()
        from test_reliability_native import camera, pose_at
        m = n.standard_human(); cam = camera(); p = n.Pose(m)
        def expect(exc, fn, needle):
            try:
                fn()
            except exc as e:
                assert needle in str(e), (needle, str(e))
                return
            raise AssertionError("no " + exc.__name__)
    """)
    proc = subprocess.run(["nice", "-n", "10", sys.executable, "-c", prelude + textwrap.dedent(code)],
                          env=env, capture_output=True, text=True, timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


# -- the boundary: NaN, Inf, wrong shapes -> ValueError naming the argument ---------------

NAN, INF = float("nan"), float("inf")


def _rejections(m, p, cam):
    rot = np.tile([1.0, 0, 0, 0], (len(m), 1))
    eye = np.eye(4)
    return [
        ("pose.rotations NaN", lambda: setattr(p.copy(), "rotations", np.where(rot == 1, NAN, rot)), "rotations"),
        ("pose.rotations shape", lambda: setattr(p.copy(), "rotations", np.zeros((3, 3))), "rotations"),
        ("pose.root_translation Inf", lambda: setattr(p.copy(), "root_translation", [INF, 0, 0]), "root_translation"),
        ("Pose.from_array NaN", lambda: n.Pose.from_array(np.full(3 + 4 * len(m), NAN)), "array"),
        ("Pose.from_array length", lambda: n.Pose.from_array(np.ones(6)), "array"),
        ("integrate qdot NaN", lambda: n.integrate(m, p, np.full(m.nv, NAN)), "qdot"),
        ("integrate qdot shape", lambda: n.integrate(m, p, np.zeros(m.nv + 1)), "qdot"),
        ("integrate dt Inf", lambda: n.integrate(m, p, np.zeros(m.nv), INF), "dt"),
        ("point_jacobian p_world NaN", lambda: n.point_jacobian(m, p, 0, [NAN, 0, 0]), "p_world"),
        ("point_jacobian segment", lambda: n.point_jacobian(m, p, 99, [0, 0, 0]), "segment"),
        ("points_jacobian shape", lambda: n.points_jacobian(m, p, [0], np.zeros((1, 2))), "p_world"),
        ("human_from_joints rows", lambda: n.human_from_joints(["pelvis"], np.zeros((2, 3))), "positions"),
        ("human_from_joints Inf", lambda: n.human_from_joints(["pelvis"], np.full((1, 3), INF)), "positions"),
        ("standard_human height NaN", lambda: n.standard_human(NAN), "height"),
        ("Camera f NaN", lambda: n.Camera(NAN, 1, 1, 10, 10), "focal length"),
        ("Camera size 0", lambda: n.Camera(100, 1, 1, 0, 10), "width"),
        ("Camera cam_from_world NaN", lambda: n.Camera(100, 1, 1, 10, 10, np.full((4, 4), NAN)), "cam_from_world"),
        ("Camera cam_from_world scaled", lambda: n.Camera(100, 1, 1, 10, 10, 2 * eye), "cam_from_world"),
        ("camera.f = NaN", lambda: setattr(camera(), "f", NAN), "focal length"),
        ("camera.width = -1", lambda: setattr(camera(), "width", -1), "width"),
        ("project shape", lambda: cam.project(np.zeros((4, 2))), "points"),
        ("gradient_rows E_X NaN", lambda: cam.gradient_rows(m, p, [0], np.zeros((1, 3)), [NAN], [0.0]), "E_X"),
        ("gradient_rows E_Y shape", lambda: cam.gradient_rows(m, p, [0], np.zeros((1, 3)), [0.0], [0.0, 1.0]), "E_Y"),
        ("sample_surface ppp NaN", lambda: n.sample_surface(m, p, cam, NAN), "points_per_pixel"),
        ("visible_points depth_tolerance NaN", lambda: n.visible_points(m, p, cam, depth_tolerance=NAN), "depth_tolerance"),
        ("visible_points silhouette_margin", lambda: n.visible_points(m, p, cam, silhouette_margin=-1), "silhouette_margin"),
        ("solid_distance length Inf", lambda: n.solid_distance({"type": "capsule", "length": INF}, eye, {"length": 1.0}, eye), "length"),
        ("solid_distance length text", lambda: n.solid_distance({"length": "long"}, eye, {"length": 1.0}, eye), "length"),
        ("solid_distance world_from_a NaN", lambda: n.solid_distance({"length": 1.0}, np.full((4, 4), NAN), {"length": 1.0}, eye), "world_from_a"),
        ("point_distances NaN", lambda: n.point_distances(m, p, [[NAN, 0, 0]]), "points"),
        ("set_limits NaN", lambda: n.standard_human().set_limits(1, [NAN] * 3, [1, 1, 1]), "lower"),
        ("set_solid radii NaN", lambda: n.standard_human().set_solid(0, {"length": 1.0, "radii_base": [NAN, 1]}), "radii_base"),
        ("add_segment transform", lambda: n.standard_human().add_segment("x", 3, "ball", np.full((4, 4), INF)), "parent_from_segment_rest"),
        ("segment index 10**12", lambda: m.solid(10 ** 12), "segment"),
        ("align_2d joint NaN", lambda: n.align_2d(m, cam, p, {"head": [NAN, 1.0]}), "joints['head']"),
        ("align_2d prior NaN", lambda: n.align_2d(m, cam, p, {"head": [80, 30], "pelvis": [80, 60]}, prior_weight=NAN), "prior_weight"),
        ("align_2d iterations 0", lambda: n.align_2d(m, cam, p, {"head": [80, 30]}, iterations=0), "iterations"),
        ("align_2d start shape", lambda: n.align_2d(m, cam, np.zeros(4), {"head": [80, 30]}), "start"),
        ("interpolate keyframe NaN", lambda: n.interpolate_keyframes(m, {0: np.full(3 + 4 * len(m), NAN)}), "keyframes[0]"),
        ("interpolate range 2**31", lambda: n.interpolate_keyframes(m, {0: p}, 0, 2 ** 31 - 1), "too long"),
    ]


def test_every_binding_rejects_nan_inf_and_shapes(model):
    p, cam = n.Pose(model), camera()
    failures = []
    for name, call, needle in _rejections(model, p, cam):
        try:
            call()
        except ValueError as exc:
            if needle not in str(exc):
                failures.append(f"{name}: message does not name {needle!r}: {exc}")
        except Exception as exc:  # noqa: BLE001 - any other type is the failure we look for
            failures.append(f"{name}: {type(exc).__name__} instead of ValueError: {exc}")
        else:
            failures.append(f"{name}: accepted")
    assert not failures, "\n".join(failures)


def test_track_arguments_rejected_naming_them(model, clips):
    clip = n.Clip(clips["good"], levels=3)
    cam, p0 = camera(), pose_at(model, 0)
    cases = [
        (dict(keyframes={0: np.full(3 + 4 * len(model), NAN)}), "keyframes[0]"),
        (dict(keyframes={0: np.zeros(5)}), "keyframes[0]"),
        (dict(keyframes={}), "keyframes"),
        (dict(keyframes={20: p0}), "frame 20"),
        (dict(keyframes={0: p0}, cameras=[cam, cam]), "cameras"),
        (dict(keyframes={0: p0}, settings={"speed": 2}), "speed"),
        (dict(keyframes={0: p0}, settings={"damping": NAN}), "damping"),
        (dict(keyframes={0: p0}, scene_constraints=[{"point": "left_ankle", "offset": NAN}]), "offset"),
        (dict(keyframes={0: p0}, scene_constraints=[{"point": "tail"}]), "tail"),
        (dict(keyframes={0: p0}, scene_constraints=[{"point": "left_ankle", "normal": [0, 0, 0]}]), "normal"),
        (dict(keyframes={0: p0}, joint_tracks=[{"point": "head", "frames": [1], "pixels": [[NAN, 1]]}]), "pixels"),
        (dict(keyframes={0: p0}, joint_tracks=[{"point": "head", "frames": [1, 2], "pixels": [[1, 1]]}]), "pixels"),
        (dict(keyframes={0: p0}, joint_tracks=[{"point": "head", "frames": [1], "pixels": [[1, 1]], "weight": NAN}]), "weight"),
    ]
    for kw, needle in cases:
        args = dict(cameras=cam)
        args.update(kw)
        with pytest.raises(ValueError) as info:
            n.track(model, clip, args.pop("cameras"), args.pop("keyframes"), last_frame=3, **args)
        assert needle in str(info.value), (kw, str(info.value))


# -- C++ exceptions arrive with their message; no crash -----------------------------------

def test_clip_errors_name_the_file(clips, tmp_path):
    rng = random.Random(11)
    bad = {"missing": tmp_path / "absent.mp4", "empty": tmp_path / "empty.avi", "dir": tmp_path}
    (tmp_path / "empty.avi").write_bytes(b"")
    for ext in ("mp4", "avi", "mov"):
        bad[f"noise_{ext}"] = tmp_path / f"noise.{ext}"
        bad[f"noise_{ext}"].write_bytes(rng.randbytes(30000))
    import cv2

    zero = tmp_path / "zero_frames.avi"
    cv2.VideoWriter(str(zero), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48)).release()
    bad["zero_frames"] = zero
    for case, path in bad.items():
        with pytest.raises(RuntimeError) as info:
            n.Clip(str(path))
        assert str(path) in str(info.value), (case, str(info.value))
    clip = n.Clip(clips["good"])
    for frame in (-1, 8, 10 ** 6):
        with pytest.raises(IndexError, match=r"walk\.avi: frame -?\d+ is past the end"):
            clip.grey(frame)
    for kw, needle in ((dict(crop=(10, 10, -5, -5)), "crop"), (dict(crop=(500, 0, 10, 10)), "crop"),
                       (dict(crop=(2 ** 31 - 1, 0, 2 ** 31 - 1, 10)), "crop"), (dict(scale=1e6), "scale"),
                       (dict(scale=1e-9), "scale"), (dict(scale=NAN), "scale"), (dict(levels=0), "levels")):
        with pytest.raises(ValueError, match=needle):
            n.Clip(clips["good"], **kw)


RISKY = {
    # Each used to hang, allocate without bound or reach OpenCV's assertions.
    "huge points_per_pixel": "n.sample_surface(m, p, cam, 1e12); n.visible_points(m, p, cam, points_per_pixel=float('inf'))",
    "body against the lens": "p.root_translation = [0, -3.99, 1.0]; n.visible_points(m, p, cam, points_per_pixel=4.0); n.render_labels(m, p, cam, True)",
    "body far away": "p.root_translation = [1e300, 0, 0]; n.render_labels(m, p, cam); n.visible_points(m, p, cam)",
    "body behind the camera": "p.root_translation = [0, -10, 0]; n.render_labels(m, p, cam); n.visible_points(m, p, cam)",
    "solid of a kilometre": "m.set_solid(0, {'type': 'capsule', 'length': 1e3, 'radii_base': [1e3, 1e3]}); n.sample_surface(m, p, cam)",
    "degenerate skeleton": "names, P = n.standard_human_joints(); expect(ValueError, lambda: n.human_from_joints(names, np.zeros_like(P)), 'zero length')",
    "huge camera image": "expect(MemoryError, lambda: n.render_labels(m, p, n.Camera(100, 0, 0, 10**6, 10**6)), '')",
    "crop overflowing ints": f"expect(ValueError, lambda: n.Clip(CLIP, crop=(2**31-1, 2**31-1, 2**31-1, 2**31-1)), 'crop')",
    "interpolation range": "expect(ValueError, lambda: n.interpolate_keyframes(m, {0: p}, 0, 2**31 - 1), 'too long')",
    "progress callback raises": "expect(KeyError, lambda: n.track(m, n.Clip(CLIP, levels=3), cam, {0: p}, last_frame=5, progress=lambda f, r: {}['boom']), 'boom')",
    "pickled pose with NaN": "q = n.Pose.__new__(n.Pose); expect(ValueError, lambda: q.__setstate__((p.rotations, np.array([np.nan, 0, 0]))), 'root_translation')",
}


@pytest.mark.parametrize("case", sorted(RISKY))
def test_risky_calls_never_crash(case, clips):
    rc, out, err = run_child(f"CLIP = {clips['good']!r}\n{RISKY[case]}\nprint('survived')")
    assert rc >= 0, f"{case}: killed by signal {-rc}\n{err[-2000:]}"
    assert rc == 0 and "survived" in out, f"{case}: {err[-2000:]}"


# -- the tracker: divergence, corrupt frames, cancel --------------------------------------

@pytest.mark.parametrize("mode,keys", [("forward", (0,)), ("full", (0, 7)), ("paper", (0, 7)),
                                       ("interpolate", (0, 7))])
def test_divergence_stops_names_the_frame_keeps_solved(model, clips, mode, keys):
    clip = n.Clip(clips["noisy"], levels=3)
    kf = {k: pose_at(model, k) for k in keys}
    settings = {"pyramid_levels": 3}
    if mode == "interpolate":  # the full solve from the keyframes' interpolation, no tracked pass
        settings["interval_start"] = "interpolate"
    elif mode != "forward":
        settings["mode"] = mode
    r = n.track(model, clip, camera(), kf, settings=settings, last_frame=7)
    assert r["status"] == "diverged", r["error"]
    import re

    m = re.search(r"frame (\d+)", r["error"])
    assert m, r["error"]
    bad = int(m.group(1))
    assert 1 <= bad <= 7
    solved = r["solved"]
    # Frames 1..3 are clean footage: tracked, finite, close to the truth (2 cm a frame).
    assert solved[: min(bad, 4)].all(), solved
    poses = r["poses"][solved]
    assert np.isfinite(poses).all()
    for f in range(1, min(bad, 4)):
        assert abs(r["poses"][f, 0] - 0.02 * f) < 0.03, (f, r["poses"][f, 0])
    assert not solved[bad:].all(), "a diverged interval must not report every frame solved"


def test_truncated_clip_fails_at_the_frame_keeps_the_rest(model, clips):
    clip = n.Clip(clips["truncated"], levels=3)
    assert clip.frame_count == 8  # the header still says 8; the bytes end earlier
    r = n.track(model, clip, camera(), {0: pose_at(model, 0)}, settings={"pyramid_levels": 3}, last_frame=7)
    assert r["status"] == "failed"
    assert "truncated.avi: frame" in r["error"] and "could not be decoded" in r["error"]
    bad = int(r["error"].split("frame ")[1].split()[0])
    assert r["solved"][:bad].all() and not r["solved"][bad:].any()
    assert np.isfinite(r["poses"][:bad]).all()


@pytest.mark.parametrize("stop_after", [1, 3, 6])
def test_cancel_at_any_frame_keeps_what_was_done(model, clips, stop_after):
    clip = n.Clip(clips["good"], levels=3)
    seen = []

    def progress(frame, residual):
        seen.append(frame)
        return len(seen) < stop_after

    r = n.track(model, clip, camera(), {0: pose_at(model, 0)}, settings={"pyramid_levels": 3},
                last_frame=7, progress=progress)
    assert r["status"] == "cancelled"
    assert len(seen) == stop_after
    solved = r["solved"]
    assert solved[: stop_after + 1].all() and not solved[stop_after + 1:].any(), solved
    assert np.isfinite(r["poses"][solved]).all()


def test_clean_clip_tracks_to_the_truth(model, clips):
    """The control for the tests above: the same clip without faults tracks every frame."""
    r = n.track(model, n.Clip(clips["good"], levels=3), camera(), {0: pose_at(model, 0)},
                settings={"pyramid_levels": 3}, last_frame=7)
    assert r["status"] == "ok" and r["solved"].all()
    assert np.abs(r["poses"][:, 0] - 0.02 * np.arange(8)).max() < 0.03


# -- degenerate keyframes and alignments --------------------------------------------------

def test_degenerate_keyframes_end_in_a_result(model, clips):
    clip = n.Clip(clips["good"], levels=3)
    cam = camera()
    # Identical keyframes on consecutive frames (a zero-length interval between them).
    r = n.track(model, clip, cam, {0: pose_at(model, 0), 1: pose_at(model, 0), 2: pose_at(model, 0)},
                settings={"pyramid_levels": 3})
    assert r["status"] in ("ok", "diverged") and np.isfinite(r["poses"][r["solved"]]).all()
    # No keyframe at the start of the range: tracked backwards from the keyframe.
    r = n.track(model, clip, cam, {4: pose_at(model, 4)}, settings={"pyramid_levels": 3}, first_frame=0, last_frame=7)
    assert r["status"] == "ok" and r["solved"].all()
    assert np.abs(r["poses"][:, 0] - 0.02 * np.arange(8)).max() < 0.05
    # Keyframes that contradict each other (0.8 m apart in two frames, both in view): never NaN,
    # never a crash.
    far = pose_at(model, 0)
    far.root_translation = [0.8, 0.0, 0.0]
    r = n.track(model, clip, cam, {0: pose_at(model, 0), 2: far}, settings={"pyramid_levels": 3})
    assert np.isfinite(r["poses"][r["solved"]]).all()
    # A range past the clip's end names the clip and the frame.
    with pytest.raises((ValueError, IndexError), match=r"walk\.avi.*frame 100|frame 100.*walk\.avi"):
        n.track(model, clip, cam, {0: pose_at(model, 0)}, last_frame=100)


def test_alignment_faults(model):
    from reenact.core import trackjob

    cam = camera()
    names, P = n.joint_positions(model, pose_at(model, 0))
    px, _ = cam.project(P)
    joints = {k: px[i] for i, k in enumerate(names)}
    # Too few markers: the workflow needs MIN_ALIGN_MARKERS and says so.
    few = dict(list(joints.items())[:2])
    with pytest.raises(ValueError, match=r"2 joint markers; alignment needs at least"):
        trackjob.align({"height": 1.75}, {"focal_px": 300, "size": [W, H]}, camera().cam_from_world, few, None)
    # A start pose far outside the joint limits: the result respects them and fits the joints.
    wild = pose_at(model, 0)
    wild.rotations = np.tile([0.0, 1.0, 0.0, 0.0], (len(model), 1))
    r = n.align_2d(model, cam, wild, joints)
    clamped = n.clamp_to_limits(model, r["pose"])
    assert np.allclose(np.abs((clamped.rotations * r["pose"].rotations).sum(1)), 1.0, atol=1e-6)
    assert np.isfinite(r["rms_px"])
    # Markers on a joint the model does not have.
    with pytest.raises(ValueError, match="tail"):
        n.align_2d(model, cam, pose_at(model, 0), {"tail": [1.0, 2.0]})


def test_body_outside_the_view_is_reported(model, clips):
    cam = camera()
    behind = pose_at(model, 0)
    behind.root_translation = [0.0, -10.0, 0.0]
    with pytest.raises(ValueError, match="camera view"):
        n.align_2d(model, cam, behind, {"head": [80, 30], "pelvis": [80, 60], "left_ankle": [70, 100]})
    # A keyframe with the body out of view is rejected at the boundary, naming the frame.
    with pytest.raises(ValueError, match="keyframe frame 0 .*outside the camera view"):
        n.track(model, n.Clip(clips["good"], levels=3), cam, {0: behind}, last_frame=3)
    # A body that leaves the view while tracking stops the run there, naming the frame, and keeps
    # the frames before it: the camera of frame 2 on looks away from the body.
    cams = [cam, cam] + [n.Camera(cam.f, cam.cx, cam.cy, cam.width, cam.height,
                                  _turned_away(cam.cam_from_world)) for _ in range(6)]  # one per clip frame (8)
    r = n.track(model, n.Clip(clips["good"], levels=3), cams, {0: pose_at(model, 0)}, last_frame=3)
    assert r["status"] != "ok" and "frame 2" in r["error"] and "camera view" in r["error"], r["error"]
    assert r["solved"][:2].all()


def _turned_away(cam_from_world):
    """The same camera turned half round about its vertical axis."""
    import numpy as np

    flip = np.diag([-1.0, 1.0, -1.0, 1.0])
    return flip @ np.asarray(cam_from_world)
