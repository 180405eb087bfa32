"""The project's 2D keypoint detector, run by the detector venv's python as a subprocess (never in
Blender's Python):

    .venv/detect/bin/python worker.py VIDEO --out KP.json [--range A:B] [--roi x,y,w,h] [--every N]
    .venv/detect/bin/python worker.py --version      # {"name", "version"} as JSON, no model load

Network: MediaPipe's BlazePose graph (mediapipe 0.10.21, `solutions.pose`, model_complexity 1 =
pose_landmark_full.tflite, with pose_detection.tflite), both files inside the wheel. Nothing is
fetched: the files are checked in site-packages first and mediapipe's downloader is replaced by
an error.

The person: the --roi box if given, else the network's own person detector on the whole first
frame. After that the same person is followed by their box: each frame is cut to a square around
the previous frame's landmarks (1.5x their extent, so the detector sees the whole figure with
context), scaled to CROP_PX (small figures, ~80-100 px tall in vtest and the old film, are
enlarged ~3x) and run through the person detector + landmark model; the landmarks are mapped
back to full-frame pixels; the landmark model runs in video mode (it starts from its previous
landmarks). A person found whose centre is far from the followed box is someone else: the frame
is left empty and the box kept. When the person is lost the box widens a little each frame (up
to LOST_MAX x its last size), and without --roi the whole frame is searched again after
LOST_FRAMES frames.

stderr: one line per frame looked at, `frame N/M` (N of M frames to look at), so a caller can
show progress and kill the process to cancel; errors are one line `reenact: error: ...`.
KP.json (format in core/keypoints.py) is written atomically (temporary file + rename) when all
frames are done.
"""
import argparse
import hashlib
import importlib.metadata
import importlib.util
import json
import os
import socket
import sys

os.environ.setdefault("GLOG_minloglevel", "2")     # mediapipe's C++ log lines off stderr

DETECTOR_NAME = "mediapipe-blazepose-full"
MODEL_COMPLEXITY = 1            # pose_landmark_full: the only landmark model the wheel carries
CROP_PX = 512                   # side of the square crop given to the network
CONTEXT = 1.5                   # crop side / the person's landmark extent
ROI_CONTEXT = 1.25              # crop side / the --roi box's longer side
LOST_GROWTH = 1.15              # the box widens by this each frame the person is not found,
LOST_MAX = 2.0                  # up to this x the last found box (wider would take in others)
LOST_FRAMES = 10                # without --roi, lost this long: search the whole frame again
SAME_PERSON = 0.45              # a found person's centre within this x crop side of the box
MIN_CONFIDENCE = 0.5            # the network's person/landmark thresholds

HERE = os.path.dirname(os.path.abspath(__file__))
KEYPOINTS_PY = os.path.join(os.path.dirname(HERE), "core", "keypoints.py")


