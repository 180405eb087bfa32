"""The camera of footage whose camera nobody wrote down: focal length, height above the floor,
tilt and roll, from the 2D joint markers of a few keyframes (numpy only, no bpy).

Method: a 1-D search over the focal length (18-100 mm equivalent lenses). For each focal f the
caller's `lift` aligns the robot model to each keyframe's markers (the Clip Editor's align_2d path:
bone lengths fixed), which places the model in 3D in front of the camera. The focals are swept by
continuation: the first is aligned from the lift's own starts (six turns about the vertical), every
other from its neighbour's solution, so the score is a smooth curve instead of one local minimum
per focal. Each focal is scored by
  - the markers' reprojection error (px), against the marker noise,
  - the feet-on-floor residual: the lowest foot point of every keyframe must lie on one plane
    (metres, against 3 cm), and
  - the angle between that plane's normal and the bodies' mean up axis (up_sigma_deg): a wrong
    focal stretches depth, which keeps the feet on a plane but turns it against the bodies,
and the best focal gives the floor plane in the first keyframe camera's frame: the world is
built on it (z up, the floor at z = 0, the origin under the camera, x along the camera's x).
Later rounds align in the world found so far (the alignment's prior toward an upright start then
agrees with the floor); the last one is finer, around the best focal.

One view cannot tell scale: the model's height is the caller's (an assumed or measured actor
height); a larger actor would give the same fit with everything farther away.
"""
import math

import numpy as np

UP_FROM = ("left_hip", "right_hip")
UP_TO = ("left_shoulder", "right_shoulder")
FEET = ("left_ankle", "right_ankle", "left_toe", "right_toe")


def level_camera(height=1.2):
    """cam_from_world (4x4, OpenCV axes) of a level camera at (0, 0, height) looking along +Y."""
    R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ np.array([0.0, 0.0, height])
    return T


def focal_grid(width, lens_mm=(16.0, 100.0), steps=25):
    """Focal lengths in pixels for lenses lens_mm[0]..lens_mm[1] on a 36 mm sensor, log-spaced."""
    lo, hi = (l / 36.0 * width for l in lens_mm)
    return list(np.exp(np.linspace(math.log(lo), math.log(hi), steps)))


def _to(T, P):
    P = np.asarray(P, float)
    return P @ T[:3, :3].T + T[:3, 3]


def floor_fit(up_vectors, feet_points):
    """(normal, offset, residual): the plane n.x = d through the feet points with n the mean up
    (refined by the feet's own plane when they spread over more than half a metre)."""
    U = np.asarray(up_vectors, float)
    F = np.asarray(feet_points, float)
    n = U.mean(0)
    n /= np.linalg.norm(n)
    if len(F) >= 3:
        c = F - F.mean(0)
        spread = c - np.outer(c @ n, n)
        if np.sqrt((spread ** 2).sum(1)).max() > 0.5:
            _, _, Vt = np.linalg.svd(c)
            m = Vt[2] * np.sign(Vt[2] @ n)
            if m @ n > math.cos(math.radians(20)):  # the feet's plane, unless it disagrees wildly
                n = m
    d = F @ n
    return n, float(d.mean()), float(np.sqrt(((d - d.mean()) ** 2).mean()))


def world_on_floor(n, d):
    """cam_from_world of a camera whose frame sees the floor as n.x = d (n up, camera coords):
    the world has z = n, the floor at z = 0, the camera above the origin."""
    z = np.asarray(n, float) / np.linalg.norm(n)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    world_from_cam = np.eye(4)
    world_from_cam[:3, :3] = np.stack([x, y, z])   # rows: world axes in camera coordinates
    world_from_cam[:3, 3] = [0.0, 0.0, -d]         # camera height above the floor
    return np.linalg.inv(world_from_cam)


def _score_focal(cam, joints_per_key, rms, marker_sigma_px, floor_sigma_m, up_sigma_deg):
    """Score of one focal from its aligned keyframes (joints in the world `cam` sees)."""
    up, feet = [], []
    for joints in joints_per_key:
        c = {j: _to(cam, p) for j, p in joints.items()}  # into the first keyframe camera's frame
        a = np.mean([c[j] for j in UP_FROM], axis=0)
        b = np.mean([c[j] for j in UP_TO], axis=0)
        up.append((b - a) / np.linalg.norm(b - a))
        feet.append(np.array([c[j] for j in FEET if j in c]))
    U = np.array(up)
    n0 = U.mean(0)
    n0 /= np.linalg.norm(n0)
    lowest = np.array([fk[np.argmin(fk @ n0)] for fk in feet])
    n, d, resid = floor_fit(U, lowest)
    r = float(np.sqrt(np.mean(np.square(rms))))
    # the trunks' mean axis against the floor's normal: people stand upright on average. A wrong
    # focal stretches depth, which keeps the feet on a plane but turns that plane against the
    # bodies' axis (planes and directions transform differently), so this is what tells focals apart
    # (the feet's own plane even where floor_fit falls back on the bodies' axis: that fallback is
    # the disagreement to score)
    lean = 0.0
    c = lowest - lowest.mean(0)
    if len(c) >= 3 and np.sqrt(((c - np.outer(c @ n0, n0)) ** 2).sum(1)).max() > 0.5:
        m = np.linalg.svd(c)[2][2]
        lean = float(np.degrees(np.arccos(min(1.0, abs(float(m @ n0))))))
    score = (r / marker_sigma_px) ** 2 + (resid / floor_sigma_m) ** 2
    if up_sigma_deg:
        score += (lean / up_sigma_deg) ** 2
    return dict(score=float(score), rms=r, resid=resid, lean=lean, n=n, d=d)


