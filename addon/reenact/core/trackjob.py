"""Runs a shot (core.shot dict) through the native core: builds the robot model, aligns 2D joint
markers into keyframe poses (seed Fig. 5) and tracks the frame range (seed §2.2-3). No bpy.

The one tracker path: `run_tracker` is the only call of `_native.track` in the product. The
Track Actor operator, `./reenact track`, the demo (`track(shot)`) and `./reenact bench
synthetic` (`run_tracker` with its prepared model, cameras and true keyframe poses) all go
through it, so every figure comes from the same code. Cameras are in the shot's dialect
(core.shot: focal_px, principal, size, cam_from_world), turned native in `native_camera` only.

Model description (stored on an armature as JSON and used by the add-on's pose conversion):
    {"joints": {joint: [x, y, z]},            # rest joints it was built from (native names)
     "segments": [{"name", "parent", "joint", "world_from_segment_rest" (4x4), "solid"}],
     "landmarks": [{"name", "segment" (index), "p_segment" [x, y, z]}]}
"""
import math
import os
import re

import numpy as np

from .. import native
from . import constraint_kinds
from . import keypoints as _kp
from . import quat

MIN_ALIGN_MARKERS = 6


def _n():
    return native.require()


# -- the robot model -----------------------------------------------------------------------

def describe(model, joints):
    """A plain-data description of a native Model (see module doc)."""
    segments = []
    for k, name in enumerate(model.segment_names):
        so = model.solid(k)
        segments.append({
            "name": name, "parent": int(model.parents[k]), "joint": model.joint_types[k],
            "world_from_segment_rest": np.asarray(model.world_from_segment_rest(k)).tolist(),
            "solid": {"type": so["type"], "length": float(so["length"]),
                      "radii_base": [float(x) for x in so["radii_base"]],
                      "radii_tip": [float(x) for x in so["radii_tip"]]}})
    landmarks = []
    for name in model.landmark_names:
        seg, p = model.landmark(name)
        landmarks.append({"name": name, "segment": int(seg), "p_segment": [float(x) for x in p]})
    return {"joints": {k: [float(x) for x in v] for k, v in joints.items()},
            "segments": segments, "landmarks": landmarks}


def model_from_joints(joints):
    names = list(joints)
    model = _n().human_from_joints(names, np.asarray([joints[k] for k in names], float))
    return describe(model, joints)


def standard_joints(height=1.75, measurements=None):
    """The standard human's rest joints at a height, adjusted to measurements: shoulder_width,
    hip_width (between the joint centres), leg_length (hip to ankle), arm_length (shoulder to
    wrist). Feet stay on the floor."""
    names, P = _n().standard_human_joints(height)
    j = {n: np.asarray(p, float) for n, p in zip(names, P)}
    m = measurements or {}

    def side_shift(prefix_joints, width, a, b):
        cur = abs(j[f"left_{a}"][0] - j[f"right_{b}"][0])
        d = (width - cur) / 2.0
        for side, sign in (("left", 1.0), ("right", -1.0)):
            for name in prefix_joints:
                key = f"{side}_{name}"
                if key in j:
                    j[key] = j[key] + np.array([sign * d * np.sign(j[f"left_{a}"][0] - j[f"right_{b}"][0]), 0, 0])

    if m.get("shoulder_width"):
        side_shift(("shoulder", "elbow", "wrist", "hand_tip"), m["shoulder_width"], "shoulder", "shoulder")
    if m.get("hip_width"):
        side_shift(("hip", "knee", "ankle", "toe"), m["hip_width"], "hip", "hip")
    if m.get("arm_length"):
        for side in ("left", "right"):
            o = j[f"{side}_shoulder"]
            cur = np.linalg.norm(j[f"{side}_elbow"] - o) + np.linalg.norm(j[f"{side}_wrist"] - j[f"{side}_elbow"])
            s = m["arm_length"] / cur
            for name in ("elbow", "wrist", "hand_tip"):
                j[f"{side}_{name}"] = o + s * (j[f"{side}_{name}"] - o)
    if m.get("leg_length"):
        floor = min(j["left_toe"][2], j["left_ankle"][2])
        for side in ("left", "right"):
            o = j[f"{side}_hip"]
            cur = np.linalg.norm(j[f"{side}_knee"] - o) + np.linalg.norm(j[f"{side}_ankle"] - j[f"{side}_knee"])
            s = m["leg_length"] / cur
            for name in ("knee", "ankle"):
                j[f"{side}_{name}"] = o + s * (j[f"{side}_{name}"] - o)
            j[f"{side}_toe"] = j[f"{side}_toe"] + (j[f"{side}_ankle"] - (o + (j[f"{side}_ankle"] - o) / s))
        lift = floor - min(j["left_toe"][2], j["left_ankle"][2])
        for k in j:
            j[k] = j[k] + np.array([0, 0, lift])
    return {k: [float(x) for x in v] for k, v in j.items()}


