#!/usr/bin/env python3
"""The README's benchmark tables, from bench/results/*.json (no figure typed by hand).

    python3 bench/make_tables.py            # markdown to stdout
    python3 bench/make_tables.py --write    # rewrite README.md between the bench-table markers
                                            # and the command list between the bench-commands ones

One table per conditions (artist, oracle; a JSON without "conditions" predates issue 15 and is
oracle), a row per `bench synthetic` result: median / mean / p90 px and world / pelvis-aligned
MPJPE mm per mode (full tracker, paper mode, interpolation), the ratios of the full tracker to
interpolation, which modes diverged or held frames, and the commit it was run at. Sweeps (JSON with "rows") get a table each.
The command list is bench/manifest.toml's runs (`./reenact bench rerun` runs the same list).
"""
import argparse
import glob
import json
import os
import shlex
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT, os.path.join(ROOT, "addon")]  # run as a script: bench.rerun reads the manifest

from bench.rerun import command, load_manifest  # noqa: E402
BEGIN, END = "<!-- bench-table:begin -->", "<!-- bench-table:end -->"
CMD_BEGIN, CMD_END = "<!-- bench-commands:begin -->", "<!-- bench-commands:end -->"
MODES = (("tracker", "full"), ("paper", "paper"), ("interp", "interp"))


def fmt(v, digits=2):
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:.{digits}f}"


def held_text(d):
    parts = []
    for pre, name in MODES[:2]:
        info = (d.get("tracker") or {}).get("full" if pre == "tracker" else "paper") or {}
        diverged = d.get(f"{pre}_diverged", info.get("status") == "diverged")
        held = d.get(f"{pre}_unsolved_frames", info.get("unsolved_frames"))
        if diverged or held:
            parts.append(f"{name}: {'diverged, ' if diverged else ''}{held or 0} held")
    return "; ".join(parts) or "none"


def label(path, d):
    name = os.path.splitext(os.path.basename(path))[0]
    bvh = os.path.splitext(os.path.basename(d.get("bvh", "")))[0]
    fr = d.get("frame_range") or [0, d.get("frames")]
    extra = [f"frames {fr[0]}:{fr[1]}", f"{d.get('fps', 0):g} fps",
             f"keyframe every {d.get('keyframe_every') or _spacing(d)}"]
    if d.get("look") and d["look"] != "clean":
        extra.append(f"look {d['look']}")
    if d.get("tracker_settings"):
        extra.append(json.dumps(d["tracker_settings"], sort_keys=True))
    return f"`{name}` ({bvh}; {', '.join(extra)})"


def _spacing(d):
    ks = d.get("keyframes") or []
    return ks[1] - ks[0] if len(ks) > 1 else 0


def get(d, pre, key):
    """A figure by its flat key, or (older results) from per_method."""
    v = d.get(f"{pre}_{key}")
    if v is None:
        mode = {"tracker": "full"}.get(pre, pre)
        v = (d.get("per_method") or {}).get(mode, {}).get(key)
    return v


def ratio(d, key):
    t, i = get(d, "tracker", key), get(d, "interp", key)
    return None if t is None or not i else t / i


