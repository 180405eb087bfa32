"""Pieces of `./reenact bench synthetic` that need no render: camera, keyframes, the interpolation
baseline and scoring (the render itself checks its camera and armature against the truth)."""
import os

import numpy as np
import pytest

from bench import bench_synthetic as BS, rerun
from cli.common import ReenactError
from reenact.core import quat as Q
from reenact.core import skeleton_map as SM


def test_look_at_is_opencv_and_centres_the_target():
    T = BS.look_at([1.0, 2.0, 1.0], 90.0, 0.0, 5.0)  # from the actor's left (+X)
    assert np.allclose(np.linalg.inv(T)[:3, 3], [6.0, 2.0, 1.0])
    uv, z = BS.project(T, 500.0, 319.5, 239.5, np.array([[1.0, 2.0, 1.0], [1.0, 2.0, 2.0], [1.0, 1.0, 1.0]]))
    assert np.allclose(uv[0], [319.5, 239.5]) and np.allclose(z, 5.0)
    assert uv[1, 1] < 239.5          # higher in the world -> higher in the image (y down)
    assert uv[2, 0] < 319.5          # seen from +X looking -X, world +Y is to the right


def test_auto_distance_frames_every_point():
    pts = np.random.default_rng(1).uniform([-2, -1, 0], [2, 1, 1.8], (200, 3))
    cam = BS.choose_camera(pts, 30.0, 10.0, None, 35.0, 640, 480)
    assert cam["motion"] == "static"
    uv, z = BS.project(cam["cam_from_world"][0], cam["f"], cam["cx"], cam["cy"], pts)
    assert z.min() > 0 and uv[:, 0].min() >= 0 and uv[:, 0].max() < 640
    assert uv[:, 1].min() >= 0 and uv[:, 1].max() < 480


def test_keyframe_list():
    assert BS.keyframe_list(120, 30) == [0, 30, 60, 90, 119]
    assert BS.keyframe_list(121, 30) == [0, 30, 60, 90, 120]
    assert BS.keyframe_list(50, 0) == [0]


def test_interpolation_hits_keyframes_and_slerps_between():
    rng = np.random.default_rng(2)
    q = Q.normalize(rng.normal(size=(11, 3, 4)))
    root = rng.normal(size=(11, 3))
    R, T = BS.interpolate_keyframes(q, root, [0, 10])
    assert np.allclose(np.abs(np.sum(R[[0, 10]] * q[[0, 10]], -1)), 1.0)
    mid = Q.slerp(q[0], q[10], np.full(3, 0.5))
    assert np.allclose(np.abs(np.sum(R[5] * mid, -1)), 1.0)
    assert np.allclose(T[5], 0.5 * (root[0] + root[10]))
    R0, T0 = BS.interpolate_keyframes(q, root, [0])
    assert np.allclose(R0, q[0]) and np.allclose(T0, root[0])


def test_baseline_on_real_mocap(shared_data):
    m = BS.prepare_motion(os.path.join(shared_data, "mocap", "bandai_dataset-1_walk_normal_001.bvh"),
                          None, None, (0, 61))
    assert m["rotations"].shape == (61, 17, 4) and abs(m["fps"] - 30) < 1e-3
    J = m["joints"]
    cam = BS.choose_camera(np.stack([J[k] for k in J], axis=1), 60, 10, None, 35, 640, 480,
                           "auto", m["root"], m["fps"])
    assert cam["motion"] == "follow" and cam["cam_from_world"].shape == (61, 4, 4)
    # a tracking shot keeps the walker near the middle of the image all the way
    uv, _ = BS.project(cam["cam_from_world"], cam["f"], cam["cx"], cam["cy"], J["pelvis"])
    assert np.abs(uv[:, 0] - 319.5).max() < 80
    ks = BS.keyframe_list(61, 30)
    R, T = BS.interpolate_keyframes(m["rotations"], m["root"], ks)
    Ji = BS.joints_from_pose(m["rest_model"], R, T)
    e2, e3 = BS.score(J, Ji, cam, ks, list(SM.SCORED_JOINTS))
    assert e2.shape == (61, len(SM.SCORED_JOINTS))
    assert e2[ks].max() < 1e-6                      # exact on keyframes
    s = BS.summary(e2, e3, ks)
    assert s["px_median"] > 1.0 and s["mpjpe_mm"] > 10  # a walk is not linear between keyframes