def standard_model(height=1.75, measurements=None):
    return model_from_joints(standard_joints(height, measurements))


def standard_segment_names():
    return list(_n().standard_human(1.75).segment_names)


def native_model(spec):
    """A native Model from a shot's model spec ({"height"} or {"joints"}, optional "solids"
    overrides) or from a model description (which has "joints" too)."""
    n = _n()
    if "joints" in spec:
        names = list(spec["joints"])
        model = n.human_from_joints(names, np.asarray([spec["joints"][k] for k in names], float))
    else:
        model = n.standard_human(float(spec.get("height", 1.75)))
    solids = dict(spec.get("solids") or {})
    for s in spec.get("segments") or ():
        solids.setdefault(s["name"], s["solid"])
    for seg, so in solids.items():
        if model.segment_index(seg) < 0:
            raise ValueError(f"model.solids: no segment named '{seg}' "
                             f"(segments: {', '.join(model.segment_names)})")
        model.set_solid(seg, {"type": so["type"], "length": float(so["length"]),
                              "radii_base": np.asarray(so["radii_base"], float),
                              "radii_tip": np.asarray(so["radii_tip"], float)})
    return model


def model_spec(desc):
    """The shot's model spec of a model description: its joints plus the solids as set."""
    return {"joints": desc["joints"], "solids": {s["name"]: s["solid"] for s in desc["segments"]}}


def to_native_pose(model, pose):
    n = _n()
    p = n.Pose(model)
    rots = np.asarray(p.rotations, float).copy()
    given = pose.get("rotations", {})
    unknown = [k for k in given if model.segment_index(k) < 0]
    if unknown:
        raise ValueError(f"pose names unknown segment '{unknown[0]}'")
    for k, name in enumerate(model.segment_names):
        if name in given:
            q = np.asarray(given[name], float)
            rots[k] = q / np.linalg.norm(q)
    p.rotations = rots
    p.root_translation = np.asarray(pose.get("root_translation", p.root_translation), float)
    return p


def from_native_pose(model, p):
    rots = np.asarray(p.rotations, float)
    return {"root_translation": [float(x) for x in p.root_translation],
            "rotations": {name: [float(x) for x in rots[k]] for k, name in enumerate(model.segment_names)}}


def native_camera(camera, cam_from_world):
    size = camera.get("size") or [640, 480]
    cx, cy = camera.get("principal") or [size[0] / 2.0, size[1] / 2.0]
    return _n().Camera(float(camera["focal_px"]), float(cx), float(cy), int(size[0]), int(size[1]),
                       np.asarray(cam_from_world, float))


def project_joints(model, cam, pose_native):
    """{landmark: [x, y]} pixels (landmarks behind the camera left out)."""
    names, P = _n().joint_positions(model, pose_native)
    px, depth = cam.project(np.asarray(P, float))
    return {n: [float(x), float(y)] for n, (x, y), d in zip(names, px, depth) if d > 0 and math.isfinite(x)}


# -- alignment from 2D joint markers (seed Fig. 5) -------------------------------------------

def align(model_desc, camera, cam_from_world, markers, init_pose, turns=6):
    """The 3D pose whose landmarks project onto 2D joint markers ({landmark: [x, y]} pixels),
    by the native Levenberg-Marquardt (align_2d: bone lengths fixed, limits kept, a prior toward
    the start pose). One view leaves depth flips open, so it starts from the armature's pose
    (the artist's rough posing) and, when that does not fit, also from it turned about the
    vertical in 60-degree steps (turns=1: the start pose only, for a warm start). Returns
    (pose dict, RMS error in pixels)."""
    n = _n()
    model = native_model(model_desc)
    cam = native_camera(camera, cam_from_world)
    if len(markers) < MIN_ALIGN_MARKERS:
        raise ValueError(f"{len(markers)} joint markers; alignment needs at least {MIN_ALIGN_MARKERS}")
    unknown = [k for k in markers if k not in model.landmark_names]
    if unknown:
        raise ValueError(f"marker '{unknown[0]}' is not a joint of the robot model "
                         f"(joints: {', '.join(model.landmark_names)})")
    joints = {k: (float(v[0]), float(v[1])) for k, v in markers.items()}
    start = n.clamp_to_limits(model, to_native_pose(model, init_pose))
    best = None
    for turn in range(max(1, min(int(turns), 6))):
        p0 = start.copy()
        if turn:

            half = math.pi / 6 * turn  # half of turn x 60 degrees
            R0 = np.asarray(model.world_from_segment_rest(0))[:3, :3]
            # a turn about the world vertical, in the root segment's rest frame
            qz = quat.from_matrix(R0.T @ quat.to_matrix([math.cos(half), 0, 0, math.sin(half)]) @ R0)
            rots = np.asarray(p0.rotations).copy()
            rots[0] = quat.mul(qz, rots[0])
            p0.rotations = rots
        try:
            out = n.align_2d(model, cam, p0, joints)
        except ValueError as exc:
            if "behind" in str(exc) or "front" in str(exc):
                continue
            raise
        if best is None or out["rms_px"] < best["rms_px"]:
            best = out
        if best["rms_px"] < 2.0:
            break  # the artist's own reading fits: keep it
    if best is None:
        raise ValueError("the armature is behind the camera at this frame: move it in front of the "
                         "camera before aligning")
    return from_native_pose(model, best["pose"]), float(best["rms_px"])


