"""2D joint keypoints of one person in a clip: the KP.json format, its reader, importers from
other detectors, and `run_detector` (the project's own detector, run in its venv, cached).
No bpy, no mediapipe: this module runs in Blender's Python, the CLI's and the detector venv's.
The detector worker loads it by file path (importing the package would pull in bpy): then
core/errors.py and core/fileio.py are loaded by path too (_core_module), so KeypointError is a
ReenactError and write_atomic is core.fileio's atomic write in both cases.

KP.json (version 1)
-------------------
    {
      "reenact_keypoints": 1,
      "video": "/abs/path/clip.mp4",          # the clip the joints are in (as given to the detector)
      "resolution": [width, height],          # pixels of the video
      "fps": 12.0,                             # the video's, or null if unknown (imports)
      "frame_count": 40,                       # the video's frames, or null if unknown
      "detector": {"name": "mediapipe-blazepose-full", "version": "0.10.21+worker.1a2b3c4d"},
      "settings": {"range": [1, 40], "roi": [x, y, w, h] | null, "every": 1, ...},
      "cache_key": "sha256 hex" | null,        # see cache_key(); null for imports
      "frames": {
        "1": {"left_knee": [412.0, 300.5, 0.93], ...},   # joint: [x, y, confidence]
        "2": {},                                          # looked at, nobody found
        ...                                               # absent: not looked at (--every, range)
      }
    }

Frames are numbered as in the shot format (core/shot.py) and Blender: frame 1 is the video's
first frame. x, y are pixels of the full video frame, origin at the top-left corner of the image,
y down (x = normalised x * width), the same as the shot's 2D markers. confidence is in [0, 1];
a joint below the caller's threshold should be treated as unsure, not as absent. Joint names are
the robot model's (PROJECT_JOINTS, as core/skeleton_map.ROBOT_JOINTS and the shot's markers)
plus a few extras a detector gives that the model has no joint for (EXTRA_JOINTS: nose, heels);
consumers use only the names they know.

Importers (each returns the same dict as read_keypoints)
-------------------------------------------------------
OpenPose writes one JSON per frame ("<name>_000000000012_keypoints.json", "people":
[{"pose_keypoints_2d": [x0, y0, c0, x1, ...]}]). The trailing number before "_keypoints" is the
0-based frame index: frame = number + 1. 25 points = BODY_25, 18 = COCO-18. A point (0, 0, 0)
is a joint OpenPose did not find and is left out.

COCO keypoint results are one JSON list [{"image_id", "category_id", "keypoints": [17 x 3],
"score"}]. image_id -> frame: frame = image_id - first_image_id + 1 (first_image_id defaults to
0, i.e. image_id is the 0-based frame index; pass 1 for 1-based ids). The third value of each
point is read as a confidence, clipped to [0, 1] (so a ground-truth visibility flag 2 reads as
1.0, 1 as 1.0, 0 as absent).

With several people in a frame, one person is followed: in the first frame with anyone, the one
with the highest mean confidence (or, with an roi, the one whose joints' centre is in the roi and
most confident); after that the one whose joints' centre is nearest the previous one's. A person
is taken only if that centre moved by less than 1.5x the previous person's size; otherwise the
frame is left empty (the tracked person is not there).

Joint mapping (robot joint <- detector points; "mid(a, b)" = midpoint, its confidence the lower
of the two; a robot joint absent from a row is not given by that detector):

| robot joint        | BlazePose (33)                    | OpenPose BODY_25 | OpenPose COCO-18 | COCO-17 |
|--------------------|-----------------------------------|------------------|------------------|---------|
| head_top           | eyes' mid + 1.6 x (eyes' mid - mouth's mid) | -      | -                | -       |
| head               | mid(ears 7, 8)                    | mid(18, 17)      | mid(17, 16)      | mid(3, 4) |
| neck               | mid(shoulders 11, 12)             | 1 Neck           | 1 Neck           | mid(5, 6) |
| pelvis             | mid(hips 23, 24)                  | 8 MidHip         | mid(11, 8)       | mid(11, 12) |
| left/right_shoulder| 11 / 12                           | 5 / 2            | 5 / 2            | 5 / 6   |
| left/right_elbow   | 13 / 14                           | 6 / 3            | 6 / 3            | 7 / 8   |
| left/right_wrist   | 15 / 16                           | 7 / 4            | 7 / 4            | 9 / 10  |
| left/right_hand_tip| 19 / 20 (index finger)            | -                | -                | -       |
| left/right_hip     | 23 / 24                           | 12 / 9           | 11 / 8           | 11 / 12 |
| left/right_knee    | 25 / 26                           | 13 / 10          | 12 / 9           | 13 / 14 |
| left/right_ankle   | 27 / 28                           | 14 / 11          | 13 / 10          | 15 / 16 |
| left/right_toe     | 31 / 32 (foot index)              | 19 / 22 BigToe   | -                | -       |
| nose (extra)       | 0                                 | 0                | 0                | 0       |
| left/right_heel (extra) | 29 / 30                      | 21 / 24          | -                | -       |

"left" is the person's left (all four detectors say so). head_top for BlazePose: the crown is
about 1.6 eye-to-mouth distances above the eyes on an adult head; its confidence is the lowest
of the eyes' and mouth's, times 0.8 (it is extrapolated).

Cache (cache_key)
-----------------
sha256 over: the clip's content fingerprint, the detector's name and version (mediapipe's version
and a hash of worker.py and this file, which do the cropping and mapping) and the settings (range, roi,
every, model). The clip's fingerprint is the sha256 of all its bytes when it is at most 256 MiB;
above that, of its size, mtime (ns) and its first and last MiB (hashing gigabytes each run would
cost more than detecting). A cached result lives in cache_dir (default
$XDG_CACHE_HOME/reenact/keypoints, else ~/.cache/reenact/keypoints) as <key>.json.
"""
import hashlib
import importlib
import json
import os
import re
import signal
import subprocess
import sys
import types

