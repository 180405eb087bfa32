"""Motion warping (Witkin & Popovic 1995) and keyframed motions blended into tracked ones.

    theta'(t) = theta(g(t)) (+) d(t)

`g` is an optional time warp (monotone, through given (output frame, source frame) pairs) and
`d` a smooth displacement: a clamped cubic spline through the displacements at the edited
keyframes (and zero at anchor frames). Rotations are displaced in the tangent space,
q'(t) = exp(d(t)) * q(g(t)) with d_k = log(q_edit q(g(t_k))^-1), so an edited pose is met
exactly and the spline only adds a low-frequency curve: the original's detail relative to its
smooth trend, log(trend^-1 q), is kept (the trend is turned by the same exp(d)).

The root is special: a heading change ("turn") at a keyframe turns the body about Z *and* the
direction of travel after it (the root path is rebuilt from its rotated velocities), then a
translation spline moves it exactly through any edited root position.
"""
from dataclasses import dataclass, field

import numpy as np

from . import quat
from .motion import Motion, heading, rest_forward


@dataclass
class KeyEdit:
    """The artist's pose at one keyframe (frame index counted from the motion's first frame,
    in output time when a time warp is used). Only what is given is changed."""
    frame: int
    rotations: dict = field(default_factory=dict)  # segment index or name -> wxyz rel. to rest
    root_translation: object = None                  # (3,) world position of the root joint
    turn: float = 0.0                                # extra heading about Z, radians


def clamped_spline(knots, values, times):
    """C2 cubic spline through (knots, values) with zero slope at both end knots, constant
    outside them. knots (m,), values (m, D), times (T,) -> (T, D)."""
    x = np.asarray(knots, dtype=float)
    t = np.asarray(times, dtype=float)
    if len(x) == 0:
        return np.zeros((len(t), max(1, np.asarray(values).shape[-1] if np.ndim(values) > 1 else 1)))
    y = np.asarray(values, dtype=float).reshape(len(x), -1)
    if len(x) == 1:
        return np.repeat(y, len(t), axis=0)
    order = np.argsort(x)
    x, y = x[order], y[order]
    if np.any(np.diff(x) <= 0):
        raise ValueError(f"two keyframes/anchors at the same frame: {x.tolist()}")
    h = np.diff(x)
    m = len(x)
    # second derivatives M from the clamped end conditions (first derivative 0 at both ends)
    a = np.zeros((m, m))
    rhs = np.zeros((m, y.shape[1]))
    a[0, 0], a[0, 1] = 2 * h[0], h[0]
    rhs[0] = 6 * ((y[1] - y[0]) / h[0])
    a[-1, -2], a[-1, -1] = h[-1], 2 * h[-1]
    rhs[-1] = 6 * (0 - (y[-1] - y[-2]) / h[-1])
    for i in range(1, m - 1):
        a[i, i - 1], a[i, i], a[i, i + 1] = h[i - 1], 2 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1])
    mm = np.linalg.solve(a, rhs)
    tc = np.clip(t, x[0], x[-1])
    i = np.clip(np.searchsorted(x, tc, side="right") - 1, 0, m - 2)
    hi = h[i][:, None]
    u = (x[i + 1][:, None] - tc[:, None])
    v = (tc[:, None] - x[i][:, None])
    return (mm[i] * u ** 3 / (6 * hi) + mm[i + 1] * v ** 3 / (6 * hi)
            + (y[i] / hi - mm[i] * hi / 6) * u + (y[i + 1] / hi - mm[i + 1] * hi / 6) * v)


def time_warp(pairs, n_source):
    """g: output frame -> source time, monotone cubic (Fritsch-Carlson) through (out, src)
    pairs, slope 1 beyond them. Returns source times for every output frame."""
    pairs = sorted((float(o), float(s)) for o, s in pairs)
    if not pairs:
        return np.arange(n_source, dtype=float)
    xo = np.array([p[0] for p in pairs])
    xs = np.array([p[1] for p in pairs])
    if np.any(np.diff(xo) <= 0) or np.any(np.diff(xs) <= 0):
        raise ValueError(f"time warp pairs must increase in both output and source frame: {pairs}")
    if xs[0] < 0 or xs[-1] > n_source - 1:
        raise ValueError(f"time warp source frames {xs[0]:g}..{xs[-1]:g} outside the motion (0..{n_source - 1})")
    n_out = int(round(xo[-1] + (n_source - 1 - xs[-1]))) + 1
    t = np.arange(n_out, dtype=float)
    g = t - xo[0] + xs[0]
    after = t > xo[-1]
    g[after] = t[after] - xo[-1] + xs[-1]
    if len(xo) >= 2:
        d = np.diff(xs) / np.diff(xo)
        slope = np.empty(len(xo))
        slope[0], slope[-1] = 1.0, 1.0
        for k in range(1, len(xo) - 1):
            slope[k] = 0.0 if d[k - 1] * d[k] <= 0 else 2.0 / (1.0 / d[k - 1] + 1.0 / d[k])
        # Fritsch-Carlson limiter keeps g monotone
        for k in range(len(d)):
            for j in (k, k + 1):
                if slope[j] > 3 * d[k]:
                    slope[j] = 3 * d[k]
        inside = (t >= xo[0]) & (t <= xo[-1])
        ti = t[inside]
        k = np.clip(np.searchsorted(xo, ti, side="right") - 1, 0, len(xo) - 2)
        hk = xo[k + 1] - xo[k]
        s = (ti - xo[k]) / hk
        h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
        h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        g[inside] = h00 * xs[k] + h10 * hk * slope[k] + h01 * xs[k + 1] + h11 * hk * slope[k + 1]
    return np.clip(g, 0.0, n_source - 1)