def test_film_look_is_grey_grainy_seeded_and_decodable(tmp_path):
    import cv2
    src = tmp_path / "src"
    src.mkdir()
    rng = np.random.default_rng(0)
    base = (rng.random((48, 64, 3)) * 255).astype(np.uint8)
    for n in range(3, 8):
        cv2.imwrite(str(src / f"{n:04d}.png"), np.roll(base, n, axis=1))
    clip, size = BS.apply_look(str(src), list(range(3, 8)), "film", 5, str(tmp_path / "a"), 12.0)
    BS.apply_look(str(src), list(range(3, 8)), "film", 5, str(tmp_path / "b"), 12.0)
    BS.apply_look(str(src), list(range(3, 8)), "clean", 0, str(tmp_path / "c"), 12.0)
    a = cv2.imread(str(tmp_path / "a" / "0001.png"))
    b = cv2.imread(str(tmp_path / "b" / "0001.png"))
    c = cv2.imread(str(tmp_path / "c" / "0001.png"))
    assert size == (64, 48)
    assert np.array_equal(a[..., 0], a[..., 1]) and np.array_equal(a, b)   # grey, same seed same film
    assert np.array_equal(c, np.roll(base, 4, axis=1))                      # clean = the render
    assert np.abs(a.astype(int) - cv2.cvtColor(cv2.cvtColor(c, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)).mean() > 3
    fps, n = BS.decode_fps(clip)
    assert n == 5 and fps > 0


def test_floor_gauge_recovers_a_turn_and_shift_on_the_floor():
    rng = np.random.default_rng(4)
    truth = rng.normal(size=(30, 3))
    a = 0.8
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    est = (truth - [1.0, 2.0, 0.0]) @ R       # R.T applied: the estimate is turned back by a
    G = BS.floor_gauge(est, truth)
    moved = est @ G[:3, :3].T + G[:3, 3]
    assert np.allclose(moved, truth, atol=1e-9)
    assert G[2, 3] == 0.0 and np.allclose(G[2, :3], [0, 0, 1])   # height is not the gauge's


def test_joint_markers_are_the_projection_plus_seeded_noise():
    J = {j: np.tile([0.1 * i, 0.0, 1.0], (5, 1)) for i, j in enumerate(BS.MARKED_JOINTS)}
    cam = dict(cam_from_world=np.stack([BS.look_at([0, 0, 1], 0, 0, 4)] * 5), f=600.0, cx=319.5, cy=239.5)
    exact = BS.joint_markers(J, cam, [0, 3], 0.0, 0)
    a = BS.joint_markers(J, cam, [0, 3], 2.5, 7)
    b = BS.joint_markers(J, cam, [0, 3], 2.5, 7)
    d = np.array([np.subtract(a[k][j], exact[k][j]) for k in range(2) for j in BS.MARKED_JOINTS])
    assert a == b and 1.5 < d.std() < 3.5
    uv, _ = BS.project(cam["cam_from_world"][0], 600.0, 319.5, 239.5, J["head"][0])
    assert np.allclose(exact[0]["head"], uv)


def test_make_tables_writes_only_between_the_markers(tmp_path):
    import importlib.util
    import json
    spec = importlib.util.spec_from_file_location("make_tables", os.path.join(
        os.path.dirname(__file__), "..", "..", "bench", "make_tables.py"))
    mt = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mt)
    res = tmp_path / "results"
    res.mkdir()
    d = dict(bvh="/x/walk.bvh", conditions="artist", frame_range=[0, 120], fps=30.0, keyframes=[0, 37],
             keyframe_every=37, tracker_px_median=2.0, tracker_px_mean=4.0, tracker_px_p90=9.0,
             tracker_mpjpe_mm=100.0, tracker_mpjpe_pelvis_mm=50.0, interp_px_median=8.0, interp_px_mean=8.0,
             interp_px_p90=20.0, interp_mpjpe_mm=80.0, interp_mpjpe_pelvis_mm=60.0, tracker_diverged=True,
             tracker_unsolved_frames=7)
    (res / "walk.json").write_text(json.dumps(d))
    readme = tmp_path / "README.md"
    readme.write_text(f"before\n{mt.BEGIN}\nold table 1.23\n{mt.END}\nmiddle\n{mt.CMD_BEGIN}\n./old cmd\n"
                      f"{mt.CMD_END}\nafter\n")
    mt.main(["--results", str(res), "--write", "--readme", str(readme)])
    text = readme.read_text()
    assert text.startswith("before\n") and text.endswith(f"{mt.CMD_END}\nafter\n") and "1.23" not in text
    assert f"{mt.END}\nmiddle\n{mt.CMD_BEGIN}\n```\n" in text and "./old cmd" not in text
    # the command list is the manifest's, one line a run, as `bench rerun` runs them
    assert ("./reenact bench synthetic --oracle --bvh ../shared/data/mocap/bandai_dataset-1_walk_normal_001.bvh "
            "--json bench/results/walk.json --plot bench/results/walk.png\n") in text
    assert "Artist conditions" in text and "2.00 / 4.00 / 9.00" in text
    assert "0.25, 0.50" in text and "1.25, 0.83" in text      # ratios to interpolation
    assert "full: diverged, 7 held" in text


def test_sweep_settings_are_objects_over_the_base_and_checked_by_name():
    from reenact import native
    N = native.require()
    cells = BS._parse_settings_list('[{"depth_prior_weight": 0}, {"depth_prior_weight": 1}]',
                                    {"interval_start": "auto"}, N)
    assert cells == [{"interval_start": "auto", "depth_prior_weight": 0},
                     {"interval_start": "auto", "depth_prior_weight": 1}]
    for bad, msg in (("[", "not JSON"), ("{}", "list of objects"), ("[]", "list of objects"),
                     ('[{"depth_prior_wieght": 1}]', "unknown tracker setting 'depth_prior_wieght'")):
        with pytest.raises(BS.ReenactError, match=msg):
            BS._parse_settings_list(bad, {}, N)


def test_manifest_entries_are_checked(tmp_path):
    runs = rerun.load_manifest()
    assert {"walk", "artist_walk_cameras"} <= {r["name"] for r in runs}
    assert all(os.path.basename(r["json"]) == r["name"] + ".json" for r in runs)
    good = 'name = "a"\nkind = "synthetic"\nargs = ["--bvh", "x.bvh"]\njson = "a.json"\nrole = "judging"\n'
    for bad, said in ((good + "[[run]]\n" + good, "name used twice"),
                      (good.replace('"x.bvh"]', '"x.bvh", "--json", "b.json"]'), "--json/--plot belong"),
                      (good.replace('"judging"', '"chosen"'), "role 'chosen'"),
                      (good.replace('json = "a.json"\n', ""), "'json' missing")):
        m = tmp_path / "m.toml"
        m.write_text("[[run]]\n" + bad)
        with pytest.raises(ReenactError, match=said):
            rerun.load_manifest(str(m))
    with pytest.raises(ReenactError, match="no run 'nope'"):
        rerun.select(runs, "walk,nope")
    assert [r["name"] for r in rerun.select(runs, "kick,walk")] == ["kick", "walk"]