import numpy as np

_CORE_DIR = os.path.dirname(os.path.abspath(__file__))


def _core_module(name):
    """core/<name>.py: the package's own module when this file was imported as reenact.core,
    else (loaded by path) the same file under a bare package that runs no package __init__."""
    if __package__:
        return importlib.import_module(f"{__package__}.{name}")
    pkg = sys.modules.get("_reenact_core")
    if pkg is None:
        pkg = types.ModuleType("_reenact_core")
        pkg.__path__ = [_CORE_DIR]
        sys.modules["_reenact_core"] = pkg
    return importlib.import_module(f"_reenact_core.{name}")


_errors = _core_module("errors")
_fileio = _core_module("fileio")

FORMAT_VERSION = 1
SIDES = ("left", "right")
PROJECT_JOINTS = ("pelvis", "neck", "head", "head_top") + tuple(
    f"{s}_{j}" for s in SIDES for j in ("shoulder", "elbow", "wrist", "hand_tip", "hip", "knee",
                                        "ankle", "toe"))
EXTRA_JOINTS = ("nose", "left_heel", "right_heel")
KNOWN_JOINTS = PROJECT_JOINTS + EXTRA_JOINTS

BIG_FILE = 256 << 20          # above this the clip's fingerprint is size+mtime+first/last MiB
EDGE_BYTES = 1 << 20

WORKER = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                      "detector", "worker.py")


class KeypointError(_errors.ReenactError):
    """A bad keypoint file or a failed detector run: str() is one line naming file and frame."""


class DetectCancelled(Exception):
    """run_detector stopped because cancel() said so; nothing was written to `out`."""


def _fail(src, where, msg):
    raise KeypointError(f"{src}: {where}: {msg}" if where else f"{src}: {msg}")


# ------------------------------------------------------------------------------------------
# Mapping tables (index in the detector's point list; see the module docstring).

