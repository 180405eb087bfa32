"""Runs a shot (core.shot dict) through the native core: builds the robot model, aligns 2D joint
markers into keyframe poses (seed Fig. 5) and tracks the frame range (seed §2.2-3). No bpy: the
Blender operators and `./reenact track --clip` both call this.

Model description (stored on an armature as JSON and used by the add-on's pose conversion):
    {"joints": {joint: [x, y, z]},            # rest joints it was built from (native names)
     "segments": [{"name", "parent", "joint", "world_from_segment_rest" (4x4), "solid"}],
     "landmarks": [{"name", "segment" (index), "p_segment" [x, y, z]}]}
"""
import math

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

def align(model_desc, camera, cam_from_world, markers, init_pose, iterations=60):
    """The 3D pose whose landmarks project onto 2D joint markers ({landmark: [x, y]} pixels):
    Levenberg-Marquardt on the reprojection error from `init_pose`, bone lengths fixed, joint
    limits enforced and a weak prior toward the initial pose resolving depth ambiguities.
    Returns (pose dict, mean error in pixels)."""
    n = _n()
    model = native_model(model_desc)
    cam = native_camera(camera, cam_from_world)
    if len(markers) < MIN_ALIGN_MARKERS:
        raise ValueError(f"{len(markers)} joint markers; alignment needs at least {MIN_ALIGN_MARKERS}")
    names = list(markers)
    for name in names:
        model.landmark(name)  # ValueError naming an unknown joint
    lm = [model.landmark(name) for name in names]
    target = np.asarray([markers[k] for k in names], float)
    pose0 = n.clamp_to_limits(model, to_native_pose(model, init_pose))
    prior = 0.5  # pixels per radian (per metre for the root) of departure from the start pose

    def residual(p):
        world = np.asarray(n.forward_kinematics(model, p))
        pts = np.asarray([world[s][:3, :3] @ q + world[s][:3, 3] for s, q in lm])
        px, depth = cam.project(pts)
        r = (np.asarray(px) - target).ravel()
        if np.any(np.asarray(depth) <= 0) or not np.all(np.isfinite(r)):
            return None, pts
        return np.concatenate([r, prior * n.difference(model, pose0, p)]), pts

    pose = pose0
    r, pts = residual(pose)
    if r is None:
        raise ValueError("the armature is behind the camera at this frame: move it in front of "
                         "the camera (or the camera) before aligning")
    cost, mu = float(r @ r), 1e-3
    for _ in range(iterations):
        J = np.vstack([cam.pixel_jacobian(model, pose, s, p) for (s, _), p in zip(lm, pts)]
                      + [prior * np.eye(model.nv)])
        H = J.T @ J
        g = J.T @ r
        improved = False
        for _ in range(8):
            step = np.linalg.solve(H + mu * (np.diag(np.diag(H)) + 1e-6 * np.eye(model.nv)), -g)
            cand = n.clamp_to_limits(model, n.integrate(model, pose, step))
            rc, pc = residual(cand)
            if rc is not None and float(rc @ rc) < cost:
                pose, r, pts, cost = cand, rc, pc, float(rc @ rc)
                mu = max(mu / 3.0, 1e-7)
                improved = True
                break
            mu *= 4.0
        if not improved or np.linalg.norm(step) < 1e-7:
            break
    err = np.linalg.norm(r[:2 * len(names)].reshape(-1, 2), axis=1)
    return from_native_pose(model, pose), float(np.mean(err))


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