# -- the camera an artist does not know ------------------------------------------------------

# chosen on the tuning motions of bench/camera_estimate_bench.py (see bench/results/camera_estimate.json)
CAMERA_ESTIMATE_SETTINGS = dict(up_sigma_deg=3.0, height_prior_m=None)


def warm_pose(pose, cam_from_world, ratio):
    """The pose seen by the same camera with its focal length scaled by ratio: the body moved
    along the camera rays by that ratio, so its image stays the same (the start of the next
    focal's alignment in the camera estimate's continuation)."""
    T = np.asarray(cam_from_world, float)
    c = T[:3, :3] @ np.asarray(pose["root_translation"], float) + T[:3, 3]
    w = T[:3, :3].T @ (c * ratio - T[:3, 3])
    return {"root_translation": [float(x) for x in w], "rotations": dict(pose["rotations"])}


def lift_keyframe(desc, model, camera, cam_from_world, keyframe, warm=None):
    """The camera estimate's lift for one keyframe ({"frame", "joints"}): the model aligned to its
    markers by a camera (dict) with pose cam_from_world. warm: None (from the rest pose in view,
    all six turns) or (f_prev, pose at f_prev) (from that pose moved for this focal, one start).
    Returns ({joint: world xyz}, rms_px, pose)."""
    if warm is None:
        init, turns = initial_pose_in_view(desc, camera, keyframe), 6
    else:
        init, turns = warm_pose(warm[1], cam_from_world, camera["focal_px"] / warm[0]), 1
    pose, err = align(desc, camera, cam_from_world, keyframe["joints"], init, turns=turns)
    names, P = _n().joint_positions(model, to_native_pose(model, pose))
    return {nm: np.asarray(p, float) for nm, p in zip(names, P)}, err, pose

def estimate_camera(shot, size):
    """A static camera for a shot that gives none: focal length, height and tilt from the 2D
    joint markers of its keyframes, the model's height and the floor under the feet
    (core.camera_estimate). Returns (camera dict in the shot format, report dict)."""
    from . import camera_estimate as CE

    marked = [m for m in shot["markers"] if len(m["joints"]) >= MIN_ALIGN_MARKERS]
    if not marked:
        raise ValueError("the shot gives no camera and no frame with enough joint markers to "
                         f"estimate one (at least {MIN_ALIGN_MARKERS} joints at a keyframe)")
    desc = describe_spec(shot["model"])
    model = native_model(shot["model"])
    W, H = int(size[0]), int(size[1])

    def camera_dict(f, cfw):
        return {"focal_px": float(f), "size": [W, H], "principal": [W / 2.0, H / 2.0],
                "cam_from_world": np.asarray(cfw).tolist(), "cam_from_world_per_frame": {}}

    def lift(f, k, cam0, warm=None):
        camera = camera_dict(f, cam0)
        return lift_keyframe(desc, model, camera, cam0, marked[k], warm)

    rest = desc["joints"]
    floor_rest = min(p[2] for p in rest.values())
    lowest = min(min(rest[j][2] for j in CE.FEET if j in rest), 1.0)
    est = CE.estimate_camera([m["joints"] for m in marked], (W, H), lift,
                             foot_height_m=lowest - floor_rest, **CAMERA_ESTIMATE_SETTINGS)
    camera = camera_dict(est["focal_px"], est["cam_from_world"])
    report = {k: est[k] for k in ("focal_px", "height_m", "tilt_deg", "roll_deg", "floor_residual_m",
                                  "reprojection_px")}
    report["keyframes"] = [m["frame"] for m in marked]
    return camera, report


# -- tracking --------------------------------------------------------------------------------

def native_constraints(shot, keyframes):
    """Shot scene constraints -> the native tracker's rows (frames 0-based), by their kinds
    (core.constraint_kinds)."""
    return constraint_kinds.native_rows(shot["constraints"], keyframes)


