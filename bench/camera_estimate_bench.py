"""The camera estimate (core/camera_estimate.py through core/trackjob.py's lift) on projected
mocap: the true joints of real mocap clips seen by known cameras, 2.5 px marker noise, no
rendering. Writes bench/results/camera_estimate.json.

  /usr/bin/python3 bench/camera_estimate_bench.py [--method new|old|both] [--set tuning|judging|all]

"old" is the camera estimate as of commit 0b520da (independent 6-turn alignments at every focal),
loaded from git, so before and after run on the same cases. Also the real clip vtest (markers of
bench/footage/vtest_coat.truth.json at its keyframes) against the camera an earlier session
guessed from the scene (sample_scenes/monster_and_heroine/vtest_walk.align.json): not a measured
camera, so its errors say how far apart two guesses are, not how wrong the estimate is.
"""
import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [os.path.join(ROOT, "addon"), ROOT]

import numpy as np  # noqa: E402

from bench import bench_synthetic as BS  # noqa: E402
from reenact.core import camera_estimate as CE, trackjob as TJ  # noqa: E402

MOCAP = os.path.join(ROOT, "..", "shared", "data", "mocap")
TUNING = ("bandai_dataset-1_walk-back_normal_001", "bandai_dataset-2_walk-turn-left_normal_001",
          "bandai_dataset-1_slash_normal_001")
JUDGING = ("bandai_dataset-1_walk_normal_001", "bandai_dataset-1_punch_normal_001",
           "bandai_dataset-1_kick_normal_001", "cmu_131_02")
W, H = 1280, 720
# (distance m, azimuth deg, elevation deg, focal px): spread over the brief's ranges
CAMERAS = ((5.0, 0.0, 10.0, 622.0), (2.5, 45.0, 0.0, 500.0), (8.0, 90.0, 25.0, 1600.0),
           (5.0, 45.0, 40.0, 900.0), (8.0, 0.0, 20.0, 1200.0))
OLD_COMMIT = "0b520da"
NOISE_PX = 2.5
KEYFRAMES = 4


