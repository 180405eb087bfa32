"""Scores 2D joint predictions against hand-annotated ground truth (../shared/ANNOTATION.md).

Pure Python + numpy. A truth file holds {"frames": {"12": {"left_knee": [x, y], ...,
"occluded": [...]}}, "keyframes": [...], "tuning_frames": [...]}; predictions are
{frame (int): {joint: [x, y]}}. Scored: the 12 limb joints every method has (ANNOTATION.md),
at frames that are neither keyframes nor tuning frames unless asked. The person's height in a
frame is nose (else head, head_top) to the lower ankle, in that frame's truth.
"""
import math

import numpy as np

LIMB_JOINTS = ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist",
               "right_wrist", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
               "right_ankle")
PCK_FRACTION = 0.05


def truth_frames(truth, role="judge"):
    """Annotated frames by role: 'judge' (never keyframes, never tuning), 'tuning', 'key', 'all'."""
    frames = sorted(int(f) for f in truth["frames"])
    keys = {int(f) for f in truth.get("keyframes", [])}
    tune = {int(f) for f in truth.get("tuning_frames", [])}
    if role == "all":
        return frames
    if role == "key":
        return [f for f in frames if f in keys]
    if role == "tuning":
        return [f for f in frames if f in tune and f not in keys]
    if role == "judge":
        return [f for f in frames if f not in keys and f not in tune]
    raise ValueError(f"unknown role {role!r}")


def height_px(joints):
    top = next((joints[k] for k in ("nose", "head", "head_top") if k in joints), None)
    ankles = [joints[k] for k in ("left_ankle", "right_ankle") if k in joints]
    if top is None or not ankles:
        return math.nan
    low = max(ankles, key=lambda p: p[1])
    return float(math.hypot(low[0] - top[0], low[1] - top[1]))


def joint_errors(pred, truth, frames):
    """Per (frame, joint) pixel errors; a joint the method has no answer for at a scored frame
    is counted as missing (returned separately), never silently skipped."""
    rows, missing = [], []
    for f in frames:
        t = truth["frames"][str(f)]
        p = pred.get(f) or {}
        h = height_px(t)
        for j in LIMB_JOINTS:
            if j not in t:
                continue
            if j not in p or p[j] is None or not np.all(np.isfinite(p[j][:2])):
                missing.append((f, j))
                continue
            e = math.hypot(p[j][0] - t[j][0], p[j][1] - t[j][1])
            rows.append((f, j, e, h))
    return rows, missing


def summary(rows, missing=()):
    """Median, mean and p90 in px and in % of height, and PCK at 5 % of height."""
    if not rows:
        return {"n": 0, "missing": len(missing)}
    e = np.array([r[2] for r in rows], float)
    h = np.array([r[3] for r in rows], float)
    pct = 100.0 * e / h
    return {"n": int(e.size), "missing": len(missing),
            "px_median": float(np.median(e)), "px_mean": float(np.mean(e)),
            "px_p90": float(np.percentile(e, 90)),
            "pct_height_median": float(np.median(pct)), "pct_height_mean": float(np.mean(pct)),
            "pct_height_p90": float(np.percentile(pct, 90)),
            "pck5": float(np.mean(e <= PCK_FRACTION * h))}


def score(pred, truth, role="judge"):
    rows, missing = joint_errors(pred, truth, truth_frames(truth, role))
    return summary(rows, missing)


def trivial_fusion(detections, truth_at_keys, frames):
    """The detector with its offsets at the keyframes interpolated between them: at each
    keyframe the offset truth - detection per joint, linearly interpolated in time (held past
    the ends) and added to the detections. What any artist could do with a detector and a few
    keyframes, without our tracker: the tracker must beat it to add anything."""
    keys = sorted(truth_at_keys)
    out = {}
    for f in frames:
        d = detections.get(f) or {}
        out[f] = {}
        for j, p in d.items():
            offs = [(k, np.subtract(truth_at_keys[k][j][:2], detections[k][j][:2]))
                    for k in keys if j in truth_at_keys[k] and j in (detections.get(k) or {})]
            if not offs:
                out[f][j] = list(p[:2])
                continue
            ks = [k for k, _ in offs]
            o = np.array([v for _, v in offs])
            off = np.array([np.interp(f, ks, o[:, 0]), np.interp(f, ks, o[:, 1])])
            out[f][j] = list(np.asarray(p[:2], float) + off)
    return out