def native_settings(settings):
    n = _n()
    s = n.default_track_settings()
    s["mode"] = "paper" if settings["mode"] == "PAPER" else "full"
    s["pyramid_levels"] = int(settings["pyramid_levels"])
    s["iterations"] = int(settings["iterations"])
    s["points_per_pixel"] = float(settings["points_per_pixel"])
    if settings.get("interval_start", "DEFAULT") != "DEFAULT":  # else the tracker's own default
        s["interval_start"] = settings["interval_start"].lower()
    # (settings["silhouette"] is not a native setting: it opens the foreground clip, see track())
    unknown = sorted(set(settings.get("tracker", {})) - set(s))
    if unknown:
        raise ValueError(f"settings.tracker: unknown tracker setting {unknown[0]!r} "
                         f"(known: {', '.join(sorted(s))})")
    s.update(settings.get("tracker", {}))
    return s


def open_clip(path, levels=4, crop=None, foreground=False):
    """The shot's clip (or its foreground against the clean plate), through the shot's crop."""
    if not path:
        raise ValueError("the shot names no clip (give --clip VIDEO)")
    if not os.path.isfile(path):
        raise ValueError(f"{path}: clip file not found")
    extra = {"crop": tuple(crop["rect"]), "scale": float(crop["scale"])} if crop else {}
    clip = _n().Clip(path, levels=levels, foreground=foreground, **extra)
    if clip.frame_count <= 0:
        raise ValueError(f"{path}: the clip has no frames")
    return clip


def camera_in_crop(camera, crop, clip):
    """The shot's camera seen in the crop's output pixels (pixel centres at integers)."""
    (x0, y0, _w, _h), s = crop["rect"], crop["scale"]
    size = camera.get("size") or [clip.width / s, clip.height / s]
    cx, cy = camera.get("principal") or [size[0] / 2.0, size[1] / 2.0]
    return dict(camera, focal_px=camera["focal_px"] * s, size=[clip.width, clip.height],
                principal=[(cx - x0 + 0.5) * s - 0.5, (cy - y0 + 0.5) * s - 0.5])


def shot_cameras(shot, camera, frame_count):
    """One native camera, or one per clip frame for a moving camera."""
    if camera["cam_from_world_per_frame"]:
        return [native_camera(camera, shot_cam(shot, f + 1)) for f in range(frame_count)]
    return native_camera(camera, camera["cam_from_world"])


def run_tracker(model, clip, cameras, keyframe_poses, settings, first_frame, last_frame,
                scene_constraints=None, joint_tracks=None, progress=None, silhouette=None, detections=None,
                damage_check=False, damage_options=None):
    """THE call of the native tracker (seed §2.2-3) in the product: prepared native model, clip,
    camera(s) and keyframe poses ({0-based frame: Pose or pose array}), 0-based frame range.
    Returns the native result dict (poses, solved, residual, points, confidence, status, ...).

    damage_check: old-film damage is found first (core.damage) and the tracker sees only the kept
    frames (duplicated, blank, ghosted and foreign frames left out, a jitter compensated in each
    frame's camera, each run between splices tracked from its own keyframes); the left-out frames
    are bridged afterwards and the result's "damage" lists the findings by video frame (from 1).
    damage_check may name the clip to analyse, {"clip": uncropped Clip, "scale": crop scale}: damage
    is a whole-frame matter (the grain of the whole frame tells a duplicate), and a crop's pixels
    are `scale` of the video's."""
    def native_track(clip, cameras, keyframe_poses, scene_constraints, joint_tracks, first_frame, last_frame,
                     progress, detections):  # the one call
        return _n().track(model, clip, cameras, keyframe_poses, scene_constraints=scene_constraints or None,
                          joint_tracks=joint_tracks or None, settings=settings, first_frame=first_frame,
                          last_frame=last_frame, progress=progress, silhouette=silhouette,
                          detections=detections or None)

    if not damage_check:
        return native_track(clip, cameras, keyframe_poses, scene_constraints, joint_tracks, first_frame,
                            last_frame, progress, detections)
    from . import damage

    n = _n()
    whole, scale = (clip, 1.0) if damage_check is True else (damage_check["clip"], float(damage_check["scale"]))
    plan = damage.prepare(whole, first_frame, last_frame, sorted(keyframe_poses), options=damage_options)
    plan["offset_px"] = {f: (x * scale, y * scale) for f, (x, y) in plan["offset_px"].items()}
    runs_out, status, error, warnings = [], "ok", "", []
    for run in plan["runs"]:
        if not run["keyframes"]:
            continue  # after a splice with no keyframe: reported by the plan, left unsolved
        kept, pos = damage.view_frames(run)
        cams = cameras if isinstance(cameras, (list, tuple)) else [cameras] * clip.frame_count
        view_cams = [damage.view_camera(cams[f], plan["offset_px"].get(f, (0.0, 0.0)), n.Camera) for f in kept]

        def on_frame(i, residual, kept=kept):
            return True if progress is None else progress(kept[i], residual)

        clip.keep_frames(kept)
        if silhouette is not None:
            silhouette.keep_frames(kept)
        try:
            out = native_track(clip, view_cams, {pos[f]: p for f, p in keyframe_poses.items() if f in pos},
                               damage.view_constraints(scene_constraints, kept, pos),
                               damage.view_rows(joint_tracks, pos), 0, len(kept) - 1, on_frame,
                               damage.view_rows(detections, pos))
        finally:
            clip.keep_frames([])
            if silhouette is not None:
                silhouette.keep_frames([])
        # the view's frame numbers back to the clip's
        back = lambda m, kept=kept: re.sub(r"\bframe (\d+)", lambda g: f"frame {kept[min(int(g.group(1)), len(kept) - 1)]}", m or "")
        warnings += [back(w) for w in out.get("warnings") or []]
        if out["status"] != "ok" and status == "ok":
            status, error = out["status"], back(out.get("error"))
        runs_out.append((run, out))
        if out["status"] == "cancelled":
            break
    res = damage.bridge_result(plan, first_frame, last_frame, runs_out)
    res.update(status=status, error=error, warnings=warnings, frames_done=int(res["solved"].sum()),
               damage=plan["messages"], damage_plan=plan)
    return res


