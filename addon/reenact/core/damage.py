"""Old-film damage: from the native report (`_native.analyse_damage`) to a plan for the tracker.

The plan says which frames the tracker must not track but bridge (duplicates, blank, ghosted and
foreign frames: their poses are interpolated from the kept neighbours in time), the image shift
of every kept frame to compensate (as a per-frame principal-point offset of its camera), where
splices split an interval into runs (each tracked from its own keyframes), which frames flicker
(reported; the clip's normalisation evens their brightness), and one line per finding.

Frames in the report and the plan are clip frames (0-based, the native numbering); messages name
video frames as the artist counts them (from `frame_base`, 1 by default). No bpy here.
"""
import numpy as np

from . import quat

# Bridged frames' reasons, in the order a message names them.
BRIDGE_REASONS = ("blank", "foreign", "duplicate", "ghost")


def analyse(clip, first=0, last=-1, options=None):
    """The native report for clip frames first..last (0-based)."""
    from .. import native

    return native.require().analyse_damage(clip, first, last, options)


def _ranges(frames):
    """Consecutive runs of sorted ints: [(a, b), ...]."""
    out = []
    for f in sorted(frames):
        if out and f == out[-1][1] + 1:
            out[-1][1] = f
        else:
            out.append([f, f])
    return [(a, b) for a, b in out]


def _span(a, b, base):
    return f"frame {a + base}" if a == b else f"frames {a + base}-{b + base}"


def plan(report, keyframes=(), jitter_px=2.0, flicker_weight=0.5, frame_base=1):
    """A tracking plan from a damage report.

    `keyframes`: clip frames (0-based) holding keyframes, to check every run has one.
    `jitter_px`: offsets larger than this are reported (all kept frames are compensated).
    Returns a dict:
      bridge: {frame: reason} (reason in BRIDGE_REASONS; duplicates also name their source),
      duplicate_of: {frame: source frame},
      kept: sorted clip frames the tracker sees,
      offset_px: {kept frame: (dx, dy)} principal-point offset of that frame's camera,
      weights: {frame: weight} for down-weighted frames (the rest weigh 1),
      runs: [{"first", "last", "kept", "keyframes", "needs_keyframe"}] split at splices,
      messages: [str] one line per finding, in frame order.
    """
    frames = [int(f) for f in report["frame"]]
    index = {f: k for k, f in enumerate(frames)}
    dup = {f: int(report["duplicate_of"][k]) for k, f in enumerate(frames) if report["duplicate_of"][k] >= 0}
    bridge = {}
    for k, f in enumerate(frames):
        if report["blank"][k]:
            bridge[f] = "blank"
        elif report["foreign"][k]:
            bridge[f] = "foreign"
        elif f in dup:
            bridge[f] = "duplicate"
        elif report["ghost"][k]:
            bridge[f] = "ghost"
    keys = sorted(int(k) for k in keyframes)
    for k in keys:  # the artist's keyframe pose holds there: the tracker must see that frame
        bridge.pop(k, None)
    kept = [f for f in frames if f not in bridge]
    offsets = {f: (float(report["offset_px"][index[f]][0]), float(report["offset_px"][index[f]][1])) for f in kept}
    weights = {f: flicker_weight for k, f in enumerate(frames) if report["flicker"][k] and f not in bridge}

    splices = [f for k, f in enumerate(frames) if report["splice"][k]]
    starts = [frames[0]] + splices if frames else []
    ends = [s - 1 for s in splices] + ([frames[-1]] if frames else [])
    runs = []
    for a, b in zip(starts, ends):
        inside = [k for k in keys if a <= k <= b]
        runs.append({"first": a, "last": b, "kept": [f for f in kept if a <= f <= b], "keyframes": inside,
                     "needs_keyframe": bool(keys) and not inside})

    notes = []  # (frame, text)
    base = frame_base
    for f in sorted(bridge):
        why = bridge[f]
        if why == "duplicate":
            notes.append((f, f"frame {f + base}: duplicate of frame {dup[f] + base} (bridged)"))
        elif why == "blank":
            notes.append((f, f"frame {f + base}: blank (bridged)"))
        elif why == "foreign":
            notes.append((f, f"frame {f + base}: unlike both neighbours, a damaged or foreign frame (bridged)"))
        else:
            a = float(report["ghost_mix"][index[f]])
            notes.append((f, f"frame {f + base}: ghosted, {a:.0%} of frame {f - 1 + base} mixed with frame "
                             f"{f + 1 + base} (bridged)"))
    shaky = [f for f in kept if np.hypot(*offsets[f]) > jitter_px]
    for a, b in _ranges(shaky):
        worst = max(np.hypot(*offsets[f]) for f in range(a, b + 1) if f in offsets)
        notes.append((a, f"{_span(a, b, base)}: jitter up to {worst:.1f} px (compensated)"))
    for f in splices:
        notes.append((f, f"frame {f + base}: splice, a new shot starts (the interval is split here)"))
    for r in runs:
        if r["needs_keyframe"] and keys:
            notes.append((r["first"], f"{_span(r['first'], r['last'], base)}: no keyframe in this run "
                                      f"(after a splice): add one there to track it"))
    for f in sorted(weights):
        k = index[f]
        notes.append((f, f"frame {f + base}: flicker, brightness x{float(report['gain'][k]):.2f} and contrast "
                         f"x{float(report['contrast'][k]):.2f} of its neighbours (evened out by normalisation)"))
    notes.sort(key=lambda n: n[0])
    return {"bridge": bridge, "duplicate_of": dup, "kept": kept, "offset_px": offsets, "weights": weights,
            "runs": runs, "messages": [t for _, t in notes]}


