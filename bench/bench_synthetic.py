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
    p.add_argument("--keyframe-every", type=int, default=30,
                   help="a keyframe each K frames (0: the first frame only); default 30")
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
def render_film(motion, cam, samples, verbose=True):
    """Render (or reuse) the clip's frames. Returns the folder of NNNN.png (source frame numbers)."""
    from reenact.core import skeleton_map as SM
    numbers = np.arange(motion["start"], motion["stop"])
    rm = motion["rest_model"]
    rest = motion["rest"]
    mesh = {k: np.asarray(v, float) for k, v in SM.MESH_JOINTS.items()}
    leg = lambda J: np.mean([np.linalg.norm(J[f"{s}_knee"] - J[f"{s}_hip"]) +
                             np.linalg.norm(J[f"{s}_ankle"] - J[f"{s}_knee"]) for s in SM.SIDES])
    J = motion["joints"]
    pts = np.concatenate([J[k] for k in J])
    toe = np.minimum(J["left_toe"][:, 2], J["right_toe"][:, 2])
    ankle = np.minimum(J["left_ankle"][:, 2], J["right_ankle"][:, 2])
    scale = leg(rest) / leg(mesh)
    floor_z = float(np.percentile(np.minimum(toe - 0.03 * scale, ankle - 0.09 * scale), 2))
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
    # the cache key is what Blender is given (plus film.py): edits elsewhere that do not change
    # the scene keep the renders
    key = _sha(_file_bytes(FILM_SCRIPT), *(_array_bytes(arrays[k]) for k in sorted(arrays)))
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
    true poses at the keyframes. Returns (rotations (n, K, 4), root (n, 3), seconds, info).
    The timing covers opening the clip, decoding and tracking (one thread), as track_fps asks."""
    model = native_model(N, motion["rest"])
    n = motion["rotations"].shape[0]
    keys = {int(k): np.concatenate([motion["root"][k], motion["rotations"][k].reshape(-1)])
            for k in keyframes}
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
    K = motion["rotations"].shape[1]
    R = np.empty((n, K, 4))
    T = np.empty((n, 3))
    last = None
    unsolved = 0
    for i in range(n):
        r = i - first
        if 0 <= r < len(poses) and solved[r]:
            last = poses[r]
        elif last is None:  # nothing solved yet: hold the first keyframe's truth
            last = keys[min(keys)]
            unsolved += 1
        else:
            unsolved += 1
        T[i] = last[:3]
        R[i] = last[3:].reshape(K, 4)
    pts = np.asarray(res["points"], float)
    tracked = [i for i in range(len(pts)) if solved[i] and (i + first) not in keys]
    info = dict(track_fps=(n - unsolved) / secs if secs > 0 else None, seconds=secs, status=res["status"],
                error=res.get("error", ""), unsolved_frames=unsolved,
                points_per_frame=float(np.mean(pts[tracked])) if tracked else None,
                residual_median=float(np.nanmedian(np.asarray(res["residual"], float))))
    if res["status"] not in ("ok",):
        log(f"reenact: bench: tracker ({mode}) {res['status']}: {res.get('error', '')}")
    return R, T, secs, info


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
def run_synthetic(args):
    from reenact.core import skeleton_map as SM
    t_start = time.time()
    frames = _parse_frames(args.frames)
    W, H = _parse_resolution(args.resolution)
    az, el, dist = _parse_camera(args.camera)
    # --settings checked before any rendering (a typo must not cost a cold render)
    settings = tracker_settings(args)
    if settings and not args.no_tracker and tracker_available() is not None:
        known = tracker_available().default_track_settings()
        unknown = sorted(set(settings) - set(known))
        if unknown:
            raise ReenactError(f"--settings: unknown tracker setting {unknown[0]!r} (known: {', '.join(sorted(known))})")
    if args.lens <= 1:
        raise ReenactError(f"--lens {args.lens}: must be a focal length in mm")
    motion = prepare_motion(args.bvh, args.mapping, args.fps, frames)
    n = motion["rotations"].shape[0]
    J = motion["joints"]
    cam = choose_camera(np.stack([J[k] for k in J], axis=1), az, el, dist, args.lens, W, H,
                        args.follow, motion["root"], motion["fps"])
    log(f"reenact: bench: {os.path.basename(args.bvh)} frames {motion['start']}:{motion['stop']} at "
        f"{motion['fps']:g} fps, camera az {az:g} el {el:g} dist {cam['distance']:.2f} m, f {cam['f']:.0f} px, "
        f"{cam['motion']}")
    frames_dir, key, t_render = render_film(motion, cam, args.samples)
    numbers = list(range(motion["start"], motion["stop"]))
    look_dir = os.path.join(CACHE, key, f"{args.look}-{args.seed}-{motion['start']}-{motion['stop']}")
    clip, _ = apply_look(frames_dir, numbers, args.look, args.seed, look_dir, motion["fps"])
    write_truth(look_dir, motion, cam, list(SM.ROBOT_JOINTS))
    dec_fps, n_dec = decode_fps(clip)
    if n_dec != n:
        raise ReenactError(f"{clip}: decoded {n_dec} frames, expected {n}")
    keyframes = keyframe_list(n, args.keyframe_every)
    names = list(SM.SCORED_JOINTS)
    results = {}
    per_frame = {}
    est2d_for_plot = None
    Ri, Ti = interpolate_keyframes(motion["rotations"], motion["root"], keyframes)
    Ji = joints_from_pose(motion["rest_model"], Ri, Ti)
    e2, e3 = score(J, Ji, cam, keyframes, names)
    results["interp"] = summary(e2, e3, keyframes)
    per_frame["interp"] = np.median(e2, axis=1)
    est_joints = {"interp": Ji}
    N = None if args.no_tracker else tracker_available()
    track_info = {}
    if N is not None:
        for mode in ("full", "paper"):
            R, T, secs, info = run_tracker(N, mode, clip, motion, cam, keyframes, tracker_settings(args))
            Jt = joints_from_pose(motion["rest_model"], R, T)
            e2, e3 = score(J, Jt, cam, keyframes, names)
            results[mode] = summary(e2, e3, keyframes)
            results[mode]["seconds"] = secs
            per_frame[mode] = np.median(e2, axis=1)
            est_joints[mode] = Jt
            track_info[mode] = info
    elif not args.no_tracker:
        log("reenact: bench: the tracker's Python API is not available yet: baseline only")

    out = dict(
        bvh=os.path.abspath(args.bvh), frames=n, frame_range=[motion["start"], motion["stop"]],
        fps=motion["fps"], keyframes=keyframes, resolution=[W, H], look=args.look, seed=args.seed,
        camera=dict(azimuth=az, elevation=el, distance=cam["distance"], lens_mm=args.lens, f_px=cam["f"],
                    cx=cam["cx"], cy=cam["cy"], motion=cam["motion"],
                    cam_from_world_first=np.asarray(cam["cam_from_world"][0]).tolist()),
        samples=args.samples, clip=clip, truth=os.path.join(look_dir, "truth.json"),
        scored_joints=names, mocap_to_model_mm=motion["mocap_mm"],
        tracker_px_median=results.get("full", {}).get("px_median"),
        tracker_px_p90=results.get("full", {}).get("px_p90"),
        tracker_mpjpe_mm=results.get("full", {}).get("mpjpe_mm"),
        paper_px_median=results.get("paper", {}).get("px_median"),
        paper_mpjpe_mm=results.get("paper", {}).get("mpjpe_mm"),
        interp_px_median=results["interp"]["px_median"], interp_px_p90=results["interp"]["px_p90"],
        interp_mpjpe_mm=results["interp"]["mpjpe_mm"],
        track_fps=track_info.get("full", {}).get("track_fps"), decode_fps=dec_fps,
        decode_pyramid_fps=_pyramid_fps(N, clip) if N is not None else None,
        tracker=track_info, tracker_settings=tracker_settings(args),
        points_per_frame=track_info.get("full", {}).get("points_per_frame"),
        dof=int(N.human_from_joints(list(motion["rest"]), np.array(list(motion["rest"].values()))).nv)
        if N is not None else _native_dof(motion),
        render_seconds=t_render, total_seconds=None,
        per_frame_px_median={k: np.round(v, 3).tolist() for k, v in per_frame.items()},
        per_method=results,
    )
    out["total_seconds"] = time.time() - t_start
    _write_json(os.path.abspath(args.json_out), out)
    # table
    print(f"{'method':10s} {'2D median px':>13s} {'2D p90 px':>10s} {'MPJPE mm':>9s}  worst joint (median px)")
    for mode in ("full", "paper", "interp"):
        if mode in results:
            r = results[mode]
            w = int(np.argmax(r["per_joint_px_median"]))
            print(f"{mode:10s} {r['px_median']:13.2f} {r['px_p90']:10.2f} {r['mpjpe_mm']:9.1f}  "
                  f"{names[w]} {r['per_joint_px_median'][w]:.1f}")
    print(f"frames {n}, keyframes {keyframes}, decode {dec_fps:.0f} fps, "
          f"track {out['track_fps'] if out['track_fps'] else '-'} fps, render {t_render:.0f} s, "
          f"total {out['total_seconds']:.0f} s; mocap->model joints {motion['mocap_mm']:.1f} mm")
    if args.plot:
        show = "full" if "full" in est_joints else "interp"
        truth2d = {j: project(cam["cam_from_world"], cam["f"], cam["cx"], cam["cy"], J[j])[0] for j in names}
        est2d = {j: project(cam["cam_from_world"], cam["f"], cam["cx"], cam["cy"], est_joints[show][j])[0]
                 for j in names}
        plot(os.path.abspath(args.plot), per_frame, keyframes, look_dir, numbers, truth2d, est2d,
             f"{os.path.basename(args.bvh)}  {W}x{H} {args.look}  overlay: green truth, red {show}",
             {m: f"{m} ({i['status']}: {i['unsolved_frames']} frames held)" for m, i in track_info.items()
              if i["status"] != "ok"})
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
    """When, at which commit and under what load a speed figure was measured: the README's speed
    sentence is generated from these, and a table measured before a tracker change says so."""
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
