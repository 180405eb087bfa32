"""The demo's steps outside Blender (`./reenact demo`, sample_scenes/monster_and_heroine).

Sources -> shots -> tracked (or keyframed) poses, each cached under out/demo/cache/ by a hash of
its inputs:
- the walk: the man in the black coat in vtest.avi (real footage), 2D joint markers at four
  keyframes aligned into 3D poses (trackjob.align, facing his walking direction), put on the
  floor, then tracked with floor-contact and straight-walk scene constraints;
- the hit: a punch (Bandai Namco mocap) rendered as an old film by the synthetic-film benchmark
  (bench_synthetic: MakeHuman mesh, Cycles, film look), tracked from a few keyframes;
- the fall and the turn: made from keyframes (fall.keyframes.json), no film shows them.
Everything here is plain Python + numpy + OpenCV (the native module for tracking); the Blender
side (library, compose, modify, render) is jobs/demo_blender.py.
"""
import hashlib
import json
import math
import os
import time
import tomllib

import numpy as np

from cli.common import ReenactError, log
from reenact.core import fileio
from reenact.core import shot as shotfmt
from bench import bench_synthetic as bs
from reenact.core import skeleton_map as SM
from reenact.core import shot as shotfmt, trackjob as TJ, quat as Q
from reenact.core import trackjob as TJ
from reenact import native
from reenact.core import keypoints as KP
from reenact.core import quat as Q
from reenact.core import skeleton_map as SM, trackjob as TJ
from reenact.core import motion as M, quat as Q, trackjob as TJ, warp

# the repository, also when the add-on is imported through Blender's scripts-folder symlink
ROOT = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
SCENE_DIR = os.path.join(ROOT, "sample_scenes", "monster_and_heroine")
WORK = os.path.join(ROOT, "out", "demo")
CACHE = os.path.join(WORK, "cache")
SCENE_FPS = 24.0


def _say(msg):
    log(f"reenact: demo: {msg}")


def _sha(*parts):
    h = hashlib.sha1()
    for p in parts:
        h.update(p if isinstance(p, bytes) else json.dumps(p, sort_keys=True, default=str).encode())
        h.update(b"|")
    return h.hexdigest()[:16]


def _file_key(path):
    """Cheap identity of a big input file (clips): size + mtime; small text files by content."""
    st = os.stat(path)
    if st.st_size < 1 << 20:
        with open(path, "rb") as f:
            return f.read()
    return f"{os.path.abspath(path)}:{st.st_size}:{int(st.st_mtime)}"


