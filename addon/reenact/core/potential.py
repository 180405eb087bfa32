"""Potential fields (seed §5.3: "functions such as Coulomb's law fused with the tracked motion").

A character's root path over a frame range is bent by Coulomb forces from the other characters
and the props,

    F_i = sum_j k q_i q_j (x_i - x_j) / |x_i - x_j|^3        (= k q_i q_j r_hat / r^2)

repulsive (q_i q_j > 0) to avoid, attractive (q_i q_j < 0, a target character) to chase.
Avoiding, the character keeps its tracked path and is pushed off it: the offset follows the
force as a critically damped spring, so the path bends smoothly round the others and comes
back, reaching the tracked goal. Chasing, it walks at its tracked speed, its heading turning
(at a bounded rate, as a walker does) toward the target's pull. Where two bodies would still
overlap the step slides along the other's circle, so no interpenetration can happen even with
a weak field.

The bent path is then fused with the tracked motion (`apply_path`): the gait is retimed to the
new path length (its clock slows where the bent path is longer, so the walking speed and the
stride stay those of the tracked walk), the lateral sway of the walk is kept and turned with
the path, and the body turns to face the new heading (root rotation about Z).
"""
from dataclasses import dataclass, field

import numpy as np

from . import quat
from .motion import gaussian_lowpass


@dataclass
class Agent:
    """One character in the plane (XY, metres).

    path: (F, 2) its tracked root positions per frame over the range (for a character that is
    not modified, simply where it is at each frame). mode: "fixed" (moves along `path`, not
    bent), "avoid" (bent, returns to its path and reaches its end), "chase" (bent toward agent
    `target`)."""
    path: np.ndarray
    mode: str = "fixed"
    charge: float = 1.0
    radius: float = 0.3
    target: int = -1
    name: str = ""

    def __post_init__(self):
        self.path = np.asarray(self.path, dtype=float)[:, :2]
        if self.mode not in ("fixed", "avoid", "chase"):
            raise ValueError(f"agent {self.name!r}: mode must be fixed, avoid or chase, not {self.mode!r}")
        if len(self.path) < 2:
            raise ValueError(f"agent {self.name!r}: its path needs at least two frames")


@dataclass
class Prop:
    """A static obstacle (or attractor) in the plane."""
    position: np.ndarray
    radius: float = 0.5
    charge: float = 1.0
    name: str = ""


@dataclass
class BentPath:
    path: np.ndarray            # (T, 2) smooth root path after the field
    source_times: np.ndarray    # (T,) fractional source frame to play at each output frame
    reached: bool               # avoid: got to the end of its path; chase: caught the target
    min_clearance: float        # smallest (distance - radii) to anything, metres
    contact_frames: int         # frames where the no-overlap slide was needed
    stride_scale: float = 1.0   # new path length / tracked path length
    meta: dict = field(default_factory=dict)


class _Track:
    """A tracked path split into its smooth course and the walk's sway, with arc length."""

    def __init__(self, path, sigma):
        self.path = path
        self.smooth = gaussian_lowpass(path, sigma)
        self.sway = path - self.smooth
        step = np.linalg.norm(np.diff(self.smooth, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(step)])
        self.length = float(self.arc[-1])
        self.speed = np.concatenate([step[:1], 0.5 * (step[1:] + step[:-1]), step[-1:]])
        self.mean_speed = float(step.mean()) if len(step) else 0.0

    def time_at(self, arc):
        """Fractional frame where the smooth path has run `arc` metres."""
        arc = np.clip(arc, 0.0, self.length)
        # arc is non-decreasing; strictly increasing where the walker moves
        a = np.maximum.accumulate(self.arc + np.arange(len(self.arc)) * 1e-12)
        return np.interp(arc, a, np.arange(len(a), dtype=float))

    def point_at(self, arc):
        t = self.time_at(arc)
        i0 = np.clip(np.floor(t).astype(int), 0, len(self.smooth) - 1)
        i1 = np.minimum(i0 + 1, len(self.smooth) - 1)
        w = np.asarray(t - i0)[..., None]
        return self.smooth[i0] * (1 - w) + self.smooth[i1] * w

    def speed_at(self, arc):
        return float(np.interp(self.time_at(arc), np.arange(len(self.speed)), self.speed))


def _lerp_rows(a, t):
    """Row t (fractional) of a, linearly interpolated."""
    i0 = int(np.clip(np.floor(t), 0, len(a) - 1))
    i1 = min(i0 + 1, len(a) - 1)
    w = t - i0
    return a[i0] * (1 - w) + a[i1] * w


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else np.zeros_like(v)