def _segment_index(skeleton, key):
    if isinstance(key, (int, np.integer)):
        if not 0 <= key < len(skeleton):
            raise ValueError(f"segment index {key} out of range (0..{len(skeleton) - 1})")
        return int(key)
    return skeleton.index(key)


def warp(motion, edits=(), anchors=(), time_pairs=(), path_aware=True):
    """Warp `motion` through the keyframe `edits` (KeyEdit list).

    anchors: frames where the displacement is zero (the original is kept there); without
    anchors the displacement of a single edit is constant, of several a smooth curve through
    them, held constant beyond the outer ones. time_pairs: (output frame, source frame) pairs
    of the time warp g. Returns a new Motion; `motion` is not changed."""
    skel = motion.skeleton
    g = time_warp(time_pairs, motion.n_frames)
    base = motion.sample(g)
    f = base.n_frames
    for e in edits:
        if not 0 <= e.frame < f:
            raise ValueError(f"keyframe {e.frame} outside the motion (0..{f - 1})")
    frames = np.arange(f, dtype=float)
    key_frames = [int(e.frame) for e in edits]
    if len(set(key_frames)) != len(key_frames):
        raise ValueError(f"two edits at the same keyframe: {sorted(key_frames)}")
    anchors = [int(a) for a in anchors if int(a) not in key_frames]
    knots = np.array(key_frames + anchors, dtype=float)
    forward = rest_forward(skel)

    world_root = base.world_root_rotation()
    out_root_world = world_root.copy()

    # heading displacement (about world Z): explicit turns, or implied by an edited root rotation
    turns = []
    targets = {}
    for e in edits:
        rots = {_segment_index(skel, k): quat.normalize(np.asarray(v, dtype=float)) for k, v in e.rotations.items()}
        targets[e.frame] = rots
        turn = float(e.turn)
        if 0 in rots:
            target_world = quat.mul(skel.rest_rotations[0], rots[0])
            f_root = quat.rotate(quat.conj(skel.rest_rotations[0]), forward)
            dyaw = quat.yaw(target_world, f_root) - quat.yaw(world_root[e.frame], f_root)
            turn = float(np.angle(np.exp(1j * dyaw)))
        turns.append(turn)
    yaw_d = clamped_spline(knots, np.array(turns + [0.0] * len(anchors)).reshape(-1, 1), frames)[:, 0]
    twist = quat.about_z(yaw_d)
    out_root_world = quat.mul(twist, world_root)

    # rotational displacements in the tangent space (segment 0 relative to the turned root)
    out_rot = base.rotations.copy()
    edited = sorted({k for rots in targets.values() for k in rots})
    if edited:
        values = np.zeros((len(knots), len(edited), 3))
        for i, e in enumerate(edits):
            for j, k in enumerate(edited):
                if k not in targets[e.frame]:
                    continue
                goal = targets[e.frame][k]
                if k == 0:
                    goal_world = quat.mul(skel.rest_rotations[0], goal)
                    values[i, j] = quat.log(quat.mul(goal_world, quat.conj(out_root_world[e.frame])))
                else:
                    values[i, j] = quat.log(quat.mul(goal, quat.conj(base.rotations[e.frame, k])))
        d = clamped_spline(knots, values.reshape(len(knots), -1), frames).reshape(f, len(edited), 3)
        for j, k in enumerate(edited):
            if k == 0:
                out_root_world = quat.mul(quat.exp(d[:, j]), out_root_world)
            else:
                out_rot[:, k] = quat.mul(quat.exp(d[:, j]), base.rotations[:, k])
    out_rot[:, 0] = quat.mul(quat.conj(skel.rest_rotations[0]), out_root_world)

    # root path: turned with the heading, pivoting at the first edit, then moved through edits
    root = base.root_translation.copy()
    if path_aware and np.any(np.abs(yaw_d) > 1e-12) and edits:
        pivot = int(min(key_frames))
        step = np.diff(base.root_translation, axis=0)
        mid_twist = quat.about_z(0.5 * (yaw_d[1:] + yaw_d[:-1]))
        step = quat.rotate(mid_twist, step)
        root = np.empty_like(root)
        root[pivot] = base.root_translation[pivot]
        for t in range(pivot + 1, f):
            root[t] = root[t - 1] + step[t - 1]
        for t in range(pivot - 1, -1, -1):
            root[t] = root[t + 1] - step[t]
    if len(knots):
        values = np.zeros((len(knots), 3))
        for i, e in enumerate(edits):
            if e.root_translation is not None:
                values[i] = np.asarray(e.root_translation, dtype=float) - root[e.frame]
        root = root + clamped_spline(knots, values, frames)
    out = base.copy(root_translation=root, rotations=out_rot)
    out.meta["warp"] = {"edits": key_frames, "anchors": anchors, "time_pairs": [list(p) for p in time_pairs]}
    return out


