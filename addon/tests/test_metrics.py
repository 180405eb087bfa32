"""3D error measures (core/metrics.py) on hand-made arrays whose answer is known."""
import numpy as np

from reenact.core import metrics as M


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _skeleton(frames=4, joints=9, seed=0):
    return np.random.default_rng(seed).normal(size=(frames, joints, 3))


def test_pa_mpjpe_of_a_rotated_scaled_moved_copy_is_zero():
    X = _skeleton()
    R = _rot_z(0.7) @ _rot_x(-0.4)
    Y = 1.8 * X @ R.T + np.array([3.0, -1.0, 0.5])
    assert np.allclose(M.pa_errors(Y, X), 0.0, atol=1e-9)
    assert M.joint_errors(Y, X).mean() > 0.5          # the world error is not zero


def test_pa_does_not_reflect():
    X = _skeleton(1, 6, seed=3)
    mirrored = X * np.array([-1.0, 1.0, 1.0])
    assert M.pa_errors(mirrored, X).mean() > 0.05


def test_pelvis_aligned_of_a_translated_copy_is_zero_but_root_error_is_the_shift():
    X = _skeleton()
    shift = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3], [0.3, 0.4, 0.0]])
    Y = X + shift[:, None, :]
    root_t, root_p = X[:, 0], Y[:, 0]
    assert np.allclose(M.pelvis_aligned_errors(Y, X, root_p, root_t), 0.0)
    assert np.allclose(M.root_errors(root_p, root_t), [0.1, 0.2, 0.3, 0.5])
    assert np.allclose(M.joint_errors(Y, X), np.linalg.norm(shift, axis=1)[:, None])


def test_a_bent_pose_shows_in_every_pose_measure():
    X = _skeleton(2, 5, seed=1)
    Y = X.copy()
    Y[:, 4] += [0.0, 0.0, 0.1]                         # one joint 10 cm off
    r = M.motion_report(Y, X, Y[:, 0], X[:, 0], np.full((2, 5), 2.0))
    assert np.isclose(r["mpjpe_mm"], 100.0 / 5) and np.isclose(r["mpjpe_pelvis_mm"], 100.0 / 5)
    assert r["pa_mpjpe_mm"] > 0
    # Procrustes minimises the squared distances: never more than without it
    assert (M.pa_errors(Y, X) ** 2).sum() <= (M.joint_errors(Y, X) ** 2).sum() + 1e-12
    assert r["root_mm"] == 0.0
    assert r["px_median"] == r["px_mean"] == r["px_p90"] == 2.0


def test_report_mask_and_pixel_stats():
    X = np.zeros((3, 2, 3))
    Y = X.copy()
    Y[2] += 1.0                                         # only frame 2 wrong
    px = np.array([[1.0, 3.0], [5.0, 7.0], [100.0, 100.0]])
    r = M.motion_report(Y, X, Y[:, 0], X[:, 0], px, mask=[True, True, False])
    assert r["mpjpe_mm"] == 0.0 and r["root_mm"] == 0.0
    assert r["px_mean"] == 4.0 and r["px_median"] == 4.0
    assert np.isclose(r["px_p90"], np.percentile([1, 3, 5, 7], 90))