# robot joint -> index, or ("mid", a, b)
BLAZEPOSE_MAP = {
    "nose": 0, "head": ("mid", 7, 8), "neck": ("mid", 11, 12), "pelvis": ("mid", 23, 24),
    "left_shoulder": 11, "right_shoulder": 12, "left_elbow": 13, "right_elbow": 14,
    "left_wrist": 15, "right_wrist": 16, "left_hand_tip": 19, "right_hand_tip": 20,
    "left_hip": 23, "right_hip": 24, "left_knee": 25, "right_knee": 26,
    "left_ankle": 27, "right_ankle": 28, "left_heel": 29, "right_heel": 30,
    "left_toe": 31, "right_toe": 32,
}
BLAZEPOSE_EYES, BLAZEPOSE_MOUTH = (2, 5), (9, 10)
HEAD_TOP_EYE_MOUTH = 1.6
HEAD_TOP_CONF = 0.8

OPENPOSE_BODY25_MAP = {
    "nose": 0, "neck": 1, "head": ("mid", 18, 17), "pelvis": 8,
    "right_shoulder": 2, "right_elbow": 3, "right_wrist": 4,
    "left_shoulder": 5, "left_elbow": 6, "left_wrist": 7,
    "right_hip": 9, "right_knee": 10, "right_ankle": 11,
    "left_hip": 12, "left_knee": 13, "left_ankle": 14,
    "left_toe": 19, "left_heel": 21, "right_toe": 22, "right_heel": 24,
}
OPENPOSE_COCO18_MAP = {
    "nose": 0, "neck": 1, "head": ("mid", 17, 16), "pelvis": ("mid", 11, 8),
    "right_shoulder": 2, "right_elbow": 3, "right_wrist": 4,
    "left_shoulder": 5, "left_elbow": 6, "left_wrist": 7,
    "right_hip": 8, "right_knee": 9, "right_ankle": 10,
    "left_hip": 11, "left_knee": 12, "left_ankle": 13,
}
COCO17_MAP = {
    "nose": 0, "head": ("mid", 3, 4), "neck": ("mid", 5, 6), "pelvis": ("mid", 11, 12),
    "left_shoulder": 5, "right_shoulder": 6, "left_elbow": 7, "right_elbow": 8,
    "left_wrist": 9, "right_wrist": 10, "left_hip": 11, "right_hip": 12,
    "left_knee": 13, "right_knee": 14, "left_ankle": 15, "right_ankle": 16,
}


def map_points(points, table):
    """points: (N, 3) array of x, y, confidence (confidence 0 = not found) -> {joint: [x, y, c]}
    by `table` (robot joint -> index or ("mid", a, b)). Joints whose points are missing are left
    out."""
    pts = np.asarray(points, dtype=float)
    out = {}
    for name, src in table.items():
        if isinstance(src, tuple):
            a, b = pts[src[1]], pts[src[2]]
            if a[2] <= 0 or b[2] <= 0:
                continue
            out[name] = [float((a[0] + b[0]) / 2), float((a[1] + b[1]) / 2), float(min(a[2], b[2]))]
        else:
            p = pts[src]
            if p[2] > 0:
                out[name] = [float(p[0]), float(p[1]), float(p[2])]
    return out


def map_blazepose(points):
    """BlazePose's 33 landmarks (pixels, confidence) -> robot joints, head_top extrapolated."""
    pts = np.asarray(points, dtype=float)
    out = map_points(pts, BLAZEPOSE_MAP)
    eyes, mouth = pts[list(BLAZEPOSE_EYES)], pts[list(BLAZEPOSE_MOUTH)]
    c = min(eyes[:, 2].min(), mouth[:, 2].min())
    if c > 0:
        e, m = eyes[:, :2].mean(axis=0), mouth[:, :2].mean(axis=0)
        top = e + HEAD_TOP_EYE_MOUTH * (e - m)
        out["head_top"] = [float(top[0]), float(top[1]), float(c * HEAD_TOP_CONF)]
    return out