def motion_from_keyframes(skeleton, keyframes, fps=30.0):
    """An untracked action made from keyframes (e.g. a fall): keyframes is a list of
    (frame, rotations (n, 4), root_translation (3,)); rotations are splined in the tangent space
    of the first keyframe, the root by a cubic spline. Frames run from the first key to the last."""
    keyframes = sorted(keyframes, key=lambda k: k[0])
    if len(keyframes) < 2:
        raise ValueError("a keyframed motion needs at least two keyframes")
    f0 = int(keyframes[0][0])
    frames = np.arange(f0, int(keyframes[-1][0]) + 1, dtype=float)
    knots = [float(k[0]) for k in keyframes]
    ref = quat.normalize(np.asarray(keyframes[0][1], dtype=float))
    rots = quat.make_continuous(np.array([quat.normalize(np.asarray(k[1], dtype=float)) for k in keyframes]), 0)
    logs = quat.log(quat.mul(quat.conj(ref)[None], rots))
    d = clamped_spline(knots, logs.reshape(len(knots), -1), frames).reshape(len(frames), len(skeleton), 3)
    rotations = quat.mul(ref[None], quat.exp(d))
    root = clamped_spline(knots, np.array([np.asarray(k[2], dtype=float) for k in keyframes]), frames)
    return Motion(skeleton, root, rotations, fps=fps, frame_start=f0, meta={"keyframed": knots})


def align_to(motion, frame, root_translation, yaw):
    """Rigidly move `motion` (turn about Z and translate) so that at `frame` its root is at
    `root_translation` (XY; Z kept) with heading `yaw` (radians)."""
    skel = motion.skeleton
    h = heading(motion)[frame]
    turn = quat.about_z(yaw - h)
    world = quat.mul(turn[None], motion.world_root_rotation())
    rot = motion.rotations.copy()
    rot[:, 0] = quat.mul(quat.conj(skel.rest_rotations[0]), world)
    pivot = motion.root_translation[frame]
    root = quat.rotate(turn[None], motion.root_translation - pivot) + pivot
    root[:, :2] += np.asarray(root_translation, dtype=float)[:2] - pivot[:2]
    return motion.copy(root_translation=root, rotations=rot)


def transition(first, second, at, blend=10, second_start=0):
    """first[:at+1] followed by second[second_start+1:], the second placed where the first is
    at frame `at` (position and heading). Over `blend` frames the second is warped by a
    displacement that starts as the whole difference to the first (which carries on playing
    past `at`) and fades to zero with a smoothstep, so pose and velocity join without a pop.
    This is how a keyframed motion (the monster falling) joins a tracked one."""
    if len(first.skeleton) != len(second.skeleton):
        raise ValueError("transition between motions of different skeletons")
    if not 0 <= at < first.n_frames:
        raise ValueError(f"transition frame {at} outside the first motion (0..{first.n_frames - 1})")
    if not 0 <= second_start < second.n_frames - 1:
        raise ValueError(f"second_start {second_start} outside the second motion")
    b = second.copy(root_translation=second.root_translation[second_start:],
                    rotations=second.rotations[second_start:])
    b = align_to(b, 0, first.root_translation[at], heading(first)[at])
    # the first motion as it would carry on (held at its end)
    idx = np.minimum(at + np.arange(b.n_frames), first.n_frames - 1)
    cont_rot = first.rotations[idx]
    cont_root = first.root_translation[idx]
    # b at frame 0 sits at first[at]; continue its root from there
    blend = max(1, int(blend))
    u = np.clip(np.arange(b.n_frames) / blend, 0.0, 1.0)
    w = 1.0 - (3 * u ** 2 - 2 * u ** 3)          # 1 at the join, 0 after `blend` frames
    d = quat.log(quat.mul(cont_rot, quat.conj(b.rotations)))
    rot = quat.mul(quat.exp(w[:, None, None] * d), b.rotations)
    root = w[:, None] * cont_root + (1 - w[:, None]) * b.root_translation
    root = np.concatenate([first.root_translation[:at + 1], root[1:]])
    rot = np.concatenate([first.rotations[:at + 1], rot[1:]])
    out = first.copy(root_translation=root, rotations=rot)
    out.meta["transition"] = {"at": at, "blend": blend, "second_start": second_start}
    return out