def _height_penalty(height, prior):
    """Zero inside prior = (low, high) metres, quadratic in log2 distance outside it."""
    if not prior or height <= 0:
        return 0.0 if prior is None or height > 0 else 100.0
    lo, hi = prior
    x = math.log2(lo / height) if height < lo else math.log2(height / hi) if height > hi else 0.0
    return x * x


def estimate_camera(markers, size, lift, relative=None, focals=None, marker_sigma_px=2.5,
                    floor_sigma_m=0.03, rounds=2, start=None, foot_height_m=0.0,
                    up_sigma_deg=None, height_prior_m=None, fine_steps=7):
    """markers: per keyframe {joint: (x, y)} pixels. size: (W, H), the principal point at the
    centre. lift(f, k, cam_from_world, warm) -> ({joint: world xyz}, rms_px, state): the model
    aligned to keyframe k's markers seen by a camera with focal f and that pose (for a moving
    camera, the first keyframe's; relative[k] = cam_k_from_cam_0 carries it to keyframe k).
    warm is None (a cold start: the lift tries its own starts) or (f_prev, state) from the
    neighbouring focal, which the lift continues from (continuation along the focal grid: the
    neighbouring focal's solution is almost this focal's, so the score varies smoothly instead
    of jumping between local minima). A 3-argument lift(f, k, cam) -> (joints, rms) is called
    cold at every focal.
    up_sigma_deg: weight of the keyframes' trunk axes against the floor normal (None: off).
    height_prior_m: (low, high) camera heights that cost nothing; outside, a weak log penalty.
    Returns a dict: focal_px, cam_from_world (the first keyframe's), height_m, floor_residual_m,
    reprojection_px, tilt_deg, roll_deg, scores [[f, score, rms_px, floor_m]], rounds.
    foot_height_m: how far the model's lowest foot joint stands above the floor at rest (the
    floor is below the joints)."""
    import inspect
    K = len(markers)
    if K < 1:
        raise ValueError("camera estimate: no keyframe with markers")
    try:
        warm_lift = len(inspect.signature(lift).parameters) >= 4
    except (TypeError, ValueError):
        warm_lift = False
    focals = sorted(focals or focal_grid(size[0], lens_mm=(18.0, 100.0), steps=13))
    cam = np.asarray(start if start is not None else level_camera(), float)
    best, all_scores, lifts = None, [], 0

    def sweep(grid, i0, cam):
        """Score every focal of grid, cold at grid[i0], then outward warm from the neighbour."""
        nonlocal lifts
        out = [None] * len(grid)
        states = [None] * len(grid)
        order = [(i0, None)] + [(i, i - 1) for i in range(i0 + 1, len(grid))] + \
                [(i, i + 1) for i in range(i0 - 1, -1, -1)]
        for i, j in order:
            f = grid[i]
            joints, rms, st = [], [], []
            for k in range(K):
                if warm_lift:
                    warm = None if j is None else (grid[j], states[j][k])
                    p, e, s_ = lift(f, k, cam, warm)
                else:
                    p, e = lift(f, k, cam)
                    s_ = None
                lifts += 1
                joints.append(p)
                rms.append(e)
                st.append(s_)
            states[i] = st
            sc = _score_focal(cam, joints, rms, marker_sigma_px, floor_sigma_m, up_sigma_deg)
            sc["score"] += _height_penalty(-(sc["d"] - foot_height_m), height_prior_m)
            sc["f"] = float(f)
            out[i] = sc
        return out

    grid = list(focals)
    for rnd in range(rounds):
        if rnd and rnd < rounds - 1:
            # middle rounds: the whole grid again, aligned in the world found so far (the
            # alignment's prior toward its upright start otherwise pulls the tilt toward level)
            grid, i0 = list(focals), int(np.argmin([abs(math.log(g / best["focal_px"])) for g in focals]))
        elif rnd:
            # the last round: finer, between the neighbours of the best focal so far, aligned in
            # the world found so far (the alignment's upright start then agrees with the floor)
            step = math.log(focals[1] / focals[0]) if len(focals) > 1 else 0.1
            f0 = best["focal_px"]
            grid = list(np.exp(np.linspace(math.log(f0) - step, math.log(f0) + step, fine_steps)))
            i0 = fine_steps // 2
        else:
            i0 = len(grid) // 2
        scores = sweep(grid, i0, cam)
        i = int(np.argmin([s["score"] for s in scores]))
        s = scores[i]
        d = s["d"] - foot_height_m
        cam = world_on_floor(s["n"], d)
        all_scores += [[x["f"], x["score"], x["rms"], x["resid"]] for x in scores]
        best = dict(focal_px=s["f"], cam_from_world=cam, height_m=-d, floor_residual_m=s["resid"],
                    reprojection_px=s["rms"], lean_deg=s["lean"], scores=list(all_scores),
                    rounds=rnd + 1)
    best["lifts"] = lifts
    R = best["cam_from_world"][:3, :3]
    forward = R[2]  # the optical axis in world coordinates
    best["tilt_deg"] = float(math.degrees(math.asin(max(-1.0, min(1.0, forward[2])))))
    best["roll_deg"] = float(math.degrees(math.atan2(R[0, 2], -R[1, 2])))
    return best
