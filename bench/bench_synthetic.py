"""`./reenact bench synthetic` and `./reenact bench speed` (issue 5).

A real mocap clip (BVH) is moved onto the robot model's standard human (core/skeleton_map.py),
Blender renders the MakeHuman mesh skinned to that skeleton (bench/synthetic/film.py), and the
tracker gets the true pose at the keyframes only. Every frame is scored against the truth, beside
interpolating the same keyframes (no image used). Renders are cached by their inputs under
bench/cache/synthetic/ (git-ignored).
"""
import hashlib
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

from cli.common import BLENDER, ROOT, ReenactError, blender_env, log
from reenact.core import shot as shotfmt, trackjob as TJ

CACHE = os.path.join(ROOT, "bench", "cache", "synthetic")
FILM_SCRIPT = os.path.join(ROOT, "bench", "synthetic", "film.py")
SCORED_EDGES = [("left_hip", "left_knee"), ("left_knee", "left_ankle"), ("right_hip", "right_knee"),
                ("right_knee", "right_ankle"), ("left_shoulder", "left_elbow"),
                ("left_elbow", "left_wrist"), ("right_shoulder", "right_elbow"),
                ("right_elbow", "right_wrist"), ("left_hip", "right_hip"),
                ("left_shoulder", "right_shoulder"), ("neck", "head"),
                ("left_shoulder", "neck"), ("right_shoulder", "neck")]


# --- arguments ---------------------------------------------------------------------------------
def add_synthetic_arguments(p):
    p.add_argument("--bvh", required=True, help="motion capture file (e.g. ../shared/data/mocap/*.bvh)")
    p.add_argument("--mapping", help="joint mapping file (robot_joint = BvhJoint[:end]); default: by names")
    p.add_argument("--frames", default="0:120", help="A:B frame range after resampling (default 0:120)")
    p.add_argument("--fps", type=float, default=None, help="film frame rate (default: the BVH's, at most 30)")
    p.add_argument("--keyframe-every", type=int, default=None,
                   help="a keyframe each K frames (0: the first frame only); default 37 (artist: not a "
                        "multiple of a gait cycle), 30 with --oracle")
    p.add_argument("--camera", default="60,10,auto",
                   help="AZ,EL,DIST: azimuth (deg, 0 = in front of the actor), elevation (deg), "
                        "distance (m or 'auto' to frame the whole motion); default 60,10,auto")
    p.add_argument("--follow", choices=("auto", "on", "off"), default="auto",
                   help="camera travels with the actor (a tracking shot: the same AZ,EL,DIST from the "
                        "smoothed path); auto = on when the pelvis travels more than 1 m")
    p.add_argument("--lens", type=float, default=35.0, help="focal length in mm (36 mm sensor); default 35")
    p.add_argument("--resolution", default="640x480", help="WxH (default 640x480)")
    p.add_argument("--look", choices=("clean", "film"), default="clean",
                   help="film: grey, grain, flicker, slight blur (an old movie)")
    p.add_argument("--seed", type=int, default=0, help="seed of the film look's grain and flicker")
    p.add_argument("--samples", type=int, default=4, help="Cycles samples per pixel (default 4)")
    p.add_argument("--conditions", choices=("artist", "oracle"), default="artist",
                   help="artist (default): keyframes aligned from noisy 2D joint markers, the model an "
                        "assumed-height standard human, the camera estimated from the markers, a "
                        "cluttered backdrop and motion blur; oracle: the true camera, skeleton and "
                        "keyframe poses, a plain backdrop (the benchmark before issue 15)")
    p.add_argument("--oracle", dest="conditions", action="store_const", const="oracle",
                   help="the same as --conditions oracle")
    p.add_argument("--marker-noise", type=float, default=2.5,
                   help="artist: Gaussian noise (px, sigma) of the 2D joint markers; default 2.5")
    p.add_argument("--marker-seed", type=int, default=0, help="artist: seed of the marker noise")
    p.add_argument("--actor-height", type=float, default=1.70,
                   help="artist: the height (m) assumed for the actor's model (one view cannot tell "
                        "scale); default 1.70")
    p.add_argument("--backdrop", choices=("plain", "cluttered"), default=None,
                   help="plain: textured floor and wall; cluttered: a brick wall and boxes before it "
                        "(default: cluttered for artist, plain for oracle)")
    p.add_argument("--motion-blur", type=float, default=None,
                   help="Cycles shutter in frames, 0 = off (default: 0.5 for artist, 0 for oracle)")
    p.add_argument("--sweep-keyframes", default=None,
                   help="K1,K2,...: one run per keyframe spacing on the same film, a row each in --json "
                        "(e.g. 15,22,30,37,45,60)")
    p.add_argument("--sweep-settings", metavar="JSON_LIST",
                   help='tuning: a JSON list of tracker settings objects, one full-mode run each on the same '
                        'film (over --settings), a row each in --json, e.g. \'[{"depth_prior_weight": 0}, '
                        '{"depth_prior_weight": 1}]\'')
    p.add_argument("--sweep-camera", action="store_true",
                   help="one run per camera cell (--sweep-distances x --sweep-azimuths, elevation "
                        "from --camera), a row each in --json")
    p.add_argument("--sweep-distances", default="2.5,5,8", help="metres (default 2.5,5,8)")
    p.add_argument("--sweep-azimuths", default="0,45,90", help="degrees (default 0,45,90)")
    p.add_argument("--json", required=True, dest="json_out", help="write the figures here")
    p.add_argument("--plot", help="write a PNG plot: error over time + overlay strip")
    p.add_argument("--no-tracker", action="store_true", help="render and score the baseline only")
    p.add_argument("--settings", default="{}",
                   help='tracker settings as JSON, e.g. \'{"interval_start": "interpolate"}\' '
                        "(keys: reenact._native.default_track_settings())")


def add_speed_arguments(p):
    p.add_argument("--bvh", default=os.path.join(ROOT, "..", "shared", "data", "mocap",
                                                 "bandai_dataset-1_walk_normal_001.bvh"))
    p.add_argument("--frames", default="0:120", help="A:B (default 0:120, the synthetic default: shares its render)")
    p.add_argument("--sizes", default="320x240,640x480,960x720")
    p.add_argument("--points", default="250,500,1000,2000", help="sample-point counts to try")
    p.add_argument("--json", dest="json_out", help="write the figures here")


def _parse_frames(text):
    try:
        a, b = text.split(":")
        a, b = int(a), int(b)
    except ValueError:
        raise ReenactError(f"--frames {text!r}: expected A:B, e.g. 0:120") from None
    if a < 0 or b <= a:
        raise ReenactError(f"--frames {text!r}: need 0 <= A < B")
    return a, b


def _parse_resolution(text):
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise ReenactError(f"--resolution {text!r}: expected WxH, e.g. 640x480") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ReenactError(f"--resolution {text!r}: out of range")
    return w, h


def _parse_camera(text):
    parts = text.split(",")
    if len(parts) != 3:
        raise ReenactError(f"--camera {text!r}: expected AZ,EL,DIST (DIST may be 'auto')")
    try:
        az, el = float(parts[0]), float(parts[1])
        dist = None if parts[2].strip().lower() == "auto" else float(parts[2])
    except ValueError:
        raise ReenactError(f"--camera {text!r}: expected numbers, e.g. 60,10,5") from None
    if dist is not None and dist <= 0.5:
        raise ReenactError(f"--camera {text!r}: distance must exceed 0.5 m")
    return az, el, dist


