"""`./reenact bench footage`: the tracker on real clips, judged against joints annotated by hand
at frames that are never keyframes and never chose a setting (bench/footage/clips.toml).

Per clip, side by side in one run, all from the same keyframes (the truth's markers at its
keyframe frames, aligned as the Clip Editor aligns them, with the camera estimated from them):
  interp          the keyframe poses interpolated (what the artist has without a tracker)
  detector        the 2D keypoint network alone (no keyframes)
  trivial_fusion  the detector with its offsets at the keyframes interpolated between them
  tracker         our tracker without detections
  fused           our tracker with the detections as evidence in every frame
"""
import json
import math
import os
import subprocess
import time
import tomllib

import numpy as np

from reenact.core import keypoints as KP
from reenact.core import shot as SH
from reenact.core import trackjob as TJ
from reenact.core.errors import ReenactError
from reenact.core.fileio import atomic_write

from . import scoring

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
TABLE = os.path.join(HERE, "clips.toml")
METHODS = ("interp", "detector", "trivial_fusion", "tracker", "fused")


def load_table(path=TABLE):
    with open(path, "rb") as f:
        table = tomllib.load(f)
    clips = table.get("clip") or []
    for c in clips:
        c["truth_path"] = os.path.join(os.path.dirname(path), c["truth"])
    return clips


def read_truth(path):
    try:
        with open(path) as f:
            t = json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        raise ReenactError(f"{path}: {exc}") from None
    for key in ("video", "frames", "keyframes"):
        if key not in t:
            raise ReenactError(f"{path}: missing '{key}'")
    return t


def joints_at(truth, frame):
    """The annotated joints at a frame as markers ({joint: [x, y]}; the 'occluded' list dropped:
    an artist places hidden joints by estimate too)."""
    return {j: [float(v[0]), float(v[1])] for j, v in truth["frames"][str(frame)].items()
            if j != "occluded" and isinstance(v, list) and len(v) == 2}


def box(points, pad_x, pad_y, size):
    P = np.asarray(points, float)
    x0, y0 = P.min(0)
    x1, y1 = P.max(0)
    h = max(y1 - y0, 1.0)
    x0, x1 = max(0, x0 - pad_x * h), min(size[0], x1 + pad_x * h)
    y0, y1 = max(0, y0 - pad_y * h), min(size[1], y1 + pad_y * h)
    return [int(x0), int(y0), int(math.ceil(x1 - x0)), int(math.ceil(y1 - y0))], h


def auto_crop(truth, size, target_px=260.0):
    """A crop around the keyframes' markers (the actor's path) scaled so the actor is about
    target_px tall: a small figure gets enough sample points, a large one costs less."""
    pts = [xy for k in truth["keyframes"] for xy in joints_at(truth, k).values()]
    rect, h = box(pts, 0.5, 0.25, size)
    heights = [box(list(joints_at(truth, k).values()), 0, 0, size)[1] for k in truth["keyframes"]]
    scale = float(np.clip(target_px / np.median(heights), 0.35, 4.0))
    return {"rect": rect, "scale": round(scale, 3)}


