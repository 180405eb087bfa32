"""Foot contact correction (Kovar, Schreiner & Gleicher 2002, "Footskate cleanup").

1. Contacts: a foot joint (ankle = heel, toe = ball of the foot) is planted where it is low
   (within `height_tol` of its own contact height) and slow (below `speed_tol`), in runs of at
   least `min_duration`; or the phases come from the scene constraints used when tracking.
2. Each contact phase gets one planted position: the centroid of the joint over the phase, at
   its contact height above the floor (so a floor at another height moves the feet with it).
3. Per frame the ankle's target is the planted position (a toe contact places the ankle so
   that the toe lands, the foot keeping its tracked orientation); outside the phases the
   correction (plant - tracked ankle at the phase's end) fades out over `blend` frames with a
   smoothstep (no pop at the boundaries: the foot leaves with its tracked velocity, which is
   small there by the contact's definition). fade_mode="plant" instead pulls the foot toward
   the plant (C1 at the release, but it holds the foot back and needs more hip drop).
4. Where a leg could not reach its target without over-stretching, the hips are lowered by the
   least amount, dilated and smoothed in time so the drop is itself smooth.
5. Analytic two-bone IK (law of cosines at the knee, then a swing of the thigh) puts each
   ankle on its target; the foot gets its planted orientation back.

Works on the array Motion of core.motion (any skeleton with two legs found by core.motion.find_legs).
"""
from dataclasses import dataclass

import numpy as np

from . import quat
from .motion import find_legs, local_from_world


@dataclass
class ContactPhase:
    leg: int          # index into the legs list (0 left, 1 right)
    joint: str        # "ankle" or "toe"
    start: int        # first frame (inclusive)
    end: int          # last frame (inclusive)
    position: np.ndarray = None  # planted world position (3,)

    @property
    def frames(self):
        return np.arange(self.start, self.end + 1)


def _joint(leg, joint):
    return leg.foot if joint == "ankle" else leg.toe