def write_json(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with fileio.atomic_write(path) as f:
        json.dump(data, f)


def read_json(path, what):
    try:
        return shotfmt.load_json(path, what)
    except shotfmt.ShotError as exc:
        raise ReenactError(str(exc)) from None


# -- the hit clip: a keyframed punch filmed by the benchmark's body ---------------------------

def hit_clip(recipe_path):
    """Render (or reuse) the hit clip. Returns {clip, truth, fps, frames, camera, seconds}."""
    r = read_json(recipe_path, "hit clip recipe")
    bvh = os.path.normpath(os.path.join(os.path.dirname(recipe_path), r["bvh"]))
    if not os.path.exists(bvh):
        raise ReenactError(f"{recipe_path}: bvh: {bvh} not found (the shared mocap data is absent)")
    t0 = time.monotonic()
    frames = tuple(r["frames"])
    motion = bs.prepare_motion(bvh, None, float(r["fps"]), frames)
    J = motion["joints"]
    az, el, dist = r["camera"]
    W, H = r["resolution"]
    cam = bs.choose_camera(np.stack([J[k] for k in J], axis=1), az, el, dist, r.get("lens", 35.0), W, H,
                           "off", motion["root"], motion["fps"])
    frames_dir, key, t_render = bs.render_film(motion, cam, int(r.get("samples", 4)))
    numbers = list(range(motion["start"], motion["stop"]))
    look_dir = os.path.join(bs.CACHE, key, f"{r['look']}-{r.get('seed', 0)}-{motion['start']}-{motion['stop']}")
    clip = os.path.join(look_dir, "clip.avi")
    truth = os.path.join(look_dir, "truth.json")
    if not (os.path.exists(clip) and os.path.exists(truth)):
        bs.apply_look(frames_dir, numbers, r["look"], int(r.get("seed", 0)), look_dir, motion["fps"])
        bs.write_truth(look_dir, motion, cam, list(SM.ROBOT_JOINTS))
    return {"clip": clip, "truth": truth, "fps": motion["fps"], "frames": len(numbers),
            "seconds": time.monotonic() - t0, "rendered_seconds": t_render, "recipe": r}


def hit_shot(info):
    """The hit clip as a shot: the film's camera, the filmed body's rest joints as the model,
    the true pose at every `keyframe_every`-th frame as the artist's keyframes (frame 1 = first)."""

    truth = read_json(info["truth"], "truth file")
    cam = truth["camera"]
    segs = truth["segments"]
    every = int(info["recipe"].get("keyframe_every", 10))
    n = len(truth["frames"])
    picks = sorted(set(list(range(0, n, every)) + [n - 1]))
    keyframes = []
    for i in picks:
        p = truth["frames"][i]["pose"]
        keyframes.append({"frame": i + 1, "root_translation": p["root_translation"],
                          "rotations": {s: q for s, q in zip(segs, p["rotations"])}})
    per_frame = [fr.get("cam_from_world", cam.get("cam_from_world")) for fr in truth["frames"]]
    moving = any(np.abs(np.asarray(m) - np.asarray(per_frame[0])).max() > 1e-9 for m in per_frame)
    shot = {"reenact_shot": 1, "clip": info["clip"], "frame_range": [1, n], "fps": info["fps"],
            "camera": dict(shotfmt.camera_from_film(cam, per_frame[0]),
                           cam_from_world_per_frame={str(i + 1): m for i, m in enumerate(per_frame)} if moving else {}),
            "model": {"joints": truth["rest_joints"]}, "keyframes": keyframes,
            "settings": {"mode": "FULL", "pyramid_levels": 4}}
    return shotfmt.validate(shot, info["truth"])


# -- the walk from vtest.avi ---------------------------------------------------------------------

def walk_shot(align_path, constraints_path):
    """The vtest shot with its marker frames aligned into keyframes (facing the direction the
    markers move, then put on the floor along the camera ray) and the scene constraints."""

    try:
        shot = shotfmt.load(align_path, constraints_path=constraints_path)
    except shotfmt.ShotError as exc:
        raise ReenactError(str(exc)) from None
    if not os.path.exists(shot["clip"]):
        raise ReenactError(f"{align_path}: clip {shot['clip']} not found (Debian package opencv-doc)")
    desc = TJ.describe_spec(shot["model"])
    model = TJ.native_model(shot["model"])
    N = TJ._n()
    markers = sorted(shot["markers"], key=lambda m: m["frame"])
    # heading: the walker faces where the pelvis markers go (image x -> world x for this camera)
    first, last = markers[0]["joints"], markers[-1]["joints"]
    dx = np.mean([last[k][0] - first[k][0] for k in ("left_hip", "right_hip") if k in first and k in last])
    cfw = np.asarray(shot["camera"]["cam_from_world"], float)
    world_dir = np.linalg.inv(cfw)[:3, 0] * np.sign(dx)       # camera x axis in world
    yaw = math.atan2(world_dir[1], world_dir[0]) - math.atan2(-1.0, 0.0)  # rest faces -Y
    R0 = np.asarray(model.world_from_segment_rest(0))[:3, :3]
    q_yaw = Q.from_matrix(R0.T @ Q.to_matrix([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]) @ R0)
    keyframes = []
    for m in markers:
        init = TJ.initial_pose_in_view(desc, shot["camera"], m)
        init["rotations"] = {"pelvis": [float(x) for x in q_yaw]}
        try:
            pose, err = TJ.align(desc, shot["camera"], TJ.shot_cam(shot, m["frame"]), m["joints"], init)
        except ValueError as exc:
            raise ReenactError(f"{align_path}: markers at frame {m['frame']}: {exc}") from None
        pose = on_floor(model, N, shot, m["frame"], pose)
        keyframes.append(dict(pose, frame=m["frame"], aligned_error_px=err))
        _say(f"vtest frame {m['frame']}: aligned from {len(m['joints'])} markers ({err:.2f} px)")
    shot["keyframes"] = keyframes
    shot["markers"] = []
    # straight walk along the keyframes' pelvis line
    a = np.asarray(keyframes[0]["root_translation"]); b = np.asarray(keyframes[-1]["root_translation"])
    d = (b - a)[:2] / max(1e-9, np.linalg.norm((b - a)[:2]))
    for c in shot["constraints"]:
        if c["type"] == "straight_walk":
            c["direction"] = [float(d[0]), float(d[1]), 0.0]
    return shot


def on_floor(model, N, shot, frame, pose):
    """Slide a pose along the camera ray through its pelvis until its lowest foot point touches
    z = 0 (the floor): one view leaves the depth to the body's size in pixels, which a few
    pixels of marker error change by a few per cent; the floor fixes it."""

    p = TJ.to_native_pose(model, pose)
    names, P = N.joint_positions(model, p)
    J = dict(zip(names, np.asarray(P)))
    lowest = min(J["left_toe"][2], J["right_toe"][2], J["left_ankle"][2] - 0.06, J["right_ankle"][2] - 0.06)
    cfw = np.asarray(TJ.shot_cam(shot, frame), float)
    centre = -cfw[:3, :3].T @ cfw[:3, 3]
    ray = np.asarray(pose["root_translation"]) - centre
    ray /= np.linalg.norm(ray)
    t = -lowest / ray[2]
    out = dict(pose)
    out["root_translation"] = [float(x) for x in np.asarray(pose["root_translation"]) + t * ray]
    return out


# -- the walk from the old silent film (the default) ---------------------------------------------

def detector_python():
    """The detector venv's python: requirements/ensure_venv.sh makes .venv/detect from the pinned
    requirements/detect.txt on a fresh machine (once; a few minutes), then just names it."""
    import subprocess

    script = os.path.join(ROOT, "requirements", "ensure_venv.sh")
    out = subprocess.run([script, "detect"], stdout=subprocess.PIPE, text=True)  # its progress on stderr
    lines = out.stdout.strip().splitlines()
    if out.returncode != 0 or not lines:
        raise ReenactError(f"{script} detect failed (exit {out.returncode}): the keypoint detector's venv")
    return lines[-1]


def _marker_box(joints, size, pad_x=0.3, pad_y=0.1):
    P = np.asarray(list(joints.values()), float)
    (x0, y0), (x1, y1) = P.min(0), P.max(0)
    h = max(y1 - y0, 1.0)
    x0, x1 = max(0.0, x0 - pad_x * h), min(size[0], x1 + pad_x * h)
    y0, y1 = max(0.0, y0 - pad_y * h), min(size[1], y1 + pad_y * h)
    return [int(x0), int(y0), int(math.ceil(x1 - x0)), int(math.ceil(y1 - y0))]


def oldfilm_shot(shot_path, detect=True):
    """The old-film walk as the tracker's shot: the markers' frames aligned into keyframes, the
    camera estimated from them (the shot gives none), and the keypoint detector's joints over the
    frame range as 2D evidence (shot["keypoints"], cached by clip and settings). Returns (shot,
    info) with the camera report, the detector ROI and the truth file that judges the walk."""

    raw = read_json(shot_path, "shot file")
    try:
        shot = shotfmt.load(shot_path)
    except shotfmt.ShotError as exc:
        raise ReenactError(str(exc)) from None
    if not os.path.exists(shot.get("clip", "")):
        raise ReenactError(f"{shot_path}: clip {shot.get('clip')} not found (the old film is read in place "
                           "from ../shared/data/video; `./reenact demo --walk vtest` uses vtest.avi instead)")
    if not shot["markers"]:
        raise ReenactError(f"{shot_path}: no markers (the keyframes' 2D joints)")
    clip = TJ.open_clip(shot["clip"], 1)
    size = (clip.width, clip.height)
    try:
        if shot.get("camera") is None:
            shot["camera"], cam_report = TJ.estimate_camera(shot, size)
        else:
            cam_report = {"given": True}
        keys = TJ.keyframes_with_markers(shot)
    except ValueError as exc:
        raise ReenactError(f"{shot_path}: {exc}") from None
    for k in keys:
        _say(f"old film frame {k['frame']}: aligned keyframe"
             + (f" ({k['aligned_error_px']:.2f} px)" if "aligned_error_px" in k else ""))
    shot = dict(shot, keyframes=keys, markers=[])
    a, b = shot["frame_range"]
    truth = raw.get("truth")
    truth = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(shot_path)), truth)) if truth else None
    if not detect:
        return shot, {"camera": cam_report, "roi": None, "truth": truth, "detector": None}
    roi = (raw.get("detect") or {}).get("roi", "auto")
    if roi == "auto":
        first = min(raw["markers"], key=lambda m: m["frame"])
        roi = _marker_box(first["joints"], size)
    kp_path = os.path.join(WORK, "oldfilm_walk.kp.json")
    t0 = time.monotonic()
    try:
        det = KP.run_detector(shot["clip"], kp_path, frame_range=(a, b), roi=tuple(roi),
                              python=detector_python(), cache_dir=os.path.join(CACHE, "keypoints"))
    except KP.KeypointError as exc:
        raise ReenactError(f"{shot_path}: detector: {exc}") from None
    found = sum(1 for js in det["frames"].values() if js)
    _say(f"detector: joints at {found}/{b - a + 1} frames "
         f"({'cached' if det.get('cached') else f'{time.monotonic() - t0:.1f} s'}; ROI {roi})")
    # the tracker's cache key is the shot: leave out what changes between runs of the same input
    shot["keypoints"] = {k: v for k, v in det.items() if k != "cached"}
    return shot, {"camera": cam_report, "roi": roi, "truth": truth, "detector": det}


