"""`./reenact bench footage-tune --json OUT`: the fusion settings chosen on the truth files'
tuning frames only (never on the judged frames the footage table reports).

Per clip, only the keyframe intervals that hold a tuning frame are tracked (fused), and each
is scored on the tuning frames alone, in % of the person's height (clips of different sizes
weigh alike); the objective is the mean over the clips of that median. One setting at a time
(coordinate descent, in the order of STAGES): its candidate values tried with the others at the
best so far, the lowest objective kept. The JSON holds every trial's per-clip figures, the
chosen settings and the frames that chose them.
"""
import json
import os

import numpy as np

from reenact.core.errors import ReenactError
from reenact.core.fileio import atomic_write

from . import run as R
from . import scoring

BASE = {"detection_weight": 10.0, "detection_sigma": 3.0, "detection_min_confidence": 0.3,
        "detection_fallback_px": 8.0, "detection_keyframe_offsets": 1}
STAGES = [
    ("detection_weight", [10.0, 100.0, 300.0, 1000.0, 3000.0]),
    ("detection_sigma", [2.0, 3.0, 5.0]),
    ("detection_min_confidence", [0.2, 0.3, 0.5, 0.7]),
    ("detection_fallback_px", [2.0, 4.0, 8.0, 16.0]),
    ("detection_keyframe_offsets", [0, 1]),
]


def add_arguments(p):
    p.add_argument("--clip", help="only these clips of bench/footage/clips.toml (comma-separated names)")
    p.add_argument("--json", required=True, metavar="OUT", help="write the sweep here")


def tuning_intervals(keys, tuning):
    """The keyframe intervals [k_i, k_i+1] that hold a tuning frame."""
    out = []
    for f in tuning:
        for ka, kb in zip(keys, keys[1:]):
            if ka < f < kb and (ka, kb) not in out:
                out.append((ka, kb))
    return out


def trial(ctxs, settings, say=print):
    """The fused tracker with `settings` on every clip's tuning intervals, scored on its tuning
    frames: {"settings", "objective", "clips": [{name, n, px_median, pct_height_median, ...}]}."""
    per = []
    for ctx in ctxs:
        pred = {}
        for span in ctx["tuning_intervals"]:
            p, _status, _dt = R.track_method(ctx, "fused", settings, span, say=lambda *_: None)
            pred.update(p)
        s = scoring.score(pred, ctx["truth"], "tuning")
        per.append({"name": ctx["clip"]["name"], **{k: s.get(k) for k in (
            "n", "missing", "px_median", "px_mean", "pct_height_median", "pck5")}})
    vals = [c["pct_height_median"] for c in per]
    obj = float(np.mean(vals)) if all(v is not None for v in vals) else None
    say(f"  {settings}: mean tuning median {obj if obj is not None else float('nan'):.3f} % height")
    return {"settings": dict(settings), "objective": obj, "clips": per}


def run(args, say=print):
    clips = R.load_table()
    if args.clip:
        names = set(args.clip.split(","))
        unknown = names - {c["name"] for c in clips}
        if unknown:
            raise ReenactError(f"{R.TABLE}: no clip named {sorted(unknown)[0]!r}")
        clips = [c for c in clips if c["name"] in names]
    out_dir = os.path.dirname(os.path.abspath(args.json)) or "."
    os.makedirs(out_dir, exist_ok=True)
    python = R.detector_python()
    ctxs = []
    for c in clips:
        ctx = R.prepare_clip(c, out_dir, python, say)
        ctx["tuning_intervals"] = tuning_intervals(ctx["keys"], scoring.truth_frames(ctx["truth"], "tuning"))
        ctxs.append(ctx)
    best = dict(BASE)
    trials, seen = [], {}

    def run_trial(st):
        key = json.dumps(st, sort_keys=True)
        if key not in seen:
            seen[key] = trial(ctxs, st, say)
            trials.append(seen[key])
        return seen[key]

    best_obj = run_trial(best)["objective"]
    for name, values in STAGES:
        for v in values:
            t = run_trial(dict(best, **{name: v}))
            if t["objective"] is not None and (best_obj is None or t["objective"] < best_obj):
                best_obj, best = t["objective"], dict(t["settings"])
        say(f"{name}: {best[name]}")
    result = {"benchmark": "footage_tuning", "base": BASE, "stages": [[n, v] for n, v in STAGES],
              "objective": "mean over clips of the fused tracker's median error on the tuning frames, "
                           "% of the person's height (one setting at a time, in the stages' order)",
              "chosen": best, "chosen_objective": best_obj, "trials": trials,
              "chosen_on": {ctx["clip"]["name"]: {"tuning_frames": scoring.truth_frames(ctx["truth"], "tuning"),
                                                  "intervals_tracked": ctx["tuning_intervals"]} for ctx in ctxs}}
    with atomic_write(args.json) as f:
        f.write(json.dumps(result, indent=1))
    say(f"chosen {best}: mean tuning median {best_obj:.3f} % height")
    return 0
