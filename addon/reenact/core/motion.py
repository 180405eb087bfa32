"""A motion as arrays, for the modifications of seed §5.3 (warping, potential fields, foot contact).

Conventions are the robot model's (native/include/reenact/body.hpp): Z up, metres, per-segment
rotation relative to the rest frame (== pose bone rotation_quaternion), root translation = world
position of the root joint. Forward kinematics:

    world_from_root(t)  = T(root_translation[t]) * R(rest_rotations[0]) * R(rotations[t, 0])
    world_from_k(t)     = world_from_parent(t) * T(offsets[k]) * R(rest_rotations[k]) * R(rotations[t, k])

which is Blender's pose bone chain (parent_from_segment rest = parent.matrix_local^-1 @
bone.matrix_local) and also a BVH skeleton's (rest rotations identity, offsets = OFFSET).
"""
from dataclasses import dataclass, field, replace
import re

import numpy as np

from . import bvh as bvh_mod, quat, skeleton_map


@dataclass
class Skeleton:
    names: list
    parents: np.ndarray          # (n,) int, -1 for the root; parent index < own index
    offsets: np.ndarray          # (n, 3) rest translation of each joint in its parent's frame
    rest_rotations: np.ndarray = None  # (n, 4) wxyz parent_from_segment rest rotation

    def __post_init__(self):
        self.names = list(self.names)
        self.parents = np.asarray(self.parents, dtype=int)
        self.offsets = np.asarray(self.offsets, dtype=float).reshape(-1, 3)
        n = len(self.names)
        if self.rest_rotations is None:
            self.rest_rotations = quat.identity((n,))
        self.rest_rotations = quat.normalize(np.asarray(self.rest_rotations, dtype=float).reshape(-1, 4))
        if self.parents.shape != (n,) or self.offsets.shape != (n, 3) or self.rest_rotations.shape != (n, 4):
            raise ValueError(f"skeleton of {n} segments: parents {self.parents.shape}, offsets "
                             f"{self.offsets.shape}, rest_rotations {self.rest_rotations.shape} do not match")
        for k, p in enumerate(self.parents):
            if p >= k:
                raise ValueError(f"segment {self.names[k]!r}: parent index {p} must come before it")

    def __len__(self):
        return len(self.names)

    def index(self, name):
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"no segment named {name!r} (have {', '.join(self.names)})") from None

    def children(self, k):
        return [i for i, p in enumerate(self.parents) if p == k]


@dataclass
class Motion:
    skeleton: Skeleton
    root_translation: np.ndarray  # (F, 3)
    rotations: np.ndarray         # (F, n, 4) wxyz relative to rest
    fps: float = 30.0
    frame_start: int = 0
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.root_translation = np.asarray(self.root_translation, dtype=float).reshape(-1, 3)
        self.rotations = quat.make_continuous(
            quat.normalize(np.asarray(self.rotations, dtype=float)), axis=0)
        f, n = self.rotations.shape[:2]
        if self.root_translation.shape[0] != f:
            raise ValueError(f"motion has {f} frames of rotations but {self.root_translation.shape[0]} "
                             "of root translation")
        if n != len(self.skeleton):
            raise ValueError(f"motion has {n} segments, skeleton {len(self.skeleton)}")

    @property
    def n_frames(self):
        return self.rotations.shape[0]

    def copy(self, **changes):
        m = replace(self, root_translation=self.root_translation.copy(),
                    rotations=self.rotations.copy(), meta=dict(self.meta))
        for k, v in changes.items():
            setattr(m, k, v)
        m.__post_init__()
        return m

    def fk(self):
        """(world_rot (F, n, 4), world_pos (F, n, 3)) of every segment's joint."""
        return forward_kinematics(self.skeleton, self.rotations, self.root_translation)

    def sample(self, times):
        """Motion at fractional frame indices `times` (0 = first frame): slerp / lerp, clamped."""
        return sample(self, times)

    def world_root_rotation(self):
        return quat.mul(self.skeleton.rest_rotations[0], self.rotations[:, 0])


