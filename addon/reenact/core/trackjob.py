"""Runs a shot (core.shot dict) through the native core: builds the robot model, aligns 2D joint
markers into keyframe poses (seed Fig. 5) and tracks the frame range (seed §2.2-3). No bpy: the
Blender operators and `./reenact track --clip` both call this.

Model description (stored on an armature as JSON and used by the add-on's pose conversion):
    {"joints": {joint: [x, y, z]},            # rest joints it was built from (native names)
     "segments": [{"name", "parent", "joint", "world_from_segment_rest" (4x4), "solid"}],
     "landmarks": [{"name", "segment" (index), "p_segment" [x, y, z]}]}
"""
import math
import re

import numpy as np

from .. import native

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

def align(model_desc, camera, cam_from_world, markers, init_pose):
    """The 3D pose whose landmarks project onto 2D joint markers ({landmark: [x, y]} pixels),
    by the native Levenberg-Marquardt (align_2d: bone lengths fixed, limits kept, a prior toward
    the start pose). One view leaves depth flips open, so it starts from the armature's pose
    (the artist's rough posing) and, when that does not fit, also from it turned about the
    vertical in 60-degree steps. Returns (pose dict, RMS error in pixels)."""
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
    for turn in range(6):
        p0 = start.copy()
        if turn:
            from . import quat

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


# -- tracking --------------------------------------------------------------------------------

def _horizontal(v):
    v = np.array(v, float)
    v[2] = 0.0
    norm = np.linalg.norm(v)
    return v / norm if norm > 1e-9 else np.array([0.0, -1.0, 0.0])


def native_constraints(shot, keyframes):
    """Shot scene constraints -> the native tracker's dicts (frames 0-based)."""
    out = []
    path = None
    if len(keyframes) >= 2:
        path = _horizontal(np.subtract(keyframes[-1]["root_translation"], keyframes[0]["root_translation"]))
    for i, c in enumerate(shot["constraints"]):
        frames = (c["frames"][0] - 1, c["frames"][1] - 1)
        base = {"name": f"{c['type']}:{c['segment']}", "frames": frames, "weight": float(c["weight"])}
        if c["type"] in ("floor_contact", "plane"):
            n_ = np.asarray(c["plane"]["normal"], float)
            base.update(point=(c["segment"], tuple(c.get("point", (0, 0, 0)))), quantity="position",
                        normal=tuple(n_), offset=float(n_ @ np.asarray(c["plane"]["point"], float)))
        elif c["type"] == "foot_plant":
            # a planted foot does not move: zero velocity of its point along x, y and z (three
            # rows d^T qdot = 0 of seed eq. 14); holds the depth a single view leaves open
            for axis, normal in zip("xyz", np.eye(3)):
                out.append(dict(base, name=f"{base['name']}:{axis}", point=(c["segment"], tuple(c.get("point", (0, 0, 0)))),
                                quantity="velocity", normal=tuple(normal), offset=0.0))
            continue
        elif c["type"] == "straight_walk":
            d = _horizontal(c["direction"])
            across = np.cross(np.array([0.0, 0.0, 1.0]), d)
            base.update(point=c["segment"], quantity="velocity", normal=tuple(across), offset=0.0)
        elif c["type"] == "constant_speed":
            d = _horizontal(c["direction"]) if "direction" in c else (path if path is not None else None)
            if d is None:
                raise ValueError(f"constraints[{i}] constant_speed: needs a 'direction' or two keyframes "
                                 "to tell the walking direction")
            base.update(point=c["segment"], quantity="acceleration", normal=tuple(d), offset=0.0)
        out.append(base)
    return out