def video_frames_in(message):
    """The native tracker names clip frames from 0; shots, markers and the artist count video
    frames from 1. Rewrites each 'frame N' of a native message into the artist's numbering."""
    return re.sub(r"\bframe (\d+)", lambda m: f"frame {int(m.group(1)) + 1}", message or "")


def track(shot, video_range=None, progress=None, stop_after=0):
    """Track a shot over video frames [first, last] (1-based, inclusive; default the shot's
    frame_range or first keyframe .. clip end). `progress(fraction, message)` returns False to
    cancel. Returns {"frames": [{frame, root_translation, rotations, residual, points,
    confidence, bridged, joints_2d}], "cancelled", "status", "error", "warnings" (trouble the tracker
    recovered from, e.g. a starting pass that diverged), "damage" (one line per damaged frame of the
    old film, video frames from 1: what was bridged, compensated or split), "keyframes" (as used)}.
    Damage is checked unless the shot's settings say "damage": false."""
    n = _n()
    settings = native_settings(shot["settings"])
    levels = max(4, settings["pyramid_levels"])
    crop = shot.get("crop")
    clip = open_clip(shot.get("clip"), levels, crop)
    model = native_model(shot["model"])
    camera_report = None
    kp = shot.get("keypoints")
    min_conf = float(settings["detection_min_confidence"])
    if shot.get("camera") is None:
        full = open_clip(shot.get("clip"), 1) if crop else clip  # the video's own size
        marked = [m for m in shot["markers"] if len(m["joints"]) >= MIN_ALIGN_MARKERS]
        if not marked and kp and not shot["keyframes"]:
            # no markers: the camera from the detector's confident joints at several frames
            if progress is not None:
                progress(0.0, "estimating the camera from the detected joints")
            lo, hi = video_range or shot.get("frame_range") or (1, clip.frame_count)
            camera, camera_report = estimate_camera(
                dict(shot, markers=detection_markers(kp, model.landmark_names, lo, hi, min_conf,
                                                     label=clip_label(shot))),
                (full.width, full.height))
            camera_report["from_detections"] = True
        else:
            if progress is not None:
                progress(0.0, "estimating the camera from the keyframes' markers")
            camera, camera_report = estimate_camera(shot, (full.width, full.height))
        shot = dict(shot, camera=camera)
    keyframes = keyframes_with_markers(shot, describe_spec(shot["model"]), progress)
    notes = []  # frames left unsolved or without detections, one line each
    if not keyframes and kp:
        lo, hi = video_range or shot.get("frame_range") or (1, clip.frame_count)
        f0 = first_alignable_frame(kp, model.landmark_names, lo, hi, min_conf, clip_label(shot))
        keyframes = [keyframe_from_detections(shot, kp, f0, model.landmark_names, min_conf, progress)]
        if f0 > lo:  # nobody to align before f0: those frames are left, the rest is tracked
            notes.append(f"{clip_label(shot)}: frames {lo}–{f0 - 1} left unsolved: fewer than "
                         f"{MIN_ALIGN_MARKERS} confident joints detected there; the first pose is "
                         f"aligned at frame {f0}")
            if video_range or shot.get("frame_range"):
                video_range = (f0, hi)
    if not keyframes:
        raise ValueError("the shot has no keyframe pose and no frame with enough joint markers")
    first, last = video_range or shot.get("frame_range") or (keyframes[0]["frame"], clip.frame_count)
    if first < 1 or last > clip.frame_count:
        raise ValueError(f"{shot['clip']}: frames {first}-{last} are outside the clip's 1-{clip.frame_count}")
    inside = [k for k in keyframes if first <= k["frame"] <= last]
    if not inside:
        raise ValueError(f"no keyframe inside frames {first}-{last} (keyframes at "
                         f"{', '.join(str(k['frame']) for k in keyframes)}): align one first")
    if kp:
        held = [k["frame"] for k in inside] + [m["frame"] for m in shot["markers"]]  # the artist's
        last, gap_notes = detection_gaps(kp, clip_label(shot), first, last, held)
        notes += gap_notes
    cam = shot["camera"]
    # the tracker sees the crop's pixels; joints_2d are projected in the video's (the shot's)
    view = shot_cameras(shot, cam, clip.frame_count)
    cameras = shot_cameras(shot, camera_in_crop(cam, crop, clip), clip.frame_count) if crop else view
    size = cam.get("size")
    if not crop and size and (size[0] != clip.width or size[1] != clip.height):
        raise ValueError(f"{shot['clip']}: the camera is for {size[0]}x{size[1]} pixels but the clip is "
                         f"{clip.width}x{clip.height}")
    joint_tracks = []
    per_joint = {}
    for m in shot["markers"]:
        if first <= m["frame"] <= last:
            for name, xy in m["joints"].items():
                per_joint.setdefault(name, []).append((m["frame"] - 1, xy))
    for name, obs in per_joint.items():
        if name in model.landmark_names and len(obs) >= 1:
            joint_tracks.append({"point": name, "frames": np.array([f for f, _ in obs], dtype=np.int32),
                                 "pixels": np.array([xy for _, xy in obs], float)})
    detections = detection_tracks(kp, model.landmark_names, first, last) if kp else []
    if crop:  # the tracker sees the crop's pixels (pixel centres at integers)
        (x0, y0, _w, _h), sc = crop["rect"], crop["scale"]
        for t in joint_tracks + detections:
            t["pixels"] = (np.asarray(t["pixels"], float) - [x0, y0] + 0.5) * sc - 0.5
    total = last - first + 1
    seen = set()
    calls = [0]

    def on_frame(frame, residual):
        calls[0] += 1
        seen.add(frame)
        if stop_after and calls[0] > stop_after:
            return False
        if progress is None:
            return True
        r = "" if residual != residual else f", residual {residual:.4f}"
        return progress(min(1.0, len(seen) / total), f"frame {frame + 1}{r}") is not False

    silhouette = None
    if shot["settings"].get("silhouette"):
        if progress is not None:
            progress(0.0, "clean plate (median of 60 frames)")
        silhouette = open_clip(shot["clip"], levels, crop, foreground=True)
    out = run_tracker(model, clip, cameras, {k["frame"] - 1: to_native_pose(model, k) for k in inside},
                      settings, first - 1, last - 1, scene_constraints=native_constraints(shot, inside),
                      joint_tracks=joint_tracks, progress=on_frame, silhouette=silhouette,
                      detections=detections,
                      damage_check=bool(shot["settings"].get("damage", True)) and (
                          {"clip": open_clip(shot["clip"], 4), "scale": crop["scale"]} if crop else True))
    bridged = set(out.get("bridged") or [])
    frames = []
    poses = np.asarray(out["poses"], float)
    names = model.segment_names
    for i, row in enumerate(poses):
        if not out["solved"][i]:
            continue
        p = n.Pose.from_array(row)
        frames.append({"frame": int(out["first_frame"]) + i + 1,
                       "root_translation": [float(x) for x in row[:3]],
                       "rotations": {name: [float(x) for x in row[3 + 4 * k: 7 + 4 * k]] for k, name in enumerate(names)},
                       "residual": float(out["residual"][i]), "points": int(out["points"][i]),
                       "confidence": float(out["confidence"][i]),
                       "bridged": int(out["first_frame"]) + i in bridged,
                       "joints_2d": project_joints(model, view[int(out["first_frame"]) + i]
                                                   if isinstance(view, list) else view, p)})
    status = out["status"]
    return {"frames": frames, "cancelled": status == "cancelled", "status": status,
            "error": video_frames_in(out.get("error")) or None,
            "warnings": notes + [video_frames_in(w) for w in out.get("warnings") or []],
            "keyframes": [k["frame"] for k in keyframes],
            "damage": list(out.get("damage") or []),
            "camera": shot["camera"], "camera_estimate": camera_report}


