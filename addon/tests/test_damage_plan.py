"""core/damage.py: a damage report becomes a plan (bridged frames, offsets, runs, messages) and
bridged poses are filled from their neighbours."""
import numpy as np

from reenact.core import damage, quat


def report(n=12, first=0):
    z = np.zeros(n, bool)
    return {"frame": np.arange(first, first + n), "duplicate_of": -np.ones(n, int),
            "shift_px": np.zeros((n, 2)), "offset_px": np.zeros((n, 2)), "blank": z.copy(), "ghost": z.copy(),
            "ghost_mix": np.zeros(n), "splice": z.copy(), "foreign": z.copy(), "gain": np.ones(n),
            "contrast": np.ones(n), "flicker": z.copy()}


def test_plan_bridges_compensates_and_splits():
    r = report()
    r["duplicate_of"][3] = 2
    r["blank"][5] = True
    r["ghost"][6] = True
    r["ghost_mix"][6] = 0.5
    r["offset_px"][8] = (6.0, -1.0)
    r["offset_px"][9] = (3.0, 0.5)
    r["splice"][10] = True
    r["flicker"][1] = True
    r["gain"][1] = 1.4
    p = damage.plan(r, keyframes=[0])
    assert p["bridge"] == {3: "duplicate", 5: "blank", 6: "ghost"}
    assert p["kept"] == [0, 1, 2, 4, 7, 8, 9, 10, 11]
    assert p["offset_px"][8] == (6.0, -1.0)
    assert p["weights"] == {1: 0.5}
    assert [(x["first"], x["last"], x["needs_keyframe"]) for x in p["runs"]] == [(0, 9, False), (10, 11, True)]
    m = p["messages"]
    assert "frame 4: duplicate of frame 3 (bridged)" in m
    assert "frame 6: blank (bridged)" in m
    assert any(s.startswith("frame 7: ghosted, 50% of frame 6 mixed with frame 8") for s in m)
    assert "frames 9-10: jitter up to 6.1 px (compensated)" in m
    assert "frame 11: splice, a new shot starts (the interval is split here)" in m
    assert any(s.startswith("frames 11-12: no keyframe in this run") for s in m)
    assert any(s.startswith("frame 2: flicker, brightness x1.40") for s in m)
    # in frame order
    firsts = [int(s.split()[1].split("-")[0].rstrip(":")) for s in m]
    assert firsts == sorted(firsts)


def test_clean_report_plans_nothing():
    p = damage.plan(report(), keyframes=[0])
    assert p["bridge"] == {} and p["messages"] == [] and len(p["runs"]) == 1
    assert p["kept"] == list(range(12))


def test_principal_point_moves_with_the_image():
    assert damage.camera_principal((319.5, 239.5), (2.0, -1.5)) == (321.5, 238.0)


def test_bridge_poses_interpolates_between_kept_frames():
    q0 = quat.identity()
    q1 = quat.about_z(np.pi / 2)
    poses = {2: {"root_translation": [0, 0, 0], "rotations": {"hips": list(q0)}},
             5: {"root_translation": [3, 0, 0], "rotations": {"hips": list(q1)}}}
    out = damage.bridge_poses(poses, [1, 3, 4, 7])
    assert np.allclose(out[3]["root_translation"], [1, 0, 0])
    assert np.allclose(out[3]["rotations"]["hips"], quat.about_z(np.pi / 6))
    assert out[1] is poses[2] and out[7] is poses[5]  # held at the ends
    assert 2 in out and out[2] is poses[2]


def test_keyframe_frames_are_never_bridged_and_views_map_back():
    r = report()
    r["duplicate_of"][4] = 3
    r["duplicate_of"][7] = 6
    p = damage.plan(r, keyframes=[0, 7])
    assert p["bridge"] == {4: "duplicate"}
    kept, position = damage.view_frames(p["runs"][0])
    assert kept == [0, 1, 2, 3, 5, 6, 7, 8, 9, 10, 11] and position[5] == 4


def _pose(x, angle):
    return np.concatenate([[x, 0, 0], quat.about_z(angle), quat.identity()])


def test_bridge_result_duplicate_takes_its_source_and_blank_is_interpolated():
    r = report(10)
    r["duplicate_of"][3] = 2
    r["blank"][5] = True
    r["splice"][8] = True
    p = damage.plan(r, keyframes=[0])
    run = p["runs"][0]
    assert run["kept"] == [0, 1, 2, 4, 6, 7]
    # what the tracker returned over the view (positions 0..5 = frames 0, 1, 2, 4, 6, 7)
    tracked = np.array([_pose(x, 0.1 * x) for x in (0.0, 1.0, 2.0, 4.0, 6.0, 7.0)])
    out = {"first_frame": 0, "poses": tracked, "solved": np.ones(6, bool), "residual": np.full(6, 0.01),
           "confidence": np.ones(6), "points": np.full(6, 100)}
    res = damage.bridge_result(p, 0, 9, [(run, out)])
    assert np.allclose(res["poses"][4], tracked[3])  # a kept frame: its own pose
    assert np.allclose(res["poses"][3], res["poses"][2])  # the duplicate: its source's pose
    assert np.allclose(res["poses"][5][:3], [5.0, 0, 0])  # the blank frame: between 4 and 6
    assert np.allclose(res["poses"][5][3:7], quat.about_z(0.5))
    assert res["solved"][:8].all() and not res["solved"][8:].any()  # after the splice: no keyframe
    assert sorted(res["bridged"]) == [3, 5]


def test_views_renumber_tracks_and_constraints():
    pos = {0: 0, 1: 1, 2: 2, 4: 3, 6: 4}
    rows = damage.view_rows([{"point": "left_ankle", "frames": np.array([1, 3, 4]),
                              "pixels": np.array([[1, 1], [3, 3], [4, 4]], float),
                              "confidence": np.array([0.9, 0.8, 0.7])}], pos)
    assert rows[0]["frames"].tolist() == [1, 3] and rows[0]["pixels"].tolist() == [[1, 1], [4, 4]]
    assert rows[0]["confidence"].tolist() == [0.9, 0.7]
    cons = damage.view_constraints([{"point": "left_toe", "frames": (3, 6), "normals": np.eye(3)[[2, 2, 2, 2]],
                                     "offsets": np.array([0.0, 0.1, 0.2, 0.3])},
                                    {"point": "right_toe", "frames": (3, 3)}], [0, 1, 2, 4, 6], pos)
    assert len(cons) == 1 and cons[0]["frames"] == (3, 4) and cons[0]["offsets"].tolist() == [0.1, 0.3]