def native_settings(settings):
    n = _n()
    s = n.default_track_settings()
    s["mode"] = "paper" if settings["mode"] == "PAPER" else "full"
    s["pyramid_levels"] = int(settings["pyramid_levels"])
    s["iterations"] = int(settings["iterations"])
    s["points_per_pixel"] = float(settings["points_per_pixel"])
    s["interval_start"] = settings.get("interval_start", "TRACK").lower()
    # (settings["silhouette"] is not a native setting: it opens the foreground clip, see track())
    unknown = sorted(set(settings.get("tracker", {})) - set(s))
    if unknown:
        raise ValueError(f"settings.tracker: unknown tracker setting {unknown[0]!r} "
                         f"(known: {', '.join(sorted(s))})")
    s.update(settings.get("tracker", {}))
    return s


def open_clip(path, levels=4):
    import os

    if not path:
        raise ValueError("the shot names no clip (give --clip VIDEO)")
    if not os.path.isfile(path):
        raise ValueError(f"{path}: clip file not found")
    clip = _n().Clip(path, levels=levels)
    if clip.frame_count <= 0:
        raise ValueError(f"{path}: the clip has no frames")
    return clip


def video_frames_in(message):
    """The native tracker names clip frames from 0; shots, markers and the artist count video
    frames from 1. Rewrites each 'frame N' of a native message into the artist's numbering."""
    return re.sub(r"\bframe (\d+)", lambda m: f"frame {int(m.group(1)) + 1}", message or "")


def track(shot, video_range=None, progress=None, stop_after=0):
    """Track a shot over video frames [first, last] (1-based, inclusive; default the shot's
    frame_range or first keyframe .. clip end). `progress(fraction, message)` returns False to
    cancel. Returns {"frames": [{frame, root_translation, rotations, residual, confidence,
    joints_2d}], "cancelled", "status", "error", "warnings" (trouble the tracker recovered from,
    e.g. a starting pass that diverged), "keyframes" (as used)}."""
    n = _n()
    settings = native_settings(shot["settings"])
    clip = open_clip(shot.get("clip"), levels=max(4, settings["pyramid_levels"]))
    model = native_model(shot["model"])
    keyframes = keyframes_with_markers(shot, describe_spec(shot["model"]), progress)
    if not keyframes:
        raise ValueError("the shot has no keyframe pose and no frame with enough joint markers")
    first, last = video_range or shot.get("frame_range") or (keyframes[0]["frame"], clip.frame_count)
    if first < 1 or last > clip.frame_count:
        raise ValueError(f"{shot['clip']}: frames {first}-{last} are outside the clip's 1-{clip.frame_count}")
    inside = [k for k in keyframes if first <= k["frame"] <= last]
    if not inside:
        raise ValueError(f"no keyframe inside frames {first}-{last} (keyframes at "
                         f"{', '.join(str(k['frame']) for k in keyframes)}): align one first")
    cam = shot["camera"]
    if cam["cam_from_world_per_frame"]:
        cameras = [native_camera(cam, shot_cam(shot, f + 1)) for f in range(clip.frame_count)]
    else:
        cameras = native_camera(cam, cam["cam_from_world"])
    size = cam.get("size")
    if size and (size[0] != clip.width or size[1] != clip.height):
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
        silhouette = n.Clip(shot["clip"], levels=max(4, settings["pyramid_levels"]), foreground=True)
    out = n.track(model, clip, cameras, {k["frame"] - 1: to_native_pose(model, k) for k in inside},
                  scene_constraints=native_constraints(shot, inside) or None,
                  joint_tracks=joint_tracks or None, settings=settings,
                  first_frame=first - 1, last_frame=last - 1, progress=on_frame, silhouette=silhouette)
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
                       "residual": float(out["residual"][i]), "confidence": float(out["confidence"][i]),
                       "joints_2d": project_joints(model, cameras[int(out["first_frame"]) + i]
                                                   if isinstance(cameras, list) else cameras, p)})
    status = out["status"]
    return {"frames": frames, "cancelled": status == "cancelled", "status": status,
            "error": video_frames_in(out.get("error")) or None,
            "warnings": [video_frames_in(w) for w in out.get("warnings") or []],
            "keyframes": [k["frame"] for k in keyframes]}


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