# ------------------------------------------------------------------------------------------
# The format: build, write, read/validate.

def make_keypoints(video, resolution, frames, detector, settings, fps=None, frame_count=None,
                   cache_key=None):
    return {
        "reenact_keypoints": FORMAT_VERSION,
        "video": str(video) if video is not None else None,
        "resolution": [int(resolution[0]), int(resolution[1])] if resolution else None,
        "fps": float(fps) if fps else None,
        "frame_count": int(frame_count) if frame_count else None,
        "detector": dict(detector),
        "settings": dict(settings),
        "cache_key": cache_key,
        "frames": {str(int(f)): {j: [round(float(v[0]), 3), round(float(v[1]), 3),
                                     round(float(v[2]), 4)] for j, v in joints.items()}
                   for f, joints in sorted(frames.items(), key=lambda kv: int(kv[0]))},
    }


def write_atomic(path, data):
    """JSON to path through a temporary file in the same folder and a rename: a reader never sees
    half a file and a failed write leaves the old one."""
    path = os.path.abspath(path)
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
    except OSError as e:
        raise KeypointError(f"{path}: cannot make its folder ({e.strerror or e})") from None
    with _fileio.atomic_write(path, error=KeypointError) as f:
        json.dump(data, f, indent=1)
        f.write("\n")


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


def validate_keypoints(src, data):
    """Checks a parsed KP.json; returns it with frame keys as ints. Errors: KeypointError, one
    line naming src and the field or frame."""
    if not isinstance(data, dict) or "reenact_keypoints" not in data:
        _fail(src, "", "not a reenact keypoints file (no \"reenact_keypoints\" field)")
    if data["reenact_keypoints"] != FORMAT_VERSION:
        _fail(src, "reenact_keypoints", f"version {data['reenact_keypoints']!r} is not supported "
              f"(this reenact reads {FORMAT_VERSION})")
    res = data.get("resolution")
    if res is not None and not (isinstance(res, list) and len(res) == 2
                                and all(isinstance(v, int) and v > 0 for v in res)):
        _fail(src, "resolution", f"expected [width, height] in pixels, got {json.dumps(res)[:40]}")
    for k in ("detector", "settings"):
        if not isinstance(data.get(k, {}), dict):
            _fail(src, k, "expected an object")
    frames = data.get("frames")
    if not isinstance(frames, dict):
        _fail(src, "frames", "expected {frame: {joint: [x, y, confidence]}}")
    out = {}
    for key, joints in frames.items():
        if not re.fullmatch(r"[0-9]+", str(key)) or int(key) < 1:
            _fail(src, f"frame {key}", "frame numbers are integers from 1 (the video's first frame)")
        f = int(key)
        if not isinstance(joints, dict):
            _fail(src, f"frame {f}", "expected {joint: [x, y, confidence]}")
        clean = {}
        for name, v in joints.items():
            if name not in KNOWN_JOINTS:
                _fail(src, f"frame {f}", f"unknown joint {name!r} (known: {', '.join(KNOWN_JOINTS)})")
            if not (isinstance(v, list) and len(v) == 3 and all(_number(x) for x in v)):
                _fail(src, f"frame {f}", f"{name}: expected [x, y, confidence], got {json.dumps(v)[:40]}")
            if not 0.0 <= v[2] <= 1.0:
                _fail(src, f"frame {f}", f"{name}: confidence {v[2]} is outside [0, 1]")
            clean[name] = [float(x) for x in v]
        out[f] = clean
    result = dict(data)
    result["frames"] = out
    return result


def read_keypoints(path):
    """Reads and validates a KP.json (frames keyed by int)."""
    try:
        with open(path) as f:
            data = json.load(f)
    except OSError as e:
        _fail(path, "", e.strerror or str(e))
    except ValueError as e:
        _fail(path, "", f"not JSON ({e})")
    return validate_keypoints(path, data)


# ------------------------------------------------------------------------------------------
# Importers.