def forward_kinematics(skeleton, rotations, root_translation):
    rotations = np.asarray(rotations, dtype=float)
    root_translation = np.asarray(root_translation, dtype=float)
    f, n = rotations.shape[:2]
    world_rot = np.empty((f, n, 4))
    world_pos = np.empty((f, n, 3))
    local = quat.mul(skeleton.rest_rotations[None], rotations)
    for k in range(n):
        p = skeleton.parents[k]
        if p < 0:
            world_rot[:, k] = local[:, k]
            world_pos[:, k] = root_translation
        else:
            world_pos[:, k] = world_pos[:, p] + quat.rotate(world_rot[:, p], skeleton.offsets[k])
            world_rot[:, k] = quat.mul(world_rot[:, p], local[:, k])
    return world_rot, world_pos


def local_from_world(skeleton, world_rot):
    """Inverse of the rotation part of forward_kinematics: rotations relative to rest."""
    world_rot = np.asarray(world_rot, dtype=float)
    out = np.empty(world_rot.shape)
    for k in range(world_rot.shape[1]):
        p = skeleton.parents[k]
        parent = quat.identity(world_rot.shape[:1]) if p < 0 else world_rot[:, p]
        out[:, k] = quat.mul(quat.conj(quat.mul(parent, skeleton.rest_rotations[k])), world_rot[:, k])
    return quat.make_continuous(out, axis=0)


def sample(motion, times):
    times = np.clip(np.asarray(times, dtype=float), 0.0, motion.n_frames - 1)
    i0 = np.floor(times).astype(int)
    i1 = np.minimum(i0 + 1, motion.n_frames - 1)
    w = times - i0
    rot = quat.slerp(motion.rotations[i0], motion.rotations[i1], np.repeat(w[:, None], motion.rotations.shape[1], 1))
    root = motion.root_translation[i0] * (1 - w)[:, None] + motion.root_translation[i1] * w[:, None]
    return motion.copy(root_translation=root, rotations=rot)


def gaussian_lowpass(x, sigma, axis=0):
    """Gaussian smoothing along `axis` (frames), edges mirrored; sigma in frames (0: copy)."""
    x = np.asarray(x, dtype=float)
    if sigma <= 0:
        return x.copy()
    radius = int(np.ceil(3 * sigma))
    t = np.arange(-radius, radius + 1)
    kernel = np.exp(-0.5 * (t / sigma) ** 2)
    kernel /= kernel.sum()
    x = np.moveaxis(x, axis, 0)
    pad = min(radius, x.shape[0] - 1)
    # odd reflection keeps the trend at the ends (no pull toward a mirrored copy)
    head = 2 * x[:1] - x[1:pad + 1][::-1]
    tail = 2 * x[-1:] - x[-pad - 1:-1][::-1]
    padded = np.concatenate([head, x, tail], axis=0)
    if pad < radius:  # very short signals: extend with the end values
        padded = np.concatenate([np.repeat(padded[:1], radius - pad, 0), padded,
                                 np.repeat(padded[-1:], radius - pad, 0)], axis=0)
    out = np.zeros_like(x)
    for i, kv in enumerate(kernel):
        out += kv * padded[i:i + x.shape[0]]
    return np.moveaxis(out, 0, axis)


# ---------------------------------------------------------------------------------------------
# Legs, for foot contact and IK. Names from the native model, BVH (CMU, Bandai) and Blender rigs.

_LEG_PATTERNS = {
    "thigh": r"(thigh|upleg|upperleg|hip(?!s)|femur)",
    "shin": r"(shin|knee|lowerleg|(?<!up)leg$|calf|tibia)",
    "foot": r"(foot|ankle)",
    "toe": r"(toe|ball)",
}


def _side(name):
    n = name.lower()
    if re.search(r"(^|[^a-z])l($|[^a-z])|left|_l$|\.l$|^l_", n):
        return "left"
    if re.search(r"(^|[^a-z])r($|[^a-z])|right|_r$|\.r$|^r_", n):
        return "right"
    return None


