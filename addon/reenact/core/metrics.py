"""Error measures of a tracked motion against the truth, as the 3D human-motion literature
reports them (WHAM, GVHMR): world-space MPJPE, pelvis-aligned MPJPE, Procrustes-aligned MPJPE
(PA-MPJPE) and the root trajectory error, plus 2D pixel statistics. numpy only.

Arrays: joints (F, J, 3) in metres, root (F, 3), pixels (F, J, 2). Results in mm / px.
"""
import numpy as np


def joint_errors(pred, truth):
    """Per frame x joint Euclidean distance, (F, J)."""
    return np.linalg.norm(np.asarray(pred, float) - np.asarray(truth, float), axis=-1)


def pelvis_aligned_errors(pred, truth, pred_root, truth_root):
    """Joint distances after each frame's root (pelvis) is moved onto the truth's: the pose
    without the path."""
    p = np.asarray(pred, float) - np.asarray(pred_root, float)[:, None, :]
    t = np.asarray(truth, float) - np.asarray(truth_root, float)[:, None, :]
    return joint_errors(p, t)


def similarity_align(pred, truth):
    """pred (J, 3) moved by the rotation, uniform scale and translation that best fit truth (J, 3)
    in least squares (Umeyama 1991)."""
    pred = np.asarray(pred, float)
    truth = np.asarray(truth, float)
    mp, mt = pred.mean(0), truth.mean(0)
    a, b = pred - mp, truth - mt
    var = float((a * a).sum())
    if var < 1e-18:
        return np.tile(mt, (len(pred), 1))
    U, S, Vt = np.linalg.svd(b.T @ a)
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:  # a reflection is not a pose
        D[2, 2] = -1.0
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D)) / var
    return s * a @ R.T + mt


def pa_errors(pred, truth):
    """Joint distances after a per-frame similarity (Procrustes) alignment, (F, J)."""
    pred = np.asarray(pred, float)
    truth = np.asarray(truth, float)
    return np.stack([joint_errors(similarity_align(p, t), t) for p, t in zip(pred, truth)])


def root_errors(pred_root, truth_root):
    """Per frame distance of the root (pelvis) from its true position, (F,)."""
    return np.linalg.norm(np.asarray(pred_root, float) - np.asarray(truth_root, float), axis=-1)


def stats(values, prefix, unit_scale=1.0):
    """{prefix_median, prefix_mean, prefix_p90} of a flat view of values (times unit_scale)."""
    v = np.asarray(values, float).ravel() * unit_scale
    return {f"{prefix}_median": float(np.median(v)), f"{prefix}_mean": float(v.mean()),
            f"{prefix}_p90": float(np.percentile(v, 90))}


def motion_report(pred, truth, pred_root, truth_root, px_errors, mask=None):
    """All figures of one mode over the frames in mask (default all): 2D px median/mean/p90,
    world MPJPE (mean, plus median), pelvis-aligned and PA-MPJPE, root error, in mm."""
    pred, truth = np.asarray(pred, float), np.asarray(truth, float)
    n = pred.shape[0]
    m = np.ones(n, bool) if mask is None else np.asarray(mask, bool)
    if not m.any():
        m = np.ones(n, bool)
    px = np.asarray(px_errors, float)[m]
    world = joint_errors(pred, truth)[m]
    pelvis = pelvis_aligned_errors(pred, truth, pred_root, truth_root)[m]
    pa = pa_errors(pred[m], truth[m])
    root = root_errors(pred_root, truth_root)[m]
    out = stats(px, "px")
    out.update(mpjpe_mm=float(world.mean() * 1000), mpjpe_mm_median=float(np.median(world) * 1000),
               mpjpe_pelvis_mm=float(pelvis.mean() * 1000), pa_mpjpe_mm=float(pa.mean() * 1000),
               root_mm=float(root.mean() * 1000))
    return out
