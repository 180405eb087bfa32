"""Damage detector on the real old film: duplicate rate on video frames 127-520 (Blender
128-521, where no annotation exists and the settings were judged), agreement of the duplicates
on Blender 1-127 with the hand annotation (bench/footage/oldfilm_man.truth.json "damage"), other
findings, and the run time per frame. Writes a JSON (default bench/results/damage_oldfilm.json).

    /usr/bin/python3 bench/damage_oldfilm.py [--video PATH] [--json OUT]
"""
import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "addon"))

from reenact import native  # noqa: E402
from reenact.core import damage  # noqa: E402

VIDEO = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "video", "oldfilm_street_climb.mp4"))
TRUTH = os.path.join(HERE, "footage", "oldfilm_man.truth.json")
# The gendarme's annotation lists the damage of the whole clip (its "damage_method"): duplicates,
# jitter (the static facade shifted > 1 px against its +-3 neighbours), flicker; no blank frame,
# ghost or splice.
TRUTH_WHOLE = os.path.join(HERE, "footage", "oldfilm_gendarme.truth.json")
JITTER_PX = 1.0  # the annotator's criterion


def agreement(found, truth):
    tp = len(found & truth)
    return {"found": sorted(found), "annotated": sorted(truth), "true_positives": tp,
            "precision": tp / len(found) if found else None, "recall": tp / len(truth) if truth else None,
            "missed": sorted(truth - found), "extra": sorted(found - truth)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--video", default=VIDEO)
    ap.add_argument("--json", default=os.path.join(HERE, "results", "damage_oldfilm.json"))
    a = ap.parse_args(argv)
    if not os.path.exists(a.video):
        print(f"damage_oldfilm: {a.video}: not found (../shared/data absent?)", file=sys.stderr)
        return 2
    n = native.require()
    clip = n.Clip(a.video, levels=4)
    t0 = time.perf_counter()
    rep = damage.analyse(clip, 0, -1)
    wall = time.perf_counter() - t0
    frames = [int(f) for f in rep["frame"]]
    dups = {f for f, d in zip(frames, rep["duplicate_of"]) if d >= 0}
    p = damage.plan(rep)
    late = [f for f in frames if f >= 127]
    late_dups = [f for f in late if f in dups]
    with open(TRUTH) as fh:
        truth = json.load(fh)
    annotated = {int(k) - 1 for k, v in truth["damage"].items() if v.startswith("duplicate")}  # Blender -> video
    early = {f for f in dups if f <= 126}
    still = set(range(73, 92))  # Blender 74-92: the annotator could not tell duplicates from stillness
    out = {
        "video": a.video, "frames": len(frames), "fps": clip.fps,
        "seconds": wall, "ms_per_frame": 1000.0 * wall / len(frames), "native_seconds": rep["seconds"],
        "noise_floor": rep["noise_floor"], "level": rep["level"], "shift_level": rep["shift_level"],
        "options": rep["options"],
        "late_range_video": [127, 520],
        "late_duplicates": len(late_dups), "late_frames": len(late),
        "late_duplicate_rate": len(late_dups) / len(late),
        "expected_rate_13_to_18fps": 1.0 - 13.0 / 18.0,
        "late_implied_original_fps": clip.fps * (1.0 - len(late_dups) / len(late)),
        "blank": [f for f, b in zip(frames, rep["blank"]) if b],
        "ghost": [f for f, b in zip(frames, rep["ghost"]) if b],
        "splice": [f for f, b in zip(frames, rep["splice"]) if b],
        "foreign": [f for f, b in zip(frames, rep["foreign"]) if b],
        "flicker": [f for f, b in zip(frames, rep["flicker"]) if b],
        "max_offset_px": float(max((x * x + y * y) ** 0.5 for x, y in rep["offset_px"])),
        "agreement_blender_1_127": agreement({f + 1 for f in early}, {f + 1 for f in annotated}),
        "agreement_blender_1_127_outside_74_92": agreement({f + 1 for f in early - still},
                                                           {f + 1 for f in annotated - still}),
        "messages": p["messages"],
    }
    with open(TRUTH_WHOLE) as fh:
        whole = json.load(fh)["damage"]
    said = {kind: {int(k) for k, v in whole.items() if kind in v} for kind in ("duplicate", "jitter", "flicker")}
    ours = {"duplicate": {f + 1 for f in dups},
            "jitter": {f + 1 for f, (x, y) in zip(frames, rep["offset_px"]) if (x * x + y * y) ** 0.5 > JITTER_PX},
            "flicker": {f + 1 for f, b in zip(frames, rep["flicker"]) if b}}
    out["whole_clip_vs_annotation"] = {k: agreement(ours[k], said[k]) for k in ours}
    for kind in ("blank", "ghost", "splice", "foreign"):  # none annotated: every finding is a false alarm
        out["whole_clip_vs_annotation"][kind] = agreement({f + 1 for f in out[kind]}, set())
    out["whole_clip_vs_annotation"]["_comment"] = (
        "Blender frame numbers (video index + 1). Truth: " + os.path.basename(TRUTH_WHOLE) + " 'damage' over "
        "frames 1-521 ('probable duplicate' counted as duplicate); jitter found = offset from the steady "
        f"position > {JITTER_PX} px. The duplicate thresholds were checked against this annotation, "
        "so it is not an independent test of them; the man's annotation of 1-127 was made separately.")
    os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
    tmp = a.json + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(out, fh, indent=1)
    os.replace(tmp, a.json)
    g = dict(out["agreement_blender_1_127"])
    for k in ("precision", "recall"):
        g[k] = float("nan") if g[k] is None else g[k]
    print(f"damage_oldfilm: {len(frames)} frames, {out['ms_per_frame']:.1f} ms/frame; duplicates on video 127-520: "
          f"{len(late_dups)}/{len(late)} = {out['late_duplicate_rate']:.3f} (13->18 fps: "
          f"{out['expected_rate_13_to_18fps']:.3f}); Blender 1-127 vs annotator: precision {g['precision']:.2f}, "
          f"recall {g['recall']:.2f}; blank {out['blank']}, ghost {out['ghost']}, splice {out['splice']}, "
          f"foreign {out['foreign']}, max offset {out['max_offset_px']:.2f} px -> {a.json}")
    for k, v in out["whole_clip_vs_annotation"].items():
        if k.startswith("_"):
            continue
        pr = "nan" if v["precision"] is None else f"{v['precision']:.3f}"
        rc = "n/a" if v["recall"] is None else f"{v['recall']:.3f}"
        print(f"damage_oldfilm: whole clip {k}: {len(v['found'])} found, {len(v['annotated'])} annotated, "
              f"precision {pr}, recall {rc}; missed {v['missed'][:12]}, extra {v['extra'][:12]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