@dataclass
class Leg:
    side: str
    thigh: int   # segment whose joint is the hip
    shin: int    # joint at the knee
    foot: int    # joint at the ankle
    toe: int = -1  # joint at the ball of the foot (-1 if the skeleton has none)


def find_legs(skeleton):
    """The two legs as chains hip -> knee -> ankle (-> toe), found by segment names and checked
    by parenthood. Raises ValueError naming what is missing."""
    legs = []
    for side in ("left", "right"):
        found = {}
        for part, pattern in _LEG_PATTERNS.items():
            for k, name in enumerate(skeleton.names):
                base = re.sub(r"(left|right|[._]?[lr]$|^[lr][._])", "", name.lower())
                if _side(name) == side and re.search(pattern, base) and part not in found:
                    if part == "shin" and re.search(_LEG_PATTERNS["thigh"], base):
                        continue
                    found[part] = k
        # chain: the foot's parent is the shin, the shin's parent the thigh
        if "foot" in found:
            shin = skeleton.parents[found["foot"]]
            thigh = skeleton.parents[shin] if shin >= 0 else -1
            if shin >= 0 and thigh >= 0:
                found["shin"], found["thigh"] = shin, thigh
        missing = [p for p in ("thigh", "shin", "foot") if p not in found]
        if missing:
            raise ValueError(f"no {side} {'/'.join(missing)} segment found among: {', '.join(skeleton.names)}")
        toe = found.get("toe", -1)
        if toe >= 0 and skeleton.parents[toe] != found["foot"]:
            kids = skeleton.children(found["foot"])
            toe = kids[0] if kids else -1
        legs.append(Leg(side, found["thigh"], found["shin"], found["foot"], toe))
    return legs


def rest_forward(skeleton, legs=None):
    """The direction the character faces at rest (XY, unit), from the hips: (left - right) x up."""
    try:
        legs = legs or find_legs(skeleton)
    except ValueError:
        return np.array([0.0, -1.0, 0.0])
    zero = quat.identity((1, len(skeleton)))
    _, pos = forward_kinematics(skeleton, zero, np.zeros((1, 3)))
    left = pos[0, legs[0].thigh]
    right = pos[0, legs[1].thigh]
    f = np.cross(left - right, [0.0, 0.0, 1.0])
    f[2] = 0.0
    n = np.linalg.norm(f)
    return f / n if n > 1e-9 else np.array([0.0, -1.0, 0.0])


def heading(motion, forward=None):
    """Per frame facing angle about Z (radians, continuous) of the root segment."""
    if forward is None:
        forward = rest_forward(motion.skeleton)
    # forward is a world direction at rest: turn it into the root segment's rest frame first
    f_root = quat.rotate(quat.conj(motion.skeleton.rest_rotations[0]), forward)
    h = quat.yaw(motion.world_root_rotation(), f_root)
    return np.unwrap(h)