# --- motion and camera ---------------------------------------------------------------------------
def prepare_motion(bvh_path, mapping_path, fps, frames):
    """Mocap -> robot model poses. Returns a dict of arrays for the clip's frames."""
    from reenact.core import bvh as B
    from reenact.core import skeleton_map as SM
    if not os.path.isfile(bvh_path):
        raise ReenactError(f"{bvh_path}: no such file")
    try:
        b = B.load(bvh_path)
        mapping = SM.load_mapping(mapping_path) if mapping_path else None
        if fps is None:
            fps = min(b.fps, 30.0)
        if abs(fps - b.fps) > 1e-3:
            b = b.resample(fps)
        a, e = frames
        if a >= b.n_frames:
            raise ReenactError(f"{bvh_path}: --frames {a}:{e} starts after the clip's "
                               f"{b.n_frames} frames at {fps:g} fps")
        e = min(e, b.n_frames)
        sk = SM.MappedSkeleton(b, mapping)
    except ValueError as exc:  # BvhError and mapping errors carry file:line
        raise ReenactError(str(exc)) from None
    rest = sk.rest_joints()
    rm = SM.RestModel(rest)
    D, root = SM.transfer(sk, rm)
    # elbows and knees become true hinges (no joint moves): the native model can hold the pose
    D = SM.hinge_project(rm, D)
    quats = rm.local_from_deltas(D)
    J = rm.joint_positions(D, root)
    mocap_err = np.array([np.linalg.norm(J[j] - sk.positions[j], axis=1) for j in SM.SCORED_JOINTS])
    sl = slice(a, e)
    return dict(bvh=b, skeleton=sk, rest=rest, rest_model=rm, fps=float(fps), start=a, stop=e,
                rotations=quats[sl], root=root[sl], deltas=D[sl],
                joints={k: v[sl] for k, v in J.items()},
                mocap_mm=float(mocap_err[:, sl].mean() * 1000))


def look_at(target, az_deg, el_deg, dist):
    az, el = math.radians(az_deg), math.radians(el_deg)
    d = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    p = np.asarray(target, float) + dist * d
    z = -d
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ p
    return T


def project(cam_from_world, f, cx, cy, P):
    """Pixels and depth of points P (..., 3). A per-frame camera (n, 4, 4) needs P (n, 3) or
    (n, M, 3)."""
    P = np.asarray(P, float)
    T = np.asarray(cam_from_world, float)
    if T.ndim == 2:
        pc = P @ T[:3, :3].T + T[:3, 3]
    elif P.ndim == 2:
        pc = np.einsum("nij,nj->ni", T[:, :3, :3], P) + T[:, :3, 3]
    else:
        pc = np.einsum("nij,nmj->nmi", T[:, :3, :3], P) + T[:, None, :3, 3]
    return np.stack([f * pc[..., 0] / pc[..., 2] + cx, f * pc[..., 1] / pc[..., 2] + cy], -1), pc[..., 2]


def _smooth(x, sigma):
    """Gaussian smoothing along axis 0 (edges padded by reflection)."""
    r = int(3 * sigma)
    if r < 1 or len(x) < 2:
        return x.copy()
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    # odd reflection keeps a straight path straight up to the ends
    pad = np.pad(x, ((r, r), (0, 0)), mode="reflect", reflect_type="odd") if len(x) > r else \
        np.pad(x, ((r, r), (0, 0)), mode="edge")
    return np.stack([np.convolve(pad[:, i], k, mode="valid") for i in range(x.shape[1])], axis=1)


def choose_camera(joints, az, el, dist, lens, W, H, follow="off", pelvis=None, fps=30.0):
    """Camera per frame (n, 4, 4) looking at the actor from azimuth/elevation/distance. Static:
    aimed at the centre of the whole motion. Follow: a tracking shot, the same view of the
    smoothed pelvis path (so a walk stays large in the frame). dist None: the nearest distance
    at which every joint of every frame is inside the image with a margin."""
    joints = np.asarray(joints, float)
    if joints.ndim == 2:
        joints = joints[None]
    n = joints.shape[0]
    f = lens / 36.0 * W
    cx, cy = W / 2.0 - 0.5, H / 2.0 - 0.5
    pts = joints.reshape(-1, 3)
    lo, hi = pts.min(0), pts.max(0)
    centre = 0.5 * (lo + hi)
    travel = 0.0 if pelvis is None else float(np.linalg.norm(np.ptp(pelvis[:, :2], axis=0)))
    moving = follow == "on" or (follow == "auto" and travel > 1.0)
    if moving:
        targets = _smooth(np.asarray(pelvis, float), sigma=0.5 * fps)
        targets[:, 2] = centre[2]
    else:
        targets = np.tile(centre, (n, 1))

    def cams(d):
        return np.stack([look_at(targets[i], az, el, d) for i in range(n)])

    if dist is None:
        dist = 1.0
        for _ in range(200):
            uv, z = project(cams(dist), f, cx, cy, joints)
            if (z.min() > 0.3 and uv[..., 0].min() > 0.08 * W and uv[..., 0].max() < 0.92 * W and
                    uv[..., 1].min() > 0.06 * H and uv[..., 1].max() < 0.94 * H):
                break
            dist *= 1.04
    return dict(cam_from_world=cams(dist), f=f, cx=cx, cy=cy, width=W, height=H, distance=dist,
                azimuth=az, elevation=el, lens=lens, target=targets.mean(0).tolist(),
                motion="follow" if moving else "static", travel_m=travel)


def _sha(*parts):
    h = hashlib.sha1()
    for p in parts:
        h.update(p if isinstance(p, bytes) else str(p).encode())
        h.update(b"|")
    return h.hexdigest()[:16]


def _array_bytes(a):
    a = np.asarray(a)
    if a.dtype.kind == "f":
        a = np.round(a, 9) + 0.0  # + 0.0 folds -0.0 into 0.0
    return str(a.dtype).encode() + str(a.shape).encode() + a.tobytes()


def _file_bytes(path):
    with open(path, "rb") as f:
        return f.read()


# --- rendering ---------------------------------------------------------------------------------
def film_key(arrays):
    """The render cache's key: film.py and the scene arrays Blender is given (scene.npz)."""
    return _sha(_file_bytes(FILM_SCRIPT), *(_array_bytes(arrays[k]) for k in sorted(arrays)))


def floor_height(motion):
    """The filmed floor's height: just under the lowest soles of the motion."""
    from reenact.core import skeleton_map as SM
    mesh = {k: np.asarray(v, float) for k, v in SM.MESH_JOINTS.items()}
    leg = lambda J: np.mean([np.linalg.norm(J[f"{s}_knee"] - J[f"{s}_hip"]) +
                             np.linalg.norm(J[f"{s}_ankle"] - J[f"{s}_knee"]) for s in SM.SIDES])
    J = motion["joints"]
    scale = leg(motion["rest"]) / leg(mesh)
    toe = np.minimum(J["left_toe"][:, 2], J["right_toe"][:, 2])
    ankle = np.minimum(J["left_ankle"][:, 2], J["right_ankle"][:, 2])
    return float(np.percentile(np.minimum(toe - 0.03 * scale, ankle - 0.09 * scale), 2))


def render_film(motion, cam, samples, verbose=True, backdrop="plain", motion_blur=0.0):
    """Render (or reuse) the clip's frames. Returns the folder of NNNN.png (source frame numbers).
    backdrop: 'plain' (textured floor and wall) or 'cluttered' (a brick wall and boxes before it);
    motion_blur: Cycles shutter in frames (0: off)."""
    from reenact.core import skeleton_map as SM
    numbers = np.arange(motion["start"], motion["stop"])
    rm = motion["rest_model"]
    rest = motion["rest"]
    mesh = {k: np.asarray(v, float) for k, v in SM.MESH_JOINTS.items()}
    leg = lambda J: np.mean([np.linalg.norm(J[f"{s}_knee"] - J[f"{s}_hip"]) +
                             np.linalg.norm(J[f"{s}_ankle"] - J[f"{s}_knee"]) for s in SM.SIDES])
    J = motion["joints"]
    pts = np.concatenate([J[k] for k in J])
    scale = leg(rest) / leg(mesh)
    floor_z = floor_height(motion)
    # a wall behind the actor, seen by the camera
    cam_pos = np.mean([np.linalg.inv(T)[:3, 3] for T in cam["cam_from_world"]], axis=0)
    d = np.array(cam["target"]) - cam_pos
    d[2] = 0
    d /= np.linalg.norm(d)
    far = float(np.max((pts - np.array(cam["target"])) @ d))
    centre = np.array(cam["target"]) + d * (far + 2.0)
    centre[2] = floor_z + 5.0
    arrays = dict(
             segment_names=np.array(rm.names), parents=np.array([-1 if p is None else p for p in rm.parent]),
             rest_rot=np.array(rm.rest_rot), rest_origin=np.array([rest[o] for o in rm.origin]),
             rest_tip=np.array([rest[t] for t in rm.tip]),
             mesh_origin=np.array([mesh[o] for o in rm.origin]), mesh_tip=np.array([mesh[t] for t in rm.tip]),
             across_scale=scale, rotations=motion["rotations"], root_translation=motion["root"],
             truth_joints=np.stack([J[o] for o in rm.origin], axis=1),
             resolution=np.array([cam["width"], cam["height"]]), samples=samples,
             cam_from_world=cam["cam_from_world"], f_px=cam["f"], floor_z=floor_z,
             wall=np.stack([centre, -d]), frame_numbers=numbers)
    # today's film (plain, sharp) keeps its cache key: the new scene fields only when used
    if backdrop != "plain":
        arrays["backdrop"] = np.array(backdrop)
    if motion_blur > 0:
        arrays["motion_blur"] = np.array(float(motion_blur))
    # the cache key is what Blender is given (plus film.py): edits elsewhere that do not change
    # the scene keep the renders
    key = film_key(arrays)
    out = os.path.join(CACHE, key)
    frames_dir = os.path.join(out, "frames")
    if all(os.path.exists(os.path.join(frames_dir, f"{n:04d}.png")) for n in numbers):
        return frames_dir, key, 0.0
    os.makedirs(frames_dir, exist_ok=True)
    scene = os.path.join(out, "scene.npz")
    np.savez(scene, **arrays)
    cmd = ["nice", "-n", "10", BLENDER, "-b", "--factory-startup", "--python-exit-code", "1",
           "--python", FILM_SCRIPT, "--", scene, frames_dir]
    t0 = time.time()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=blender_env(), bufsize=1)
    tail = []
    for line in proc.stdout:
        tail = (tail + [line])[-40:]
        if line.startswith("reenact:") and verbose:
            sys.stderr.write(line)
    if proc.wait() != 0:
        msg = next((l.strip() for l in reversed(tail) if l.startswith("reenact: film:")), None)
        if os.environ.get("REENACT_DEBUG"):
            sys.stderr.write("".join(tail))
        raise ReenactError(msg or f"Blender failed rendering the film (exit {proc.returncode}); "
                                  "rerun with --debug")
    return frames_dir, key, time.time() - t0


