"""`./reenact bench model` (issue 3): cost of the robot model per tracker iteration — forward
kinematics, surface sampling, z-buffer, visibility and gradient rows for ~2,000 points at one
pose on one core, and how it grows with points, image size and segments. The C++ program is
bench/bench_model.cpp (target bench_model); this runs it after an incremental build."""
import os
import subprocess

from cli.common import BUILD_DIR, ReenactError, ensure_built


def add_arguments(p):
    p.add_argument("--reps", type=int, default=200, help="timed repetitions per figure (median is printed)")


def run(args):
    ensure_built()
    exe = os.path.join(BUILD_DIR, "bench_model")
    if not os.path.exists(exe):
        raise ReenactError(f"{exe} was not built (configure with -DREENACT_BUILD_BENCH=ON)")
    # One core, as the target says; taskset keeps the OS from spreading the timing run.
    cmd = [exe, "--reps", str(max(5, args.reps))]
    if os.path.exists("/usr/bin/taskset"):
        cmd = ["taskset", "-c", "0"] + cmd
    return subprocess.call(cmd)