def prepare(clip, first, last, keyframes, options=None, **plan_args):
    """The one call a tracking job makes before tracking clip frames first..last (0-based):
    analyse them and plan with the keyframes (clip frames). See plan()."""
    return plan(analyse(clip, first, last, options), keyframes=keyframes, **plan_args)


def view_frames(run):
    """For one run of a plan: the video frames to give Clip.keep_frames() (position i of the view
    is frame kept[i]) and the map back {frame: position} for keyframes and cameras."""
    kept = list(run["kept"])
    return kept, {f: i for i, f in enumerate(kept)}


def camera_principal(principal, offset_px):
    """Principal point of a kept frame whose whole image is shifted by offset_px: the scene
    projects offset_px further, so the point moves with it."""
    return (float(principal[0]) + offset_px[0], float(principal[1]) + offset_px[1])


def bridge_poses(poses, bridged):
    """Fill bridged frames from the kept neighbours in time.

    `poses`: {frame: {"root_translation": (3,), "rotations": {segment: (w, x, y, z)}}} of the
    tracked (kept) frames; `bridged`: frames to fill. Between two kept frames translation is
    linear and each rotation a slerp; before the first or after the last kept frame the nearest
    is held. Returns a new dict with both.
    """
    known = sorted(poses)
    out = dict(poses)
    if not known:
        return out
    for f in sorted(bridged):
        if f in poses:
            continue
        before = [k for k in known if k < f]
        after = [k for k in known if k > f]
        if not before or not after:
            out[f] = poses[before[-1] if before else after[0]]
            continue
        a, b = before[-1], after[0]
        t = (f - a) / float(b - a)
        pa, pb = poses[a], poses[b]
        root = (1 - t) * np.asarray(pa["root_translation"], float) + t * np.asarray(pb["root_translation"], float)
        rot = {name: [float(x) for x in quat.slerp(np.asarray(q, float), np.asarray(pb["rotations"][name], float), t)]
               for name, q in pa["rotations"].items()}
        out[f] = {"root_translation": [float(x) for x in root], "rotations": rot, "bridged": True}
    return out


# --- the tracker's view of a run (run_tracker's damage path) --------------------------------------

def view_camera(camera, offset_px, make_camera):
    """A native camera for a kept frame whose whole image is shifted by offset_px (jitter
    compensated through the principal point); `make_camera(f, cx, cy, w, h, cam_from_world)`."""
    if abs(offset_px[0]) < 1e-9 and abs(offset_px[1]) < 1e-9:
        return camera
    cx, cy = camera_principal((camera.cx, camera.cy), offset_px)
    return make_camera(camera.f, cx, cy, camera.width, camera.height, camera.cam_from_world)