def detection_tracks(keypoints, landmarks, first, last):
    """A keypoint detector's joints (core.keypoints dict) as the tracker's detections (native
    track(detections=...)): one track per joint with its confidence per frame; which count, and
    how much, is the tracker's settings' (detection_min_confidence, detection_weight)."""
    per = {}
    for f, joints in keypoints["frames"].items():
        f = int(f)
        if not first <= f <= last:
            continue
        for name, (x, y, c) in joints.items():
            if name in landmarks and c > 0:
                per.setdefault(name, []).append((f - 1, (x, y), c))
    return [{"point": name, "frames": np.array([f for f, _, _ in obs], dtype=np.int32),
             "pixels": np.array([xy for _, xy, _ in obs], float),
             "confidence": np.array([c for _, _, c in obs], float)}
            for name, obs in sorted(per.items())]


def confident_joints(keypoints, frame, landmarks, min_conf):
    """{joint: [x, y]} of the model's joints the detector gives at `frame` with confidence."""
    js = keypoints["frames"].get(str(frame)) or keypoints["frames"].get(frame) or {}
    return {k: [float(v[0]), float(v[1])] for k, v in js.items() if k in landmarks and v[2] >= min_conf}


def clip_label(shot):
    """The clip as named in one-line messages: its file name."""
    return os.path.basename(shot.get("clip") or "") or "the clip"