def _error(msg, code=2):
    print(f"reenact: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def identity():
    # the code that crops and maps joints is part of the version: a change invalidates the cache
    h = hashlib.sha256()
    for path in (os.path.abspath(__file__), KEYPOINTS_PY):
        with open(path, "rb") as f:
            h.update(f.read())
    code = h.hexdigest()[:8]
    try:
        mp_version = importlib.metadata.version("mediapipe")
    except importlib.metadata.PackageNotFoundError:
        _error(f"{sys.executable}: mediapipe is not installed in this python "
               "(make the venv: requirements/ensure_venv.sh detect)")
    return {"name": DETECTOR_NAME, "version": f"{mp_version}+worker.{code}"}


def _load_keypoints():
    # core/keypoints.py by path: importing the add-on package would pull in bpy
    spec = importlib.util.spec_from_file_location("reenact_keypoints", KEYPOINTS_PY)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _offline_pose(video_mode):
    """mp.solutions.pose.Pose on the wheel's own model files, with downloads refused. In video
    mode the landmark model starts from the previous frame's landmarks (the crop follows the
    person, so they stay near where they were in it) and runs the person detector only when it
    loses them: on the old film's small, grainy figures this finds the man in far more frames
    than detecting every crop afresh (bench/detect_speed.py measures it)."""
    import mediapipe as mp
    from mediapipe.python.solutions import download_utils

    root = os.path.dirname(mp.__file__)
    for rel in ("modules/pose_detection/pose_detection.tflite",
                "modules/pose_landmark/pose_landmark_full.tflite",
                "modules/pose_landmark/pose_landmark_cpu.binarypb"):
        if not os.path.isfile(os.path.join(root, rel)):
            _error(f"{os.path.join(root, rel)}: missing from the mediapipe wheel "
                   "(remake the venv: requirements/ensure_venv.sh detect)")

    def refuse(model_path):
        raise RuntimeError(f"{model_path}: reenact fetches nothing at run time")

    download_utils.download_oss_model = refuse
    socket.socket.connect = lambda self, *a: refuse("a network connection")
    return mp.solutions.pose.Pose(static_image_mode=not video_mode, model_complexity=MODEL_COMPLEXITY,
                                  smooth_landmarks=False, enable_segmentation=False,
                                  min_detection_confidence=MIN_CONFIDENCE,
                                  min_tracking_confidence=MIN_CONFIDENCE)


def _parse_range(text):
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        _error(f"--range {text}: expected FIRST:LAST frames (1 = the video's first frame)")
    if a < 1 or b < a:
        _error(f"--range {text}: expected 1 <= FIRST <= LAST")
    return a, b


def _parse_roi(text, width, height):
    try:
        x, y, w, h = (int(float(v)) for v in text.split(","))
    except ValueError:
        _error(f"--roi {text}: expected x,y,w,h in pixels")
    if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > width or y + h > height:
        _error(f"--roi {text}: must be a box inside the {width}x{height} frame")
    return x, y, w, h


class Person:
    """The followed person's box: centre and square side in full-frame pixels."""

    def __init__(self, cx, cy, side):
        self.cx, self.cy, self.side = float(cx), float(cy), float(side)

    @classmethod
    def from_points(cls, pts):
        import numpy as np
        xy = pts[:, :2]
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        c = (lo + hi) / 2
        return cls(c[0], c[1], max(float((hi - lo).max()) * CONTEXT, 24.0))


def _landmarks(result, x0, y0, scale):
    """Network result on a crop -> (33, 3) full-frame pixels and confidence, or None."""
    import numpy as np
    if result.pose_landmarks is None:
        return None
    pts = np.zeros((33, 3))
    for i, lm in enumerate(result.pose_landmarks.landmark):
        conf = lm.visibility * (lm.presence if lm.HasField("presence") else 1.0)
        pts[i] = (x0 + lm.x * scale, y0 + lm.y * scale, min(max(conf, 0.0), 1.0))
    return pts


def _run_crop(pose, frame_rgb, box):
    """Cuts the square `box` out of the frame (edge pixels repeated outside), scales it to
    CROP_PX and runs the network; landmarks in full-frame pixels or None."""
    import cv2
    half = box.side / 2
    x0, y0 = box.cx - half, box.cy - half
    s = CROP_PX / box.side
    # full frame -> crop: p' = s (p - (x0, y0)); warpAffine pads the outside with edge pixels
    m = [[s, 0.0, -s * x0], [0.0, s, -s * y0]]
    import numpy as np
    crop = cv2.warpAffine(frame_rgb, np.array(m), (CROP_PX, CROP_PX), flags=cv2.INTER_CUBIC,
                          borderMode=cv2.BORDER_REPLICATE)
    return _landmarks(pose.process(crop), x0, y0, box.side)


def _run_full(pose, frame_rgb):
    h, w = frame_rgb.shape[:2]
    pts = _landmarks(pose.process(frame_rgb), 0.0, 0.0, 1.0)
    if pts is not None:         # landmarks are normalised to the image: x by width, y by height
        pts[:, 0] *= w
        pts[:, 1] *= h
    return pts


def main(argv=None):
    ap = argparse.ArgumentParser(prog="worker.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("video", nargs="?")
    ap.add_argument("--out")
    ap.add_argument("--range")
    ap.add_argument("--roi")
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--cache-key")
    ap.add_argument("--version", action="store_true")
    args = ap.parse_args(argv)
    if args.version:
        print(json.dumps(identity()))
        return 0
    if not args.video or not args.out:
        _error("usage: worker.py VIDEO --out KP.json [--range A:B] [--roi x,y,w,h] [--every N]")
    if args.every < 1:
        _error(f"--every {args.every}: expected a whole number >= 1")

    import cv2
    import numpy as np
    kp = _load_keypoints()

    cap = cv2.VideoCapture(args.video)
    if not cap.isOpened():
        _error(f"{args.video}: cannot read this video")
    width, height = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    fps = cap.get(cv2.CAP_PROP_FPS) or None
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None
    first, last = _parse_range(args.range) if args.range else (1, count or 10 ** 9)
    if count and first > count:
        _error(f"--range {args.range}: the video has {count} frames")
    if count:
        last = min(last, count)
    roi = _parse_roi(args.roi, width, height) if args.roi else None
    todo = range(first, last + 1, args.every)       # a range: O(1) "in" and len

    tracker = _offline_pose(video_mode=True)     # on the crops that follow the person
    finder = None                                # on whole frames, made when first needed
    box, last_found, lost = None, None, 0
    if roi:
        x, y, w, h = roi
        box = Person(x + w / 2, y + h / 2, max(w, h) * ROI_CONTEXT)
    start_box = box
    frames, frame_no, done = {}, 0, 0
    while frame_no < todo[-1]:
        if frame_no + 1 not in todo:
            if not cap.grab():
                break
            frame_no += 1
            continue
        ok, bgr = cap.read()
        if not ok:
            break
        frame_no += 1
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        pts = None
        if box is None:
            finder = finder or _offline_pose(video_mode=False)
            pts = _run_full(finder, rgb)
        else:
            pts = _run_crop(tracker, rgb, box)
            if pts is not None:
                found = Person.from_points(pts)
                if np.hypot(found.cx - box.cx, found.cy - box.cy) > SAME_PERSON * box.side:
                    pts = None          # someone else came into the crop: forget them
                    tracker.reset()
        if pts is not None:
            new = Person.from_points(pts)
            ref = last_found or box
            if ref is not None:         # the box follows, its size changing smoothly
                new.side = float(np.clip(new.side, ref.side / 1.25, ref.side * 1.25))
            box = last_found = new
            lost = 0
            frames[frame_no] = kp.map_blazepose(pts)
        else:
            frames[frame_no] = {}
            lost += 1
            if box is not None:
                ref = last_found or start_box
                box = Person(box.cx, box.cy, min(box.side * LOST_GROWTH, ref.side * LOST_MAX))
                if start_box is None and lost >= LOST_FRAMES:
                    box = last_found = None     # lost for a while: search the whole frame again
        done += 1
        print(f"frame {done}/{len(todo)}", file=sys.stderr, flush=True)
    cap.release()
    if done == 0:
        _error(f"{args.video}: no frames could be read in {first}..{last}")
    if done < len(todo):
        print(f"reenact: warning: {args.video}: the video ended at frame {frame_no}, "
              f"before {todo[-1]}", file=sys.stderr, flush=True)
    settings = {"range": [first, last] if args.range else None, "roi": list(roi) if roi else None,
                "every": args.every}
    data = kp.make_keypoints(os.path.abspath(args.video), (width, height), frames, identity(),
                             settings, fps=fps, frame_count=count, cache_key=args.cache_key)
    data["settings"]["crop_px"] = CROP_PX
    kp.write_atomic(args.out, data)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