def _runs(mask):
    """(start, end) inclusive of the True runs of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(int))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1))


def ground_height(motion, legs=None, world_pos=None):
    """Where the tracked floor is: the 5th percentile height of the lowest foot joint."""
    legs = legs or find_legs(motion.skeleton)
    if world_pos is None:
        world_pos = motion.fk()[1]
    joints = [l.toe if l.toe >= 0 else l.foot for l in legs]
    return float(np.percentile(world_pos[:, joints, 2].min(axis=1), 5))


def detect_contacts(motion, legs=None, height_tol=0.03, speed_tol=0.5, min_duration=0.1, max_gap=0.1):
    """Contact phases from foot height and horizontal speed (metres, metres per second). Gaps
    up to `max_gap` seconds are closed (no foot lifts and lands again that fast) and runs
    shorter than `min_duration` seconds dropped."""
    min_frames = max(1, int(round(min_duration * motion.fps)))
    gap_frames = int(round(max_gap * motion.fps))
    legs = legs or find_legs(motion.skeleton)
    _, pos = motion.fk()
    phases = []
    for li, leg in enumerate(legs):
        for joint in ("ankle", "toe"):
            k = _joint(leg, joint)
            if k < 0:
                continue
            p = pos[:, k]
            z = p[:, 2]
            floor_z = np.percentile(z, 5)
            v = np.linalg.norm(np.gradient(p[:, :2], axis=0), axis=1) * motion.fps
            mask = (z < floor_z + height_tol) & (v < speed_tol)
            # close short gaps (a jittery frame), then drop short runs
            for s, e in _runs(~mask):
                if 0 < s and e < len(mask) - 1 and e - s + 1 <= gap_frames:
                    mask[s:e + 1] = True
            for s, e in _runs(mask):
                if e - s + 1 >= min_frames:
                    phases.append(ContactPhase(li, joint, int(s), int(e)))
    return phases


def plant(motion, phases, legs=None, floor_height=None, tracked_floor=None):
    """Planted position of every phase (centroid XY; Z = contact height on the new floor)."""
    legs = legs or find_legs(motion.skeleton)
    _, pos = motion.fk()
    if tracked_floor is None:
        tracked_floor = ground_height(motion, legs, pos)
    lift = 0.0 if floor_height is None else floor_height - tracked_floor
    # one contact height per joint kind and leg: the median over all its phases
    heights = {}
    for ph in phases:
        k = _joint(legs[ph.leg], ph.joint)
        heights.setdefault((ph.leg, ph.joint), []).append(pos[ph.frames, k, 2])
    heights = {key: float(np.median(np.concatenate(v))) for key, v in heights.items()}
    # Phases of one foot that touch or overlap (heel strike, foot flat, toe roll) share their
    # plants, and a heel plant sits at the foot's length from its toe plant, so pinning both
    # never pulls the foot apart.
    f = pos.shape[0]
    plants = {}
    for li, leg in enumerate(legs):
        mask = np.zeros(f, bool)
        for ph in phases:
            if ph.leg == li:
                mask[ph.start:ph.end + 1] = True
        for s0, e0 in _runs(mask):
            group = [ph for ph in phases if ph.leg == li and s0 <= ph.start <= e0]
            got = {}
            for joint in ("ankle", "toe"):
                frames = [ph.frames for ph in group if ph.joint == joint]
                if frames:
                    k = _joint(leg, joint)
                    p = pos[np.concatenate(frames), k].mean(axis=0)
                    p[2] = heights[(li, joint)] + lift
                    got[joint] = p
            if "ankle" in got and "toe" in got:
                length = float(np.linalg.norm(motion.skeleton.offsets[leg.toe]))
                dz = got["ankle"][2] - got["toe"][2]
                flat = np.sqrt(max(length ** 2 - dz ** 2, 1e-8))
                dxy = got["ankle"][:2] - got["toe"][:2]
                n = np.linalg.norm(dxy)
                if n > 1e-9:
                    got["ankle"][:2] = got["toe"][:2] + dxy / n * flat
            for ph in group:
                plants[id(ph)] = got[ph.joint]
    out = [ContactPhase(ph.leg, ph.joint, ph.start, ph.end, plants[id(ph)].copy()) for ph in phases]
    return out, lift


def _smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return 3 * u ** 2 - 2 * u ** 3


def _fade(values, known, blend):
    """Fill the unknown frames of an offset curve `values` (F, D): each known run's end value
    fades to zero over `blend` frames (over half the gap when the gap is shorter than 2 blend)."""
    return _blend_targets(values, known, np.zeros_like(values), blend) if known.any() else np.zeros_like(values)


def _blend_targets(targets, known, current, blend):
    """Targets (F, D) on the known frames; elsewhere the curve `current` pulled toward the
    nearest known targets with weight 1 - smoothstep(distance / blend). Blending toward the
    (constant) plant rather than fading a constant offset makes the join C1: the foot leaves
    its plant with zero velocity and meets its own motion with its own velocity."""
    f = len(targets)
    out = np.where(known[:, None], targets, current)
    runs = _runs(known)
    if not runs:
        return out
    t = np.arange(f)
    for i, (s0, e0) in enumerate(runs):
        prev_e = runs[i - 1][1] if i > 0 else None
        next_s = runs[i + 1][0] if i + 1 < len(runs) else None
        # after the run
        reach_after = blend if next_s is None else min(blend, (next_s - e0) / 2.0)
        reach_before = blend if prev_e is None else min(blend, (s0 - prev_e) / 2.0)
        after = (t > e0) & (t < e0 + reach_after + 1) & ~known
        before = (t < s0) & (t > s0 - reach_before - 1) & ~known
        if after.any():
            w = 1 - _smoothstep((t[after] - e0) / max(reach_after, 1e-9))
            out[after] += w[:, None] * (targets[e0] - current[after])
        if before.any():
            w = 1 - _smoothstep((s0 - t[before]) / max(reach_before, 1e-9))
            out[before] += w[:, None] * (targets[s0] - current[before])
    return out


def _dilate_smooth(x, radius):
    """A smooth curve >= x: a running max over 2*radius+1 frames, then a Gaussian whose
    support (2 sigma) lies inside that window."""
    if radius <= 0:
        return x.copy()
    f = len(x)
    padded = np.concatenate([np.full(radius, x[0]), x, np.full(radius, x[-1])])
    mx = np.max(np.stack([padded[i:i + f] for i in range(2 * radius + 1)]), axis=0)
    sigma = radius / 2.0
    t = np.arange(-radius, radius + 1)
    kernel = np.exp(-0.5 * (t / sigma) ** 2)
    kernel /= kernel.sum()
    padded = np.concatenate([np.full(radius, mx[0]), mx, np.full(radius, mx[-1])])
    return np.convolve(padded, kernel, mode="valid")


def leg_lengths(skeleton, leg):
    return float(np.linalg.norm(skeleton.offsets[leg.shin])), float(np.linalg.norm(skeleton.offsets[leg.foot]))


def _knee_axes(world_rot, world_pos, leg):
    """Unit bend axis (F, 3) of the knee: the mean bend axis (knee - hip) x (ankle - knee) over
    the clearly bent frames, fixed in the thigh's frame, so a nearly straight leg never flips
    its knee."""
    hip, knee, ankle = world_pos[:, leg.thigh], world_pos[:, leg.shin], world_pos[:, leg.foot]
    a1 = knee - hip
    a2 = ankle - knee
    n = np.cross(a1, a2) / (np.linalg.norm(a1, axis=1) * np.linalg.norm(a2, axis=1))[:, None]
    bent = np.linalg.norm(n, axis=1) > np.sin(np.radians(10))
    thigh = world_rot[:, leg.thigh]
    if bent.any():
        local = quat.rotate(quat.conj(thigh[bent]), n[bent] / np.linalg.norm(n[bent], axis=1, keepdims=True))
        axis = local.mean(axis=0)
    else:
        axis = np.array([1.0, 0.0, 0.0])
    axis = axis / np.linalg.norm(axis)
    return quat.rotate(thigh, np.broadcast_to(axis, (len(thigh), 3)))


def two_bone_ik(skeleton, world_rot, world_pos, leg, target, foot_world=None):
    """Analytic IK of one leg toward ankle `target` (F, 3): the knee turns about its bend axis
    by the angle that makes the hip-ankle distance right (solved exactly on the ankle's circle),
    then the thigh swings the ankle onto the target. Returns new world rotations of thigh,
    shin, foot (F, 4 each) and the ankle reached (F, 3)."""
    l1, l2 = leg_lengths(skeleton, leg)
    hip = world_pos[:, leg.thigh]
    knee = world_pos[:, leg.shin]
    ankle = world_pos[:, leg.foot]
    n = _knee_axes(world_rot, world_pos, leg)
    d = np.linalg.norm(target - hip, axis=1)
    h = hip - knee
    w = ankle - knee
    w_par = np.sum(w * n, axis=1, keepdims=True) * n
    w_perp = w - w_par
    nxw = np.cross(n, w_perp)
    c0 = np.sum(h * w_par, axis=1)
    cx = np.sum(h * w_perp, axis=1)
    cy = np.sum(h * nxw, axis=1)
    rho = np.hypot(cx, cy)
    phi0 = np.arctan2(cy, cx)
    # |h - R(phi) w|^2 = |h|^2 + |w|^2 - 2 (c0 + rho cos(phi - phi0)) = d^2
    c = (np.sum(h * h, axis=1) + np.sum(w * w, axis=1) - d ** 2 - 2 * c0) / (2 * np.maximum(rho, 1e-12))
    c = np.clip(c, -1.0, 1.0)
    delta = np.arccos(c)
    cand = np.stack([phi0 + delta, phi0 - delta], axis=1)
    cand = np.angle(np.exp(1j * cand))
    phi = cand[np.arange(len(cand)), np.argmin(np.abs(cand), axis=1)]
    r_bend = quat.from_axis_angle(n, phi)
    ankle_bent = knee + quat.rotate(r_bend, w)
    swing = quat.between(ankle_bent - hip, target - hip)
    thigh = quat.mul(swing, world_rot[:, leg.thigh])
    shin = quat.mul(swing, quat.mul(r_bend, world_rot[:, leg.shin]))
    foot = quat.mul(swing, quat.mul(r_bend, world_rot[:, leg.foot])) if foot_world is None else foot_world
    reached = hip + quat.rotate(swing, ankle_bent - hip)
    return thigh, shin, foot, reached


def _straightness(world_pos, skeleton, leg):
    l1, l2 = leg_lengths(skeleton, leg)
    return np.linalg.norm(world_pos[:, leg.foot] - world_pos[:, leg.thigh], axis=1) / (l1 + l2)


def fix_foot_contact(motion, phases=None, floor_height=None, tracked_floor=None, blend=None,
                     max_stretch=0.98, legs=None, detect=None, fade_mode="offset"):
    """The motion with its planted feet held on the floor. Returns (new Motion, planted phases).
    phases: ContactPhase list (e.g. from scene constraints) or None to detect them (keyword
    arguments for detect_contacts in `detect`). blend: frames over which corrections fade
    (default a quarter of a second). max_stretch: the longest hip-ankle distance allowed, as a
    fraction of the leg's length, before the hips are lowered. fade_mode: "offset" or "plant"
    (see the module's note 3)."""
    legs = legs or find_legs(motion.skeleton)
    skel = motion.skeleton
    fps = motion.fps
    blend = int(round(fps / 4)) if blend is None else int(blend)
    blend = max(blend, 1)
    if phases is None:
        phases = detect_contacts(motion, legs, **(detect or {}))
    f = motion.n_frames
    for ph in phases:
        if not (0 <= ph.start <= ph.end < f):
            raise ValueError(f"contact phase {ph.start}..{ph.end} outside the motion (0..{f - 1})")
    planted, lift = plant(motion, phases, legs, floor_height, tracked_floor)

    m = motion.copy()
    m.root_translation[:, 2] += lift
    world_rot, world_pos = m.fk()

    # per leg: ankle offset to its target and foot rotation, on the constrained frames
    ankle_off = []
    foot_turn = []
    for li, leg in enumerate(legs):
        f_rot = world_rot[:, leg.foot]
        ankle = world_pos[:, leg.foot]
        target = np.full((f, 3), np.nan)
        toe_target = np.full((f, 3), np.nan)
        for ph in planted:
            if ph.leg != li:
                continue
            if ph.joint == "ankle":
                target[ph.frames] = ph.position
            else:
                toe_target[ph.frames] = ph.position
        has_a = ~np.isnan(target[:, 0])
        has_t = ~np.isnan(toe_target[:, 0])
        turn = np.zeros((f, 3))
        if leg.toe >= 0:
            toe_off = skel.offsets[leg.toe]
            both = has_a & has_t
            if both.any():
                # foot flat: turn the foot about the ankle so the toe points at its plant
                cur = quat.rotate(f_rot[both], toe_off)
                turn[both] = quat.log(quat.between(cur, toe_target[both] - target[both]))
            # the turn fades in before (heel strike) and out after (toe roll): continuous
            turn = _fade(turn, both, blend) if both.any() else turn
            only_t = has_t & ~has_a
            turned = quat.mul(quat.exp(turn[only_t]), f_rot[only_t])
            target[only_t] = toe_target[only_t] - quat.rotate(turned, toe_off)
        known = has_a | has_t
        off = np.where(known[:, None], target - ankle, 0.0)
        if fade_mode == "plant":
            target[~known] = 0.0
            ankle_off.append(_blend_targets(target, known, ankle, blend) - ankle)
        else:
            ankle_off.append(_fade(off, known, blend))
        foot_turn.append(turn)

    # lower the hips where a leg would over-stretch
    drop = np.zeros(f)
    for li, leg in enumerate(legs):
        l1, l2 = leg_lengths(skel, leg)
        limit = np.maximum(max_stretch, np.minimum(_straightness(world_pos, skel, leg), 0.9999)) * (l1 + l2)
        v = world_pos[:, leg.foot] + ankle_off[li] - world_pos[:, leg.thigh]
        vz = v[:, 2]
        n2 = np.sum(v * v, axis=1)
        disc = vz ** 2 - (n2 - limit ** 2)
        need = np.where(n2 > limit ** 2, -vz - np.sqrt(np.maximum(disc, 0.0)), 0.0)
        need = np.where(disc < 0, -vz, need)  # out of reach sideways: as low as it helps
        drop = np.maximum(drop, np.maximum(need, 0.0))
    drop = _dilate_smooth(drop, blend * 2) if drop.any() else drop
    targets = [world_pos[:, leg.foot] + ankle_off[li] for li, leg in enumerate(legs)]
    m.root_translation[:, 2] -= drop
    world_rot, world_pos = m.fk()

    new_world = world_rot.copy()
    reached = {}
    for li, leg in enumerate(legs):
        target = targets[li]
        foot = quat.mul(quat.exp(foot_turn[li]), world_rot[:, leg.foot])
        thigh, shin, foot, got = two_bone_ik(skel, world_rot, world_pos, leg, target, foot_world=foot)
        new_world[:, leg.thigh] = thigh
        new_world[:, leg.shin] = shin
        new_world[:, leg.foot] = foot
        reached[leg.side] = float(np.max(np.linalg.norm(got - target, axis=1)))
    # every segment below the feet keeps its local rotation; re-derive the leg locals
    local = local_from_world(skel, new_world)
    rot = m.rotations.copy()
    for leg in legs:
        for k in (leg.thigh, leg.shin, leg.foot):
            rot[:, k] = local[:, k]
    out = m.copy(rotations=rot)
    out.meta["foot_contact"] = {"phases": len(planted), "floor_lift": lift, "max_hip_drop": float(drop.max()),
                                "ik_residual": reached}
    return out, planted


def measures(motion, phases, legs=None):
    """Foot slide per contact phase (horizontal path length of the planted joint, metres), leg
    straightness (hip-ankle / leg length), joint acceleration (m/s^2, max over joints), and
    the acceleration near phase boundaries."""
    legs = legs or find_legs(motion.skeleton)
    _, pos = motion.fk()
    slides = []
    for ph in phases:
        k = _joint(legs[ph.leg], ph.joint)
        p = pos[ph.start:ph.end + 1, k, :2]
        slides.append(float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0)
    straight = max(float(_straightness(pos, motion.skeleton, leg).max()) for leg in legs)
    acc = np.linalg.norm(pos[2:] - 2 * pos[1:-1] + pos[:-2], axis=-1).max(axis=1) * motion.fps ** 2
    near = set()
    for ph in phases:
        for b in (ph.start, ph.end):
            near.update(range(max(0, b - 4), min(len(acc), b + 3)))
    boundary = float(acc[sorted(near)].max()) if near else 0.0
    return {
        "slide_mean": float(np.mean(slides)) if slides else 0.0,
        "slide_max": float(np.max(slides)) if slides else 0.0,
        "slides": slides,
        "max_straightness": straight,
        "max_accel": float(acc.max()),
        "p99_accel": float(np.percentile(acc, 99)),
        "boundary_accel": boundary,
    }


def inject_sliding(motion, speed_gain=1.15, wobble=0.03, period_s=1.3):
    """A copy whose root travels `speed_gain` times as far as the legs step (plus a sideways
    wobble of `wobble` metres): the feet slide during their contacts. For tests/benchmarks."""
    out = motion.copy()
    r = out.root_translation
    start = r[0, :2].copy()
    r[:, :2] = start + (r[:, :2] - start) * speed_gain
    t = np.arange(motion.n_frames) / motion.fps
    r[:, 0] += wobble * np.sin(2 * np.pi * t / period_s)
    return out
