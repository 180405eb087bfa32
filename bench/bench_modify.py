"""`./reenact bench modify`: the three motion-modification measures, before and after, on real
mocap walks from ../shared/data/mocap (issue 8): warping exactness and detail, avoid/chase
distances, foot slide per contact phase with leg stretch and joint acceleration."""
import os
import time

import numpy as np

from cli.common import ROOT, ReenactError
from reenact.core import bvh
from reenact.core.motion import from_bvh
from reenact.core import quat
from reenact.core.motion import heading, rotation_detail, translation_detail
from reenact.core.warp import KeyEdit, warp
from reenact.core.potential import Agent, bend_paths
from reenact.core.foot_contact import detect_contacts, fix_foot_contact, inject_sliding, measures

WALKS = (("bandai_dataset-1_walk_normal_001.bvh", "cm"), ("cmu_131_01.bvh", "cmu"))


def add_arguments(p):
    p.add_argument("--mocap", default=os.path.join(os.path.dirname(ROOT), "shared", "data", "mocap"),
                   help="folder with the BVH walks (default ../shared/data/mocap)")
    p.add_argument("--speed-gain", type=float, default=1.10,
                   help="injected sliding: root travels this times as far as the legs step")
    p.add_argument("--wobble", type=float, default=0.02, help="injected sideways wobble, metres")


def _load(folder, name, unit):
    path = os.path.join(folder, name)
    if not os.path.exists(path):
        print(f"  skip {name}: {path} absent")
        return None
    return from_bvh(bvh.load(path), unit=unit)


def bench_warp(m):
    arm = m.skeleton.index("UpperArm_R") if "UpperArm_R" in m.skeleton.names else len(m.skeleton) - 1
    f1, f2 = int(m.n_frames * 0.3), int(m.n_frames * 0.55)
    goal = quat.mul(quat.from_axis_angle([1.0, 0.0, 0.0], 0.9), m.rotations[f1, arm])
    root_goal = m.root_translation[f1] + [0.35, 0.1, -0.05]
    edits = [KeyEdit(f1, rotations={arm: goal}, root_translation=root_goal),
             KeyEdit(f2, turn=np.radians(25.0))]
    t0 = time.perf_counter()
    out = warp(m, edits, anchors=[0, m.n_frames - 1], path_aware=True)
    dt = time.perf_counter() - t0
    rot_err = np.linalg.norm(quat.log(quat.mul(quat.conj(out.rotations[f1, arm]), goal)))
    root_err = np.linalg.norm(out.root_translation[f1] - root_goal)
    turn_err = abs((heading(out) - heading(m))[f2] - np.radians(25.0))
    d0 = rotation_detail(m.rotations, 3.0)
    d1 = rotation_detail(out.rotations, 3.0)
    dh = heading(out) - heading(m)
    r0 = translation_detail(m.root_translation, 3.0)
    r1 = quat.rotate(quat.about_z(-dh), translation_detail(out.root_translation, 3.0))
    print(f"  keyframe error: rotation {rot_err:.1e} rad, root {root_err:.1e} m, heading {turn_err:.1e} rad")
    print(f"  detail (motion - low-pass, sigma 3 frames): rotation |detail| max {np.abs(d0).max():.4f} rad; "
          f"change max {np.abs(d1 - d0).max():.4f}, mean {np.abs(d1 - d0).mean():.5f} rad")
    print(f"  root detail max {np.abs(r0).max() * 100:.2f} cm; change max {np.abs(r1 - r0).max() * 100:.2f} cm; "
          f"{m.n_frames} frames in {dt * 1000:.1f} ms")