def detector_python():
    """The detector venv's python (made on first use by requirements/ensure_venv.sh)."""
    out = subprocess.run([os.path.join(ROOT, "requirements", "ensure_venv.sh"), "detect"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise ReenactError(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "detector venv failed")
    return out.stdout.strip().splitlines()[-1]


def project_frames(shot, frames):
    model = TJ.native_model(shot["model"])
    out = {}
    for fr in frames:
        cam = TJ.native_camera(shot["camera"], TJ.shot_cam(shot, fr["frame"]))
        out[fr["frame"]] = TJ.project_joints(model, cam, TJ.to_native_pose(model, fr))
    return out


def prepare_clip(clip, out_dir, python, say=print):
    """Everything a clip's methods share: the truth, the shot with its keyframes aligned and its
    camera estimated, the detections (the detector run, or its cache) and the three methods
    that need no tracking (interp, detector, trivial_fusion)."""
    truth = read_truth(clip["truth_path"])
    video = truth["video"]
    if not os.path.isfile(video):
        raise ReenactError(f"{clip['truth_path']}: video {video} not found")
    frames = sorted(int(f) for f in truth["frames"])
    a, b = frames[0], frames[-1]
    full = TJ.open_clip(video, 1)
    size = (full.width, full.height)
    keys = [int(k) for k in truth["keyframes"]]
    data = {"reenact_shot": 1, "clip": video, "frame_range": [a, b], "fps": truth.get("fps") or full.fps,
            "model": {"height": float(clip.get("height_m", 1.75))},
            "markers": [{"frame": k, "joints": joints_at(truth, k)} for k in keys],
            "crop": auto_crop(truth, size), "settings": clip.get("settings", {})}
    # markers only for the model's joints (an annotator's nose has no landmark to pull)
    names = set(TJ.native_model(SH.validate(data, src=clip["truth_path"])["model"]).landmark_names)
    for m in data["markers"]:
        m["joints"] = {j: v for j, v in m["joints"].items() if j in names}
    shot = SH.validate(data, src=clip["truth_path"])
    t0 = time.perf_counter()
    shot["camera"], cam_report = TJ.estimate_camera(shot, size)
    key_poses = TJ.keyframes_with_markers(shot)
    shot = dict(shot, keyframes=key_poses, markers=[])
    setup_s = time.perf_counter() - t0
    say(f"{clip['name']}: camera f={cam_report['focal_px']:.0f} px, {cam_report['height_m']:.2f} m high, "
        f"tilt {cam_report['tilt_deg']:.1f} deg; keyframes {keys}; crop {shot['crop']}")

    pred, timing = {}, {}
    pred["interp"] = project_frames(shot, TJ.interpolate_keyframes(key_poses, a, b))

    roi = clip.get("detect_roi")
    if roi == "auto":
        roi = box(list(joints_at(truth, keys[0]).values()), 0.3, 0.1, size)[0]
    kp_path = os.path.join(out_dir, f"{clip['name']}.kp.json")
    t0 = time.perf_counter()
    det = KP.run_detector(video, kp_path, frame_range=(a, b), roi=roi, python=python,
                          cache_dir=os.path.join(ROOT, "bench", "cache", "keypoints"))
    det_s = time.perf_counter() - t0
    timing_path = os.path.join(ROOT, "bench", "cache", "keypoints", f"{det.get('cache_key')}.timing.json")
    if not det.get("cached"):
        with open(timing_path, "w") as f:
            json.dump({"seconds": det_s, "frames": b - a + 1}, f)
    try:
        with open(timing_path) as f:
            tm = json.load(f)
        timing["detector_fps"] = tm["frames"] / tm["seconds"]
    except (OSError, ValueError, KeyError):
        timing["detector_fps"] = None
    det_xy = {int(f): {j: v[:2] for j, v in js.items()} for f, js in det["frames"].items()}
    pred["detector"] = det_xy
    pred["trivial_fusion"] = scoring.trivial_fusion(det_xy, {k: joints_at(truth, k) for k in keys}, frames)
    return {"clip": clip, "truth": truth, "video": video, "frames": frames, "range": (a, b), "size": size,
            "keys": keys, "shot": shot, "cam_report": cam_report, "setup_s": setup_s, "det": det,
            "pred": pred, "timing": timing, "roi": roi}


def track_method(ctx, name, tracker_settings=None, video_range=None, say=print):
    """One tracked method over the clip (or `video_range`): 'tracker' (no detections) or 'fused'.
    `tracker_settings` override the shot's native tracker settings (the tuning sweep). Returns
    (predictions {frame: joints_2d}, status, seconds)."""
    shot = ctx["shot"]
    if tracker_settings:
        st = dict(shot["settings"])
        st["tracker"] = dict(st.get("tracker", {}), **tracker_settings)
        shot = dict(shot, settings=st)
    if name == "fused":
        shot = dict(shot, keypoints=ctx["det"])
    a, b = video_range or ctx["range"]
    t0 = time.perf_counter()
    res = TJ.track(shot, (a, b))
    dt = time.perf_counter() - t0
    pred = {fr["frame"]: fr["joints_2d"] for fr in res["frames"]}
    status = {"status": res["status"], "error": res["error"], "warnings": res["warnings"],
              "unsolved_frames": [f for f in range(a, b + 1) if f not in pred]}
    say(f"{ctx['clip']['name']}: {name} {res['status']} in {dt:.1f} s"
        + (f" ({len(status['unsolved_frames'])} frames unsolved)" if status["unsolved_frames"] else ""))
    return pred, status, dt


def contacts_from_detections(det, a, b, height_px, still=0.03, min_frames=3, min_conf=0.5, floor_px=2.5):
    """Foot plants an artist would mark from the footage alone: runs of at least `min_frames`
    frames where a detected ankle stays within `still` x the person's height (at least
    `floor_px`, the network's jitter on a small figure) of where the run began (the network's
    confident ankles; no truth, no tracker). Shot constraints (type foot_plant, Blender frames)."""
    out = []
    tol = max(still * height_px, floor_px)
    for side in ("left", "right"):
        run = []
        for f in range(a, b + 2):
            at = det["frames"].get(f, det["frames"].get(str(f))) if f <= b else None  # int or JSON keys
            p = (at or {}).get(f"{side}_ankle")
            ok = p is not None and p[2] >= min_conf
            if ok and run and math.hypot(p[0] - run[0][1][0], p[1] - run[0][1][1]) <= tol:
                run.append((f, p))
                continue
            if len(run) >= min_frames:
                out.append({"type": "foot_plant", "segment": f"foot.{side[0].upper()}", "frames": [run[0][0], run[-1][0]]})
            run = [(f, p)] if ok else []
    return out


def foot_slide(result, shot, constraints):
    """The largest 3D drift (m) of a planted ankle from where its plant began, per constraint,
    in the tracked result (what "no foot sliding on constrained contacts" measures)."""
    model = TJ.native_model(shot["model"])
    n = TJ._n()
    by_frame = {fr["frame"]: fr for fr in result["frames"]}
    slides = []
    for c in constraints:
        joint = {"foot.L": "left_ankle", "foot.R": "right_ankle"}[c["segment"]]
        pts = []
        for f in range(c["frames"][0], c["frames"][1] + 1):
            if f not in by_frame:
                continue
            names, P = n.joint_positions(model, TJ.to_native_pose(model, by_frame[f]))
            pts.append(np.asarray(P, float)[list(names).index(joint)])
        if len(pts) >= 2:
            slides.append(float(max(np.linalg.norm(np.asarray(pts) - pts[0], axis=1))))
    return slides


def track_without_keyframes(ctx, say=print):
    """The no-keyframe column: no markers, no keyframe, no camera; the camera estimated from the
    detections, the first frame aligned from them (align_2d with the pose prior), the rest
    tracked with them, foot plants from the detections as scene constraints."""
    a, b = ctx["range"]
    h = float(np.median([scoring.height_px(ctx["truth"]["frames"][str(f)]) for f in ctx["frames"]]))
    plants = contacts_from_detections(ctx["det"], a, b, h)
    shot = dict(ctx["shot"], camera=None, keyframes=[], markers=[], keypoints=ctx["det"],
                constraints=list(ctx["shot"].get("constraints") or []) + plants)
    shot = SH.validate(shot, src=ctx["clip"]["truth_path"])
    # the run starts at the first frame the detector sees the person well enough to align
    names = TJ.native_model(shot["model"]).landmark_names
    min_conf = float(TJ.native_settings(shot["settings"])["detection_min_confidence"])
    first = next((f for f in range(a, b + 1)
                  if len(TJ.confident_joints(ctx["det"], f, names, min_conf)) >= TJ.MIN_ALIGN_MARKERS), a)
    t0 = time.perf_counter()
    try:
        res = TJ.track(shot, (first, b))
    except (ValueError, ReenactError) as exc:
        say(f"{ctx['clip']['name']}: without keyframes: {exc}")
        return {}, {"status": "failed", "error": str(exc), "warnings": [],
                    "unsolved_frames": list(range(a, b + 1))}, time.perf_counter() - t0, plants, []
    dt = time.perf_counter() - t0
    pred = {fr["frame"]: fr["joints_2d"] for fr in res["frames"]}
    status = {"status": res["status"], "error": res["error"], "warnings": res["warnings"],
              "unsolved_frames": [f for f in range(a, b + 1) if f not in pred]}
    slides = foot_slide(res, dict(shot, camera=res["camera"]), plants)
    say(f"{ctx['clip']['name']}: without keyframes {res['status']} in {dt:.1f} s; {len(plants)} foot plants, "
        f"largest slide {max(slides, default=0) * 100:.1f} cm")
    return pred, status, dt, plants, slides


def run_clip(clip, out_dir, python, say=print):
    ctx = prepare_clip(clip, out_dir, python, say)
    truth, shot, keys, frames = ctx["truth"], ctx["shot"], ctx["keys"], ctx["frames"]
    a, b = ctx["range"]
    pred, timing, status = ctx["pred"], ctx["timing"], {}
    for name in ("tracker", "fused"):
        pred[name], status[name], dt = track_method(ctx, name, say=say)
        timing[f"{name}_fps"] = (b - a + 1) / dt
    timing["fused_cost_ratio"] = timing["tracker_fps"] / timing["fused_fps"]
    pred["nokey_fused"], status["nokey_fused"], dt, plants, slides = track_without_keyframes(ctx, say)
    timing["nokey_fused_fps"] = (b - a + 1) / dt

    row = {"name": clip["name"], "video": ctx["video"], "frames_scored": scoring.truth_frames(truth, "judge"),
           "tuning_frames": scoring.truth_frames(truth, "tuning"), "keyframes": keys,
           "keyframe_spacing_s": float(np.mean(np.diff(keys))) / float(shot["fps"]) if len(keys) > 1 else None,
           "fps": float(shot["fps"]), "resolution": list(ctx["size"]), "crop": shot["crop"],
           "height_px": float(np.median([scoring.height_px(truth["frames"][str(f)]) for f in frames])),
           "camera_estimate": ctx["cam_report"], "setup_s": ctx["setup_s"], "status": status,
           "detector": ctx["det"].get("detector"), "detect_roi": ctx["roi"]}
    row.update(timing)
    row["nokey_foot_plants"] = plants
    row["nokey_foot_slide_m"] = slides
    row["nokey_foot_slide_max_m"] = max(slides, default=None)
    for m in METHODS + ("nokey_fused",):
        for role in ("judge", "tuning"):
            s = scoring.score(pred[m], truth, role)
            tag = "" if role == "judge" else "_tuning"
            for k, v in s.items():
                row[f"{m}{tag}_{k}"] = v
    # the names: *_px_median etc. per method, and fused_pct_height_median
    row["unsolved_frames"] = {m: status[m]["unsolved_frames"] for m in status}
    return row


def run(args, say=print):
    clips = load_table()
    if args.clip:
        names = set(args.clip.split(","))
        unknown = names - {c["name"] for c in clips}
        if unknown:
            raise ReenactError(f"{TABLE}: no clip named {sorted(unknown)[0]!r} "
                               f"(clips: {', '.join(c['name'] for c in clips)})")
        clips = [c for c in clips if c["name"] in names]
    out_dir = os.path.dirname(os.path.abspath(args.json)) or "."
    os.makedirs(out_dir, exist_ok=True)
    python = detector_python()
    rows = []
    for c in clips:
        rows.append(run_clip(c, out_dir, python, say))
        lines = [f"  {m:15s} median {rows[-1][f'{m}_px_median']:.2f} px  mean {rows[-1][f'{m}_px_mean']:.2f}"
                 f"  p90 {rows[-1][f'{m}_px_p90']:.2f}  ({rows[-1][f'{m}_pct_height_median']:.2f} % height)"
                 for m in METHODS + ("nokey_fused",) if rows[-1].get(f"{m}_px_median") is not None]
        say("\n".join(lines))
    result = {"benchmark": "footage", "clips": rows,
              "holdout": "scored on each truth file's judged frames (never keyframes, never tuning "
                         "frames); *_tuning_* figures are on the tuning frames, the only ones a "
                         "setting may be chosen on"}
    with atomic_write(args.json) as f:
        f.write(json.dumps(result, indent=1))
    return result
