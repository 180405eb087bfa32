#!/usr/bin/env python3
"""Layers of the native core point one way: a file may include only headers of layers below
its own (and its own header). Reads the #include "reenact/..." lines of
native/include/reenact/*.hpp and native/src/*.cpp; prints each upward or unknown include with
file and line and exits 1. `--selftest` checks that an upward include in a copy is caught.

The order below is the architecture (README "Design"); a new header gets its line here.
"""
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

# Lowest first. Headers on one line sit beside each other and must not include each other.
LAYERS = [
    ["selftest"],                          # build check (Eigen, OpenCV), no model
    ["body"],                              # the robot model: segments, solids, Pose, standard human
    ["kinematics"],                        # Data, forward kinematics, Jacobians, pose manifold
    ["camera", "collision"],               # pinhole camera, eq. 5/8 rows | interference distances
    ["visibility"],                        # surface samples, z-buffer, visible points, PointSampler
    ["frames"],                            # clip decoding, pyramids with gradients, frame cache
    ["damage"],                            # old-film damage per frame (duplicates, jitter, blank, ghost, splice)
    ["robust_loss", "scene_constraints"],  # Tukey loss | eq. 14 rows and the KKT solve
    ["align"],                             # 2D joints -> pose at one frame (beside the tracker)
    ["track_input"],                       # TrackSettings (one field table), TrackInput, checks
    ["detections"],                        # 2D detections: confidence, robust loss, left/right swaps
    ["frame_tracker"],                     # per-frame estimate (eq. 8, coarse to fine)
    ["sequence"],                          # track_sequence: frame after frame, divergence
    ["interval"],                          # keyframe intervals: full (steps, cost terms) / paper
    ["track"],                             # track(): the whole clip, the one entry
]
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}
INCLUDE = re.compile(r'^\s*#\s*include\s+"reenact/([A-Za-z0-9_]+)\.hpp"')


def check(native: pathlib.Path) -> list:
    problems = []
    files = sorted((native / "include" / "reenact").glob("*.hpp")) + sorted((native / "src").glob("*.cpp"))
    for path in files:
        layer = path.stem
        if layer not in RANK:
            problems.append(f"{path}: '{layer}' is in no layer (add it to LAYERS in {__file__})")
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            m = INCLUDE.match(line)
            if not m or m.group(1) == layer:
                continue
            dep = m.group(1)
            if dep not in RANK:
                problems.append(f"{path}:{n}: includes reenact/{dep}.hpp, which is in no layer")
            elif RANK[dep] >= RANK[layer]:
                how = "beside" if RANK[dep] == RANK[layer] else "above"
                problems.append(f"{path}:{n}: '{layer}' includes '{dep}', a layer {how} it")
    return problems


def selftest(native: pathlib.Path) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        copy = pathlib.Path(tmp) / "native"
        for sub in ("include", "src"):
            shutil.copytree(native / sub, copy / sub)
        if check(copy):
            print("selftest: the tree itself does not pass")
            return 1
        victim = copy / "include" / "reenact" / "kinematics.hpp"
        victim.write_text('#include "reenact/track.hpp"\n' + victim.read_text())
        run = subprocess.run([sys.executable, __file__, str(copy)], capture_output=True, text=True)
        if run.returncode == 0 or "'kinematics' includes 'track'" not in run.stdout:
            print("selftest: an upward include (kinematics -> track) was not caught:\n" + run.stdout)
            return 1
        print("selftest: caught " + run.stdout.strip())
    return 0


def main(argv) -> int:
    args = [a for a in argv if a != "--selftest"]
    native = pathlib.Path(args[0]) if args else pathlib.Path(__file__).resolve().parents[1]
    if "--selftest" in argv:
        return selftest(native)
    problems = check(native)
    for p in problems:
        print(p)
    if not problems:
        print(f"layers: {sum(len(n) for n in LAYERS)} headers in {len(LAYERS)} layers, no include upward")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