def check_truth(shot, result, truth_path, det=None):
    """The tracked walk judged on the hand-annotated truth (bench/footage's file and scorer):
    only its judged frames (never a truth keyframe, never a tuning frame) inside the walk that
    are not the walk's own keyframes; the 12 limb joints. Beside it the keyframes' interpolation
    (what the artist has without the tracker) and the detector alone. Each frame carries the
    walk's label there (tracked / interpolated / held), and the walk is also scored per label."""
    from bench.footage import scoring

    truth = read_json(truth_path, "truth file")
    a, b = shot["frame_range"]
    keys = {k["frame"] for k in shot["keyframes"]}
    frames = [f for f in scoring.truth_frames(truth, "judge") if a <= f <= b and f not in keys]
    excluded = {"truth_keyframes": [int(f) for f in truth.get("keyframes", []) if a <= int(f) <= b],
                "tuning_frames": [int(f) for f in truth.get("tuning_frames", []) if a <= int(f) <= b]}
    if not frames:
        raise ReenactError(f"{truth_path}: no judged frame inside the walk (frames {a}-{b})")
    labels = frame_labels(result)
    model = TJ.native_model(shot["model"])
    interp = {fr["frame"]: fr for fr in interpolate(shot, a, b)}
    got = {fr["frame"]: fr for fr in result["frames"]}
    pred = {"walk": {}, "interpolated": {}}
    for f in frames:
        cam = TJ.native_camera(shot["camera"], TJ.shot_cam(shot, f))
        pred["walk"][f] = TJ.project_joints(model, cam, TJ.to_native_pose(model, got[f]))
        pred["interpolated"][f] = TJ.project_joints(model, cam, TJ.to_native_pose(model, interp[f]))
    if det is not None:
        pred["detector"] = {int(f): {j: v[:2] for j, v in js.items()} for f, js in det["frames"].items()}
    rows = {m: scoring.joint_errors(p, truth, frames) for m, p in pred.items()}
    per = {}
    for f in frames:
        row = {"label": labels[f]}
        for m, (r, missing) in rows.items():
            e = [x[2] for x in r if x[0] == f]
            row[f"{m}_px"] = float(np.mean(e)) if e else None  # no answer stays None, never 0
        per[f] = row
    methods = {m: scoring.summary(r, missing) for m, (r, missing) in rows.items()}
    by_label = {}
    for lab in LABELS:
        fs = {f for f in frames if labels[f] == lab}
        if fs:
            r, missing = rows["walk"]
            by_label[lab] = dict(scoring.summary([x for x in r if x[0] in fs], [x for x in missing if x[0] in fs]),
                                 frames=sorted(fs))
    return {"source": shot["clip"], "truth": truth_path, "frame_range": [a, b], "fps": shot.get("fps"),
            "keyframes": sorted(keys), "judged_frames": frames, "excluded": excluded,
            "joints": list(scoring.LIMB_JOINTS), "labels": label_counts(labels),
            "methods": methods, "walk_by_label": by_label, "frames": per,
            "method": result["method"], "detector_in_tracker": det is not None and result["method"] == "tracker"}


