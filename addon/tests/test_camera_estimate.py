"""The camera estimate (core/camera_estimate.py) on a hand-made scene: a rigid stick figure
standing at several places on a floor, seen by a tilted camera. `lift` here is OpenCV's PnP of
the known figure (the add-on passes its align_2d path instead)."""
import math

import numpy as np
import pytest

from reenact.core import camera_estimate as CE

cv2 = pytest.importorskip("cv2")

FIGURE = {  # metres, z up, feet on z = 0
    "left_ankle": (0.1, 0.0, 0.08), "right_ankle": (-0.1, 0.05, 0.08), "left_toe": (0.12, -0.15, 0.02),
    "right_toe": (-0.12, -0.1, 0.02), "left_knee": (0.1, 0.0, 0.5), "right_knee": (-0.1, 0.02, 0.5),
    "left_hip": (0.1, 0.0, 0.92), "right_hip": (-0.1, 0.0, 0.92), "left_shoulder": (0.19, 0.0, 1.42),
    "right_shoulder": (-0.19, 0.0, 1.42), "neck": (0.0, 0.0, 1.5), "head": (0.0, -0.02, 1.62),
    "left_elbow": (0.3, -0.1, 1.15), "right_elbow": (-0.3, 0.1, 1.15), "left_wrist": (0.32, -0.25, 0.95),
    "right_wrist": (-0.35, 0.2, 0.95),
}
NAMES = list(FIGURE)
W, H = 640, 480


def _camera(height, tilt_deg):
    """A camera at (0, -6, height) looking along +Y, tilted down by tilt_deg."""
    t = math.radians(tilt_deg)
    fwd = np.array([0.0, math.cos(t), -math.sin(t)])
    x = np.array([1.0, 0.0, 0.0])
    y = np.cross(fwd, x)
    R = np.stack([x, y, fwd])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ np.array([0.0, -6.0, height])
    return T


def _scene(f, cam, places, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    figures, markers = [], []
    for (px, py, yaw) in places:
        c, s = math.cos(yaw), math.sin(yaw)
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        P = np.array([FIGURE[j] for j in NAMES]) @ Rz.T + [px, py, 0.0]
        pc = P @ cam[:3, :3].T + cam[:3, 3]
        uv = f * pc[:, :2] / pc[:, 2:] + [W / 2 - 0.5, H / 2 - 0.5]
        uv += rng.normal(0, noise, uv.shape)
        figures.append(P)
        markers.append({j: uv[i] for i, j in enumerate(NAMES)})
    return figures, markers


def _pnp_lift(markers):
    body = np.array([FIGURE[j] for j in NAMES])

    def lift(f, k, cam0):
        Kmat = np.array([[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1.0]])
        uv = np.array([markers[k][j] for j in NAMES])
        ok, rvec, tvec = cv2.solvePnP(body, uv, Kmat, None, flags=cv2.SOLVEPNP_SQPNP)
        Rb, _ = cv2.Rodrigues(rvec)
        pc = body @ Rb.T + tvec.ravel()
        proj = f * pc[:, :2] / pc[:, 2:] + [W / 2 - 0.5, H / 2 - 0.5]
        rms = float(np.sqrt(((proj - uv) ** 2).sum(1).mean()))
        world = (pc - cam0[:3, 3]) @ cam0[:3, :3]          # camera -> the current world guess
        return {j: world[i] for i, j in enumerate(NAMES)}, rms
    return lift


@pytest.mark.parametrize("noise", [0.0, 1.0])
def test_focal_height_and_tilt_of_a_figure_walking_about(noise):
    f, cam = 700.0, _camera(1.6, 12.0)
    places = [(-1.5, 0.0, 0.3), (0.5, 2.5, -0.8), (1.2, -1.0, 1.9), (-0.4, 4.0, 2.8), (0.0, 1.0, 0.0)]
    _, markers = _scene(f, cam, places, noise)
    est = CE.estimate_camera(markers, (W, H), _pnp_lift(markers), foot_height_m=0.02)
    assert abs(est["focal_px"] - f) / f < 0.1
    assert abs(est["height_m"] - 1.6) < 0.1
    assert abs(est["tilt_deg"] - (-12.0)) < 2.0
    assert abs(est["roll_deg"]) < 2.0
    assert est["floor_residual_m"] < 0.05


def test_the_score_tells_focal_lengths_apart():
    f, cam = 700.0, _camera(1.6, 12.0)
    places = [(-1.5, 0.0, 0.3), (0.5, 2.5, -0.8), (1.2, -1.0, 1.9), (-0.4, 4.0, 2.8)]
    _, markers = _scene(f, cam, places)
    scores = {round(s[0]): s[1] for s in CE.estimate_camera(markers, (W, H), _pnp_lift(markers))["scores"]}
    near = min(scores, key=lambda g: abs(g - f))
    far = min(scores, key=lambda g: abs(g - 2 * f))
    assert scores[far] > 10 * scores[near]


def test_world_on_floor_puts_the_floor_at_zero():
    n = np.array([0.0, -math.cos(0.2), math.sin(0.2)])   # up, in camera coordinates
    cam = CE.world_on_floor(n, -1.5)
    p = np.array([0.3, 0.0, 4.0])
    p = p - (p @ n + 1.5) * n                             # a point on the floor n.x = -1.5
    world = np.linalg.inv(cam) @ np.append(p, 1.0)
    assert abs(world[2]) < 1e-9
    assert np.isclose(np.linalg.inv(cam)[2, 3], 1.5)      # the camera 1.5 m above it


# -- projected mocap through the product's lift (trackjob.align), as bench/camera_estimate_bench.py

JUDGING_CASE = ("bandai_dataset-1_kick_normal_001", 1)  # (motion, camera index of the bench)


def test_focal_and_tilt_of_projected_mocap_through_the_product_lift(shared_data):
    """A judging case of the bench: focal within 15 %, tilt within 3 deg. NOT a before/after
    test: the old method (commit 0b520da) also passes this case (bench/results/
    camera_estimate_old_kick.json), and the new one fails most other cases. Run time: 20 focals x 4 keyframes warm aligns plus six starts at the
    first focal of each round; an align_2d takes 0.2-0.6 s on the loaded 2-core machine, so the
    estimate needs about 32 x 4 x 0.6 = 77 s at worst; 240 s leaves room for load, the old
    method's 6 x 20 x 4 starts (about 290 s) would not fit."""
    import time
    from bench import camera_estimate_bench as B
    from reenact.core import trackjob as TJ
    name, ci = JUDGING_CASE
    motion = next(m for _, m in B.mocap_cases([name]))
    c = B.mocap_case(motion, ci)
    t = time.time()
    est, _ = B.estimate("new", c["markers"], c["frames"], c["desc"], (B.W, B.H), None)
    seconds = time.time() - t
    assert abs(est["focal_px"] - c["focal_px"]) / c["focal_px"] < 0.15
    assert abs(est["tilt_deg"] - c["tilt_deg"]) < 3.0
    assert est["lifts"] == (13 + 7) * len(c["frames"])
    assert seconds < 240.0
    assert TJ.CAMERA_ESTIMATE_SETTINGS["up_sigma_deg"]
