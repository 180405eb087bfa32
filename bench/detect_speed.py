#!/usr/bin/env python3
"""Detector speed and how often it finds the person, on the real clips (issue 17, part 1).

    /usr/bin/python3 bench/detect_speed.py [--json bench/results/detect_speed.json] [--sheets]

Runs the project's detector (detector/worker.py in .venv/detect, via core.keypoints.run_detector,
cache off) on each clip and writes one JSON entry per run: frames looked at, the fraction with a
person found, the fraction with confident joints (>= 8 of the 12 limb joints at confidence >=
0.5), wall-clock fps over the frames (model loading excluded; startup_s separately), the worker's
CPU-seconds per frame (getrusage of the child: less sensitive to other processes on a shared
machine) and the load average while it ran. --sheets draws the joints over a few frames of each
run into bench/results/detect_<name>.png (ignored by git) to look at.
The ROIs were chosen by looking at the first frame of each range (never from annotation files).
"""
import argparse
import json
import os
import resource
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))

from reenact.core import keypoints as K  # noqa: E402

SHARED_VIDEO = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "video"))
VTEST = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"
LIMBS = [f"{s}_{j}" for s in K.SIDES for j in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")]

# name, video, shot frame range, roi (x, y, w, h in the range's first frame) or None
RUNS = [
    ("mmhuman3d_single", os.path.join(SHARED_VIDEO, "mmhuman3d_single_person_demo.mp4"), (1, 40), None),
    ("mmhuman3d_multi", os.path.join(SHARED_VIDEO, "mmhuman3d_multi_person_demo.mp4"), (1, 40), None),
    # the man in the black coat, walking right to left (~80 px tall)
    ("vtest_roi", VTEST, (1, 60), (630, 235, 65, 90)),
    ("vtest_no_roi", VTEST, (1, 60), None),
    # the man walking along the wall to the window and climbing (~100-140 px tall)
    ("oldfilm_man_roi", os.path.join(SHARED_VIDEO, "oldfilm_street_climb.mp4"), (1, 331), (80, 250, 80, 145)),
    ("oldfilm_no_roi", os.path.join(SHARED_VIDEO, "oldfilm_street_climb.mp4"), (1, 331), None),
]


def measure(name, video, frame_range, roi, python):
    stamps = []
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load0 = os.getloadavg()[0]
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        kp = K.run_detector(video, os.path.join(tmp, "kp.json"), frame_range, roi=roi, python=python,
                            progress=lambda n, m: stamps.append(time.monotonic()),
                            cache_dir=os.path.join(tmp, "cache"))
    total = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    frames = kp["frames"]
    looked = len(frames)
    found = sum(1 for j in frames.values() if j)
    confident = K.confident_frames(kp, joints=LIMBS, threshold=0.5, min_joints=8)
    steady = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else None
    conf = [j[n][2] for j in frames.values() for n in LIMBS if n in j]
    heights = []
    for j in frames.values():
        if "head_top" in j and any(f"{s}_ankle" in j for s in K.SIDES):
            heights.append(max(j[f"{s}_ankle"][1] for s in K.SIDES if f"{s}_ankle" in j) - j["head_top"][1])
    return {
        "name": name, "video": video, "resolution": kp["resolution"], "range": list(frame_range),
        "roi": list(roi) if roi else None, "detector": kp["detector"],
        "frames_looked": looked, "frames_found": found,
        "found_fraction": round(found / looked, 4) if looked else 0.0,
        "frames_confident": len(confident),
        "confident_fraction": round(len(confident) / looked, 4) if looked else 0.0,
        "limb_confidence_median": round(sorted(conf)[len(conf) // 2], 4) if conf else None,
        "person_height_px_median": round(sorted(heights)[len(heights) // 2], 1) if heights else None,
        "fps": round(steady, 2) if steady else None,
        "startup_s": round(stamps[0] - t0, 2) if stamps else None,
        "total_s": round(total, 2),
        "cpu_s_per_frame": round(cpu / looked, 4) if looked else None,
        "fps_cpu": round(looked / cpu, 2) if cpu > 0 else None,
        "load_average_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],
        "unfound_frames": [f for f, j in sorted(frames.items()) if not j],
        "_kp": kp,
    }


def sheet(result, path, every=None):
    import cv2
    kp = result.pop("_kp")
    frames = sorted(kp["frames"])
    pick = frames[::every or max(1, len(frames) // 6)][:8]
    cap = cv2.VideoCapture(kp["video"])
    tiles, n = [], 0
    while n < pick[-1]:
        ok, img = cap.read()
        n += 1
        if not ok:
            break
        if n not in pick:
            continue
        joints = kp["frames"][n]
        if joints:
            xs = [v[0] for v in joints.values()]
            ys = [v[1] for v in joints.values()]
            cx, cy, half = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, max(max(xs) - min(xs), max(ys) - min(ys)) * 0.8 + 10
        else:
            h, w = img.shape[:2]
            cx, cy, half = w / 2, h / 2, max(w, h) / 2
        s = 240 / (2 * half)
        m = [[s, 0, 120 - s * cx], [0, s, 120 - s * cy]]
        import numpy as np
        tile = cv2.warpAffine(img, np.array(m, dtype=float), (240, 240), borderMode=cv2.BORDER_CONSTANT)
        for name, (x, y, c) in joints.items():
            col = (0, 0, 255) if c < 0.5 else ((255, 0, 255) if name.startswith("right") else (0, 255, 0))
            cv2.circle(tile, (int(s * x + m[0][2]), int(s * y + m[1][2])), 3, col, -1)
        cv2.putText(tile, str(n), (4, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 255, 255), 2)
        tiles.append(tile)
    if tiles:
        cv2.imwrite(path, cv2.hconcat(tiles))


def print_table(path):
    with open(path) as f:
        runs = json.load(f)["runs"]
    print("| run | size | frames | person found | confident joints | height px | fps | fps per CPU-s | load |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        w, h = r["resolution"]
        roi = " (roi)" if r["roi"] else ""
        print(f"| {r['name']}{roi} | {w}x{h} | {r['range'][0]}-{r['range'][1]} | {r['found_fraction']:.0%} "
              f"| {r['confident_fraction']:.0%} | {r['person_height_px_median']} | {r['fps']} "
              f"| {r['fps_cpu']} | {r['load_average_1min'][1]} |")
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default=os.path.join(ROOT, "bench", "results", "detect_speed.json"))
    ap.add_argument("--python", default=os.path.join(ROOT, ".venv", "detect", "bin", "python"))
    ap.add_argument("--only", help="comma-separated run names")
    ap.add_argument("--sheets", action="store_true")
    ap.add_argument("--table", action="store_true", help="print the JSON's runs as a Markdown table")
    args = ap.parse_args()
    if args.table:
        return print_table(args.json)
    if not os.path.isfile(args.python):
        print(f"reenact: error: {args.python}: no detector venv (requirements/ensure_venv.sh detect)", file=sys.stderr)
        return 2
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    runs = [r for r in RUNS if not args.only or r[0] in args.only.split(",")]
    results = []
    for name, video, frame_range, roi in runs:
        if not os.path.isfile(video):
            print(f"{name}: skipped, {video} not found", file=sys.stderr)
            continue
        try:
            r = measure(name, video, frame_range, roi, args.python)
        except K.KeypointError as e:
            print(f"reenact: error: {e}", file=sys.stderr)
            return 2
        if args.sheets:
            sheet(r, os.path.join(os.path.dirname(args.json), f"detect_{name}.png"))
        r.pop("_kp", None)
        print(f"{name}: {r['frames_looked']} frames, found {r['found_fraction']:.0%}, confident "
              f"{r['confident_fraction']:.0%}, {r['fps']} fps ({r['fps_cpu']} per CPU-second), "
              f"load {r['load_average_1min']}", file=sys.stderr)
        results.append(r)
    if args.only and os.path.isfile(args.json):      # a partial run replaces only its own entries
        with open(args.json) as f:
            old = [r for r in json.load(f)["runs"] if r["name"] not in {r["name"] for r in results}]
        order = [r[0] for r in RUNS]
        results = sorted(old + results, key=lambda r: order.index(r["name"]) if r["name"] in order else 99)
    out = {"machine": {"cpus": os.cpu_count()}, "runs": results}
    K.write_atomic(args.json, out)
    print(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
