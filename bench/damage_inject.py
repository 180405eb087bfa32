"""Damage added to a clean real clip (OpenCV's vtest.avi: a static street camera, walkers, 10 fps)
at known frames, then found by the native analysis: precision and recall per kind (blank, jitter
shift, ghost = blend of the neighbours, duplicate, splice = another shot from a frame on; the
frames of the other shot itself are not scored). Several
trials, each a different stretch of the clip and different frames. Writes a JSON (default
bench/results/damage_inject.json).

    /usr/bin/python3 bench/damage_inject.py [--video PATH] [--trials N] [--json OUT]
"""
import argparse
import json
import os
import shutil
import sys
import tempfile

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "addon"))

from reenact import native  # noqa: E402
from reenact.core import damage  # noqa: E402

VIDEO = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"  # Debian's opencv-doc
OTHER = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "video", "mmhuman3d_single_person_demo.mp4"))
KINDS = ("blank", "jitter", "ghost", "duplicate", "splice")
FRAMES = 80


def read(path, start, n, size=None):
    cap = cv2.VideoCapture(path)
    cap.set(cv2.CAP_PROP_POS_FRAMES, start)
    out = []
    for _ in range(n):
        ok, f = cap.read()
        if not ok:
            break
        g = cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)
        out.append(cv2.resize(g, size, interpolation=cv2.INTER_AREA) if size else g)
    return out


def reencode(img):
    """A copy as a transfer makes it: through a lossy codec (JPEG q 90) once more."""
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)


def inject(frames, other, rng):
    """Damage at distinct frames (kept 3 apart, so each is judged against clean neighbours);
    returns the damaged frames and the truth {kind: set of frames}."""
    n = len(frames)
    out = [f.copy() for f in frames]
    truth = {k: set() for k in KINDS}
    slots = list(range(3, n - 12, 4))
    rng.shuffle(slots)
    per = 3
    for kind in ("blank", "jitter", "ghost", "duplicate"):
        for _ in range(per):
            k = slots.pop()
            if kind == "blank":
                level = rng.choice([12, 240])
                out[k] = np.clip(level + rng.normal(0, 1.5, out[k].shape), 0, 255).astype(np.uint8)
            elif kind == "jitter":
                ang = rng.uniform(0, 2 * np.pi)
                mag = rng.uniform(3.0, 6.0)
                m = np.float32([[1, 0, mag * np.cos(ang)], [0, 1, mag * np.sin(ang)]])
                out[k] = cv2.warpAffine(frames[k], m, (frames[k].shape[1], frames[k].shape[0]),
                                        flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
            elif kind == "ghost":
                a = rng.uniform(0.3, 0.7)
                out[k] = np.clip(a * frames[k - 1].astype(float) + (1 - a) * frames[k + 1], 0, 255).astype(np.uint8)
            else:
                out[k] = reencode(frames[k - 1])
            truth[kind].add(k)
    s = n - 8  # the last 8 frames: another shot
    out[s:] = other[:n - s]
    truth["splice"].add(s)
    return out, truth


def found_sets(rep, plan):
    frames = [int(f) for f in rep["frame"]]
    jit = {f for f in plan["kept"] if np.hypot(*plan["offset_px"][f]) > 2.0}
    return {"blank": {f for f, b in zip(frames, rep["blank"]) if b},
            "jitter": jit,
            "ghost": {f for f, b in zip(frames, rep["ghost"]) if b},
            "duplicate": {f for f, d in zip(frames, rep["duplicate_of"]) if d >= 0},
            "splice": {f for f, b in zip(frames, rep["splice"]) if b},
            "foreign": {f for f, b in zip(frames, rep["foreign"]) if b}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--video", default=VIDEO)
    ap.add_argument("--other", default=OTHER)
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--seed", type=int, default=17, help="17 chose ghost_min_change; others are held out")
    ap.add_argument("--json", default=os.path.join(HERE, "results", "damage_inject.json"))
    a = ap.parse_args(argv)
    for p in (a.video, a.other):
        if not os.path.exists(p):
            print(f"damage_inject: {p}: not found", file=sys.stderr)
            return 2
    n = native.require()
    rng = np.random.default_rng(a.seed)
    total = {k: {"tp": 0, "found": 0, "truth": 0} for k in KINDS}
    trials = []
    tmp = tempfile.mkdtemp(prefix="reenact-damage-")
    try:
        for t in range(a.trials):
            start = int(rng.integers(0, 700))
            clean = read(a.video, start, FRAMES)
            other = read(a.other, (8 * t) % 32, 8, (clean[0].shape[1], clean[0].shape[0]))  # a 40-frame clip
            if len(other) < 8:
                print(f"damage_inject: {a.other}: fewer than 8 frames from {(8 * t) % 32}", file=sys.stderr)
                return 2
            frames, truth = inject(clean, other, rng)
            d = os.path.join(tmp, f"t{t}")
            os.makedirs(d)
            for i, f in enumerate(frames):
                cv2.imwrite(os.path.join(d, f"f_{i:04d}.png"), f)
            rep = damage.analyse(n.Clip(os.path.join(d, "f_%04d.png")))
            found = found_sets(rep, damage.plan(rep))
            # The other shot's own frames have no known truth (a handheld phone clip: it shakes and
            # moves); what is found there is kept apart, not scored.
            cut = min(truth["splice"])
            other_found = {k: sorted(f for f in v if f > cut) for k, v in found.items()}
            found = {k: (v if k == "splice" else {f for f in v if f < cut}) for k, v in found.items()}
            row = {"start_frame": start, "truth": {k: sorted(v) for k, v in truth.items()},
                   "found": {k: sorted(v) for k, v in found.items()}, "found_in_other_shot": other_found}
            for k in KINDS:
                tp = len(found[k] & truth[k])
                total[k]["tp"] += tp
                total[k]["found"] += len(found[k])
                total[k]["truth"] += len(truth[k])
            trials.append(row)
            print(f"damage_inject: trial {t} (vtest from {start}): " + ", ".join(
                f"{k} {len(found[k] & truth[k])}/{len(truth[k])} (+{len(found[k] - truth[k])})" for k in KINDS))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    per_kind = {k: {**v, "precision": v["tp"] / v["found"] if v["found"] else None,
                    "recall": v["tp"] / v["truth"] if v["truth"] else None} for k, v in total.items()}
    out = {"seed": a.seed, "video": a.video, "other_shot": a.other, "frames_per_trial": FRAMES, "trials": trials,
           "per_kind": per_kind, "jitter_reported_above_px": 2.0}
    os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
    with open(a.json + ".tmp", "w") as fh:
        json.dump(out, fh, indent=1)
    os.replace(a.json + ".tmp", a.json)
    print("damage_inject: " + "; ".join(
        f"{k} P {v['precision'] if v['precision'] is not None else float('nan'):.2f} R {v['recall']:.2f}"
        for k, v in per_kind.items()) + f" -> {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
