"""`./reenact bench KIND ...`: accuracy and speed benchmarks (numbers come from here, not tests).

Each kind lives in its own module with `add_arguments(parser)` and `run(args)`:
  synthetic, speed  -> bench_synthetic.py (synthetic films of real mocap, issue 5)
  model             -> bench_model.py (robot model, issue 3)
  modify            -> bench_modify.py (motion modification, issue 8)
  footage           -> footage/run.py (real clips against hand-annotated joints, issue 17)
  footage-tune      -> footage/tune.py (the fusion settings chosen on the tuning frames only)
  rerun             -> rerun.py (the runs of bench/manifest.toml, the results behind the README)
"""
import importlib

KINDS = {
    "synthetic": ("bench_synthetic", "add_synthetic_arguments", "run_synthetic",
                  "track a synthetic film of real mocap; errors vs truth and baselines"),
    "speed": ("bench_synthetic", "add_speed_arguments", "run_speed",
              "tracking fps vs clip size and sample points, beside decoding alone"),
    "model": ("bench_model", "add_arguments", "run", "robot model kinematics speed/accuracy"),
    "modify": ("bench_modify", "add_arguments", "run",
               "motion modification: warping, avoid/chase, foot slide before/after (issue 8)"),
    "footage": ("footage.cli", "add_arguments", "run",
                "real clips against hand-annotated joints: interpolation, detector, fusion, tracker"),
    "footage-tune": ("footage.tune", "add_arguments", "run",
                     "the fusion settings swept on the footage truth's tuning frames only"),
    "rerun": ("rerun", "add_arguments", "run",
              "re-run the benchmark runs of bench/manifest.toml (the results behind the README)"),
}


def add_parser(sub):
    p = sub.add_parser("bench", help="accuracy and speed benchmarks",
                       description="Accuracy and speed benchmarks (see bench/ and README).")
    kinds = p.add_subparsers(dest="bench_kind", metavar="KIND")
    kinds.required = True
    for kind, (mod, add, _run, help_text) in KINDS.items():
        kp = kinds.add_parser(kind, help=help_text, description=help_text)
        getattr(importlib.import_module(f"bench.{mod}"), add)(kp)
    return p


def run(args):
    mod, _add, fn, _help = KINDS[args.bench_kind]
    return getattr(importlib.import_module(f"bench.{mod}"), fn)(args)