def first_alignable_frame(keypoints, landmarks, first, last, min_conf, label):
    """The first frame of [first, last] with MIN_ALIGN_MARKERS confident joints: where a shot
    without keyframes is aligned from the detections. None there: ValueError naming the frames
    (and why the detector found no one: nobody, or someone else in the person's box)."""
    for f in range(first, last + 1):
        if len(confident_joints(keypoints, f, landmarks, min_conf)) >= MIN_ALIGN_MARKERS:
            return f
    why = _kp.gap_message(keypoints, label, first, last, then="nothing to align", kept=False)
    raise ValueError((why + "; " if why else f"{label}: ") +
                     f"no frame of {first}–{last} has {MIN_ALIGN_MARKERS} confident joints to align "
                     "the first pose from: give the shot a keyframe")


def detection_gaps(keypoints, label, first, last, key_frames):
    """Frames of [first, last] the detector looked at and found nobody (or someone else) in:
    (the last frame worth tracking, [one line each]). key_frames: the frames the artist holds
    (keyframes, markers). Past the last of those and the last detection there is nothing to hold the model to the person (they left the frame, or the
    detector stopped following): those frames are left unsolved and said so; gaps before are
    tracked from the image and the keyframes, and said so."""
    looked = {int(f): js for f, js in keypoints["frames"].items() if first <= int(f) <= last}
    seen = [f for f, js in looked.items() if js]
    end = max(seen + list(key_frames) + [first])
    tail = [f for f in range(end + 1, last + 1) if f in looked]
    notes = []
    if tail and len(tail) == last - end:   # every trailing frame looked at, nobody followed there
        why = _kp.gap_message(keypoints, label, end + 1, last, then="no detection and no keyframe "
                              f"after frame {end}", kept=False)
        notes.append(f"{why}: frames {end + 1}–{last} left unsolved, {first}–{end} kept")
        last = end
    inner = dict(keypoints, frames={f: js for f, js in looked.items() if f <= last})
    why = _kp.gap_message(inner, label, then="tracked there from the image and keyframes alone", kept=False)
    if why:
        notes.insert(0, why)
    return last, notes


def detection_markers(keypoints, landmarks, first, last, min_conf, count=5, label=None):
    """Up to `count` frames spread over [first, last] with at least MIN_ALIGN_MARKERS confident
    joints, as markers ({frame, joints}): what the camera estimate reads when nobody marked."""
    good = [f for f in range(first, last + 1)
            if len(confident_joints(keypoints, f, landmarks, min_conf)) >= MIN_ALIGN_MARKERS]
    if not good:
        where = f"{label}: frames {first}–{last}" if label else f"frames {first}-{last}"
        raise ValueError(f"{where}: the detector found nobody with at least {MIN_ALIGN_MARKERS} "
                         "confident joints; the camera cannot be estimated (give the shot a camera)")
    pick = sorted({good[round(i * (len(good) - 1) / max(count - 1, 1))] for i in range(min(count, len(good)))})
    return [{"frame": f, "joints": confident_joints(keypoints, f, landmarks, min_conf)} for f in pick]