# -- tracking (cached) ---------------------------------------------------------------------------

def tracker_ready():
    try:
        N = native.require()
    except Exception:  # noqa: BLE001 - absence reported by the caller
        return False
    return hasattr(N, "track")


def native_track(shot, a, b, progress=None):
    """The shot through the one tracker path (core.trackjob.track: its crop, scene constraints
    and keyframes) over frames a..b; per-frame poses in the shot's 1-based frames.
    `progress(fraction, message)` as trackjob's."""

    model = TJ.native_model(shot["model"])
    res = TJ.track(shot, (a, b), progress=progress)
    if res["status"] not in ("ok",):
        _say(f"tracker status {res['status']}: {res['error'] or ''}")
    for w in res["warnings"]:
        _say(f"tracker: {w}")
    frames = [{k: fr[k] for k in ("frame", "root_translation", "rotations", "residual", "points", "confidence")}
              for fr in res["frames"]]
    if not frames:
        raise ReenactError(f"tracking {shot['clip']}: no frame solved ({res['status']}: {res['error'] or ''})")
    frames, rejected = plausible(shot, model, frames, a, b)
    if rejected:
        _say(f"tracked frames {rejected} rejected: their joints land more than 12 % of the body's "
             "height in pixels from the keyframes' interpolation (a lost track)")
    return fill_unsolved(frames, a, b), res["status"], res["error"] or ""


def plausible(shot, model, frames, a, b, fraction=0.12):
    """Drop tracked frames whose projected joints are, by median, farther than `fraction` of the
    actor's height in pixels from the keyframes' interpolation: a track that was lost (limbs
    flung away, body fallen over) between sound keyframes. Returns (kept frames, rejected)."""

    keys = {k["frame"] for k in shot["keyframes"]}
    interp = {fr["frame"]: fr for fr in interpolate(shot, a, b)}
    kept, rejected = [], []
    for fr in frames:
        f = fr["frame"]
        if f in keys:
            kept.append(fr)
            continue
        cam = TJ.native_camera(shot["camera"], TJ.shot_cam(shot, f))
        got = TJ.project_joints(model, cam, TJ.to_native_pose(model, fr))
        ref = TJ.project_joints(model, cam, TJ.to_native_pose(model, interp[f]))
        names = [n for n in ref if n in got]
        ys = np.array([ref[n][1] for n in names])
        d = np.median([np.hypot(got[n][0] - ref[n][0], got[n][1] - ref[n][1]) for n in names])
        if d <= fraction * max(1.0, np.ptp(ys)):
            kept.append(fr)
        else:
            rejected.append(f)
    return kept, rejected


def fill_unsolved(frames, a, b):
    """Frames the tracker left unsolved (a diverged interval) slerped between the solved ones
    around them (keyframes are always solved), marked `solved: False`, residual NaN."""

    have = {fr["frame"]: dict(fr, solved=True, label="tracked") for fr in frames}
    known = sorted(have)
    out = []
    for f in range(a, b + 1):
        if f in have:
            out.append(have[f])
            continue
        lo = max([k for k in known if k < f], default=known[0])
        hi = min([k for k in known if k > f], default=known[-1])
        # before the first / after the last solved frame there is nothing to slerp towards
        label = "held" if f < known[0] or f > known[-1] else "interpolated"
        u = 0.0 if hi == lo else (f - lo) / (hi - lo)
        A, B = have[lo], have[hi]
        rots = {s: [float(x) for x in Q.slerp(np.asarray(A["rotations"][s]), np.asarray(B["rotations"][s]), u)]
                for s in A["rotations"]}
        root = (1 - u) * np.asarray(A["root_translation"]) + u * np.asarray(B["root_translation"])
        out.append({"frame": f, "root_translation": [float(x) for x in root], "rotations": rots,
                    "residual": float("nan"), "points": 0, "solved": False, "label": label})
    return out


LABELS = ("keyframe", "tracked", "interpolated", "held")


def frame_labels(result):
    """{frame: label} for a walk: 'keyframe' (the artist's aligned pose), 'tracked' (solved by
    the tracker), 'interpolated' (slerped between solved frames: the tracker lost or rejected
    it, or no tracker), 'held' (outside the solved frames: the nearest solved pose repeated)."""
    keys = set(result["keyframes"])
    out = {}
    for fr in result["frames"]:
        f = fr["frame"]
        if f in keys:
            out[f] = "keyframe"
        elif "label" in fr:
            out[f] = fr["label"]
        else:  # the interpolation baseline (no tracker) or a result cached before labels
            out[f] = "tracked" if fr.get("solved", False) else "interpolated"
    return out


def label_counts(labels):
    return {k: sum(1 for v in labels.values() if v == k) for k in LABELS}