def run_table(items):
    head = ["result"]
    for _, name in MODES:
        head += [f"{name} px med / mean / p90", f"{name} mm world / pelvis"]
    head += ["full/interp px med, mean", "full/interp mm world, pelvis", "diverged / held", "run at"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for path, d in items:
        row = [label(path, d)]
        for pre, _ in MODES:
            row.append(" / ".join(fmt(get(d, pre, f"px_{k}")) for k in ("median", "mean", "p90")))
            row.append(" / ".join(fmt(get(d, pre, k), 1) for k in ("mpjpe_mm", "mpjpe_pelvis_mm")))
        row.append(", ".join(fmt(ratio(d, k)) for k in ("px_median", "px_mean")))
        row.append(", ".join(fmt(ratio(d, k)) for k in ("mpjpe_mm", "mpjpe_pelvis_mm")))
        row.append(held_text(d))
        row.append(made_at(d))
        lines.append("| " + " | ".join(row) + " |")
    return lines


def made_at(d):
    """The commit (and day) a result was measured at; results from before that was recorded say so."""
    if not d.get("commit"):
        return "not recorded"
    return f"{d['commit'][:7]}{' (native edited)' if d.get('native_tree_dirty') else ''}, {d['measured_at'][:10]}"


def camera_table(items):
    lines = ["| result | focal px (true) | focal error | camera position error m | camera height m (true) | "
             "bone length error mm mean / max |", "|---|---|---|---|---|---|"]
    for path, d in items:
        ce = d.get("camera_estimate")
        if not ce:
            continue
        b = d.get("bone_length_err_mm") or {}
        lines.append(f"| `{os.path.splitext(os.path.basename(path))[0]}` | {fmt(ce['focal_px'], 0)} "
                     f"({fmt(ce['focal_true_px'], 0)}) | {ce['focal_err_pct']:+.1f}% | {fmt(ce['position_err_m'])} | "
                     f"{fmt(ce.get('height_m'))} ({fmt(ce.get('height_true_m'))}) | "
                     f"{fmt(b.get('mean'), 0)} / {fmt(b.get('max'), 0)} |")
    return lines if len(lines) > 2 else []


def sweep_table(path, d):
    rows = d["rows"]
    cell_keys = [k for k in ("distance_m", "azimuth_deg", "keyframe_every", "settings") if k in rows[0]]
    head = cell_keys + ["full px med / mean", "interp px med / mean", "full mm world / pelvis",
                        "interp mm world / pelvis", "ratio px med, mean", "ratio mm world, pelvis", "diverged / held"]
    film = ""
    if "frame_range" in d:
        film = f"; frames {d['frame_range'][0]}:{d['frame_range'][1]}, {d.get('fps', 0):g} fps"
    if "resolution" in d:
        film += f", {d['resolution'][0]}x{d['resolution'][1]}, {d.get('samples')} samples"
    out = [f"`{os.path.basename(path)}` ({os.path.basename(d.get('bvh', ''))}, {d.get('conditions', 'oracle')} "
           f"conditions{film}{'' if d.get('complete', True) else ', INCOMPLETE: stopped before every cell ran'}; "
           f"run at {made_at(d)}):", "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [fmt(r[k], 1) if isinstance(r[k], float) else
                 (f"`{json.dumps(r[k])}`" if isinstance(r[k], dict) else str(r[k])) for k in cell_keys]
        cells += [" / ".join(fmt(r.get(f"{p}_px_{k}")) for k in ("median", "mean")) for p in ("tracker", "interp")]
        cells += [" / ".join(fmt(r.get(f"{p}_{k}"), 1) for k in ("mpjpe_mm", "mpjpe_pelvis_mm"))
                  for p in ("tracker", "interp")]
        cells.append(", ".join(fmt(r.get(f"ratio_{k}")) for k in ("px_median", "px_mean")))
        cells.append(", ".join(fmt(r.get(f"ratio_{k}")) for k in ("mpjpe_mm", "mpjpe_pelvis_mm")))
        cells.append(held_text(r))
        out.append("| " + " | ".join(cells) + " |")
    return out


def tables(results_dir):
    runs = {"artist": [], "oracle": []}
    sweeps = []
    for path in sorted(glob.glob(os.path.join(results_dir, "*.json"))):
        with open(path) as f:
            d = json.load(f)
        if "rows" in d and d["rows"] and "interp_px_median" in d["rows"][0]:
            sweeps.append((path, d))
        elif "interp_px_median" in d:
            runs[d.get("conditions", "oracle")].append((path, d))
    out = [f"_Generated by `bench/make_tables.py` from `bench/results/*.json`; 2D in px over the "
           f"non-keyframe frames, 3D MPJPE in mm (world; pelvis-aligned)._", ""]
    for cond, items in runs.items():
        if not items:
            continue
        out += [f"**{cond.capitalize()} conditions**" + (
            " (keyframes aligned from noisy 2D markers, camera and model estimated)" if cond == "artist" else
            " (the true camera, skeleton and keyframe poses)") + ":", ""]
        out += run_table(items) + [""]
        cam = camera_table(items)
        if cam:
            out += ["Camera and model estimated from the keyframes' markers:", ""] + cam + [""]
    for path, d in sweeps:
        out += sweep_table(path, d) + [""]
    return "\n".join(out).rstrip() + "\n"


def commands():
    """The manifest's runs as shell commands, in a code block."""
    return "```\n" + "".join(shlex.join(command(r)) + "\n" for r in load_manifest()) + "```\n"


def _replace_block(text, begin, end, body, readme):
    if begin not in text or end not in text:
        raise SystemExit(f"{readme}: no {begin} ... {end} block to rewrite")
    a = text.index(begin) + len(begin)
    return text[:a] + "\n" + body + text[text.index(end):]


def write_readme(readme, text):
    with open(readme) as f:
        old = f.read()
    new = _replace_block(old, BEGIN, END, text, readme)
    new = _replace_block(new, CMD_BEGIN, CMD_END, commands(), readme)
    tmp = readme + ".tmp"
    with open(tmp, "w") as f:
        f.write(new)
    os.replace(tmp, readme)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--results", default=os.path.join(HERE, "results"))
    p.add_argument("--write", action="store_true", help="rewrite README.md's bench-table block")
    p.add_argument("--readme", default=os.path.join(ROOT, "README.md"))
    a = p.parse_args(argv)
    text = tables(a.results)
    if a.write:
        write_readme(a.readme, text)
        print(f"make_tables: {a.readme} rewritten", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