def bench_potential(m):
    a = m.root_translation[:, :2]
    mid = 0.5 * (a[0] + a[-1])
    b = 2 * mid - a + [0.05, 0.0]  # the same walk turned 180 degrees: head-on
    n = len(a)
    radius = 0.3
    before = np.linalg.norm(a - b, axis=1).min()
    t0 = time.perf_counter()
    res = bend_paths([Agent(a, "avoid", radius=radius), Agent(b, "avoid", radius=radius)], k=1.0, fps=m.fps)
    dt = time.perf_counter() - t0
    T = max(len(r.path) for r in res)
    at = lambda p, t: p[min(t, len(p) - 1)]
    after = min(np.linalg.norm(at(res[0].path, t) - at(res[1].path, t)) for t in range(T))
    print(f"  avoid (head-on, radius {radius} m each): min distance {before:.2f} m -> {after:.2f} m "
          f"(limit {2 * radius:.2f}); reached goals {res[0].reached}/{res[1].reached}; "
          f"path length x{res[0].stride_scale:.3f}, {n} -> {len(res[0].path)} frames; "
          f"no-overlap slide used {res[0].contact_frames + res[1].contact_frames} frames; {dt * 1000:.0f} ms")
    slow = np.stack([np.interp(np.arange(2 * n) / 2.0, np.arange(n), a[:, c]) for c in range(2)], axis=1)
    ch = bend_paths([Agent(slow, "fixed", radius=radius), Agent(a + [3.0, 0.5], "chase", radius=radius, target=0)],
                    k=1.0, fps=m.fps)[1]
    d = np.array([np.linalg.norm(ch.path[t] - at(slow, t)) for t in range(len(ch.path))])
    d_free = np.linalg.norm((a + [3.0, 0.5])[-1] - slow[n - 1])
    print(f"  chase (target at half speed, chaser 3 m aside): distance {d[0]:.2f} m -> {d[-1]:.2f} m "
          f"(unchased at the end {d_free:.2f} m); min {d.min():.3f} m (bodies touch at {2 * radius:.2f})")


def bench_foot(m, speed_gain, wobble):
    slid = inject_sliding(m, speed_gain=speed_gain, wobble=wobble)
    phases = detect_contacts(slid)
    b = measures(slid, phases)
    c = measures(m, phases)
    t0 = time.perf_counter()
    fixed, _ = fix_foot_contact(slid, phases)
    dt = time.perf_counter() - t0
    a = measures(fixed, phases)
    meta = fixed.meta["foot_contact"]
    print(f"  {len(phases)} contact phases ({m.n_frames} frames at {m.fps:.0f} fps), fixed in {dt * 1000:.0f} ms")
    print(f"  {'measure':34s} {'clean':>9s} {'slid':>9s} {'fixed':>9s}")
    rows = [("foot slide per phase, mean (cm)", "slide_mean", 100), ("foot slide per phase, max (cm)", "slide_max", 100),
            ("leg straightness max (hip-ankle/len)", "max_straightness", 1),
            ("joint accel max (m/s^2)", "max_accel", 1), ("joint accel 99th pct (m/s^2)", "p99_accel", 1),
            ("joint accel at phase ends (m/s^2)", "boundary_accel", 1)]
    for label, key, scale in rows:
        print(f"  {label:34s} {c[key] * scale:9.3f} {b[key] * scale:9.3f} {a[key] * scale:9.3f}")
    print(f"  hips lowered by up to {meta['max_hip_drop'] * 100:.1f} cm; IK residual "
          f"{max(meta['ik_residual'].values()):.1e} m")


def run(args):
    if not os.path.isdir(args.mocap):
        raise ReenactError(f"mocap folder not found: {args.mocap}")
    print("== motion modification measures (issue 8)")
    for name, unit in WALKS:
        m = _load(args.mocap, name, unit)
        if m is None:
            continue
        print(f"-- {name}")
        print(" warping:")
        bench_warp(m)
        print(" potential field:")
        bench_potential(m)
        print(f" foot contact (injected sliding: root x{args.speed_gain}, wobble {args.wobble} m):")
        bench_foot(m, args.speed_gain, args.wobble)
    return 0