def from_bvh(bvh_data, unit=None):
    """A Motion in the robot world (Z up, metres) from a core.bvh.Bvh: each BVH joint is a
    segment with identity rest rotation; joints with position channels keep their frame-0
    translation as their offset (only the root translates)."""
    scale = skeleton_map.detect_unit(bvh_data)[1] if unit is None else (
        bvh_mod.UNITS[unit] if isinstance(unit, str) else float(unit))
    c = bvh_mod.Z_UP_FROM_BVH
    rl = np.einsum("ij,nkjl,ml->nkim", c, bvh_data.local_rotations(), c)
    tl = np.einsum("ij,nkj->nki", c, bvh_data.local_translations()) * scale
    parents = np.array([j.parent for j in bvh_data.joints])
    # The segment that carries the travel becomes the root (Bandai files move 'Hips' under a
    # static 'joint_Root'); joints above it are folded into it and dropped.
    root = 0
    while True:
        kids = [k for k in range(len(parents)) if parents[k] == root]
        moving = np.ptp(tl[:, root], axis=0).max() > 1e-3
        if moving or len(kids) != 1:
            break
        root = kids[0]
    keep = [k for k in range(len(parents)) if k == root or _is_descendant(parents, k, root)]
    world_r = np.tile(np.eye(3), (tl.shape[0], 1, 1))
    world_t = np.zeros((tl.shape[0], 3))
    chain = []
    k = root
    while k >= 0:
        chain.append(k)
        k = parents[k]
    for k in reversed(chain):
        world_t = world_t + np.einsum("nij,nj->ni", world_r, tl[:, k])
        world_r = world_r @ rl[:, k]
    rl = rl.copy()
    rl[:, root] = world_r
    new_index = {k: i for i, k in enumerate(keep)}
    new_parents = [-1 if k == root else new_index[parents[k]] for k in keep]
    offsets = tl[0, keep]
    offsets[0] = 0.0
    rot = quat.from_matrix(rl[:, keep])
    skel = Skeleton([bvh_data.names[k] for k in keep], new_parents, offsets)
    return Motion(skel, world_t, rot, fps=bvh_data.fps, frame_start=0,
                  meta={"source": getattr(bvh_data, "path", ""), "metres_per_unit": scale})


def _is_descendant(parents, k, ancestor):
    while k >= 0:
        k = parents[k]
        if k == ancestor:
            return True
    return False


def rotation_detail(q, sigma):
    """High-frequency part of a rotation curve (F, ..., 4): log(trend^-1 q) with the trend the
    Gaussian-smoothed (renormalised) quaternion curve; rotation vectors (F, ..., 3)."""
    q = quat.make_continuous(q, axis=0)
    trend = quat.normalize(gaussian_lowpass(q, sigma, axis=0))
    return quat.log(quat.mul(quat.conj(trend), q))


def translation_detail(x, sigma):
    """x minus its Gaussian low-pass (frames on axis 0)."""
    return np.asarray(x, dtype=float) - gaussian_lowpass(x, sigma, axis=0)


def skeleton_from_model(model):
    """The Skeleton of a native robot Model (reenact._native): same segments, parents and
    parent_from_segment rest transforms, so forward_kinematics matches the native one."""
    names = list(model.segment_names)
    parents = list(model.parents)
    offsets, rests = [], []
    for k, p in enumerate(parents):
        t = np.asarray(model.parent_from_segment_rest(k) if p >= 0 else model.world_from_segment_rest(k), float)
        offsets.append(t[:3, 3] if p >= 0 else np.zeros(3))
        rests.append(quat.from_matrix(t[:3, :3]))
    return Skeleton(names, parents, np.array(offsets), np.array(rests))


def rebase(motion, skeleton):
    """The same movement on `skeleton`: the same joints (names, parents, rest joint positions)
    with other rest orientations (e.g. Blender bones pointing at their child instead of a BVH's
    identity frames). World joint positions are unchanged."""
    old = motion.skeleton
    if list(skeleton.names) != list(old.names) or list(skeleton.parents) != list(old.parents):
        raise ValueError("rebase needs the same segments in the same order")
    n = len(old)
    ident = quat.identity((1, n))
    old_rest, old_pos = forward_kinematics(old, ident, np.zeros((1, 3)))
    new_rest, new_pos = forward_kinematics(skeleton, ident, np.zeros((1, 3)))
    if np.abs((old_pos - old_pos[:, :1]) - (new_pos - new_pos[:, :1])).max() > 1e-6:
        raise ValueError("rebase needs the same rest joint positions")
    # world_new = world_old * C with C = old_rest^-1 new_rest (constant per segment)
    c = quat.mul(quat.conj(old_rest[0]), new_rest[0])
    world_old, _ = motion.fk()
    world_new = quat.mul(world_old, c[None])
    rot = local_from_world(skeleton, world_new)
    return motion.copy(skeleton=skeleton, rotations=rot)