def old_module():
    """core/camera_estimate.py as of OLD_COMMIT (the before-method)."""
    src = subprocess.run(["git", "-C", ROOT, "show", f"{OLD_COMMIT}:addon/reenact/core/camera_estimate.py"],
                         check=True, capture_output=True, text=True).stdout
    path = os.path.join(tempfile.mkdtemp(), "camera_estimate_old.py")
    with open(path, "w") as fh:
        fh.write(src)
    spec = importlib.util.spec_from_file_location("camera_estimate_old", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def camera_truth(cfw, floor_z=0.0):
    T = np.asarray(cfw, float)
    pos = -T[:3, :3].T @ T[:3, 3]
    return float(pos[2] - floor_z), float(math.degrees(math.asin(T[2, 2])))


def estimate(method, markers, frames, desc, size, old):
    """(estimate dict, seconds): `method` on keyframes' markers with the model desc."""
    model = TJ.native_model(desc)
    Wd, Hd = size
    keys = [{"frame": fr, "joints": m} for fr, m in zip(frames, markers)]

    def camera_dict(f, cfw):
        return {"focal_px": float(f), "size": [Wd, Hd], "principal": [Wd / 2.0, Hd / 2.0],
                "cam_from_world": np.asarray(cfw).tolist(), "cam_from_world_per_frame": {}}

    rest = desc["joints"]
    lowest = min(rest[j][2] for j in CE.FEET if j in rest) - min(p[2] for p in rest.values())
    t = time.time()
    if method == "old":
        def lift(f, k, cam0):
            p, e, _ = TJ.lift_keyframe(desc, model, camera_dict(f, cam0), cam0, keys[k])
            return p, e
        est = old.estimate_camera(markers, size, lift, foot_height_m=lowest)
    else:
        def lift(f, k, cam0, warm=None):
            return TJ.lift_keyframe(desc, model, camera_dict(f, cam0), cam0, keys[k], warm)
        est = CE.estimate_camera(markers, size, lift, foot_height_m=lowest,
                                 **TJ.CAMERA_ESTIMATE_SETTINGS)
    return est, time.time() - t


def mocap_cases(names):
    for name in names:
        path = os.path.join(MOCAP, name + ".bvh")
        if not os.path.isfile(path):
            raise SystemExit(f"{path}: no such file (the benchmark needs ../shared/data/mocap)")
        motion = BS.prepare_motion(path, None, 30.0, (0, 10 ** 6))
        yield name, motion


def mocap_case(motion, ci, cameras=CAMERAS):
    """Keyframes, markers, model and true camera of one motion seen by cameras[ci]."""
    J = motion["joints"]
    n = motion["rotations"].shape[0]
    floor_z = BS.floor_height(motion)
    frames = [int(round(x)) for x in np.linspace(0, n - 1, KEYFRAMES)]
    # the model at the actor's size (its joint extent): scale is not what is measured here
    extent = lambda joints: max(v[2] for v in joints.values()) - min(v[2] for v in joints.values())
    h = 1.75 * extent(motion["rest"]) / extent(TJ.standard_joints(1.75))
    desc = TJ.model_from_joints(TJ.standard_joints(h))
    dist, az, el, f = cameras[ci]
    cam = BS.choose_camera(np.stack([J[j] for j in J], 1), az, el, dist, f * 36.0 / W, W, H)
    cam["cx"], cam["cy"] = W / 2.0, H / 2.0
    markers = BS.joint_markers(J, cam, frames, NOISE_PX, seed=ci)
    h_true, tilt_true = camera_truth(cam["cam_from_world"][0], floor_z)
    return dict(frames=frames, markers=markers, desc=desc, focal_px=f, height_m=h_true,
                tilt_deg=tilt_true, distance_m=dist, azimuth_deg=az, elevation_deg=el)


def run_mocap(names, methods, old, cameras, old_cases=None):
    rows = []
    for mi, (name, motion) in enumerate(mocap_cases(names)):
        for ci in range(len(cameras)):
            c = mocap_case(motion, ci, cameras)
            f, h_true, tilt_true = c["focal_px"], c["height_m"], c["tilt_deg"]
            for method in methods:
                if method == "old" and old_cases is not None and (mi, ci) not in old_cases:
                    continue  # the old method takes minutes: only on the cases asked for
                try:
                    est, sec = estimate(method, c["markers"], c["frames"], c["desc"], (W, H), old)
                except ValueError as exc:
                    rows.append(dict(motion=name, camera=ci, method=method, error=str(exc)))
                    continue
                row = dict(motion=name, camera=ci, method=method, distance_m=c["distance_m"],
                           azimuth_deg=c["azimuth_deg"], elevation_deg=c["elevation_deg"],
                           focal_true_px=f, focal_px=est["focal_px"],
                           focal_err_pct=100.0 * (est["focal_px"] - f) / f,
                           height_true_m=h_true, height_m=est["height_m"],
                           height_err_m=est["height_m"] - h_true, tilt_true_deg=tilt_true,
                           tilt_deg=est["tilt_deg"], tilt_err_deg=est["tilt_deg"] - tilt_true,
                           roll_deg=est["roll_deg"], seconds=sec, lifts=est.get("lifts"))
                print(f"{method:3s} {name[:34]:34s} cam{ci} f {est['focal_px']:6.0f}/{f:5.0f} "
                      f"({row['focal_err_pct']:+5.0f}%) h {est['height_m']:5.2f}/{h_true:4.2f} "
                      f"tilt {est['tilt_deg']:5.1f}/{tilt_true:5.1f} {sec:5.1f}s", flush=True)
                rows.append(row)
    return rows


def run_vtest(methods, old):
    truth = json.load(open(os.path.join(ROOT, "bench", "footage", "vtest_coat.truth.json")))
    shot = json.load(open(os.path.join(ROOT, "sample_scenes", "monster_and_heroine", "vtest_walk.align.json")))
    frames = truth["keyframes"]
    desc = TJ.describe_spec(shot["model"])
    names = set(desc["joints"])
    markers = [{j: v for j, v in truth["frames"][str(k)].items() if j in names} for k in frames]
    h_true, tilt_true = camera_truth(shot["camera"]["cam_from_world"])
    f_true = shot["camera"]["focal_px"]
    rows = []
    for method in methods:
        est, sec = estimate(method, markers, frames, desc, tuple(truth["resolution"]), old)
        rows.append(dict(method=method, focal_px=est["focal_px"], focal_guess_px=f_true,
                         height_m=est["height_m"], height_guess_m=h_true, tilt_deg=est["tilt_deg"],
                         tilt_guess_deg=tilt_true, seconds=sec, keyframes=frames))
        print(f"{method} vtest f {est['focal_px']:.0f}/{f_true:.0f} h {est['height_m']:.2f}/{h_true:.2f} "
              f"tilt {est['tilt_deg']:.1f}/{tilt_true:.1f} {sec:.1f}s", flush=True)
    return rows


def summary(rows):
    out = {}
    for method in sorted({r["method"] for r in rows}):
        ok = [r for r in rows if r["method"] == method and "error" not in r]
        if not ok:
            continue
        fe = np.abs([r["focal_err_pct"] for r in ok])
        out[method] = dict(cases=len(ok), failed=sum(1 for r in rows if r["method"] == method and "error" in r),
                           focal_err_pct_median=float(np.median(fe)), focal_err_pct_p90=float(np.percentile(fe, 90)),
                           height_err_m_median=float(np.median(np.abs([r["height_err_m"] for r in ok]))),
                           tilt_err_deg_median=float(np.median(np.abs([r["tilt_err_deg"] for r in ok]))),
                           tilt_err_deg_p90=float(np.percentile(np.abs([r["tilt_err_deg"] for r in ok]), 90)),
                           seconds_median=float(np.median([r["seconds"] for r in ok])))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--method", choices=("new", "old", "both"), default="both")
    p.add_argument("--set", choices=("tuning", "judging", "all", "none"), default="judging")
    p.add_argument("--cameras", default=None, help="comma list of camera indices (default all)")
    p.add_argument("--no-vtest", action="store_true")
    p.add_argument("--motions", default=None, help="comma list of motion names (instead of --set)")
    p.add_argument("--rounds", type=int, default=None, help="rounds of the new method (default: the product's)")
    p.add_argument("--old-cases", default=None,
                   help="motion:camera index pairs (e.g. 0:0,1:2) to run the old method on (default all)")
    p.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "camera_estimate.json"))
    a = p.parse_args()
    methods = ["old", "new"] if a.method == "both" else [a.method]
    old = old_module() if "old" in methods else None
    cams = CAMERAS if a.cameras is None else [CAMERAS[int(i)] for i in a.cameras.split(",")]
    names = {"tuning": TUNING, "judging": JUDGING, "all": TUNING + JUDGING, "none": ()}[a.set]
    old_cases = None if a.old_cases is None else {tuple(int(x) for x in c.split(":")) for c in a.old_cases.split(",")}
    if a.motions:
        names = tuple(a.motions.split(","))
    if a.rounds:
        TJ.CAMERA_ESTIMATE_SETTINGS["rounds"] = a.rounds
    rows = run_mocap(names, methods, old, cams, old_cases)
    data = dict(command=" ".join(sys.argv), noise_px=NOISE_PX, keyframes=KEYFRAMES, size=[W, H],
                cameras=[dict(distance_m=c[0], azimuth_deg=c[1], elevation_deg=c[2], focal_px=c[3]) for c in cams],
                set=a.set, old_cases=a.old_cases, settings={k: v for k, v in TJ.CAMERA_ESTIMATE_SETTINGS.items()},
                summary=summary(rows), cases=rows)
    if not a.no_vtest:
        data["vtest"] = dict(note="camera to compare with is a guess from the scene (f 800, 10.6 m, "
                                  "41 deg down), not a measurement", rows=run_vtest(methods, old))
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    tmp = a.out + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, a.out)
    print(json.dumps(data["summary"], indent=1))


if __name__ == "__main__":
    main()