def _rotate2(v, a):
    c, s = np.cos(a), np.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def bend_paths(agents, props=(), k=1.0, fps=30.0, max_turn_rate=np.radians(120.0),
               dodge=0.5, path_sigma=None, max_frames=None, spring_period=1.0, push_reach=2.5):
    """Run the field over all agents together (each sees the others where they are now).
    k: Coulomb constant (metres^2: with q = 1 the push equals the pull of the path at
    sqrt(k) metres). An avoiding agent keeps its tracked path and timing and is pushed off it:
    its offset from the path follows the force like a critically damped spring (period
    `spring_period` seconds; a unit push holds it 1 m off), so with nothing near it walks
    exactly its own path and it always comes back to it, reaching its goal. A chasing agent
    steers (at most max_turn_rate radians per second) toward the target. dodge: how much a
    head-on push is turned to the walker's right (breaks the symmetry of a head-on meeting).
    push_reach: metres beyond which a push fades out (smoothly, over the last half), so a
    character standing far off does not hold a walker off its goal; over the last second of
    its path the offset fades to zero (the goal is met exactly).
    Returns a BentPath for every agent (fixed ones keep their path)."""
    agents = list(agents)
    props = list(props)
    for i, a in enumerate(agents):
        if a.mode == "chase" and not 0 <= a.target < len(agents) or a.target == i and a.mode == "chase":
            raise ValueError(f"agent {a.name or i!r}: chase needs another agent as target, got {a.target}")
    sigma = path_sigma if path_sigma is not None else 0.5 * fps  # about one step
    tracks = [_Track(a.path, sigma) for a in agents]
    n_max = max_frames or int(3 * max(len(a.path) for a in agents))
    turn_step = max_turn_rate / fps

    pos = [t.smooth[0].copy() for t in tracks]
    head = []
    for t in tracks:
        d = t.smooth[min(len(t.smooth) - 1, max(1, int(fps // 2)))] - t.smooth[0]
        head.append(np.arctan2(d[1], d[0]) if np.linalg.norm(d) > 1e-6 else 0.0)
    progress = [0.0] * len(agents)
    done = [a.mode == "fixed" for a in agents]
    caught = [False] * len(agents)
    out = [[p.copy()] for p in pos]
    travelled = [[0.0] for _ in agents]
    history = [[0.0] for _ in agents]  # progress along the own path, per output frame
    clearance = [np.inf] * len(agents)
    contacts = [0] * len(agents)
    # avoiding agents: source clock, offset from the tracked path and its velocity (per frame)
    clock = [0.0] * len(agents)
    offset = [np.zeros(2) for _ in agents]
    offset_v = [np.zeros(2) for _ in agents]
    omega = 2 * np.pi / (spring_period * fps)
    clocks = [[0.0] for _ in agents]

    def where(j, frame):
        """Position of agent j at output frame `frame` (fixed agents follow their track)."""
        if agents[j].mode == "fixed":
            return tracks[j].path[min(frame, len(tracks[j].path) - 1)]
        return pos[j]

    for frame in range(1, n_max):
        if all(done):
            break
        new_pos = list(pos)
        active = [not d for d in done]
        for i, a in enumerate(agents):
            if not active[i]:
                continue
            tr = tracks[i]
            x = pos[i]
            if a.mode == "avoid":
                n_src = len(tr.smooth)
                base = _lerp_rows(tr.smooth, clock[i])
                tangent = _lerp_rows(tr.smooth, min(clock[i] + 1, n_src - 1)) - base
                fwd = _unit(tangent + offset_v[i]) if np.linalg.norm(tangent + offset_v[i]) > 1e-9 else \
                    np.array([np.cos(head[i]), np.sin(head[i])])
                force = np.zeros(2)
                near = [(where(j, frame - 1), agents[j].charge, j) for j in range(len(agents)) if j != i]
                near += [(np.asarray(p.position, float)[:2], p.charge, None) for p in props]
                for y, q, j in near:
                    d = x - y
                    dist = max(np.linalg.norm(d), 1e-3)
                    if dist >= push_reach:
                        continue
                    u = min(1.0, (push_reach - dist) / (0.5 * push_reach))
                    f = k * a.charge * q * d / dist ** 3 * (3 * u ** 2 - 2 * u ** 3)
                    if a.charge * q > 0:
                        frontal = max(0.0, -float(np.dot(_unit(d), fwd)))
                        f = f + dodge * frontal * np.linalg.norm(f) * np.array([fwd[1], -fwd[0]])
                    force += f
                # critically damped spring toward the path, driven by the push (1 m per unit)
                acc = omega ** 2 * (force - offset[i]) - 2 * omega * offset_v[i]
                offset_v[i] = offset_v[i] + acc
                offset[i] = offset[i] + offset_v[i]
                # retime: the gait advances by the tracked speed over the new path's speed
                v_track = np.linalg.norm(tangent)
                v_new = np.linalg.norm(tangent + offset_v[i])
                rate = float(np.clip(v_track / v_new, 0.5, 1.0)) if v_new > 1e-9 else 1.0
                clock[i] = min(clock[i] + rate, n_src - 1.0)
                # the last second of the path brings the walker back onto it, at its goal
                u = np.clip((n_src - 1.0 - clock[i]) / fps, 0.0, 1.0)
                offset[i] = offset[i] * (3 * u ** 2 - 2 * u ** 3) if u < 1.0 else offset[i]
                nx = _lerp_rows(tr.smooth, clock[i]) + offset[i]
                for y, r, j in [(where(j, frame), agents[j].radius, j) for j in range(len(agents))
                                if j != i and agents[j].mode == "fixed"] + \
                               [(np.asarray(p.position, float)[:2], p.radius, None) for p in props]:
                    reach = a.radius + r
                    d = nx - y
                    dist = np.linalg.norm(d)
                    if dist < reach:
                        nx = y + (d / dist if dist > 1e-9 else np.array([1.0, 0.0])) * reach
                        offset[i] = nx - _lerp_rows(tr.smooth, clock[i])
                        contacts[i] += 1
                moved = float(np.linalg.norm(nx - x))
                head[i] = float(np.arctan2(*(nx - x)[::-1])) if moved > 1e-9 else head[i]
                new_pos[i] = nx
                travelled[i].append(travelled[i][-1] + moved)
                history[i].append(progress[i])
                clocks[i].append(clock[i])
                if clock[i] >= n_src - 1.0:
                    done[i] = True
                continue
            speed = tr.speed_at(progress[i])  # the tracked walk's speed at this point of its path
            # chase: the wish is the target's pull itself (the Coulomb attraction below)
            force = np.zeros(2)
            sources = [(where(j, frame - 1), agents[j].charge, agents[j].radius, j)
                       for j in range(len(agents)) if j != i]
            sources += [(np.asarray(p.position, float)[:2], p.charge, p.radius, None) for p in props]
            fwd = np.array([np.cos(head[i]), np.sin(head[i])])
            for y, q, r, j in sources:
                d = x - y
                dist = max(np.linalg.norm(d), 1e-3)
                qq = a.charge * q
                if a.mode == "chase" and j == a.target:
                    qq = -abs(qq)  # the target attracts
                f = k * qq * d / dist ** 3
                if qq > 0:
                    # a push from ahead is turned partly to the walker's right
                    frontal = max(0.0, -float(np.dot(_unit(d), fwd)))
                    right = np.array([fwd[1], -fwd[0]])
                    f = f + dodge * frontal * np.linalg.norm(f) * right
                force += f
            if np.linalg.norm(force) > 1e-9:
                desired = np.arctan2(force[1], force[0])
                turn = np.angle(np.exp(1j * (desired - head[i])))
                head[i] += float(np.clip(turn, -turn_step, turn_step))
            fwd = np.array([np.cos(head[i]), np.sin(head[i])])
            nx = x + speed * fwd
            # no interpenetration: slide along what we would enter (fixed ones where they are
            # now; moving ones are separated after everybody has stepped)
            now = [(where(j, frame), agents[j].radius, j) for j in range(len(agents))
                   if j != i and agents[j].mode == "fixed"]
            now += [(np.asarray(p.position, float)[:2], p.radius, None) for p in props]
            for y, r, j in now:
                reach = a.radius + r
                d = nx - y
                dist = np.linalg.norm(d)
                if dist < reach:
                    nx = y + (d / dist if dist > 1e-9 else np.array([1.0, 0.0])) * reach
                    contacts[i] += 1
                    if a.mode == "chase" and j == a.target:
                        caught[i] = True
            moved = float(np.linalg.norm(nx - x))
            progress[i] += moved
            new_pos[i] = nx
            travelled[i].append(travelled[i][-1] + moved)
            history[i].append(progress[i])
            if a.mode == "chase" and progress[i] >= tr.length:
                done[i] = True
        pos = new_pos
        moving = [i for i, a in enumerate(agents) if a.mode != "fixed"]
        for ii, i in enumerate(moving):
            for j in moving[ii + 1:]:
                d = pos[i] - pos[j]
                dist = np.linalg.norm(d)
                reach = agents[i].radius + agents[j].radius
                if dist < reach:
                    u = d / dist if dist > 1e-9 else np.array([1.0, 0.0])
                    push = 0.5 * (reach - dist) * u
                    pos[i] = pos[i] + push
                    pos[j] = pos[j] - push
                    offset[i] = offset[i] + push  # (used by avoiding agents only)
                    offset[j] = offset[j] - push
                    contacts[i] += 1
                    contacts[j] += 1
                    for a_, b_ in ((i, j), (j, i)):
                        if agents[a_].mode == "chase" and agents[a_].target == b_:
                            caught[a_] = True
        for i in range(len(agents)):
            if active[i]:
                out[i].append(pos[i].copy())
        # clearance to everything, at this frame
        for i, a in enumerate(agents):
            if a.mode == "fixed":
                continue
            for j in range(len(agents)):
                if j != i:
                    c = np.linalg.norm(where(i, frame) - where(j, frame)) - a.radius - agents[j].radius
                    clearance[i] = min(clearance[i], c)
            for p in props:
                c = np.linalg.norm(where(i, frame) - np.asarray(p.position, float)[:2]) - a.radius - p.radius
                clearance[i] = min(clearance[i], c)

    results = []
    for i, a in enumerate(agents):
        tr = tracks[i]
        if a.mode == "fixed":
            results.append(BentPath(tr.smooth.copy(), np.arange(len(tr.path), dtype=float), True,
                                    float("inf"), 0))
            continue
        path = np.array(out[i])
        arc = np.array(travelled[i][:len(path)])
        new_length = float(arc[-1])
        if a.mode == "avoid":
            scale = new_length / tr.length if tr.length > 1e-9 else 1.0
            src = np.array(clocks[i][:len(path)])
            reached = bool(np.linalg.norm(path[-1] - tr.smooth[-1]) < 0.05)
        else:
            scale = 1.0
            src = tr.time_at(arc)  # gait follows the distance walked; stands while blocked
            reached = caught[i]
        results.append(BentPath(path, src, reached, float(clearance[i]), contacts[i], scale,
                                meta={"progress": np.array(history[i][:len(path)])}))
    return results


def apply_path(motion, bent, path_sigma=None, heading_sigma=None):
    """Fuse a bent path with the tracked `motion` (whose root XY made the agent's path): the
    gait is played at `bent.source_times`, the root follows `bent.path` plus the walk's own
    sway (turned with the path), and the body turns to the new heading about Z."""
    fps = motion.fps
    sigma = path_sigma if path_sigma is not None else 0.5 * fps
    hs = heading_sigma if heading_sigma is not None else 0.25 * fps
    tr = _Track(motion.root_translation[:, :2], sigma)
    base = motion.sample(bent.source_times)
    src = np.clip(bent.source_times, 0, motion.n_frames - 1)

    def direction(path):
        d = np.gradient(gaussian_lowpass(path, hs), axis=0)
        ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        moving = np.linalg.norm(d, axis=1) > 1e-4
        if not moving.any():
            return np.zeros(len(path))
        idx = np.arange(len(path))
        return np.interp(idx, idx[moving], ang[moving])

    old_dir = np.interp(src, np.arange(motion.n_frames), direction(tr.smooth))
    new_dir = direction(bent.path)
    delta = new_dir - old_dir
    # the same turn at the first frame would be a jump: only turns relative to the start count
    # when the tracked and the bent path start alike (they do: the field starts from the track)
    sway = np.stack([np.interp(src, np.arange(motion.n_frames), tr.sway[:, c]) for c in range(2)], axis=1)
    c, s = np.cos(delta), np.sin(delta)
    sway = np.stack([c * sway[:, 0] - s * sway[:, 1], s * sway[:, 0] + c * sway[:, 1]], axis=1)
    root = base.root_translation.copy()
    root[:, :2] = bent.path + sway
    skel = motion.skeleton
    world = quat.mul(quat.about_z(delta), base.world_root_rotation())
    rot = base.rotations.copy()
    rot[:, 0] = quat.mul(quat.conj(skel.rest_rotations[0])[None], world)
    out = base.copy(root_translation=root, rotations=rot)
    out.meta["potential_field"] = {"stride_scale": bent.stride_scale, "reached": bent.reached,
                                   "min_clearance": bent.min_clearance}
    return out


def root_path(motion):
    return motion.root_translation[:, :2].copy()
