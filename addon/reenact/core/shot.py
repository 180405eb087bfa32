"""The shot description: everything the tracker needs about one shot, as a JSON file.

`./reenact track --clip VIDEO --alignment ALIGN.json [--constraints FILE]` reads it, and the
Blender operator `reenact.track_actor` builds the same dict from the scene, so both paths run the
same tracking code (core.trackjob). Pure Python (no bpy).

Format (version 1). Frames are numbered as in Blender: frame 1 is the video's first frame.
World = the armature's space: Z up, metres, the actor faces -Y at rest. Poses use the robot
model's convention (body.hpp): per-segment unit quaternion [w, x, y, z] relative to rest, root
translation in world. Pixels: x right, y down, origin at the image's top-left corner.

    {
      "reenact_shot": 1,
      "clip": "walk.mp4",              # optional here (given by --clip); relative to this file
      "frame_range": [1, 40],          # optional; default: first keyframe/marker .. clip end
      "fps": 24,                       # optional; default: the clip's
      "camera": {                      # pinhole in OpenCV convention (x right, y down, z forward)
        "focal_px": 800.0,
        "principal": [320, 240],       # optional; default: image centre
        "size": [640, 480],            # optional; default: the clip's
        "cam_from_world": [[...4x4 row-major...]],
        "cam_from_world_per_frame": {"12": [[...]], ...}   # optional (a solved moving camera)
      },
      "crop": {"rect": [x, y, w, h], "scale": 3.0},   # optional: track on this rectangle of the
                                       # video (pixels), enlarged `scale` times (a small actor);
                                       # camera, markers and results stay in the video's pixels
      "model": {"height": 1.75}        # the standard human scaled to a height, or
             | {"joints": {"pelvis": [x, y, z], ...}},    # built from rest joint positions
                                       # (names: native standard_human_joints / landmarks);
               optional "solids": {"thigh.L": {"type": "tapered_cylinder", "length": 0.4,
                                   "radii_base": [0.08, 0.08], "radii_tip": [0.05, 0.05]}, ...}
      "keyframes": [                   # poses the artist aligned (seed §3.1)
        {"frame": 1, "root_translation": [x, y, z], "rotations": {"pelvis": [w, x, y, z], ...}}
      ],
      "markers": [                     # 2D joint positions (Clip Editor tracks named after joints);
        {"frame": 1, "joints": {"left_knee": [412.0, 300.5], ...}}   # aligned into keyframes
      ],
      "keypoints": "walk_kp.json",     # optional: a 2D joint detector's output (KP.json,
                                       # core/keypoints.py), relative to this file; the tracker
                                       # uses it as confidence-weighted evidence at every frame
                                       # (the add-on puts the dict itself here)
      "constraints": [                 # scene constraints (seed §3.2), see CONSTRAINT_TYPES
        {"type": "floor_contact", "segment": "left_foot", "frames": [5, 14],
         "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}},
        {"type": "foot_plant", "segment": "left_foot", "frames": [5, 9]},  # planted: no sliding
        {"type": "straight_walk", "segment": "pelvis", "frames": [1, 40], "direction": [0, -1, 0]},
        {"type": "constant_speed", "segment": "pelvis", "frames": [1, 40]},
        {"type": "plane", "segment": "right_hand", "frames": [20, 22],
         "plane": {"point": [...], "normal": [...]}}
      ],
      "settings": {"mode": "FULL", "pyramid_levels": 3, "points_per_pixel": 0.05, "iterations": 4,
                   "interval_start": "DEFAULT",  # the tracker's own (its settings table, the one
                                                 # place); or "TRACK", "INTERPOLATE" (start each
                                                 # interval from the keyframes' interpolation),
                                                 # "AUTO" (both, the better kept per interval)
                   "silhouette": false,        # true (a static camera): the outline term against
                                               # the clean plate's foreground
                   "tracker": {"smoothness": 0.02}}   # optional: native tracker settings as they
    }                                                 # are (_native.default_track_settings())

A constraints file (`--constraints FILE`) is either a list of constraints or {"constraints": [...]}.
"""
import json
import math
import os