def _centre_size(joints):
    xy = np.array([v[:2] for v in joints.values()])
    size = float(np.ptp(xy, axis=0).max()) if len(xy) > 1 else 0.0
    return xy.mean(axis=0), size


def _follow_person(candidates_by_frame, roi=None):
    """{frame: [joints dict per person]} -> {frame: joints of the followed person} (see the
    module docstring for the rule)."""
    out, prev = {}, None
    for f in sorted(candidates_by_frame):
        people = [p for p in candidates_by_frame[f] if p]
        pick = None
        if prev is None:
            if roi is not None:
                x, y, w, h = roi
                people = [p for p in people
                          if x <= _centre_size(p)[0][0] <= x + w and y <= _centre_size(p)[0][1] <= y + h]
            if people:
                pick = max(people, key=lambda p: np.mean([v[2] for v in p.values()]))
        elif people:
            pc, ps = prev
            dist = [float(np.linalg.norm(_centre_size(p)[0] - pc)) for p in people]
            i = int(np.argmin(dist))
            if dist[i] < 1.5 * max(ps, 1.0):
                pick = people[i]
        out[f] = pick or {}
        if pick:
            prev = _centre_size(pick)
    return out


def _frame_of_openpose_file(name):
    m = re.search(r"([0-9]+)_keypoints\.json$", name)
    return int(m.group(1)) + 1 if m else None


def import_openpose(folder, roi=None, video=None, resolution=None):
    """A folder of OpenPose *_keypoints.json files (BODY_25 or COCO-18) -> keypoints dict."""
    try:
        names = sorted(n for n in os.listdir(folder) if n.endswith("_keypoints.json"))
    except OSError as e:
        _fail(folder, "", e.strerror or str(e))
    if not names:
        _fail(folder, "", "no OpenPose *_keypoints.json files in this folder")
    candidates, model = {}, None
    for n in names:
        path = os.path.join(folder, n)
        f = _frame_of_openpose_file(n)
        if f is None:
            _fail(path, "", "no frame number before _keypoints.json")
        try:
            with open(path) as fh:
                data = json.load(fh)
        except ValueError as e:
            _fail(path, f"frame {f}", f"not JSON ({e})")
        if not isinstance(data, dict) or not isinstance(data.get("people"), list):
            _fail(path, f"frame {f}", "not an OpenPose file (no \"people\" list)")
        people = []
        for i, person in enumerate(data["people"]):
            kp = person.get("pose_keypoints_2d") if isinstance(person, dict) else None
            if not isinstance(kp, list) or not all(_number(v) for v in kp):
                _fail(path, f"frame {f}", f"people[{i}].pose_keypoints_2d: expected a list of numbers")
            if len(kp) == 75:
                this = "BODY_25"
            elif len(kp) == 54:
                this = "COCO-18"
            else:
                _fail(path, f"frame {f}", f"people[{i}].pose_keypoints_2d has {len(kp)} numbers: "
                      "expected 75 (BODY_25) or 54 (COCO-18)")
            if model is None:
                model = this
            elif this != model:
                _fail(path, f"frame {f}", f"people[{i}] is {this}, earlier files are {model}")
            pts = np.array(kp, dtype=float).reshape(-1, 3)
            pts[:, 2] = np.clip(pts[:, 2], 0.0, 1.0)
            people.append(map_points(pts, OPENPOSE_BODY25_MAP if this == "BODY_25" else OPENPOSE_COCO18_MAP))
        candidates[f] = people
    frames = _follow_person(candidates, roi)
    return validate_keypoints(folder, make_keypoints(
        video, resolution, frames, {"name": f"openpose-{(model or 'BODY_25').lower()}", "version": "import"},
        {"source": os.path.abspath(folder), "roi": list(roi) if roi else None}))


