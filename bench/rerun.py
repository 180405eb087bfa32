"""`./reenact bench rerun [--only NAME[,NAME]] [--list]`: the runs of bench/manifest.toml, one after
another (niced), each writing its result in bench/results.

The manifest is the one list of the benchmark runs behind the README (bench/make_tables.py writes
the README's command list from it). Each run is its own `./reenact bench KIND ...` process, so a
failing run is reported and the next one still runs; renders come from the shared cache when
their scene is unchanged, so a fully cached rerun is tracking and scoring only.
"""
import json
import os
import shlex
import subprocess
import sys
import time
import tomllib

import numpy as np

from bench import bench_synthetic as BS  # the render cache's key (film_cached)
from cli.common import ROOT, ReenactError, log

MANIFEST = os.path.join(ROOT, "bench", "manifest.toml")
ROLES = ("judging", "tuning")


def load_manifest(path=MANIFEST):
    """The [[run]] entries, checked: one clear line naming the entry that is wrong."""
    try:
        with open(path, "rb") as f:
            runs = tomllib.load(f).get("run", [])
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ReenactError(f"{path}: {exc}") from None
    seen = set()
    for i, r in enumerate(runs):
        where = f"{path}: run {i + 1} ({r.get('name', 'no name')})"
        for key, kind in (("name", str), ("kind", str), ("args", list), ("json", str), ("role", str)):
            if not isinstance(r.get(key), kind):
                raise ReenactError(f"{where}: '{key}' missing or not a {kind.__name__}")
        if r["name"] in seen:
            raise ReenactError(f"{where}: name used twice")
        if r["role"] not in ROLES:
            raise ReenactError(f"{where}: role {r['role']!r} is not one of {', '.join(ROLES)}")
        if any(a in ("--json", "--plot") for a in r["args"]):
            raise ReenactError(f"{where}: --json/--plot belong in 'json'/'plot', not in 'args'")
        seen.add(r["name"])
    return runs


def command(run):
    """The run as the README shows it (and as it is run): ./reenact bench KIND ARGS --json J [--plot P]."""
    cmd = ["./reenact", "bench", run["kind"], *run["args"], "--json", run["json"]]
    if run.get("plot"):
        cmd += ["--plot", run["plot"]]
    return cmd


def select(runs, only):
    """The runs named in --only, in the order given (all of them without --only)."""
    if not only:
        return runs
    by_name = {r["name"]: r for r in runs}
    names = [n.strip() for n in only.split(",") if n.strip()]
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ReenactError(f"--only: no run {unknown[0]!r} in {os.path.relpath(MANIFEST, ROOT)} "
                           f"(runs: {', '.join(by_name)})")
    return [by_name[n] for n in names]


def film_cached(run):
    """Whether the film of the run's last result is complete in the render cache and still what
    today's film.py would render: its clip path names the cache key (.../synthetic/KEY/LOOK/
    clip.avi), and the key made again from today's film.py and the cached scene.npz must match."""
    try:
        with open(os.path.join(ROOT, run["json"])) as f:
            d = json.load(f)
    except (OSError, ValueError):
        return False
    key = os.path.basename(os.path.dirname(os.path.dirname(d.get("clip") or "")))
    folder = os.path.join(BS.CACHE, key)
    frames = os.path.join(folder, "frames")
    if not key or not os.path.isdir(frames) or len(os.listdir(frames)) < int(d.get("frames") or 1):
        return False
    try:
        with np.load(os.path.join(folder, "scene.npz")) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError):
        return False
    return BS.film_key(arrays) == key


def add_arguments(p):
    p.add_argument("--only", help="NAME[,NAME...]: these runs only, in this order (default: all)")
    p.add_argument("--list", action="store_true", help="list the runs and their commands; run nothing")
    p.add_argument("--cached", action="store_true",
                   help="only the runs whose last result's film is still in the render cache (no rendering; "
                        "a run whose scene or film.py changed since renders anyway)")
    p.add_argument("--manifest", default=MANIFEST, help="the manifest (default bench/manifest.toml)")


def _summary(path):
    """A one-line headline of a written result (render time, the full tracker's figures)."""
    try:
        with open(path) as f:
            d = json.load(f)
    except (OSError, ValueError):
        return "no readable JSON"
    if "rows" in d:
        render = sum(r.get("render_seconds") or 0 for r in d["rows"])
        return f"{len(d['rows'])} cells{'' if d.get('complete', True) else ' (incomplete)'}, render {render:.0f} s"
    px, mm = d.get("tracker_px_median"), d.get("tracker_mpjpe_mm")
    head = f"full {px:.2f} px median, {mm:.1f} mm" if px is not None and mm is not None else "written"
    return f"{head}, render {d.get('render_seconds') or 0:.0f} s"


def run(args):
    runs = select(load_manifest(args.manifest), args.only)
    if args.cached:
        runs = [r for r in runs if film_cached(r)]
    if args.list:
        for r in runs:
            state = "missing" if not os.path.exists(os.path.join(ROOT, r["json"])) else (
                "cached" if film_cached(r) else "present")
            print(f"{r['name']:38s} {r['role']:8s} {state:8s} {shlex.join(command(r))}")
        return 0
    failed = []
    t_all = time.time()
    for i, r in enumerate(runs, 1):
        log(f"reenact: rerun [{i}/{len(runs)}] {r['name']}: {shlex.join(command(r))}")
        t0 = time.time()
        # the same CLI in a child process (cwd = the repository: the manifest's paths are relative)
        proc = subprocess.run(["nice", "-n", "10", sys.executable, "-m", "cli", "bench", r["kind"],
                               *command(r)[3:]], cwd=ROOT)
        secs = time.time() - t0
        if proc.returncode != 0:
            failed.append(r["name"])
            log(f"reenact: rerun [{i}/{len(runs)}] {r['name']}: FAILED (exit {proc.returncode}) after {secs:.0f} s")
        else:
            log(f"reenact: rerun [{i}/{len(runs)}] {r['name']}: done in {secs:.0f} s "
                f"({_summary(os.path.join(ROOT, r['json']))})")
    log(f"reenact: rerun: {len(runs) - len(failed)} of {len(runs)} runs done in {time.time() - t_all:.0f} s"
        + (f"; failed: {', '.join(failed)}" if failed else "")
        + "; README tables: python3 bench/make_tables.py --write")
    return 1 if failed else 0