def view_rows(rows, pos):
    """Frame-indexed inputs (joint tracks, detections: "frames" (K,) with per-frame arrays beside
    it) seen through a view: entries at left-out frames dropped, frames renumbered {frame: position}."""
    out = []
    for t in rows or []:
        frames = [int(f) for f in t["frames"]]
        keep = [i for i, f in enumerate(frames) if f in pos]
        if not keep:
            continue
        r = dict(t, frames=np.array([pos[frames[i]] for i in keep], dtype=np.int32))
        for key in ("pixels", "confidence"):
            if key in t:
                r[key] = np.asarray(t[key])[keep]
        out.append(r)
    return out


def view_constraints(rows, kept, pos):
    """Scene constraints seen through a view: their (first, last) frames become the positions of
    the kept frames inside; per-frame planes keep the kept frames' rows."""
    out = []
    for c in rows or []:
        if c.get("frames") is None:
            out.append(c)
            continue
        a, b = int(c["frames"][0]), int(c["frames"][1])
        inside = [f for f in kept if a <= f <= b]
        if not inside:
            continue
        r = dict(c, frames=(pos[inside[0]], pos[inside[-1]]))
        if "normals" in c:
            idx = [f - a for f in inside]
            r["normals"] = np.asarray(c["normals"])[idx]
            r["offsets"] = np.asarray(c["offsets"])[idx]
        out.append(r)
    return out


def _pose_mix(pa, pb, t):
    """Pose arrays (3 + 4n: root translation, then a (w, x, y, z) per segment) mixed at t."""
    pa, pb = np.asarray(pa, float), np.asarray(pb, float)
    out = (1 - t) * pa + t * pb
    for k in range(3, len(pa), 4):
        out[k:k + 4] = quat.slerp(pa[k:k + 4], pb[k:k + 4], t)
    return out


def bridge_result(plan, first, last, runs_out):
    """One result over clip frames first..last from the runs tracked through their views.

    `runs_out`: [(run, native result)] with each result over the run's kept frames (positions).
    Kept frames take their tracked pose; a duplicate takes its source's pose; a blank, ghosted or
    foreign frame is interpolated between the solved kept frames around it (or holds the nearer
    one at a run's end). Frames of a run that was not tracked stay unsolved.
    """
    n = last - first + 1
    width = None
    for _run, out in runs_out:
        p = np.asarray(out["poses"], float)
        if p.size:
            width = p.shape[1]
    width = width or 3
    poses = np.zeros((n, width))
    solved = np.zeros(n, bool)
    residual = np.full(n, np.nan)
    confidence = np.zeros(n)
    points = np.zeros(n, np.int64)
    for run, out in runs_out:
        kept = run["kept"]
        p = np.asarray(out["poses"], float)
        for i, f in enumerate(kept):
            j = i - int(out.get("first_frame", 0))  # poses[0] is the view's first_frame
            if j >= len(p) or not out["solved"][j]:
                continue
            k = f - first
            poses[k], solved[k] = p[j], True
            residual[k] = out["residual"][j]
            confidence[k] = out["confidence"][j]
            points[k] = out["points"][j]
    bridged = []
    for f in sorted(plan["bridge"]):
        k = f - first
        if not 0 <= k < n:
            continue
        run = next((r for r, _o in runs_out if r["first"] <= f <= r["last"]), None)
        if run is None:
            continue
        src = plan["duplicate_of"].get(f)
        if src is not None and first <= src <= last and solved[src - first]:
            poses[k], solved[k], confidence[k] = poses[src - first], True, confidence[src - first]
        else:
            before = [g for g in run["kept"] if g < f and solved[g - first]]
            after = [g for g in run["kept"] if g > f and solved[g - first]]
            if not before and not after:
                continue
            if before and after:
                a, b = before[-1], after[0]
                poses[k] = _pose_mix(poses[a - first], poses[b - first], (f - a) / float(b - a))
                confidence[k] = min(confidence[a - first], confidence[b - first])
            else:
                g = before[-1] if before else after[0]
                poses[k], confidence[k] = poses[g - first], confidence[g - first]
            solved[k] = True
        bridged.append(f)
    return {"first_frame": first, "poses": poses, "solved": solved, "residual": residual,
            "confidence": confidence, "points": points, "bridged": bridged}