def keyframe_from_detections(shot, keypoints, frame, landmarks, min_conf, progress=None):
    """The first frame's pose from the detector's joints alone (align_2d with the pose prior),
    for a shot with keypoints and no keyframe."""
    joints = confident_joints(keypoints, frame, landmarks, min_conf)
    if len(joints) < MIN_ALIGN_MARKERS:
        found = "the detector found nobody" if not joints else f"the detector found {len(joints)} confident joints"
        raise ValueError(f"frame {frame}: {found}; at least {MIN_ALIGN_MARKERS} confident joints needed to "
                         "align the first frame")
    desc = describe_spec(shot["model"])
    init = initial_pose_in_view(desc, shot["camera"], {"frame": frame, "joints": joints})
    pose, err = align(desc, shot["camera"], shot_cam(shot, frame), joints, init)
    if progress:
        progress(0.0, f"aligned frame {frame} from {len(joints)} detected joints ({err:.2f} px)")
    return dict(pose, frame=frame, aligned_error_px=err, from_detections=True)


def interpolate_keyframes(keyframes, first, last):
    """Keyframe poses slerped (rotations) and lerped (root) in between, one per frame of
    [first, last]; held before the first and after the last keyframe. The baseline every
    tracked result is judged against: what the artist has without the tracker."""
    ks = sorted(keyframes, key=lambda k: k["frame"])
    segs = list(ks[0]["rotations"])
    frames = []
    for f in range(first, last + 1):
        lo = max((k for k in ks if k["frame"] <= f), key=lambda k: k["frame"], default=ks[0])
        hi = min((k for k in ks if k["frame"] >= f), key=lambda k: k["frame"], default=ks[-1])
        t = 0.0 if hi["frame"] == lo["frame"] else (f - lo["frame"]) / (hi["frame"] - lo["frame"])
        rots = {s: [float(x) for x in quat.slerp(np.asarray(lo["rotations"][s], float),
                                                 np.asarray(hi["rotations"][s], float), t)]
                for s in segs if s in lo["rotations"] and s in hi["rotations"]}
        root = (1 - t) * np.asarray(lo["root_translation"], float) + t * np.asarray(hi["root_translation"], float)
        frames.append({"frame": f, "root_translation": [float(x) for x in root], "rotations": rots})
    return frames


def _mean_px(r, count):
    return float(np.mean(np.linalg.norm(r[:2 * count].reshape(-1, 2), axis=1)))


def keyframes_with_markers(shot, model_desc=None, progress=None):
    """Keyframes of the shot plus one per marker frame without a keyframe pose (aligned from
    the nearest keyframe pose, or the model's rest placed in front of the camera)."""
    keyframes = {k["frame"]: k for k in shot["keyframes"]}
    desc = model_desc or describe_spec(shot["model"])
    for m in shot["markers"]:
        if m["frame"] in keyframes or len(m["joints"]) < MIN_ALIGN_MARKERS:
            continue
        if keyframes:
            near = min(keyframes, key=lambda f: abs(f - m["frame"]))
            init = keyframes[near]
        else:
            init = initial_pose_in_view(desc, shot["camera"], m)
        pose, err = align(desc, shot["camera"], shot_cam(shot, m["frame"]), m["joints"], init)
        keyframes[m["frame"]] = dict(pose, frame=m["frame"], aligned_error_px=err)
        if progress:
            progress(0.0, f"aligned frame {m['frame']} from {len(m['joints'])} markers ({err:.2f} px)")
    return [keyframes[f] for f in sorted(keyframes)]


def describe_spec(spec):
    model = native_model(spec)
    if "joints" in spec:
        joints = spec["joints"]
    else:
        names, P = _n().standard_human_joints(float(spec.get("height", 1.75)))
        joints = {k: [float(x) for x in p] for k, p in zip(names, P)}
    return describe(model, joints)


def shot_cam(shot, frame):
    c = shot["camera"]
    return c["cam_from_world_per_frame"].get(frame, c["cam_from_world"])


def initial_pose_in_view(desc, camera, markers):
    """Rest pose with the pelvis on the camera ray through the markers' centroid, at the depth
    where the markers' height in pixels matches the model's."""
    cfw = np.asarray(shot_cam({"camera": camera}, markers["frame"]), float)
    xy = np.asarray(list(markers["joints"].values()), float)
    size = camera.get("size") or [640, 480]
    cx, cy = camera.get("principal") or [size[0] / 2.0, size[1] / 2.0]
    f = camera["focal_px"]
    zs = [p[2] for p in desc["joints"].values()]
    pixel_height = max(np.ptp(xy[:, 1]), 1.0)
    depth = f * (max(zs) - min(zs)) * 0.9 / pixel_height
    centre = xy.mean(axis=0)
    ray_cam = np.array([(centre[0] - cx) / f, (centre[1] - cy) / f, 1.0]) * depth
    world_from_cam = np.linalg.inv(cfw)
    p = world_from_cam[:3, :3] @ ray_cam + world_from_cam[:3, 3]
    root = desc["segments"][0]["world_from_segment_rest"]
    return {"root_translation": [float(p[0]), float(p[1]), float(root[2][3])], "rotations": {}}
