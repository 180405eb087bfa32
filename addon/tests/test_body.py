"""The robot model through Python: shapes, errors, Jacobians and projection against OpenCV."""
import pickle

import numpy as np
import pytest

from reenact import native

from _camera import cam_from_world_looking_at as look_at

if not native.available():
    pytest.skip("native module not built (./reenact build)", allow_module_level=True)
_native = native.require()


@pytest.fixture
def human():
    return _native.standard_human(1.75)


def test_structure_and_names(human):
    assert len(human) == 17
    assert human.segment_names[0] == "pelvis"
    assert "upper_arm.L" in human.segment_names and "shin.R" in human.segment_names
    assert human.nv == sum(human.nv_per_segment) == 46
    assert human.joint_types[human.segment_index("forearm.L")] == "hinge"
    assert all(p < i for i, p in enumerate(human.parents))
    names, P = _native.standard_human_joints(1.75)
    assert P.shape == (len(names), 3)
    got_names, got = _native.joint_positions(human, _native.Pose(human))
    lookup = dict(zip(got_names, got))
    for n, p in zip(names, P):
        np.testing.assert_allclose(lookup[n], p, atol=1e-12)


def test_pose_array_round_trip_and_pickle(human):
    rng = np.random.default_rng(0)
    pose = _native.Pose(human)
    q = rng.normal(size=(17, 4))
    pose.rotations = q
    pose.root_translation = [0.1, 0.2, 0.9]
    arr = pose.to_array()
    assert arr.shape == (3 + 4 * 17,)
    back = _native.Pose.from_array(arr)
    np.testing.assert_allclose(back.rotations, q / np.linalg.norm(q, axis=1, keepdims=True))
    again = pickle.loads(pickle.dumps(back))
    np.testing.assert_allclose(again.to_array(), arr)


def test_bad_shapes_raise_value_error_naming_argument(human):
    pose = _native.Pose(human)
    with pytest.raises(ValueError, match="p_world"):
        _native.point_jacobian(human, pose, "hand.L", np.zeros(4))
    with pytest.raises(ValueError, match="segment"):
        _native.point_jacobian(human, pose, "tail", np.zeros(3))
    with pytest.raises(ValueError, match="qdot"):
        _native.integrate(human, pose, np.zeros(human.nv + 1))
    with pytest.raises(ValueError, match="positions"):
        _native.human_from_joints(["pelvis", "chest"], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="cam_from_world"):
        _native.Camera(800, 320, 240, 640, 480, np.ones((4, 4)))
    with pytest.raises(ValueError, match="points"):
        _native.Camera(800, 320, 240, 640, 480).project(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="array"):
        _native.Pose.from_array(np.zeros(6))
    short = _native.Pose.from_array(np.r_[np.zeros(3), 1.0, 0, 0, 0])
    with pytest.raises(ValueError, match="pose"):
        _native.forward_kinematics(human, short)


def test_point_jacobian_matches_finite_differences(human):
    rng = np.random.default_rng(1)
    pose = _native.integrate(human, _native.Pose(human), rng.normal(scale=0.4, size=human.nv))
    W = _native.forward_kinematics(human, pose)
    k = human.segment_index("hand.R")
    p_seg = np.array([0.01, 0.05, 0.02, 1.0])
    J = _native.point_jacobian(human, pose, k, (W[k] @ p_seg)[:3])
    h = 1e-6
    for c in range(human.nv):
        e = np.zeros(human.nv)
        e[c] = h
        a = _native.forward_kinematics(human, _native.integrate(human, pose, e))[k] @ p_seg
        b = _native.forward_kinematics(human, _native.integrate(human, pose, -e))[k] @ p_seg
        np.testing.assert_allclose(J[:, c], (a - b)[:3] / (2 * h), atol=1e-7)
    many = _native.points_jacobian(human, pose, np.array([k, k]), np.stack([(W[k] @ p_seg)[:3]] * 2))
    assert many.shape == (2, 3, human.nv)
    np.testing.assert_allclose(many[1], J)