from . import constraint_kinds
from . import keypoints as kpfmt
from .errors import ReenactError
from .fileio import atomic_write
import numpy as np

FORMAT_VERSION = 1
CONSTRAINT_TYPES = constraint_kinds.NAMES  # the registry's kinds (core/constraint_kinds.py)
TRACKER_MODES = ("FULL", "PAPER")
INTERVAL_STARTS = ("DEFAULT", "TRACK", "INTERPOLATE", "AUTO")  # DEFAULT: the native tracker's
DEFAULT_SETTINGS = {"mode": "FULL", "pyramid_levels": 3, "points_per_pixel": 0.05, "iterations": 4,
                    "interval_start": "DEFAULT", "silhouette": False,
                    # old-film damage found and bridged before tracking (core.damage)
                    "damage": True}


class ShotError(ReenactError):
    """Bad shot description: the message names the file and the field (or line:column)."""


def load_json(path, what="shot file"):
    """Parse a JSON file; errors name the file and line:column."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise ShotError(f"{path}: {what} not found") from None
    except OSError as exc:
        raise ShotError(f"{path}: cannot read {what}: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ShotError(f"{path}:{line}: {what} is not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ShotError(f"{path}:{exc.lineno}:{exc.colno}: {exc.msg}") from None


def load(path, clip=None, constraints_path=None, keypoints_given=False):
    """Read and validate a shot file (plus an optional separate constraints file). `clip`
    overrides the file's clip; keypoints_given: the caller adds shot["keypoints"] (./reenact
    track --detect/--keypoints), so a shot with neither keyframes nor markers is complete.
    Returns a normalised dict (see validate)."""
    data = load_json(path)
    if constraints_path:
        extra = load_json(constraints_path, "constraints file")
        if isinstance(extra, dict):
            extra = extra.get("constraints")
        if not isinstance(extra, list):
            raise ShotError(f"{constraints_path}: expected a list of constraints "
                            "or {\"constraints\": [...]}")
        for i, c in enumerate(extra):  # errors name the constraints file, not the shot
            validate_constraint(constraints_path, f"constraints[{i}]", c)
        if not isinstance(data, dict):
            raise ShotError(f"{path}: expected a JSON object at the top level")
        data = dict(data, constraints=list(data.get("constraints") or []) + extra)
    shot = validate(data, path, keypoints_given)
    base = os.path.dirname(os.path.abspath(path))
    if isinstance(shot.get("keypoints"), str):
        kp_path = os.path.normpath(os.path.join(base, shot["keypoints"]))
        if not os.path.isfile(kp_path):
            _fail(path, "keypoints", f"{shot['keypoints']}: no such keypoints file (relative to the shot file)")
        shot["keypoints"] = load_keypoints(kp_path)
    if clip:
        shot["clip"] = os.path.abspath(clip)
    elif shot.get("clip"):
        shot["clip"] = os.path.normpath(os.path.join(base, shot["clip"]))
    return shot


def load_keypoints(path):
    """A KP.json (core/keypoints.py) for shot["keypoints"]; a bad one is a ShotError naming it."""
    try:
        return dict(kpfmt.read_keypoints(path), path=path)   # path: for messages naming it
    except kpfmt.KeypointError as exc:
        raise ShotError(str(exc)) from None


def save(path, shot):
    """Write a shot dict atomically (core.fileio)."""
    with atomic_write(path, error=ShotError) as f:
        json.dump(shot, f, indent=1)
        f.write("\n")


# -- validation ------------------------------------------------------------------------------

def _fail(src, where, msg):
    raise ShotError(f"{src}: {where}: {msg}")


def _number(src, where, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _fail(src, where, f"expected a finite number, got {json.dumps(v)[:40]}")
    return float(v)


def _vector(src, where, v, n):
    if not isinstance(v, (list, tuple)) or len(v) != n:
        _fail(src, where, f"expected a list of {n} numbers")
    return [_number(src, f"{where}[{i}]", x) for i, x in enumerate(v)]


def _matrix4(src, where, m):
    if not isinstance(m, (list, tuple)) or len(m) != 4:
        _fail(src, where, "expected a 4x4 matrix (list of 4 rows)")
    rows = [_vector(src, f"{where}[{i}]", r, 4) for i, r in enumerate(m)]
    if max(abs(x - y) for x, y in zip(rows[3], (0, 0, 0, 1))) > 1e-6:
        _fail(src, where, "last row must be [0, 0, 0, 1]")
    return rows


def _frame(src, where, v):
    if isinstance(v, bool) or not isinstance(v, int):
        _fail(src, where, f"expected an integer frame, got {json.dumps(v)[:40]}")
    return v


def _frames(src, where, v):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        _fail(src, where, "expected [first, last] frames")
    a, b = _frame(src, f"{where}[0]", v[0]), _frame(src, f"{where}[1]", v[1])
    if b < a:
        _fail(src, where, f"last frame {b} is before first frame {a}")
    return [a, b]


def _quaternion(src, where, q):
    q = _vector(src, where, q, 4)
    n = math.sqrt(sum(x * x for x in q))
    if n < 1e-9:
        _fail(src, where, "zero quaternion")
    if abs(n - 1) > 1e-3:
        _fail(src, where, f"quaternion is not unit length ({n:.4f})")
    return [x / n for x in q]


def validate_pose(src, where, p):
    if not isinstance(p, dict):
        _fail(src, where, "expected an object with root_translation and rotations")
    out = {"root_translation": _vector(src, f"{where}.root_translation",
                                       p.get("root_translation", [0, 0, 0]), 3)}
    rots = p.get("rotations", {})
    if not isinstance(rots, dict):
        _fail(src, f"{where}.rotations", "expected {segment: [w, x, y, z]}")
    out["rotations"] = {str(k): _quaternion(src, f"{where}.rotations.{k}", v) for k, v in rots.items()}
    return out


def _plane(src, where, p):
    if not isinstance(p, dict):
        _fail(src, where, "expected {\"point\": [x,y,z], \"normal\": [x,y,z]}")
    normal = _vector(src, f"{where}.normal", p.get("normal", [0, 0, 1]), 3)
    n = math.sqrt(sum(x * x for x in normal))
    if n < 1e-9:
        _fail(src, f"{where}.normal", "zero normal")
    return {"point": _vector(src, f"{where}.point", p.get("point", [0, 0, 0]), 3),
            "normal": [x / n for x in normal]}


def validate_constraint(src, where, c):
    if not isinstance(c, dict):
        _fail(src, where, "expected an object")
    kind = c.get("type")
    if kind not in CONSTRAINT_TYPES:
        _fail(src, f"{where}.type", f"unknown constraint type {json.dumps(kind)}; "
                                    f"expected one of {', '.join(CONSTRAINT_TYPES)}")
    segment = c.get("segment")
    if not isinstance(segment, str) or not segment:
        _fail(src, f"{where}.segment", "expected a segment name")
    out = {"type": kind, "segment": segment, "frames": _frames(src, f"{where}.frames", c.get("frames")),
           "weight": _number(src, f"{where}.weight", c.get("weight", 1.0))}
    k = constraint_kinds.KINDS[kind]
    if k.plane:
        out["plane"] = _plane(src, f"{where}.plane", c.get("plane", {}))
    if k.contact:
        out["point"] = _vector(src, f"{where}.point", c.get("point", [0, 0, 0]), 3)  # segment frame
    if k.direction:
        d = _vector(src, f"{where}.direction", c.get("direction", [0, -1, 0]), 3)
        n = math.sqrt(sum(x * x for x in d))
        if n < 1e-9:
            _fail(src, f"{where}.direction", "zero direction")
        out["direction"] = [x / n for x in d]
    return out


def camera_from_film(film_camera, cam_from_world):
    """The shot's camera dialect (the only one the tracker reads) from a synthetic film's
    camera ({"f", "cx", "cy", "width", "height"}, bench/synthetic/film.py's truth files)."""
    c = film_camera
    return {"focal_px": float(c["f"]), "principal": [float(c["cx"]), float(c["cy"])],
            "size": [int(c["width"]), int(c["height"])],
            "cam_from_world": [[float(x) for x in row] for row in cam_from_world],
            "cam_from_world_per_frame": {}}


def validate_crop(src, where, c, size=None):
    """{"rect": [x, y, w, h] (integer pixels of the video), "scale": s > 0}."""
    if not isinstance(c, dict):
        _fail(src, where, "expected {\"rect\": [x, y, w, h], \"scale\": s}")
    rect = _vector(src, f"{where}.rect", c.get("rect"), 4)
    if any(v != int(v) for v in rect) or rect[0] < 0 or rect[1] < 0 or rect[2] < 1 or rect[3] < 1:
        _fail(src, f"{where}.rect", "expected whole pixels [x, y, w, h] with x, y >= 0 and w, h >= 1")
    if size and (rect[0] + rect[2] > size[0] or rect[1] + rect[3] > size[1]):
        _fail(src, f"{where}.rect", f"reaches past the camera's {size[0]}x{size[1]} pixels")
    scale = _number(src, f"{where}.scale", c.get("scale", 1.0))
    if not 0 < scale <= 16:
        _fail(src, f"{where}.scale", "expected a scale in (0, 16]")
    return {"rect": [int(v) for v in rect], "scale": scale}


def validate(data, src="<shot>", keypoints_given=False):
    """Check a shot dict (from JSON or from the add-on) and return a normalised copy.
    Raises ShotError naming `src` and the offending field."""
    if not isinstance(data, dict):
        raise ShotError(f"{src}: expected a JSON object at the top level")
    version = data.get("reenact_shot", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        _fail(src, "reenact_shot", f"unsupported version {json.dumps(version)} (this reads {FORMAT_VERSION})")
    shot = {"reenact_shot": FORMAT_VERSION}
    if data.get("clip") is not None:
        if not isinstance(data["clip"], str):
            _fail(src, "clip", "expected a file path")
        shot["clip"] = data["clip"]
    if data.get("frame_range") is not None:
        shot["frame_range"] = _frames(src, "frame_range", data["frame_range"])
    if data.get("fps") is not None:
        fps = _number(src, "fps", data["fps"])
        if fps <= 0:
            _fail(src, "fps", "must be positive")
        shot["fps"] = fps

    cam = data.get("camera")
    if cam is None:
        # no camera: core.trackjob estimates it from the keyframes' markers (the model's height
        # and the floor under the feet fix the rest), and reports what it found
        shot["camera"] = None
        return _validate_rest(src, data, shot, {}, keypoints_given)
    if not isinstance(cam, dict):
        _fail(src, "camera", "expected {focal_px, cam_from_world, ...}, or leave it out to estimate it")
    camera = {"focal_px": _number(src, "camera.focal_px", cam.get("focal_px"))}
    if camera["focal_px"] <= 0:
        _fail(src, "camera.focal_px", "must be positive")
    if cam.get("size") is not None:
        size = _vector(src, "camera.size", cam["size"], 2)
        if min(size) < 1:
            _fail(src, "camera.size", "must be at least 1x1 pixels")
        camera["size"] = [int(size[0]), int(size[1])]
    if cam.get("principal") is not None:
        camera["principal"] = _vector(src, "camera.principal", cam["principal"], 2)
    camera["cam_from_world"] = _matrix4(src, "camera.cam_from_world", cam.get("cam_from_world"))
    per_frame = cam.get("cam_from_world_per_frame") or {}
    if not isinstance(per_frame, dict):
        _fail(src, "camera.cam_from_world_per_frame", "expected {frame: 4x4}")
    camera["cam_from_world_per_frame"] = {}
    for k, m in per_frame.items():
        try:
            f = int(k)
        except ValueError:
            _fail(src, f"camera.cam_from_world_per_frame.{k}", "key must be a frame number")
        camera["cam_from_world_per_frame"][f] = _matrix4(src, f"camera.cam_from_world_per_frame.{k}", m)
    shot["camera"] = camera
    return _validate_rest(src, data, shot, camera, keypoints_given)


def _validate_rest(src, data, shot, camera, keypoints_given=False):
    if data.get("crop") is not None:
        shot["crop"] = validate_crop(src, "crop", data["crop"], camera.get("size"))

    model = data.get("model", {"height": 1.75})
    if not isinstance(model, dict):
        _fail(src, "model", "expected {\"height\": h}, {\"joints\": {...}} or {\"segments\": [...]}")
    if "joints" in model:
        joints = model["joints"]
        if not isinstance(joints, dict) or not joints:
            _fail(src, "model.joints", "expected {joint: [x, y, z]}")
        shot["model"] = {"joints": {str(k): _vector(src, f"model.joints.{k}", v, 3) for k, v in joints.items()}}
    else:
        h = _number(src, "model.height", model.get("height", 1.75))
        if not 0.2 <= h <= 5.0:
            _fail(src, "model.height", f"{h} m is not a plausible body height (0.2 .. 5)")
        shot["model"] = {"height": h}
    solids = model.get("solids") or {}
    if not isinstance(solids, dict):
        _fail(src, "model.solids", "expected {segment: {type, length, radii_base, radii_tip}}")
    shot["model"]["solids"] = {}
    for seg, so in solids.items():
        where = f"model.solids.{seg}"
        if not isinstance(so, dict):
            _fail(src, where, "expected {type, length, radii_base, radii_tip}")
        kind = so.get("type", "tapered_cylinder")
        if kind not in ("tapered_cylinder", "ellipsoid", "capsule"):
            _fail(src, f"{where}.type", "expected tapered_cylinder, ellipsoid or capsule")
        out = {"type": kind, "length": _number(src, f"{where}.length", so.get("length")),
               "radii_base": _vector(src, f"{where}.radii_base", so.get("radii_base"), 2),
               "radii_tip": _vector(src, f"{where}.radii_tip", so.get("radii_tip", so.get("radii_base")), 2)}
        if out["length"] <= 0 or min(out["radii_base"] + out["radii_tip"]) <= 0:
            _fail(src, where, "length and radii must be positive")
        shot["model"]["solids"][str(seg)] = out

    keyframes = data.get("keyframes") or []
    if not isinstance(keyframes, list):
        _fail(src, "keyframes", "expected a list")
    shot["keyframes"] = []
    for i, k in enumerate(keyframes):
        if not isinstance(k, dict):
            _fail(src, f"keyframes[{i}]", "expected an object")
        pose = validate_pose(src, f"keyframes[{i}]", k)
        pose["frame"] = _frame(src, f"keyframes[{i}].frame", k.get("frame"))
        shot["keyframes"].append(pose)
    seen = [k["frame"] for k in shot["keyframes"]]
    dup = sorted({f for f in seen if seen.count(f) > 1})
    if dup:
        _fail(src, "keyframes", f"frame {dup[0]} has more than one keyframe")
    shot["keyframes"].sort(key=lambda k: k["frame"])

    markers = data.get("markers") or []
    if not isinstance(markers, list):
        _fail(src, "markers", "expected a list")
    shot["markers"] = []
    for i, m in enumerate(markers):
        if not isinstance(m, dict) or not isinstance(m.get("joints"), dict):
            _fail(src, f"markers[{i}]", "expected {\"frame\": f, \"joints\": {name: [x, y]}}")
        shot["markers"].append({
            "frame": _frame(src, f"markers[{i}].frame", m.get("frame")),
            "joints": {str(j): _vector(src, f"markers[{i}].joints.{j}", xy, 2) for j, xy in m["joints"].items()}})

    kp = data.get("keypoints")
    if isinstance(kp, str):
        shot["keypoints"] = kp          # a path: load() reads it, relative to the shot file
    elif isinstance(kp, dict):
        try:
            shot["keypoints"] = kpfmt.validate_keypoints(f"{src}: keypoints", kp)
        except kpfmt.KeypointError as exc:
            raise ShotError(str(exc)) from None
    elif kp is not None:
        _fail(src, "keypoints", "expected the path of a keypoints file (KP.json from ./reenact detect)")

    constraints = data.get("constraints") or []
    if not isinstance(constraints, list):
        _fail(src, "constraints", "expected a list")
    shot["constraints"] = [validate_constraint(src, f"constraints[{i}]", c) for i, c in enumerate(constraints)]

    settings = dict(DEFAULT_SETTINGS)
    given = data.get("settings") or {}
    if not isinstance(given, dict):
        _fail(src, "settings", "expected an object")
    for key, value in given.items():
        if key not in DEFAULT_SETTINGS:
            continue  # settings of newer trackers pass through unknown keys harmlessly
        settings[key] = value
    if settings["mode"] not in TRACKER_MODES:
        _fail(src, "settings.mode", f"expected one of {', '.join(TRACKER_MODES)}")
    if settings["interval_start"] not in INTERVAL_STARTS:
        _fail(src, "settings.interval_start", f"expected one of {', '.join(INTERVAL_STARTS)}")
    for key in ("silhouette", "damage"):
        if not isinstance(settings[key], bool):
            _fail(src, f"settings.{key}", "expected true or false")
    for key in ("pyramid_levels", "iterations"):
        if isinstance(settings[key], bool) or not isinstance(settings[key], int) or settings[key] < 1:
            _fail(src, f"settings.{key}", "expected a positive integer")
    settings["points_per_pixel"] = _number(src, "settings.points_per_pixel", settings["points_per_pixel"])
    # expert settings passed to the native tracker as they are (its default_track_settings() keys)
    tracker = given.get("tracker", {})
    if not isinstance(tracker, dict) or not all(
            isinstance(k, str) and isinstance(v, (int, float, str)) and not isinstance(v, bool)
            for k, v in tracker.items()):
        _fail(src, "settings.tracker", "expected an object of tracker settings (name: number or word)")
    for k, v in tracker.items():
        if isinstance(v, float) and not math.isfinite(v):
            _fail(src, f"settings.tracker.{k}", "expected a finite number")
    if tracker:
        settings["tracker"] = dict(tracker)
    shot["settings"] = settings

    if not shot["keyframes"] and not shot["markers"] and "keypoints" not in shot and not keypoints_given:
        _fail(src, "keyframes", "the shot needs at least one keyframe pose, one frame of 2D joint markers "
              "or a keypoint network's joints (keypoints)")
    return shot


def parse_range(text):
    """'A:B' -> (A, B) for --range."""
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise ShotError(f"--range {text!r}: expected FIRST:LAST frame numbers, e.g. 1:40") from None
    if b < a:
        raise ShotError(f"--range {text!r}: last frame {b} is before first frame {a}")
    return a, b


def cam_from_world_at(camera, frame):
    """The camera pose at a frame: the per-frame one when present, else the static one."""
    return camera["cam_from_world_per_frame"].get(frame, camera["cam_from_world"])


def focal_px(lens_mm, sensor_mm, sensor_fit, width, height):
    """Focal length in pixels of a Blender camera rendered (or filmed) at width x height."""
    if sensor_fit == 'VERTICAL' or (sensor_fit == 'AUTO' and height > width):
        return lens_mm / sensor_mm * height
    return lens_mm / sensor_mm * width


def opencv_from_blender_camera(world_from_camera, world_from_armature=None):
    """cam_from_world (4x4 lists) in OpenCV's convention (x right, y down, z forward) for a
    Blender camera (looking along its -Z, Y up), with the tracker's world = the armature's space."""

    cv_from_blender = np.diag([1.0, -1.0, -1.0, 1.0])
    m = cv_from_blender @ np.linalg.inv(np.asarray(world_from_camera, float))
    if world_from_armature is not None:
        m = m @ np.asarray(world_from_armature, float)
    return m.tolist()


def principal_px(shift_x, shift_y, width, height):
    """Principal point (pixels, y down) of a Blender camera's lens shift (units of the larger
    image side; +x shift moves the image content left, +y moves it down)."""
    side = max(width, height)
    return [width / 2.0 - shift_x * side, height / 2.0 + shift_y * side]