def track(name, shot, force_interpolate=False):
    """Per-frame poses of a shot: {"frames": [{frame, root_translation, rotations, residual,
    points}], "method", "seconds", "keyframes"}; cached by the shot's content and clip."""
    method = "tracker" if tracker_ready() and not force_interpolate else "interpolated"
    native_so = [os.path.join(ROOT, "addon", "reenact", f) for f in os.listdir(os.path.join(ROOT, "addon", "reenact"))
                 if f.startswith("_native")]
    key = _sha(name, method, "gate-0.12", "labels-1", shot, _file_key(shot["clip"]),
               [int(os.path.getmtime(p)) for p in native_so] if method == "tracker" else 0)
    path = os.path.join(CACHE, f"track-{name}-{key}.json")
    if os.path.exists(path):
        with open(path) as f:
            out = json.load(f)
        out["cached"] = True
        return out
    a, b = shot["frame_range"]
    t0 = time.monotonic()
    if method == "tracker":
        last = [time.monotonic()]

        def native_progress(_fraction, message):
            if time.monotonic() - last[0] > 5:
                last[0] = time.monotonic()
                _say(f"track {name}: {message}")
            return True
        try:
            frames, status, error = native_track(shot, a, b, native_progress)
        except (ValueError, RuntimeError, IndexError) as exc:
            raise ReenactError(f"tracking {name}: {exc}") from None
        solved = sum(1 for fr in frames if fr.get("solved"))
        if solved < len(frames):
            _say(f"track {name}: {status} ({error}); {solved}/{len(frames)} frames tracked, "
                 "the others interpolated between them")
    else:
        _say(f"track {name}: the tracker's Python API is not available: keyframes interpolated")
        frames = interpolate(shot, a, b)
    solved = [fr["frame"] for fr in frames if fr.get("solved", method != "tracker")]
    out = {"name": name, "method": method, "frames": frames, "seconds": time.monotonic() - t0,
           "solved_frames": solved,
           "keyframes": [k["frame"] for k in shot["keyframes"]], "fps": shot.get("fps", SCENE_FPS),
           "key": key}
    write_json(path, out)
    out["cached"] = False
    return out


def check_markers(shot, frames, check_path):
    """The tracked walk measured on real footage: 2D joint markers placed by eye at frames the
    tracker never saw (`vtest_walk.check.json`), against the model's projected joints. Returns
    {frame: {"tracked": px, "interpolated": px, "joints": n}} (mean distance over the joints)
    and the means, so tracking is judged against simply interpolating the keyframes."""

    check = read_json(check_path, "held-out markers")
    model = TJ.native_model(shot["model"])
    got = {fr["frame"]: fr for fr in frames}
    a, b = shot["frame_range"]
    interp = {fr["frame"]: fr for fr in interpolate(shot, a, b)}
    keys = {k["frame"] for k in shot["keyframes"]}
    per = {}
    groups = {"head": ("head_top", "head", "neck"),
              "torso": ("left_shoulder", "right_shoulder", "left_hip", "right_hip"),
              "legs": ("left_knee", "right_knee", "left_ankle", "right_ankle", "left_toe", "right_toe"),
              "wrists": ("left_wrist", "right_wrist")}
    by_group = {g: {"tracked": [], "interpolated": []} for g in groups}
    for m in check.get("markers", []):
        f = int(m["frame"])
        if f in keys or f not in got:
            continue  # a keyframe is exact by construction; outside the shot nothing to compare
        cam = TJ.native_camera(shot["camera"], TJ.shot_cam(shot, f))
        row = {}
        for label, fr in (("tracked", got[f]), ("interpolated", interp[f])):
            uv = TJ.project_joints(model, cam, TJ.to_native_pose(model, fr))
            dj = {j: math.hypot(uv[j][0] - xy[0], uv[j][1] - xy[1]) for j, xy in m["joints"].items() if j in uv}
            row[label] = float(np.mean(list(dj.values()))) if dj else float("nan")
            row["joints"] = len(dj)
            for g, names in groups.items():
                by_group[g][label] += [dj[j] for j in names if j in dj]
        per[f] = row
    if not per:
        raise ReenactError(f"{check_path}: no held-out marker frame inside the shot (frames {a}-{b}, "
                           f"keyframes {sorted(keys)})")
    mean = {k: float(np.mean([r[k] for r in per.values()])) for k in ("tracked", "interpolated")}
    group_mean = {g: {k: float(np.mean(v)) for k, v in d.items() if v} for g, d in by_group.items()}
    # frames that chose the demo's settings, frames that chose other things (interval start, outline
    # term), frames that never chose anything (check.json "chose" / "never_chose")
    demo = [f for f in check.get("chose", {}).get("demo_settings", []) if f in per]
    never = [f for f in check.get("never_chose", []) if f in per]
    other = [f for f in per if f not in demo and f not in never]
    split = {name: {k: float(np.mean([per[f][k] for f in fs])) for k in ("tracked", "interpolated")} | {"frames": fs}
             for name, fs in (("demo_settings", demo), ("other_choices", other), ("never_chose", never)) if fs}
    return {"frames": per, "mean": mean, "groups": group_mean, "split": split, "seen_clip": not never,
            "path": check_path}