def test_integrate_difference_inverse(human):
    rng = np.random.default_rng(2)
    a = _native.Pose(human)
    qdot = rng.normal(scale=0.5, size=human.nv)
    b = _native.integrate(human, a, qdot, 0.5)
    np.testing.assert_allclose(_native.difference(human, a, b), 0.5 * qdot, atol=1e-9)


def test_projection_matches_opencv(human):
    cv2 = pytest.importorskip("cv2")
    T = look_at([1.5, -4.0, 1.6], [0.0, 0.0, 1.0])
    cam = _native.Camera(700.0, 330.5, 238.0, 640, 480, T)
    _, P = _native.joint_positions(human, _native.Pose(human))
    px, depth = cam.project(P)
    K = np.array([[700.0, 0, 330.5], [0, 700.0, 238.0], [0, 0, 1]])
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    ref, _ = cv2.projectPoints(P.reshape(-1, 1, 3), rvec, T[:3, 3], K, None)
    np.testing.assert_allclose(px, ref.reshape(-1, 2), atol=1e-6)
    np.testing.assert_allclose(depth, (P @ T[:3, :3].T + T[:3, 3])[:, 2])


def test_gradient_rows_shape_and_consistency(human):
    T = look_at([0.0, -4.0, 1.0], [0.0, 0.0, 1.0])
    cam = _native.Camera(800.0, 320.0, 240.0, 640, 480, T)
    pose = _native.Pose(human)
    W = _native.forward_kinematics(human, pose)
    segs = np.array([0, 6, 12])
    pts = np.stack([W[k][:3, 3] + W[k][:3, 1] * 0.05 for k in segs])
    ex, ey = np.array([0.3, -0.2, 1.0]), np.array([0.1, 0.5, -0.4])
    rows = cam.gradient_rows(human, pose, segs, pts, ex, ey)
    assert rows.shape == (3, human.nv)
    for i, k in enumerate(segs):
        PJ = cam.pixel_jacobian(human, pose, int(k), pts[i])
        np.testing.assert_allclose(rows[i], ex[i] * PJ[0] + ey[i] * PJ[1], atol=1e-9)
    with pytest.raises(ValueError, match="E_X"):
        cam.gradient_rows(human, pose, segs, pts, ex[:2], ey)


def test_human_from_joints_follows_given_skeleton():
    names, P = _native.standard_human_joints(1.6)
    P = P + [0.3, 0.0, 0.0]
    m = _native.human_from_joints(names, P)
    got_names, got = _native.joint_positions(m, _native.Pose(m))
    lookup = dict(zip(got_names, got))
    for n, p in zip(names, P):
        np.testing.assert_allclose(lookup[n], p, atol=1e-9)


def test_visible_points_side_view_hides_far_leg(human):
    # From the actor's left the left leg stands in front of the right one.
    cam = _native.Camera(1000.0, 319.5, 239.5, 640, 480, look_at([6.0, 0.0, 0.6], [0.0, 0.0, 0.6]))
    pose = _native.Pose(human)
    vis = _native.visible_points(human, pose, cam, points_per_pixel=0.5)
    n = len(vis["segments"])
    assert n > 500
    for key, shape in (("p_segment", (n, 3)), ("p_world", (n, 3)), ("pixels", (n, 2)), ("depth", (n,)),
                       ("near_silhouette", (n,))):
        assert vis[key].shape == shape, key
    inner = ~vis["near_silhouette"]
    seg = vis["segments"]
    assert np.sum(inner & (seg == human.segment_index("thigh.L"))) > 100
    assert np.sum(inner & (seg == human.segment_index("thigh.R"))) == 0
    # Visible points project where they say, and the label image agrees away from edges.
    px, depth = cam.project(vis["p_world"])
    np.testing.assert_allclose(px, vis["pixels"], atol=1e-9)
    label, zbuf = _native.render_labels(human, pose, cam)
    assert label.shape == (480, 640) and zbuf.dtype == np.float32
    ij = np.rint(vis["pixels"][inner]).astype(int)
    agree = label[ij[:, 1], ij[:, 0]] == seg[inner]
    assert agree.mean() > 0.95
    assert np.isinf(zbuf[label < 0]).all()