def apply_look(frames_dir, numbers, look, seed, out_dir, fps):
    """Frames as the tracker sees them: PNGs (the film look applied) and an AVI (MJPG)."""
    import cv2
    os.makedirs(out_dir, exist_ok=True)
    rng = np.random.default_rng(seed)
    first = cv2.imread(os.path.join(frames_dir, f"{numbers[0]:04d}.png"))
    H, W = first.shape[:2]
    avi = os.path.join(out_dir, "clip.avi")
    tmp = avi + ".tmp.avi"
    writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"MJPG"), fps, (W, H))
    if not writer.isOpened():
        raise ReenactError(f"{avi}: OpenCV cannot write MJPG AVI")
    for i, n in enumerate(numbers):
        img = cv2.imread(os.path.join(frames_dir, f"{n:04d}.png"))
        if img is None:
            raise ReenactError(f"{frames_dir}/{n:04d}.png: unreadable frame")
        if look == "film":
            g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float32)
            g = cv2.GaussianBlur(g, (0, 0), 0.8)
            g = g * (1.0 + rng.normal(0, 0.06)) + rng.normal(0, 4)        # flicker
            g += rng.normal(0, 7.0, g.shape).astype(np.float32)            # grain
            yy, xx = np.mgrid[0:H, 0:W]
            r2 = ((xx - W / 2) / (W / 2)) ** 2 + ((yy - H / 2) / (H / 2)) ** 2
            g *= (1.0 - 0.25 * r2).astype(np.float32)                      # vignette
            img = cv2.cvtColor(np.clip(g, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
        cv2.imwrite(os.path.join(out_dir, f"{i:04d}.png"), img)
        writer.write(img)
    writer.release()
    os.replace(tmp, avi)
    return avi, (W, H)


def decode_fps(clip):
    """Frames per second of reading + decoding + greying the clip alone (one thread)."""
    import cv2
    cv2.setNumThreads(1)
    cap = cv2.VideoCapture(clip)
    n = 0
    t0 = time.perf_counter()
    while True:
        ok, img = cap.read()
        if not ok:
            break
        cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        n += 1
    dt = time.perf_counter() - t0
    cap.release()
    return n / dt if dt > 0 else float("nan"), n


# --- baselines and scoring ---------------------------------------------------------------------
def keyframe_list(n, every):
    if every <= 0:
        return [0]
    ks = list(range(0, n, every))
    if ks[-1] != n - 1:
        ks.append(n - 1)
    return ks


def interpolate_keyframes(rotations, root, keyframes):
    """The baseline: keyframe poses slerped (rotations) and lerped (root) in between; held after
    the last keyframe. No image is used."""
    from reenact.core import quat as Q
    n = rotations.shape[0]
    R = np.empty_like(rotations)
    T = np.empty_like(root)
    ks = sorted(keyframes)
    for i in range(n):
        if i <= ks[0]:
            R[i], T[i] = rotations[ks[0]], root[ks[0]]
            continue
        if i >= ks[-1]:
            R[i], T[i] = rotations[ks[-1]], root[ks[-1]]
            continue
        b = next(k for k in ks if k >= i)
        a = max(k for k in ks if k <= i)
        t = 0.0 if b == a else (i - a) / (b - a)
        R[i] = Q.slerp(rotations[a], rotations[b], np.full(rotations.shape[1], t))
        T[i] = (1 - t) * root[a] + t * root[b]
    return R, T


def joints_from_pose(rest_model, rotations, root):
    D = rest_model.deltas_from_local(rotations)
    return rest_model.joint_positions(D, root)


def score(truth, est, cam, keyframes, names):
    """Per frame x joint 2D error (px) and 3D error (m) over the scored joints."""
    T = np.stack([truth[j] for j in names], axis=1)
    E = np.stack([est[j] for j in names], axis=1)
    uv_t, _ = project(cam["cam_from_world"], cam["f"], cam["cx"], cam["cy"], T)
    uv_e, _ = project(cam["cam_from_world"], cam["f"], cam["cx"], cam["cy"], E)
    e2 = np.linalg.norm(uv_t - uv_e, axis=-1)
    e3 = np.linalg.norm(T - E, axis=-1)
    return e2, e3


def summary(e2, e3, keyframes):
    mask = np.ones(e2.shape[0], bool)
    mask[list(keyframes)] = False
    if not mask.any():
        mask[:] = True
    a2, a3 = e2[mask], e3[mask]
    return dict(px_median=float(np.median(a2)), px_p90=float(np.percentile(a2, 90)),
                px_mean=float(a2.mean()), mpjpe_mm=float(a3.mean() * 1000),
                # per scored joint (in sm.SCORED_JOINTS order): a wave moves one arm only
                per_joint_px_median=[round(float(v), 3) for v in np.median(a2, axis=0)],
                per_joint_mm_mean=[round(float(v) * 1000, 1) for v in a3.mean(axis=0)])


# --- the tracker (issue 4) ---------------------------------------------------------------------
def tracker_available():
    try:
        from reenact import native
        N = native.require()
    except Exception:  # noqa: BLE001 - absence is reported, not raised
        return None
    return N if hasattr(N, "track") and hasattr(N, "Clip") else None


def native_model(N, rest):
    names = list(rest)
    return N.human_from_joints(names, np.array([rest[k] for k in names]))


def native_camera(N, cam, cam_from_world):
    """The film's camera in the shot's dialect, made native where every camera is (trackjob)."""
    return TJ.native_camera(shotfmt.camera_from_film(cam, np.asarray(cam_from_world, float)), cam_from_world)


def tracker_settings(args):
    """--settings as a dict (a one-line error for bad JSON; unknown keys are the tracker's error)."""
    try:
        s = json.loads(getattr(args, "settings", "{}") or "{}")
    except ValueError as exc:
        raise ReenactError(f"--settings: not JSON ({exc})") from None
    if not isinstance(s, dict):
        raise ReenactError("--settings: expected a JSON object")
    return s


def run_tracker(N, mode, clip, motion, cam, keyframes, settings=None):
    """Track `clip` with the native tracker (issue 4) in `mode` ('full' or 'paper'), given the
    true poses at the keyframes (oracle). Returns (rotations (n, K, 4), root (n, 3), seconds, info)."""
    model = native_model(N, motion["rest"])
    keys = {int(k): np.concatenate([motion["root"][k], motion["rotations"][k].reshape(-1)])
            for k in keyframes}
    return track_poses(N, mode, clip, model, cam, keys, motion["rotations"].shape[0], settings)


def track_poses(N, mode, clip, model, cam, keys, n, settings=None):
    """Track n frames of `clip` from keyframe poses keys {frame: (3 + 4 K,)} with the camera cam
    (per frame when cam['motion'] is 'follow'). Returns (rotations (n, K, 4), root (n, 3), seconds,
    info); info names the frames held at an earlier pose (not solved). The timing covers opening
    the clip, decoding and tracking (one thread), as track_fps asks."""
    s = {"mode": mode}
    s.update(settings or {})
    t0 = time.perf_counter()
    c = N.Clip(clip)
    Ts = np.asarray(cam["cam_from_world"])
    if cam.get("motion") == "follow":
        cameras = [native_camera(N, cam, Ts[i]) for i in range(n)]
    else:
        cameras = native_camera(N, cam, Ts[0])
    res = TJ.run_tracker(model, c, cameras, keys, s, 0, n - 1)  # the one tracker path
    secs = time.perf_counter() - t0
    poses = np.asarray(res["poses"], float)
    solved = np.asarray(res["solved"], bool)
    first = int(res["first_frame"])
    K = (len(next(iter(keys.values()))) - 3) // 4
    R = np.empty((n, K, 4))
    T = np.empty((n, 3))
    last = None
    held = []
    for i in range(n):
        r = i - first
        if 0 <= r < len(poses) and solved[r]:
            last = poses[r]
        else:
            if last is None:  # nothing solved yet: hold the first keyframe
                last = keys[min(keys)]
            held.append(i)
        T[i] = last[:3]
        R[i] = last[3:].reshape(K, 4)
    pts = np.asarray(res["points"], float)
    tracked = [i for i in range(len(pts)) if solved[i] and (i + first) not in keys]
    info = dict(track_fps=(n - len(held)) / secs if secs > 0 else None, seconds=secs, status=res["status"],
                error=res.get("error", ""), unsolved_frames=len(held), held_frames=held,
                diverged=res["status"] == "diverged",
                points_per_frame=float(np.mean(pts[tracked])) if tracked else None,
                residual_median=float(np.nanmedian(np.asarray(res["residual"], float))),
                warnings=list(res.get("warnings") or []))
    if res["status"] not in ("ok",):
        log(f"reenact: bench: tracker ({mode}) {res['status']}: {res.get('error', '')}")
    return R, T, secs, info


# --- artist conditions (issue 15) -----------------------------------------------------------------
MARKED_JOINTS = ("head", "neck", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
                 "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee", "right_knee",
                 "left_ankle", "right_ankle", "left_toe", "right_toe")


def joint_markers(J, cam, keyframes, sigma, seed):
    """The artist's 2D joint markers at the keyframes: the true joints projected, plus Gaussian
    noise (sigma px, seeded). [{joint: (x, y)}] in keyframe order."""
    rng = np.random.default_rng(seed)
    out = []
    for k in keyframes:
        m = {}
        for j in MARKED_JOINTS:
            uv, _ = project(cam["cam_from_world"][k], cam["f"], cam["cx"], cam["cy"], J[j][k])
            m[j] = (uv + rng.normal(0.0, sigma, 2)).tolist()
        out.append(m)
    return out


def native_joints(N, model, R, T):
    """{landmark: (n, 3)} of the native model at poses R (n, K, 4), T (n, 3)."""
    rows = {}
    for i in range(len(T)):
        names, P = N.joint_positions(model, N.Pose.from_array(np.concatenate([T[i], R[i].reshape(-1)])))
        for k, name in enumerate(names):
            rows.setdefault(name, []).append(P[k])
    return {k: np.asarray(v, float) for k, v in rows.items()}


def floor_gauge(est, truth):
    """The turn about the vertical and the shift (4x4) that best carry estimated joints (M, 3)
    onto the truth's in the floor plane: what one view and an artist's floor cannot tell (where
    on the floor, facing which way), fixed from the keyframes only."""
    est, truth = np.asarray(est, float), np.asarray(truth, float)
    ce, ct = est.mean(0), truth.mean(0)
    a, b = (est - ce)[:, :2], (truth - ct)[:, :2]
    yaw = math.atan2(float((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()), float((a * b).sum()))
    G = np.eye(4)
    c, s_ = math.cos(yaw), math.sin(yaw)
    G[:2, :2] = [[c, -s_], [s_, c]]
    G[:2, 3] = ct[:2] - G[:2, :2] @ ce[:2]
    return G


def artist_setup(N, motion, cam, keyframes, args, floor_z):
    """Keyframe poses, model and camera as an artist gets them from the footage alone (the
    truth is used for the markers and, for a tracking shot, the camera's path relative to its
    first frame, standing in for Blender's camera solve, which is not run). Returns a dict."""
    from reenact.core import camera_estimate as CE
    from reenact.core import trackjob as TJ
    W, H = cam["width"], cam["height"]
    n = motion["rotations"].shape[0]
    J = motion["joints"]
    markers = joint_markers(J, cam, keyframes, args.marker_noise, args.marker_seed)
    rest = TJ.standard_joints(args.actor_height)
    desc = TJ.model_from_joints(rest)
    model = TJ.native_model(desc)
    Ts = np.asarray(cam["cam_from_world"])
    moving = cam["motion"] == "follow"
    # cam_k_from_cam_0: a camera solve's relative path (identity for a fixed camera)
    rel = [Ts[k] @ np.linalg.inv(Ts[keyframes[0]]) if moving else np.eye(4) for k in keyframes]

    def camera_dict(f, cfw):
        return {"focal_px": float(f), "size": [W, H], "principal": [cam["cx"], cam["cy"]],
                "cam_from_world": np.asarray(cfw).tolist(), "cam_from_world_per_frame": {}}

    def align(f, i, cam0):
        cfw = rel[i] @ cam0
        camera = camera_dict(f, cfw)
        init = TJ.initial_pose_in_view(desc, camera, {"frame": keyframes[i], "joints": markers[i]})
        pose, err = TJ.align(desc, camera, cfw, markers[i], init)
        return pose, err

    def lift(f, i, cam0):
        pose, err = align(f, i, cam0)
        names, P = N.joint_positions(model, TJ.to_native_pose(model, pose))
        return {nm: np.asarray(p, float) for nm, p in zip(names, P)}, err

    # the standard human stands on z = 0: its lowest foot joint is that far above the floor
    lowest = min(rest[j][2] for j in CE.FEET if j in rest)
    est = CE.estimate_camera(markers, (W, H), lift, relative=rel if moving else None,
                             marker_sigma_px=max(args.marker_noise, 0.5), foot_height_m=lowest)
    f = est["focal_px"]
    cam0 = est["cam_from_world"]
    # the estimated camera per frame, in the estimated world (floor at z = 0)
    est_T = np.stack([(Ts[i] @ np.linalg.inv(Ts[keyframes[0]]) if moving else np.eye(4)) @ cam0
                      for i in range(n)])
    est_cam = dict(cam, f=f, cam_from_world=est_T)
    keys, aligned_err, key_joints = {}, [], []
    seg = list(model.segment_names)
    for i, k in enumerate(keyframes):
        pose, err = align(f, i, cam0)
        p = TJ.to_native_pose(model, pose)
        keys[int(k)] = np.asarray(p.to_array(), float)
        aligned_err.append(err)
    R = np.stack([keys[k][3:].reshape(len(seg), 4) for k in keyframes])
    T = np.stack([keys[k][:3] for k in keyframes])
    kj = native_joints(N, model, R, T)
    names = list(SM_scored())
    G = floor_gauge(np.concatenate([kj[j] for j in names]),
                    np.concatenate([J[j][keyframes] for j in names]))
    G[2, 3] = floor_z  # the estimated floor (z = 0) onto the filmed floor
    # the camera against the truth, in the truth's world
    p_est = (G @ np.linalg.inv(cam0))[:3, 3]
    p_true = np.linalg.inv(Ts[keyframes[0]])[:3, 3]
    true_tilt = -float(cam["elevation"])
    bones = [(a, b) for a, b in SCORED_EDGES]
    lt = np.array([np.linalg.norm(np.subtract(motion["rest"][a], motion["rest"][b])) for a, b in bones])
    le = np.array([np.linalg.norm(np.subtract(rest[a], rest[b])) for a, b in bones])
    extent = lambda joints: float(max(v[2] for v in joints.values()) - min(v[2] for v in joints.values()))
    report = dict(focal_px=f, focal_true_px=cam["f"], focal_err_pct=100.0 * (f - cam["f"]) / cam["f"],
                  position_err_m=float(np.linalg.norm(p_est - p_true)), position_est=p_est.tolist(),
                  position_true=p_true.tolist(), height_m=est["height_m"],
                  height_true_m=float(p_true[2] - floor_z), tilt_deg=est["tilt_deg"], tilt_true_deg=true_tilt,
                  roll_deg=est["roll_deg"], floor_residual_m=est["floor_residual_m"],
                  reprojection_px=est["reprojection_px"], focal_scores=est["scores"],
                  moving_camera_path="truth relative to the first keyframe (stands in for a camera "
                                     "solve)" if moving else None,
                  gauge="turn about the vertical and floor-plane shift fitted to the keyframes' "
                        "truth (one view cannot tell them); the estimated floor put on the filmed one")
    return dict(model=model, rest=rest, cam=est_cam, keys=keys, gauge=G, markers=markers,
                camera_estimate=report, aligned_px=aligned_err,
                model_info=dict(kind="standard human at an assumed height (one view cannot tell "
                                     "scale; alignment keeps bone lengths, so nothing more is fitted)",
                                height_m=args.actor_height,
                                # lowest to highest rest joint (toe to head top), model vs truth
                                joint_extent_m=extent(rest), true_joint_extent_m=extent(motion["rest"])),
                bone_length_err_mm=dict(mean=float(np.abs(le - lt).mean() * 1000),
                                        max=float(np.abs(le - lt).max() * 1000)))


def SM_scored():
    from reenact.core import skeleton_map as SM
    return SM.SCORED_JOINTS


def interpolate_native(keys, n, K):
    """Interpolation of keyframe arrays {frame: (3 + 4 K,)} (the baseline), as rotations, root."""
    ks = sorted(keys)
    rot = np.zeros((n, K, 4))
    root = np.zeros((n, 3))
    for k in ks:
        rot[k] = keys[k][3:].reshape(K, 4)
        root[k] = keys[k][:3]
    return interpolate_keyframes(rot, root, ks)


# --- truth on disk -------------------------------------------------------------------------------
def write_truth(out_dir, motion, cam, names_all):
    J = motion["joints"]
    n = motion["rotations"].shape[0]
    cam_json = dict(f=cam["f"], cx=cam["cx"], cy=cam["cy"], width=cam["width"], height=cam["height"],
                    motion=cam["motion"],
                    convention="OpenCV: x right, y down, z forward; pixel centres at integers; "
                               "cam_from_world per frame")
    frames = []
    for i in range(n):
        P = np.array([J[j][i] for j in names_all])
        uv, z = project(cam["cam_from_world"][i], cam["f"], cam["cx"], cam["cy"], P)
        fr = dict(frame=i, source_frame=int(motion["start"] + i),
                  cam_from_world=np.asarray(cam["cam_from_world"][i]).round(9).tolist(),
                  joints3d={j: P[k].round(6).tolist() for k, j in enumerate(names_all)},
                  joints2d={j: uv[k].round(3).tolist() for k, j in enumerate(names_all)},
                  pose=dict(root_translation=motion["root"][i].round(6).tolist(),
                            rotations=motion["rotations"][i].round(7).tolist()))
        frames.append(fr)
        _write_json(os.path.join(out_dir, f"{i:04d}.json"), dict(camera=cam_json, **fr))
    _write_json(os.path.join(out_dir, "truth.json"),
                dict(camera=cam_json, fps=motion["fps"], segments=motion["rest_model"].names,
                     rest_joints={k: np.asarray(v).tolist() for k, v in motion["rest"].items()},
                     frames=frames))


def _write_json(path, data):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
    os.replace(tmp, path)


# --- plot (OpenCV: matplotlib is not installed here) ---------------------------------------------
COLOURS = {"full": (40, 40, 220), "paper": (200, 120, 0), "interp": (0, 160, 0)}


def plot(path, series, keyframes, frames_dir, numbers, truth2d, est2d, title, labels=None):
    import cv2
    Wp, Hp = 1200, 360
    img = np.full((Hp, Wp, 3), 255, np.uint8)
    x0, y0, x1, y1 = 70, 40, Wp - 20, Hp - 45
    n = max(len(v) for v in series.values())
    ymax = max(5.0, max(float(np.percentile(v, 99)) for v in series.values()) * 1.1)
    X = lambda i: int(x0 + (x1 - x0) * i / max(1, n - 1))
    Y = lambda e: int(y1 - (y1 - y0) * min(e, ymax) / ymax)
    cv2.rectangle(img, (x0, y0), (x1, y1), (0, 0, 0), 1)
    for k in keyframes:
        cv2.line(img, (X(k), y0), (X(k), y1), (180, 180, 180), 1)
    for t in np.linspace(0, ymax, 5):
        cv2.putText(img, f"{t:.0f}", (15, Y(t) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    for name, v in series.items():
        pts = np.array([[X(i), Y(e)] for i, e in enumerate(v)], np.int32)
        cv2.polylines(img, [pts], False, COLOURS.get(name, (0, 0, 0)), 2)
    cv2.putText(img, title, (x0, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    cv2.putText(img, "median 2D joint error (px) per frame; grey lines = keyframes; frame ->",
                (x0, Hp - 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    lx = x1 - 330
    for i, name in enumerate(series):
        cv2.line(img, (lx, y0 + 15 + 18 * i), (lx + 30, y0 + 15 + 18 * i), COLOURS.get(name, (0, 0, 0)), 2)
        cv2.putText(img, (labels or {}).get(name, name), (lx + 36, y0 + 20 + 18 * i),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    # overlay strip: truth (green) vs estimate (red) on a few frames away from keyframes
    picks = [i for i in np.linspace(0, len(numbers) - 1, 6).astype(int)][1:5]
    tiles = []
    for i in picks:
        fr = cv2.imread(os.path.join(frames_dir, f"{i:04d}.png"))
        if fr is None:
            continue
        for (a, b) in SCORED_EDGES:
            for uv, col in ((truth2d, (0, 200, 0)), (est2d, (0, 0, 255))):
                pa, pb = uv[a][i], uv[b][i]
                cv2.line(fr, tuple(int(v) for v in pa), tuple(int(v) for v in pb), col, 2)
        # crop around the actor (truth joints) so the skeletons can be compared
        pts = np.array([truth2d[j][i] for j in truth2d])
        c = 0.5 * (pts.min(0) + pts.max(0))
        half = max(40.0, 0.75 * float(np.max(pts.max(0) - pts.min(0))))
        x0c, y0c = int(max(0, c[0] - half)), int(max(0, c[1] - half))
        x1c, y1c = int(min(fr.shape[1], c[0] + half)), int(min(fr.shape[0], c[1] + half))
        crop = cv2.resize(fr[y0c:y1c, x0c:x1c], (Wp // 4, Wp // 4))
        cv2.putText(crop, f"frame {i}", (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2)
        tiles.append(crop)
    if tiles:
        strip = np.concatenate(tiles, axis=1)
        if strip.shape[1] < Wp:
            strip = np.pad(strip, ((0, 0), (0, Wp - strip.shape[1]), (0, 0)), constant_values=255)
        img = np.concatenate([img, strip[:, :Wp]], axis=0)
    tmp = path + ".tmp.png"
    cv2.imwrite(tmp, img)
    os.replace(tmp, path)


# --- the command ------------------------------------------------------------------------------
MODE_KEYS = {"full": "tracker", "paper": "paper", "interp": "interp"}


def _parse_list(text, what, kind=float):
    try:
        vals = [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ReenactError(f"{what} {text!r}: expected numbers separated by commas") from None
    if not vals:
        raise ReenactError(f"{what} {text!r}: empty")
    return vals


def score_modes(J, cam, est, est_cams, G, keyframes, names):
    """Per mode: 2D (the estimate seen through the camera the tracker was given, against the
    truth seen through the true camera) and 3D (the estimate carried into the truth's world by G)
    figures over the non-keyframe frames, plus per-frame medians and per-joint figures."""
    from reenact.core import metrics as MT
    Tt = np.stack([J[j] for j in names], axis=1)
    uv_t, _ = project(cam["cam_from_world"], cam["f"], cam["cx"], cam["cy"], Tt)
    n = Tt.shape[0]
    mask = np.ones(n, bool)
    mask[list(keyframes)] = False
    results, per_frame = {}, {}
    for mode, Je in est.items():
        c = est_cams[mode]
        E = np.stack([Je[j] for j in names], axis=1)
        uv_e, _ = project(c["cam_from_world"], c["f"], c["cx"], c["cy"], E)
        e2 = np.linalg.norm(uv_t - uv_e, axis=-1)
        Ew = E @ G[:3, :3].T + G[:3, 3]
        root_e = Je["pelvis"] @ G[:3, :3].T + G[:3, 3]
        r = MT.motion_report(Ew, Tt, root_e, J["pelvis"], e2, mask)
        m = mask if mask.any() else np.ones(n, bool)
        r["per_joint_px_median"] = [round(float(v), 3) for v in np.median(e2[m], axis=0)]
        r["per_joint_mm_mean"] = [round(float(v) * 1000, 1) for v in MT.joint_errors(Ew, Tt)[m].mean(axis=0)]
        results[mode] = r
        per_frame[mode] = np.median(e2, axis=1)
    return results, per_frame


def bench_once(args, motion, camera, every, N, verbose=True, settings=None, modes=("full", "paper")):
    """One film tracked and scored under args.conditions (the tracker in `modes`, with `settings`,
    default --settings). Returns (the result dict, plot data)."""
    from reenact.core import skeleton_map as SM
    t_start = time.time()
    W, H = _parse_resolution(args.resolution)
    az, el, dist = camera
    artist = args.conditions == "artist"
    backdrop = args.backdrop or ("cluttered" if artist else "plain")
    blur = args.motion_blur if args.motion_blur is not None else (0.5 if artist else 0.0)
    n = motion["rotations"].shape[0]
    J = motion["joints"]
    cam = choose_camera(np.stack([J[k] for k in J], axis=1), az, el, dist, args.lens, W, H,
                        args.follow, motion["root"], motion["fps"])
    if verbose:
        log(f"reenact: bench: {os.path.basename(args.bvh)} frames {motion['start']}:{motion['stop']} at "
            f"{motion['fps']:g} fps, camera az {az:g} el {el:g} dist {cam['distance']:.2f} m, "
            f"f {cam['f']:.0f} px, {cam['motion']}; {args.conditions} conditions, {backdrop} backdrop, "
            f"motion blur {blur:g}")
    frames_dir, key, t_render = render_film(motion, cam, args.samples, backdrop=backdrop, motion_blur=blur)
    numbers = list(range(motion["start"], motion["stop"]))
    look_dir = os.path.join(CACHE, key, f"{args.look}-{args.seed}-{motion['start']}-{motion['stop']}")
    clip, _ = apply_look(frames_dir, numbers, args.look, args.seed, look_dir, motion["fps"])
    write_truth(look_dir, motion, cam, list(SM.ROBOT_JOINTS))
    dec_fps, n_dec = decode_fps(clip)
    if n_dec != n:
        raise ReenactError(f"{clip}: decoded {n_dec} frames, expected {n}")
    keyframes = keyframe_list(n, every)
    names = list(SM.SCORED_JOINTS)
    settings = tracker_settings(args) if settings is None else settings
    floor_z = floor_height(motion)
    K = motion["rotations"].shape[1]
    extra = {}
    if artist:
        if N is None:
            raise ReenactError("artist conditions align keyframes with the native core: run ./reenact build")
        setup = artist_setup(N, motion, cam, keyframes, args, floor_z)
        model, keys, est_cam, G = setup["model"], setup["keys"], setup["cam"], setup["gauge"]
        joints_of = lambda R, T: native_joints(N, model, R, T)
        extra = dict(camera_estimate=setup["camera_estimate"], bone_length_err_mm=setup["bone_length_err_mm"],
                     model=setup["model_info"], markers=dict(joints=list(MARKED_JOINTS), sigma_px=args.marker_noise,
                                                              seed=args.marker_seed),
                     keyframe_align_px=setup["aligned_px"])
        log(f"reenact: bench: camera estimate f {est_cam['f']:.0f} px (true {cam['f']:.0f}, "
            f"{extra['camera_estimate']['focal_err_pct']:+.1f}%), position off by "
            f"{extra['camera_estimate']['position_err_m']:.2f} m; bone lengths off by "
            f"{extra['bone_length_err_mm']['mean']:.0f} mm (mean)")
    else:
        keys = {int(k): np.concatenate([motion["root"][k], motion["rotations"][k].reshape(-1)]) for k in keyframes}
        model = native_model(N, motion["rest"]) if N is not None else None
        est_cam, G = cam, np.eye(4)
        joints_of = lambda R, T: joints_from_pose(motion["rest_model"], R, T)
        extra = dict(bone_length_err_mm=dict(mean=0.0, max=0.0))
    Ri, Ti = interpolate_native(keys, n, K)
    est = {"interp": joints_of(Ri, Ti)}
    track_info = {}
    if N is not None and not args.no_tracker:
        for mode in modes:
            R, T, secs, info = track_poses(N, mode, clip, model, est_cam, keys, n, settings)
            est[mode] = joints_of(R, T)
            track_info[mode] = info
    elif not args.no_tracker:
        log("reenact: bench: the tracker's Python API is not available yet: baseline only")
    est_cams = {m: est_cam for m in est}
    results, per_frame = score_modes(J, cam, est, est_cams, G, keyframes, names)
    for mode, info in track_info.items():
        results[mode]["seconds"] = info["seconds"]
    out = dict(
        bvh=os.path.abspath(args.bvh), conditions=args.conditions, frames=n,
        frame_range=[motion["start"], motion["stop"]], fps=motion["fps"], keyframe_every=every,
        keyframes=keyframes, resolution=[W, H], look=args.look, seed=args.seed,
        backdrop=backdrop, motion_blur_shutter_frames=blur,
        camera=dict(azimuth=az, elevation=el, distance=cam["distance"], lens_mm=args.lens, f_px=cam["f"],
                    cx=cam["cx"], cy=cam["cy"], motion=cam["motion"],
                    cam_from_world_first=np.asarray(cam["cam_from_world"][0]).tolist()),
        samples=args.samples, clip=clip, truth=os.path.join(look_dir, "truth.json"),
        scored_joints=names, mocap_to_model_mm=motion["mocap_mm"])
    out.update(extra)
    out.update(_provenance())  # which tracker made the figures (the README table says so)
    for mode, prefix in MODE_KEYS.items():
        r = results.get(mode, {})
        for k in ("px_median", "px_mean", "px_p90", "mpjpe_mm", "mpjpe_mm_median", "mpjpe_pelvis_mm",
                  "pa_mpjpe_mm", "root_mm"):
            out[f"{prefix}_{k}"] = r.get(k)
        info = track_info.get(mode)
        if mode == "interp":
            info = dict(unsolved_frames=0, diverged=False, held_frames=[])
        if info is not None:
            out[f"{prefix}_unsolved_frames"] = info["unsolved_frames"]
            out[f"{prefix}_diverged"] = info["diverged"]
            out[f"{prefix}_held_frames"] = info["held_frames"]
    out.update(
        track_fps=track_info.get("full", {}).get("track_fps"), decode_fps=dec_fps,
        decode_pyramid_fps=_pyramid_fps(N, clip) if N is not None else None,
        tracker=track_info, tracker_settings=settings,
        points_per_frame=track_info.get("full", {}).get("points_per_frame"),
        dof=int(model.nv) if model is not None else _native_dof(motion),
        render_seconds=t_render, total_seconds=time.time() - t_start,
        per_frame_px_median={k: np.round(v, 3).tolist() for k, v in per_frame.items()},
        per_method=results)
    plot_data = dict(per_frame=per_frame, keyframes=keyframes, look_dir=look_dir, numbers=numbers,
                     cam=cam, est_cam=est_cam, est=est, J=J, names=names, track_info=track_info)
    return out, plot_data


def print_table(out):
    names = out["scored_joints"]
    print(f"{'method':8s} {'px median':>9s} {'mean':>7s} {'p90':>7s} {'MPJPE':>7s} {'pelvis':>7s} "
          f"{'PA':>6s} {'root':>7s}  held  worst joint (median px)")
    for mode in ("full", "paper", "interp"):
        r = out["per_method"].get(mode)
        if r is None:
            continue
        pre = MODE_KEYS[mode]
        w = int(np.argmax(r["per_joint_px_median"]))
        held = out.get(f"{pre}_unsolved_frames", 0)
        print(f"{mode:8s} {r['px_median']:9.2f} {r['px_mean']:7.2f} {r['px_p90']:7.2f} {r['mpjpe_mm']:7.1f} "
              f"{r['mpjpe_pelvis_mm']:7.1f} {r['pa_mpjpe_mm']:6.1f} {r['root_mm']:7.1f}  {held:4d}  "
              f"{names[w]} {r['per_joint_px_median'][w]:.1f}")
    ce = out.get("camera_estimate")
    if ce:
        print(f"camera estimate: f {ce['focal_px']:.0f} px (true {ce['focal_true_px']:.0f}, {ce['focal_err_pct']:+.1f}%), "
              f"position off by {ce['position_err_m']:.2f} m, height {ce['height_m']:.2f} m (true "
              f"{ce['height_true_m']:.2f}), tilt {ce['tilt_deg']:.1f} deg (true {ce['tilt_true_deg']:.1f}); "
              f"bone lengths off by {out['bone_length_err_mm']['mean']:.0f} mm mean, "
              f"{out['bone_length_err_mm']['max']:.0f} max")
    print(f"{out['conditions']} conditions, frames {out['frames']}, keyframes {out['keyframes']}, "
          f"decode {out['decode_fps']:.0f} fps, track {out['track_fps'] or 0:.1f} fps, "
          f"render {out['render_seconds']:.0f} s, total {out['total_seconds']:.0f} s; "
          f"mocap->model joints {out['mocap_to_model_mm']:.1f} mm")


def write_plot(path, out, pd, args):
    W, H = out["resolution"]
    show = "full" if "full" in pd["est"] else "interp"
    c, e = pd["cam"], pd["est_cam"]
    truth2d = {j: project(c["cam_from_world"], c["f"], c["cx"], c["cy"], pd["J"][j])[0] for j in pd["names"]}
    est2d = {j: project(e["cam_from_world"], e["f"], e["cx"], e["cy"], pd["est"][show][j])[0] for j in pd["names"]}
    plot(os.path.abspath(path), pd["per_frame"], pd["keyframes"], pd["look_dir"], pd["numbers"], truth2d, est2d,
         f"{os.path.basename(args.bvh)}  {W}x{H} {out['conditions']}  overlay: green truth, red {show}",
         {m: f"{m} ({i['status']}: {i['unsolved_frames']} frames held)" for m, i in pd["track_info"].items()
          if i["status"] != "ok"})


SWEEP_FIELDS = ("px_median", "px_mean", "px_p90", "mpjpe_mm", "mpjpe_pelvis_mm", "pa_mpjpe_mm", "root_mm",
                "unsolved_frames", "diverged", "held_frames")


def sweep_row(out, **cell):
    row = dict(cell)
    for pre in ("tracker", "paper", "interp"):
        for k in SWEEP_FIELDS:
            row[f"{pre}_{k}"] = out.get(f"{pre}_{k}")
    for k in ("px_median", "px_mean", "mpjpe_mm", "mpjpe_pelvis_mm"):
        t, i = row.get(f"tracker_{k}"), row.get(f"interp_{k}")
        row[f"ratio_{k}"] = t / i if t is not None and i else None
    if "camera_estimate" in out:
        ce = out["camera_estimate"]
        row["camera_estimate"] = {k: ce[k] for k in ("focal_px", "focal_true_px", "focal_err_pct", "position_err_m")}
    row.update(keyframes=out["keyframes"], camera_distance=out["camera"]["distance"],
               render_seconds=out["render_seconds"], total_seconds=out["total_seconds"])
    return row


def sweep_plot(path, rows, label, title):
    """Tracker / interpolation ratios per cell (2D median, 2D mean, 3D world, 3D pelvis-aligned),
    one group of bars a cell; 1.0 = as good as interpolating."""
    import cv2
    keys = [("ratio_px_median", (40, 40, 220), "2D median"), ("ratio_px_mean", (120, 120, 255), "2D mean"),
            ("ratio_mpjpe_mm", (200, 120, 0), "3D world"), ("ratio_mpjpe_pelvis_mm", (0, 160, 0), "3D pelvis")]
    Wp, Hp = max(700, 110 * len(rows) + 120), 420
    img = np.full((Hp, Wp, 3), 255, np.uint8)
    x0, y0, x1, y1 = 60, 50, Wp - 20, Hp - 70
    vals = [r.get(k) or 0.0 for r in rows for k, _, _ in keys]
    ymax = max(1.2, min(6.0, max(vals) * 1.1))
    Y = lambda v: int(y1 - (y1 - y0) * min(v, ymax) / ymax)
    cv2.rectangle(img, (x0, y0), (x1, y1), (0, 0, 0), 1)
    for t in np.linspace(0, ymax, 5):
        cv2.putText(img, f"{t:.1f}", (15, Y(t) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    cv2.line(img, (x0, Y(1.0)), (x1, Y(1.0)), (0, 0, 0), 1)
    gw = (x1 - x0) / max(1, len(rows))
    for i, r in enumerate(rows):
        bw = gw * 0.8 / len(keys)
        for j, (k, col, _) in enumerate(keys):
            v = r.get(k)
            if v is None:
                continue
            xa = int(x0 + gw * i + gw * 0.1 + bw * j)
            cv2.rectangle(img, (xa, Y(v)), (int(xa + bw - 2), y1), col, -1)
        cv2.putText(img, label(r), (int(x0 + gw * i + 4), y1 + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1)
        if r.get("tracker_diverged"):
            cv2.putText(img, "diverged", (int(x0 + gw * i + 4), y1 + 34), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 255), 1)
    cv2.putText(img, title, (x0, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    cv2.putText(img, "full tracker / interpolation (below the black line: better than interpolating)",
                (x0, 42), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1)
    for j, (_, col, name) in enumerate(keys):
        cv2.rectangle(img, (x0 + 150 * j, Hp - 25), (x0 + 150 * j + 20, Hp - 12), col, -1)
        cv2.putText(img, name, (x0 + 150 * j + 26, Hp - 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1)
    tmp = path + ".tmp.png"
    cv2.imwrite(tmp, img)
    os.replace(tmp, path)


def run_synthetic(args):
    frames = _parse_frames(args.frames)
    _parse_resolution(args.resolution)
    az, el, dist = _parse_camera(args.camera)
    # --settings checked before any rendering (a typo must not cost a cold render)
    settings = tracker_settings(args)
    N = None if (args.no_tracker and args.conditions == "oracle") else tracker_available()
    if settings and not args.no_tracker and N is not None:
        known = N.default_track_settings()
        unknown = sorted(set(settings) - set(known))
        if unknown:
            raise ReenactError(f"--settings: unknown tracker setting {unknown[0]!r} (known: {', '.join(sorted(known))})")
    if args.lens <= 1:
        raise ReenactError(f"--lens {args.lens}: must be a focal length in mm")
    every = args.keyframe_every if args.keyframe_every is not None else (37 if args.conditions == "artist" else 30)
    sweep_k = _parse_list(args.sweep_keyframes, "--sweep-keyframes", int) if args.sweep_keyframes else None
    dists = _parse_list(args.sweep_distances, "--sweep-distances")
    azs = _parse_list(args.sweep_azimuths, "--sweep-azimuths")
    if args.sweep_camera and any(d <= 0.5 for d in dists):
        raise ReenactError(f"--sweep-distances {args.sweep_distances!r}: distances must exceed 0.5 m")
    motion = prepare_motion(args.bvh, args.mapping, args.fps, frames)
    json_out = os.path.abspath(args.json_out)
    sweep_s = _parse_settings_list(args.sweep_settings, settings, N) if args.sweep_settings else None
    if sweep_s:
        return run_settings_sweep(args, motion, (az, el, dist), every, N, settings, sweep_s, json_out)
    if sweep_k or args.sweep_camera:
        rows = []
        base = dict(bvh=os.path.abspath(args.bvh), conditions=args.conditions,
                    frame_range=[motion["start"], motion["stop"]], fps=motion["fps"], **_provenance())
        if sweep_k:
            cells = [dict(keyframe_every=k, camera=(az, el, dist)) for k in sweep_k]
            label = lambda r: f"K={r['keyframe_every']}"
            title = f"{os.path.basename(args.bvh)}: keyframe spacing sweep ({args.conditions})"
        else:
            cells = [dict(distance_m=d, azimuth_deg=a, camera=(a, el, d)) for d in dists for a in azs]
            label = lambda r: f"{r['distance_m']:g}m {r['azimuth_deg']:g}d"
            title = f"{os.path.basename(args.bvh)}: camera sweep ({args.conditions})"
        for c in cells:
            cell = {k: v for k, v in c.items() if k != "camera"}
            out, _ = bench_once(args, motion, c["camera"], c.get("keyframe_every", every), N)
            rows.append(sweep_row(out, **cell))
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in rows[-1].items()
                              if k.startswith("ratio") or k in cell}))
            _write_json(json_out, dict(base, rows=rows, complete=False))  # a partial sweep survives
        _write_json(json_out, dict(base, rows=rows, complete=True,
                                   backdrop=out["backdrop"], motion_blur_shutter_frames=out["motion_blur_shutter_frames"]))
        if args.plot:
            sweep_plot(os.path.abspath(args.plot), rows, label, title)
        return 0
    out, pd = bench_once(args, motion, (az, el, dist), every, N)
    _write_json(json_out, out)
    print_table(out)
    if args.plot:
        write_plot(args.plot, out, pd, args)
    return 0


def _parse_settings_list(text, base, N):
    """--sweep-settings as a list of full settings dicts (each over --settings); one-line errors."""
    try:
        cells = json.loads(text)
    except ValueError as exc:
        raise ReenactError(f"--sweep-settings: not JSON ({exc})") from None
    if not isinstance(cells, list) or not cells or not all(isinstance(c, dict) for c in cells):
        raise ReenactError("--sweep-settings: expected a non-empty JSON list of objects")
    known = set(N.default_track_settings()) if N is not None else None
    out = []
    for c in cells:
        if known is not None and set(c) - known:
            raise ReenactError(f"--sweep-settings: unknown tracker setting {sorted(set(c) - known)[0]!r}")
        out.append(dict(base, **c))
    return out


def run_settings_sweep(args, motion, camera, every, N, base, cells, json_out):
    """Tuning: one film, the full tracker once per settings cell (paper mode skipped), a row each."""
    if N is None or args.no_tracker:
        raise ReenactError("--sweep-settings needs the tracker (./reenact build; no --no-tracker)")
    rows = []
    head = dict(bvh=os.path.abspath(args.bvh), conditions=args.conditions,
                frame_range=[motion["start"], motion["stop"]], fps=motion["fps"], keyframe_every=every,
                resolution=list(_parse_resolution(args.resolution)), samples=args.samples, base_settings=base)
    for i, c in enumerate(cells):
        out, _ = bench_once(args, motion, camera, every, N, verbose=i == 0, settings=c, modes=("full",))
        row = sweep_row(out, settings=c)
        row["tracker_warnings"] = out["tracker"]["full"]["warnings"]
        rows.append(row)
        print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()
                          if k.startswith("ratio") or k == "settings" or k.endswith("unsolved_frames")}))
        _write_json(json_out, dict(head, rows=rows, complete=False))  # a partial sweep survives
    _write_json(json_out, dict(head, rows=rows, complete=True, backdrop=out["backdrop"],
                               motion_blur_shutter_frames=out["motion_blur_shutter_frames"]))
    return 0


def _pyramid_fps(N, clip):
    """Decoding plus the tracker's image pyramids and gradients (its own floor), one thread."""
    t0 = time.perf_counter()
    c = N.Clip(clip)
    c.decode_all()
    dt = time.perf_counter() - t0
    return c.frame_count / dt if dt > 0 else None


def _native_dof(motion):
    try:
        from reenact import native
        N = native.require()
        rest = motion["rest"]
        return int(N.human_from_joints(list(rest), np.array(list(rest.values()))).nv)
    except Exception:  # noqa: BLE001
        return None


def scaled_camera(cam, s):
    """The same camera for frames resized by s (pixel centres at integers)."""
    c = dict(cam)
    c.update(f=cam["f"] * s, cx=(cam["cx"] + 0.5) * s - 0.5, cy=(cam["cy"] + 0.5) * s - 0.5,
             width=int(round(cam["width"] * s)), height=int(round(cam["height"] * s)))
    return c


def resized_clip(src_dir, n, size, out_dir):
    import cv2
    os.makedirs(out_dir, exist_ok=True)
    avi = os.path.join(out_dir, "clip.avi")
    if os.path.exists(avi):
        return avi
    tmp = avi + ".tmp.avi"
    writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"MJPG"), 30.0, size)
    for i in range(n):
        img = cv2.imread(os.path.join(src_dir, f"{i:04d}.png"))
        writer.write(cv2.resize(img, size, interpolation=cv2.INTER_AREA))
    writer.release()
    os.replace(tmp, avi)
    return avi


def _provenance():
    """When, at which commit and under what load a figure was measured: the README's speed
    sentence and benchmark tables are generated from these, so a figure measured before a tracker
    change says so."""
    def git(*a):
        r = subprocess.run(["git", "-C", ROOT, *a], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        return r.stdout.strip() if r.returncode == 0 else None

    dirty = git("status", "--porcelain", "--untracked-files=no", "--", "native", "addon/reenact")
    return dict(measured_at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), commit=git("rev-parse", "HEAD"),
                commit_date=git("log", "-1", "--format=%cI"), native_tree_dirty=bool(dirty),
                load_average=[round(x, 2) for x in os.getloadavg()], cpu_count=os.cpu_count())


def run_speed(args):
    """Frames per second of the `full` tracker against clip size and sample-point count, beside
    decoding alone, on one synthetic film (rendered once at 640x480, resized)."""
    from reenact.core import skeleton_map as SM
    frames = _parse_frames(args.frames)
    sizes = [_parse_resolution(x) for x in args.sizes.split(",")]
    try:
        points = [int(x) for x in args.points.split(",")]
    except ValueError:
        raise ReenactError(f"--points {args.points!r}: expected numbers, e.g. 250,500,1000") from None
    motion = prepare_motion(args.bvh, None, None, frames)
    J = motion["joints"]
    n = motion["rotations"].shape[0]
    cam = choose_camera(np.stack([J[k] for k in J], axis=1), 60.0, 10.0, None, 35.0, 640, 480,
                        "auto", motion["root"], motion["fps"])
    frames_dir, key, _ = render_film(motion, cam, 4)
    numbers = list(range(motion["start"], motion["stop"]))
    base = os.path.join(CACHE, key, f"clean-0-{motion['start']}-{motion['stop']}")
    apply_look(frames_dir, numbers, "clean", 0, base, motion["fps"])
    keyframes = keyframe_list(n, 30)
    N = tracker_available()
    load_at_start = [round(x, 2) for x in os.getloadavg()]
    rows = []
    for (w, h) in sizes:
        s = w / 640.0
        clip = resized_clip(base, n, (w, h), os.path.join(CACHE, key, f"speed-{w}x{h}-{motion['start']}-{motion['stop']}"))
        dec, _ = decode_fps(clip)
        row = dict(width=w, height=h, decode_fps=dec, track={})
        if N is not None:
            c = scaled_camera(cam, s)
            for pts in points:
                _, _, secs, info = run_tracker(N, "full", clip, motion, c, keyframes, {"max_points": pts})
                row["track"][str(pts)] = dict(track_fps=info.get("track_fps"),
                                             points_per_frame=info.get("points_per_frame"),
                                             status=info["status"], unsolved_frames=info["unsolved_frames"])
        rows.append(row)
        track_txt = "  ".join(
            f"{p}: {v['track_fps']:.1f} fps ({v['points_per_frame'] or 0:.0f} used"
            + (f", {v['status']} {v['unsolved_frames']} unsolved)" if v["status"] != "ok" else ")")
            for p, v in row["track"].items()) or "tracker n/a"
        print(f"{w}x{h}: decode {dec:.0f} fps   {track_txt}")
    out = dict(bvh=os.path.abspath(args.bvh), frames=n, keyframes=keyframes, rows=rows,
               dof=_native_dof(motion), threads=1, load_average_at_start=load_at_start, **_provenance())
    if args.json_out:
        _write_json(os.path.abspath(args.json_out), out)
    if N is None:
        log("reenact: bench: the tracker's Python API is not available yet: decoding only")
    return 0