def interpolate(shot, a, b):
    """Keyframe poses slerped in between (the baseline when no tracker is built)."""
    ks = shot["keyframes"]
    segs = list(ks[0]["rotations"])
    frames = []
    for f in range(a, b + 1):
        lo = max([k for k in ks if k["frame"] <= f], key=lambda k: k["frame"], default=ks[0])
        hi = min([k for k in ks if k["frame"] >= f], key=lambda k: k["frame"], default=ks[-1])
        t = 0.0 if hi["frame"] == lo["frame"] else (f - lo["frame"]) / (hi["frame"] - lo["frame"])
        rots = {s: [float(x) for x in Q.slerp(np.asarray(lo["rotations"][s]), np.asarray(hi["rotations"][s]), t)]
                for s in segs}
        root = (1 - t) * np.asarray(lo["root_translation"]) + t * np.asarray(hi["root_translation"])
        frames.append({"frame": f, "root_translation": [float(x) for x in root], "rotations": rots,
                       "residual": float("nan")})
    return frames


# -- poses -> the scene's frame rate and body -----------------------------------------------------

def resample(frames, src_fps, dst_fps=SCENE_FPS):
    """Per-frame poses at another frame rate (slerp / lerp), first frame kept; returns a list."""
    n = len(frames)
    segs = list(frames[0]["rotations"])
    R = np.array([[fr["rotations"][s] for s in segs] for fr in frames], float)
    R = Q.make_continuous(R, axis=0)
    T = np.array([fr["root_translation"] for fr in frames], float)
    m = int(math.floor((n - 1) * dst_fps / src_fps + 1e-6)) + 1
    out = []
    for j in range(m):
        x = j * src_fps / dst_fps
        i = min(int(x), n - 2)
        t = x - i
        rots = Q.slerp(R[i], R[i + 1], np.full(len(segs), t))
        out.append({"root_translation": [float(v) for v in (1 - t) * T[i] + t * T[i + 1]],
                    "rotations": {s: [float(v) for v in rots[k]] for k, s in enumerate(segs)}})
    return out


def retarget(poses, src_rest_joints, src_height, dst_height):
    """Poses of one body onto the standard human of another height: the same world rotations of
    every segment (through the rest frames of both), the root scaled by the leg lengths."""

    N = TJ._n()
    dst_model = N.standard_human(float(dst_height))
    names, P = N.standard_human_joints(float(dst_height))
    dst_rest = {k: np.asarray(p) for k, p in zip(names, P)}
    dst = SM.RestModel(dst_rest, [np.asarray(dst_model.world_from_segment_rest(k))[:3, :3]
                                  for k in range(len(dst_model))])
    if src_rest_joints is None:  # already the standard human: only the size changes
        src_rest = {k: v * (src_height / dst_height) for k, v in dst_rest.items()}
        src = SM.RestModel(src_rest, dst.rest_rot)
    else:
        src_rest = {k: np.asarray(v, float) for k, v in src_rest_joints.items()}
        src = SM.RestModel(src_rest)
    segs = src.names
    Qs = np.array([[p["rotations"].get(s, [1, 0, 0, 0]) for s in segs] for p in poses], float)
    D = src.deltas_from_local(Qs)
    Qd = dst.local_from_deltas(D)
    leg = lambda J: np.linalg.norm(np.asarray(J["left_hip"]) - J["left_knee"]) + np.linalg.norm(
        np.asarray(J["left_knee"]) - J["left_ankle"])
    s = leg(dst_rest) / leg(src_rest)
    floor = min(src_rest["left_toe"][2], src_rest["left_ankle"][2] - 0.06)
    dst_floor = min(dst_rest["left_toe"][2], dst_rest["left_ankle"][2] - 0.06)
    out = []
    for i, p in enumerate(poses):
        t = np.asarray(p["root_translation"], float)
        t = np.array([t[0] * s, t[1] * s, (t[2] - floor) * s + dst_floor])
        out.append({"root_translation": [float(x) for x in t],
                    "rotations": {n: [float(x) for x in Qd[i, k]] for k, n in enumerate(segs)}})
    return out


def keyframed(spec_path, height):
    """Poses of a keyframe file (fall.keyframes.json: per key a frame, the root offset from the
    standing pelvis, rotations as rotation vectors in degrees in each segment's rest frame) on
    the standard human of `height`, splined by core.warp.motion_from_keyframes."""

    spec = read_json(spec_path, "keyframe file")
    N = TJ._n()
    model = N.standard_human(float(height))
    skel = M.skeleton_from_model(model)
    segs = list(model.segment_names)
    pelvis = np.asarray(model.world_from_segment_rest(0))[:3, 3]
    scale = float(height) / 1.75
    keys = []
    for i, k in enumerate(spec.get("keys") or []):
        rots = np.tile([1.0, 0, 0, 0], (len(segs), 1))
        for seg, rv in (k.get("rotations") or {}).items():
            if seg not in segs:
                raise ReenactError(f"{spec_path}: keys[{i}].rotations: no segment '{seg}' "
                                   f"(segments: {', '.join(segs)})")
            rots[segs.index(seg)] = Q.exp(np.radians(np.asarray(rv, float)))
        root = pelvis + scale * np.asarray(k.get("root", [0, 0, 0]), float)
        keys.append((int(k["frame"]), rots, root))
    if len(keys) < 2:
        raise ReenactError(f"{spec_path}: needs at least two keys")
    motion = warp.motion_from_keyframes(skel, keys, fps=float(spec.get("fps", SCENE_FPS)))
    return [{"root_translation": [float(x) for x in motion.root_translation[i]],
             "rotations": {s: [float(x) for x in motion.rotations[i, k]] for k, s in enumerate(segs)}}
            for i in range(motion.n_frames)], spec


# -- the figure a person judges the tracking by ----------------------------------------------------