def test_render_surface_points_lie_on_their_segment(human):
    cam = _native.Camera(800.0, 319.5, 239.5, 640, 480, look_at([0.5, -4.0, 1.2], [0.0, 0.0, 1.0]))
    pose = _native.Pose(human)
    label, depth, surf = _native.render_labels(human, pose, cam, with_surface=True)
    assert surf.shape == (480, 640, 3)
    on = label >= 0
    assert np.isnan(surf[~on]).all() and np.isfinite(surf[on]).all()
    k = human.segment_index("thigh.L")
    y = surf[label == k][:, 1]
    assert y.min() > -1e-3 and y.max() < human.solid(k)["length"] + 1e-3


def test_sample_surface_density_scales(human):
    cam = _native.Camera(800.0, 319.5, 239.5, 640, 480, look_at([0.0, -4.0, 1.0], [0.0, 0.0, 1.0]))
    pose = _native.Pose(human)
    a = _native.sample_surface(human, pose, cam, 0.25)
    b = _native.sample_surface(human, pose, cam, 1.0)
    assert 3.0 < len(b["segments"]) / len(a["segments"]) < 5.0
    np.testing.assert_allclose(np.linalg.norm(b["normals"], axis=1), 1.0)
    with pytest.raises(ValueError, match="points_per_pixel"):
        _native.sample_surface(human, pose, cam, 0.0)


def test_collision_distances(human):
    pose_a = _native.Pose(human)
    other = _native.standard_human(1.6)
    pose_b = _native.Pose(other)
    pose_b.root_translation = pose_a.root_translation + [3.0, 0.0, 0.0]
    far = _native.body_distances(human, pose_a, other, pose_b)
    assert far.shape == (17, 17) and far.min() > 1.0
    pose_b.root_translation = pose_a.root_translation + [0.0, -0.2, 0.0]
    near = _native.body_distances(human, pose_a, other, pose_b)
    assert near.min() < 0.0
    W_a = _native.forward_kinematics(human, pose_a)
    W_b = _native.forward_kinematics(other, pose_b)
    i, j = np.unravel_index(np.argmin(near), near.shape)
    d, ca, cb = _native.solid_distance(human.solid(int(i)), W_a[i], other.solid(int(j)), W_b[j])
    assert d == pytest.approx(near[i, j])
    capsule = {"type": "capsule", "length": 1.0, "radii_base": [0.1, 0.1]}
    shifted = np.eye(4)
    shifted[0, 3] = 0.5
    assert _native.solid_distance(capsule, np.eye(4), capsule, shifted)[0] == pytest.approx(0.3)
    with pytest.raises(ValueError, match="world_from_b"):
        _native.solid_distance(capsule, np.eye(4), capsule, np.zeros((3, 3)))
    P = _native.point_distances(human, pose_a, np.array([[0.0, 0.0, 1.1], [5.0, 0.0, 1.0]]))
    assert P.shape == (2, 17) and P[0].min() < 0.0 < P[1].min()
    a, b, ra, rb = _native.swept_spheres(human, pose_a)
    assert a.shape == b.shape == (17, 3) and (ra > 0).all()


def test_point_jacobian_in_camera_frame(human):
    T = look_at([1.0, -3.0, 1.5], [0.0, 0.0, 1.0])
    cam = _native.Camera(800.0, 320.0, 240.0, 640, 480, T)
    pose = _native.Pose(human)
    W = _native.forward_kinematics(human, pose)
    # a point off the joint centre, so segment 7's own joint columns are not all zero
    p = W[7][:3, :3] @ np.array([0.03, 0.1, 0.02]) + W[7][:3, 3]
    Jw = _native.point_jacobian(human, pose, 7, p)
    k = human.idx_v[7]
    assert np.abs(Jw[:, k:k + 3]).max() > 0.05  # hand.L's own ball joint moves the point
    Jc = _native.point_jacobian(human, pose, 7, p, camera=cam)
    np.testing.assert_allclose(Jc, T[:3, :3] @ Jw, atol=1e-12)
