"""`./reenact detect VIDEO --out KP.json`: the project's 2D joint detector on a clip.

Runs core.keypoints.run_detector in the detector venv (.venv/detect, made from
requirements/detect.txt if missing); the result is cached by clip content and settings, so a
second run with the same settings reads the cache. KP.json's format: core/keypoints.py."""
import os

from cli.common import ReenactError, log, parse_roi, run_detection
from reenact.core import shot as shotfmt


def add_parser(sub):
    p = sub.add_parser("detect", help="detect the actor's 2D joints in a clip (KP.json)",
                       description="Detects one person's 2D joints with confidences in every frame "
                                   "of VIDEO (BlazePose in the project's detector venv, offline) and "
                                   "writes KP.json (format: addon/reenact/core/keypoints.py). Cached "
                                   "by clip content and settings. Ctrl-C cancels (nothing written).")
    p.add_argument("video", metavar="VIDEO")
    p.add_argument("--out", required=True, metavar="KP.json", help="keypoints file to write")
    p.add_argument("--range", dest="frame_range", metavar="A:B",
                   help="frames to look at (1 = the video's first frame; default: all)")
    p.add_argument("--roi", metavar="x,y,w,h",
                   help="box around the person in the first frame (pixels; default: the network finds them)")
    p.add_argument("--every", type=int, default=1, metavar="N", help="look at every Nth frame (default 1)")
    return p


def run(args):
    if not os.path.isfile(args.video):
        raise ReenactError(f"{args.video}: no such video file")
    if not os.path.isdir(os.path.dirname(os.path.abspath(args.out))):
        raise ReenactError(f"{args.out}: the output folder does not exist")
    if args.every < 1:
        raise ReenactError(f"--every {args.every}: expected a whole number >= 1")
    try:
        rng = shotfmt.parse_range(args.frame_range) if args.frame_range else None
    except shotfmt.ShotError as exc:
        raise ReenactError(str(exc)) from None
    if rng and rng[0] < 1:
        raise ReenactError(f"--range {args.frame_range}: frames start at 1 (the video's first frame)")
    roi = parse_roi(args.roi) if args.roi else None
    data = run_detection(args.video, args.out, rng, roi, args.every)
    looked = len(data["frames"])
    found = sum(1 for js in data["frames"].values() if js)
    how = "cached" if data.get("cached") else "detected"
    print(f"reenact: {how}: {found} of {looked} frames with the person; wrote {args.out}")
    if found == 0:
        log(f"reenact: warning: {args.video}: nobody found in the frames looked at")
    return 0