EDGES = [("head_top", "head"), ("head", "neck"), ("neck", "left_shoulder"), ("neck", "right_shoulder"),
         ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"), ("right_shoulder", "right_elbow"),
         ("right_elbow", "right_wrist"), ("neck", "chest"), ("chest", "abdomen"), ("abdomen", "pelvis"),
         ("pelvis", "left_hip"), ("pelvis", "right_hip"), ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
         ("left_ankle", "left_toe"), ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
         ("right_ankle", "right_toe")]


def tracking_figure(shot, result, markers, out_png, picks=None, held_out=None, check=None):
    """A PNG: the tracked model (solids outline + skeleton; left side green, right side orange)
    drawn over the clip's frames at a few frames, zoomed on the actor, with the 2D markers where
    there are some (the held-out markers in yellow, with the model's error against them from
    `check`), above the per-frame residual curve (keyframes marked)."""
    import cv2

    N = TJ._n()
    model = TJ.native_model(shot["model"])
    cam_spec = shot["camera"]
    cap = cv2.VideoCapture(shot["clip"])
    frames = {fr["frame"]: fr for fr in result["frames"]}
    labels = frame_labels(result)
    a, b = min(frames), max(frames)
    picks = picks or sorted(set(int(round(x)) for x in np.linspace(a, b, 6)))
    tiles = []
    for f in picks:
        cap.set(cv2.CAP_PROP_POS_FRAMES, f - 1)
        ok, img = cap.read()
        if not ok:
            raise ReenactError(f"{shot['clip']}: cannot read frame {f}")
        cam = TJ.native_camera(cam_spec, TJ.shot_cam(shot, f))
        p = TJ.to_native_pose(model, frames[f])
        uv = TJ.project_joints(model, cam, p)
        # solids as point clouds along each segment: a silhouette of the model
        W = np.asarray(N.forward_kinematics(model, p))
        over = img.copy()
        for k in range(len(model)):
            so = model.solid(k)
            L = float(so["length"])
            rb, rt = np.asarray(so["radii_base"]), np.asarray(so["radii_tip"])
            ts = np.linspace(0, 1, 12)
            ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
            pts = []
            for t in ts:
                r = (1 - t) * rb + t * rt
                if so["type"] == "ellipsoid":
                    r = r * math.sqrt(max(0.0, 1 - (2 * t - 1) ** 2))
                for a_ in ang:
                    pts.append([r[0] * math.cos(a_), t * L, r[1] * math.sin(a_)])
            pts = np.asarray(pts) @ W[k][:3, :3].T + W[k][:3, 3]
            px, depth = cam.project(pts)
            name = model.segment_names[k]
            col = (60, 200, 60) if name.endswith(".L") else (40, 140, 255) if name.endswith(".R") else (230, 200, 60)
            hull = cv2.convexHull(np.asarray(px, np.float32).reshape(-1, 1, 2).astype(np.int32))
            cv2.fillConvexPoly(over, hull, col)
        img = cv2.addWeighted(over, 0.45, img, 0.55, 0)
        for j0, j1 in EDGES:
            if j0 in uv and j1 in uv:
                side = (0, 255, 0) if "left" in j1 else (0, 128, 255) if "right" in j1 else (255, 255, 0)
                cv2.line(img, tuple(int(round(v)) for v in uv[j0]), tuple(int(round(v)) for v in uv[j1]),
                         side, 1, cv2.LINE_AA)
        for group, colour in ((markers, (255, 0, 255)), (held_out or [], (0, 230, 255))):
            for m in group:
                if m["frame"] == f:
                    for xy in m["joints"].values():
                        cv2.drawMarker(img, (int(round(xy[0])), int(round(xy[1]))), colour, cv2.MARKER_CROSS, 5, 1)
        xs = np.array([v[0] for v in uv.values()]); ys = np.array([v[1] for v in uv.values()])
        cx, cy = int(np.mean(xs)), int(np.mean(ys))
        half = int(max(np.ptp(ys), 40) * 0.75)
        x0, y0 = max(0, cx - half), max(0, cy - half)
        crop = img[y0:y0 + 2 * half, x0:x0 + 2 * half]
        crop = cv2.resize(crop, (240, 240), interpolation=cv2.INTER_CUBIC)
        label = f"frame {f} ({labels[f]})"
        cv2.putText(crop, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.putText(crop, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        row = (check or {}).get("frames", {}).get(f)
        walk_px = row and row.get("walk_px", row.get("tracked"))
        interp_px = row and row.get("interpolated_px", row.get("interpolated"))
        if walk_px is not None and interp_px is not None:
            txt = f"held out: {walk_px:.1f} px (interp. {interp_px:.1f})"
            cv2.putText(crop, txt, (6, 232), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 2, cv2.LINE_AA)
            cv2.putText(crop, txt, (6, 232), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(crop)
    strip = np.concatenate(tiles, axis=1)
    Wp = strip.shape[1]
    Hp = 200
    plot = np.full((Hp, Wp, 3), 255, np.uint8)
    x0, y0, x1, y1 = 60, 30, Wp - 20, Hp - 35
    res = np.array([frames[f].get("residual", float("nan")) for f in range(a, b + 1)], float)
    finite = res[np.isfinite(res)]
    ymax = float(np.percentile(finite, 98)) * 1.15 if finite.size else 1.0
    ymax = ymax if ymax > 0 else 1.0
    X = lambda f: int(x0 + (x1 - x0) * (f - a) / max(1, b - a))
    Y = lambda v: int(y1 - (y1 - y0) * min(v, ymax) / ymax)
    cv2.rectangle(plot, (x0, y0), (x1, y1), (0, 0, 0), 1)
    for k in result["keyframes"]:
        cv2.line(plot, (X(k), y0), (X(k), y1), (190, 190, 190), 1)
    run = []  # one polyline per stretch of tracked frames (interpolated ones have no residual)
    for f, v in list(zip(range(a, b + 1), res)) + [(b + 1, float("nan"))]:
        if np.isfinite(v):
            run.append((X(f), Y(v)))
            cv2.circle(plot, run[-1], 2, (200, 60, 20), -1)
        elif run:
            if len(run) > 1:
                cv2.polylines(plot, [np.array(run, np.int32)], False, (200, 60, 20), 2)
            run = []
    for t in np.linspace(0, ymax, 3):
        cv2.putText(plot, f"{t:.3g}", (5, Y(t) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    title = (f"{os.path.basename(shot['clip'])}: tracked model over the footage (green = left side, "
             f"orange = right, magenta = the keyframes' 2D markers, yellow = held-out markers); "
             f"below: residual per frame ({result['method']})")
    cv2.putText(plot, title, (x0, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1)
    counts = label_counts(labels)
    tracked = "; " + ", ".join(f"{counts[k]} {k}" for k in LABELS if counts[k])
    if check and "methods" in check:
        w, i = check["methods"]["walk"], check["methods"]["interpolated"]
        tracked += (f"; held-out truth: walk {w['px_mean']:.2f} px, keyframes interpolated "
                    f"{i['px_mean']:.2f} px (mean over {len(check['frames'])} frames)")
    elif check:
        tracked += (f"; held-out markers: tracked {check['mean']['tracked']:.2f} px, keyframes interpolated "
                    f"{check['mean']['interpolated']:.2f} px (mean over {len(check['frames'])} frames)")
    cv2.putText(plot, f"frame {a} .. {b}; grey lines = keyframes{tracked}" +
                ("" if finite.size else "  (no residuals: keyframes interpolated, tracker not built)"),
                (x0, Hp - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1)
    img = np.concatenate([strip, plot], axis=0)
    os.makedirs(os.path.dirname(out_png), exist_ok=True)
    with fileio.atomic_path(out_png, ".png") as tmp:
        cv2.imwrite(tmp, img)
    # the footage row alone: the contact sheet puts it above the re-enactment
    with fileio.atomic_path(strip_path(out_png), ".png") as tmp:
        cv2.imwrite(tmp, strip)
    return out_png


def strip_path(figure_png):
    return figure_png[:-len(".png")] + "_strip.png"


def read_looks(scene_dir):
    """The characters' looks from the scene folder's `looks.toml` ({character: look}): the robot
    solids' colour, bulk, roughness, noise and per-segment scale, and `body = "human"` with the
    human mesh's colours. They go into the demo's job, so a changed look re-renders the frames."""

    path = os.path.join(scene_dir, "looks.toml")
    if not os.path.exists(path):
        raise ReenactError(f"{path}: not found (the characters' looks)")
    try:
        with open(path, "rb") as f:
            data = tomllib.loads(f.read().decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ReenactError(f"{path}: {exc}") from None
    for name, look in data.items():
        if not isinstance(look, dict):
            raise ReenactError(f"{path}: '{name}' must be a table ([{name}])")
        if look.get("body", "solids") not in ("solids", "human"):
            raise ReenactError(f"{path}: [{name}] body = '{look['body']}': expected \"solids\" or \"human\"")
    return data


def contact_sheet(frames_dir, first, last, out_png, count=12, fps=SCENE_FPS, source=None):
    """A grid of `count` rendered frames, each labelled with its frame number and time; with
    `source` = (strip PNG, caption), the footage the walk was tracked from (the tracked model
    drawn over it) as a row above the re-enactment."""
    import cv2

    picks = sorted(set(int(round(x)) for x in np.linspace(first, last, count)))
    tiles = []
    for f in picks:
        img = cv2.imread(os.path.join(frames_dir, f"frame_{f:04d}.png"))
        if img is None:
            continue
        h, w = img.shape[:2]
        s = 320.0 / w
        img = cv2.resize(img, (320, int(round(h * s))), interpolation=cv2.INTER_AREA)
        label = f"{f}  ({(f - first) / fps:.1f} s)"
        cv2.putText(img, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(img)
    if not tiles:
        raise ReenactError(f"{frames_dir}: no rendered frames for the contact sheet")
    cols = 4
    while len(tiles) % cols:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[i:i + cols], axis=1) for i in range(0, len(tiles), cols)]
    sheet = np.concatenate(rows, axis=0)
    if source:
        top = cv2.imread(source[0])
        if top is None:
            raise ReenactError(f"{source[0]}: cannot read the footage row of the contact sheet")
        Wd = sheet.shape[1]
        top = cv2.resize(top, (Wd, int(round(top.shape[0] * Wd / top.shape[1]))), interpolation=cv2.INTER_AREA)

        def bar(text):
            b = np.full((28, Wd, 3), 255, np.uint8)
            cv2.putText(b, text, (8, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
            return b
        sheet = np.concatenate([bar(source[1]), top, bar("the re-enactment: the monster walks with the tracked "
                                                         "walk (retargeted, bent toward the heroine)"), sheet], axis=0)
    with fileio.atomic_path(out_png, ".png") as tmp:
        cv2.imwrite(tmp, sheet)
    return out_png