def import_coco(path, first_image_id=0, roi=None, video=None, resolution=None):
    """A COCO keypoint results JSON (list of person detections, 17 keypoints) -> keypoints dict."""
    try:
        with open(path) as fh:
            data = json.load(fh)
    except OSError as e:
        _fail(path, "", e.strerror or str(e))
    except ValueError as e:
        _fail(path, "", f"not JSON ({e})")
    if isinstance(data, dict) and isinstance(data.get("annotations"), list):
        data = data["annotations"]     # a dataset file: its annotations have the same fields
    if not isinstance(data, list):
        _fail(path, "", "expected a COCO keypoint results list [{\"image_id\", \"keypoints\"}]")
    candidates = {}
    for i, det in enumerate(data):
        if not isinstance(det, dict) or not isinstance(det.get("image_id"), int):
            _fail(path, f"[{i}]", "expected {\"image_id\": int, \"keypoints\": [51 numbers]}")
        f = det["image_id"] - first_image_id + 1
        if f < 1:
            _fail(path, f"[{i}] frame {f}", f"image_id {det['image_id']} is before first_image_id "
                  f"{first_image_id}")
        kp = det.get("keypoints")
        if not isinstance(kp, list) or len(kp) != 51 or not all(_number(v) for v in kp):
            _fail(path, f"[{i}] frame {f}", "keypoints: expected 51 numbers (17 COCO points x, y, v)")
        if det.get("category_id", 1) != 1:
            continue
        pts = np.array(kp, dtype=float).reshape(17, 3)
        pts[:, 2] = np.clip(pts[:, 2], 0.0, 1.0)
        candidates.setdefault(f, []).append(map_points(pts, COCO17_MAP))
    if not candidates:
        _fail(path, "", "no person detections")
    frames = _follow_person(candidates, roi)
    return validate_keypoints(path, make_keypoints(
        video, resolution, frames, {"name": "coco-17", "version": "import"},
        {"source": os.path.abspath(path), "first_image_id": first_image_id,
         "roi": list(roi) if roi else None}))


# ------------------------------------------------------------------------------------------
# Cache and the detector run.

def clip_fingerprint(video):
    """sha256 of the clip's bytes (<= 256 MiB), else of size, mtime and first/last MiB."""
    st = os.stat(video)
    h = hashlib.sha256()
    with open(video, "rb") as f:
        if st.st_size <= BIG_FILE:
            h.update(b"full:")
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        else:
            h.update(f"big:{st.st_size}:{st.st_mtime_ns}:".encode())
            h.update(f.read(EDGE_BYTES))
            f.seek(st.st_size - EDGE_BYTES)
            h.update(f.read(EDGE_BYTES))
    return h.hexdigest()


def cache_key(video, detector, settings):
    blob = json.dumps({"clip": clip_fingerprint(video), "detector": detector, "settings": settings},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def default_cache_dir():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "reenact", "keypoints")


def _settings(frame_range, roi, every):
    return {"range": list(frame_range) if frame_range else None,
            "roi": [int(v) for v in roi] if roi else None, "every": int(every)}


def detector_identity(python):
    """{"name", "version"} of the worker in that venv (asks it; does not import mediapipe)."""
    try:
        r = subprocess.run([python, WORKER, "--version"], capture_output=True, text=True, timeout=120)
    except OSError as e:
        raise KeypointError(f"{python}: cannot run the detector's python ({e.strerror or e}); "
                            "make its venv with requirements/ensure_venv.sh detect")
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no output"])[-1]
        raise KeypointError(f"{WORKER}: --version failed: {last}")
    return json.loads(r.stdout)


def run_detector(video, out, frame_range=None, roi=None, python=None, progress=None, cancel=None,
                 every=1, cache_dir=None):
    """Detects the person's 2D joints in `video` into `out` (KP.json, written atomically) and
    returns the keypoints dict (as read_keypoints) with "cached": True/False added.

    frame_range: (first, last) shot frames (1 = the video's first frame), None = whole clip.
    roi: (x, y, w, h) pixels around the person in the first frame of the range, None = the
    network's own person detector. python: the detector venv's python (.venv/detect/bin/python,
    from requirements/ensure_venv.sh detect). progress(done, total) is called per frame;
    cancel() -> True stops the worker (DetectCancelled; `out` untouched). A result with the same
    cache key (clip content, detector version, settings) is reused without running anything."""
    if not python:
        raise KeypointError("no detector python given: make it with requirements/ensure_venv.sh detect")
    if not os.path.isfile(video):
        raise KeypointError(f"{video}: no such video file")
    settings = _settings(frame_range, roi, every)
    ident = detector_identity(python)
    key = cache_key(video, ident, settings)
    cache_dir = cache_dir or default_cache_dir()
    cached = os.path.join(cache_dir, key + ".json")
    if os.path.isfile(cached):
        try:
            data = read_keypoints(cached)
        except KeypointError:
            data = None              # a damaged cache entry is redone, not trusted
        if data is not None and data.get("cache_key") == key:
            with open(cached) as f:
                raw = json.load(f)
            raw["video"] = os.path.abspath(video)
            write_atomic(out, raw)
            data["cached"] = True
            return data
    os.makedirs(cache_dir, exist_ok=True)
    cmd = [python, WORKER, os.path.abspath(video), "--out", cached, "--every", str(int(every)),
           "--cache-key", key]
    if frame_range:
        cmd += ["--range", f"{int(frame_range[0])}:{int(frame_range[1])}"]
    if roi:
        cmd += ["--roi", ",".join(str(int(v)) for v in roi)]
    env = dict(os.environ, PYTHONNOUSERSITE="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=True)
    errors, last = [], None
    try:
        for line in proc.stderr:
            line = line.strip()
            m = re.fullmatch(r"frame ([0-9]+)/([0-9]+)", line)
            if m and progress:
                progress(int(m.group(1)), int(m.group(2)))
            elif line.startswith("reenact: error:"):
                errors.append(line[len("reenact: error:"):].strip())
            elif line and not line.startswith(("W0000", "I0000", "WARNING:")):
                last = line        # a crash's last line (mediapipe's log lines aside)
            if cancel and cancel():
                _stop(proc)
                raise DetectCancelled(f"{video}: detection cancelled")
        rc = proc.wait()
    except BaseException:
        _stop(proc)
        raise
    if rc != 0:
        raise KeypointError(errors[-1] if errors else
                            f"{video}: the detector failed (exit {rc}): {last or 'no message'}")
    data = read_keypoints(cached)
    with open(cached) as f:
        write_atomic(out, json.load(f))
    data["cached"] = False
    return data


def _stop(proc):
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except OSError:
            proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def joint_tracks(data, threshold=0.5, joints=PROJECT_JOINTS):
    """Keypoints -> one Clip Editor track per joint: {joint: [(frame, x, y, confidence, enabled)]}
    with x, y normalised as Blender's markers are (0..1, y up: x/width, 1 - y/height), frame the
    video's (1 = first; the marker's frame is frame - clip.frame_offset, as in ops_track),
    enabled False where the network is unsure (confidence < threshold). Joints never seen
    get no track."""
    w, h = data["resolution"]
    out = {}
    for f, js in sorted(data["frames"].items()):
        for name in joints:
            if name in js:
                x, y, c = js[name]
                out.setdefault(name, []).append((int(f), x / w, 1.0 - y / h, c, c >= threshold))
    return out


def confident_frames(data, joints=None, threshold=0.5, min_joints=None):
    """Frames in which at least min_joints (default: all) of `joints` (default: the 12 limb
    joints) have confidence >= threshold."""
    joints = joints or [f"{s}_{j}" for s in SIDES for j in ("shoulder", "elbow", "wrist", "hip",
                                                            "knee", "ankle")]
    need = len(joints) if min_joints is None else min_joints
    return [f for f, js in sorted(data["frames"].items())
            if sum(1 for j in joints if j in js and js[j][2] >= threshold) >= need]
