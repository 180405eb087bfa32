"""Unit quaternions as numpy arrays, **w x y z** order (Blender's and Eigen's coefficient order as
shown to users), shape (..., 4); every function broadcasts over the leading axes.

Rotation vectors (exp/log map) are the tangent space used for smooth displacements: a rotation
of angle a about unit axis u is the vector a*u.
"""
import numpy as np

_EPS = 1e-12


def identity(shape=()):
    q = np.zeros(tuple(shape) + (4,))
    q[..., 0] = 1.0
    return q


def normalize(q):
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    return q / np.maximum(n, _EPS)


def conj(q):
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


inverse = conj  # for unit quaternions


def mul(a, b):
    """Hamilton product a*b (apply b first, then a)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def rotate(q, v):
    """Rotate vectors v (..., 3) by q (..., 4)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def exp(rotvec):
    """Rotation vector (..., 3) -> unit quaternion (..., 4)."""
    r = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle, with its Taylor series near zero
    small = angle < 1e-8
    s = np.where(small, 0.5 - angle ** 2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(half), s * r], axis=-1)


def log(q):
    """Unit quaternion -> rotation vector of angle in [0, pi] (q and -q give the same)."""
    q = normalize(q)
    q = np.where(q[..., :1] < 0.0, -q, q)
    w = np.clip(q[..., :1], -1.0, 1.0)
    u = q[..., 1:]
    s = np.linalg.norm(u, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-8
    scale = np.where(small, 2.0 / np.maximum(w, _EPS), angle / np.where(small, 1.0, s))
    return scale * u


def from_axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), _EPS)
    return exp(axis * np.asarray(angle, dtype=float)[..., None])


def about_z(angle):
    """Rotation about world Z (yaw) by `angle` radians, shape (..., 4)."""
    angle = np.asarray(angle, dtype=float)
    z = np.zeros(angle.shape)
    return np.stack([np.cos(0.5 * angle), z, z, np.sin(0.5 * angle)], axis=-1)


def to_matrix(q):
    q = normalize(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1)
    return m.reshape(q.shape[:-1] + (3, 3))


def from_matrix(m):
    """Rotation matrix (..., 3, 3) -> unit quaternion with w >= 0 (Shepperd's method)."""
    m = np.asarray(m, dtype=float)
    shape = m.shape[:-2]
    r = m.reshape(-1, 3, 3)
    tr = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    # candidates: 4w^2, 4x^2, 4y^2, 4z^2 (times 1); pick the largest for stability
    cand = np.stack([1 + tr, 1 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2],
                     1 - r[:, 0, 0] + r[:, 1, 1] - r[:, 2, 2], 1 - r[:, 0, 0] - r[:, 1, 1] + r[:, 2, 2]], axis=-1)
    best = np.argmax(cand, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(cand[np.arange(len(r)), best], _EPS))
    a21, a12 = r[:, 2, 1], r[:, 1, 2]
    a02, a20 = r[:, 0, 2], r[:, 2, 0]
    a10, a01 = r[:, 1, 0], r[:, 0, 1]
    q = np.empty((len(r), 4))
    rows = [
        np.stack([0.25 * s, (a21 - a12) / s, (a02 - a20) / s, (a10 - a01) / s], -1),
        np.stack([(a21 - a12) / s, 0.25 * s, (a01 + a10) / s, (a02 + a20) / s], -1),
        np.stack([(a02 - a20) / s, (a01 + a10) / s, 0.25 * s, (a12 + a21) / s], -1),
        np.stack([(a10 - a01) / s, (a02 + a20) / s, (a12 + a21) / s, 0.25 * s], -1),
    ]
    for k in range(4):
        q[best == k] = rows[k][best == k]
    q = normalize(q)
    q = np.where(q[:, :1] < 0, -q, q)
    return q.reshape(shape + (4,))


# Names used by the BVH reader (core/bvh.py).
quat_from_matrix = from_matrix
matrix_from_quat = to_matrix


def _axis_matrix(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    o, z = np.ones_like(angle), np.zeros_like(angle)
    if axis == "X":
        m = [o, z, z, z, c, -s, z, s, c]
    elif axis == "Y":
        m = [c, z, s, z, o, z, -s, z, c]
    else:
        m = [c, -s, z, s, c, z, z, z, o]
    return np.stack(m, axis=-1).reshape(np.shape(angle) + (3, 3))


def matrix_from_euler(angles, order):
    """Euler angles (..., 3) in radians, given in the order of `order` (e.g. "ZXY" = BVH channels
    Zrotation Xrotation Yrotation) -> R = R_order[0] @ R_order[1] @ R_order[2] (..., 3, 3)."""
    angles = np.asarray(angles, dtype=float)
    order = order.upper()
    if len(order) != 3 or sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"rotation order must be a permutation of XYZ, got {order!r}")
    m = _axis_matrix(order[0], angles[..., 0])
    for i in (1, 2):
        m = m @ _axis_matrix(order[i], angles[..., i])
    return m


def euler_from_matrix(m, order):
    """Inverse of matrix_from_euler: angles (..., 3) in radians, in the order of `order`."""
    m = np.asarray(m, dtype=float)
    order = order.upper()
    if len(order) != 3 or sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"rotation order must be a permutation of XYZ, got {order!r}")
    i, j, k = ("XYZ".index(c) for c in order)
    # R = R_i(a) R_j(b) R_k(c); sign of the permutation decides the formula's signs
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    b = np.arcsin(np.clip(sign * m[..., i, k], -1.0, 1.0))
    a = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    c = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    # gimbal lock: put everything on the first angle
    lock = np.abs(np.cos(b)) < 1e-9
    if np.any(lock):
        a_lock = np.arctan2(sign * m[..., k, j], m[..., j, j])
        a = np.where(lock, a_lock, a)
        c = np.where(lock, 0.0, c)
    return np.stack([a, b, c], axis=-1)


def between(a, b):
    """Smallest rotation taking direction a (..., 3) onto direction b (..., 3)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), _EPS)
    b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), _EPS)
    c = np.cross(a, b)
    d = np.sum(a * b, axis=-1, keepdims=True)
    q = np.concatenate([1.0 + d, c], axis=-1)
    # opposite directions: any axis perpendicular to a
    opposite = (1.0 + d[..., 0]) < 1e-9
    if np.any(opposite):
        perp = np.cross(a, np.array([1.0, 0.0, 0.0]))
        weak = np.linalg.norm(perp, axis=-1) < 1e-6
        perp = np.where(weak[..., None], np.cross(a, np.array([0.0, 1.0, 0.0])), perp)
        q = np.where(opposite[..., None], np.concatenate([np.zeros(d.shape), perp], axis=-1), q)
    return normalize(q)


def slerp(a, b, t):
    """Spherical interpolation from a (t=0) to b (t=1), shortest way; t broadcasts as (...)."""
    a = normalize(a)
    b = normalize(b)
    t = np.asarray(t, dtype=float)[..., None]
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -b, b)
    return normalize(mul(a, exp(t * log(mul(conj(a), b)))))


def make_continuous(q, axis=0):
    """Flip signs along `axis` (time) so consecutive quaternions lie in the same hemisphere."""
    q = np.array(q, dtype=float)
    q = np.moveaxis(q, axis, 0)
    for i in range(1, q.shape[0]):
        flip = np.sum(q[i] * q[i - 1], axis=-1) < 0.0
        q[i][flip] *= -1.0
    return np.moveaxis(q, 0, axis)


def yaw(q, forward=(0.0, -1.0, 0.0)):
    """Heading angle (radians, about world Z, atan2 of the XY direction) of `forward` turned by q."""
    f = rotate(q, np.broadcast_to(np.asarray(forward, dtype=float), np.shape(q)[:-1] + (3,)))
    return np.arctan2(f[..., 1], f[..., 0])


def swing_twist_z(q):
    """Split q = twist_z * swing with twist a rotation about world Z (yaw) and swing the rest."""
    q = normalize(q)
    twist = np.zeros(q.shape)
    twist[..., 0] = q[..., 0]
    twist[..., 3] = q[..., 3]
    twist = normalize(np.where(np.linalg.norm(twist, axis=-1, keepdims=True) < 1e-9, identity(q.shape[:-1]), twist))
    swing = mul(conj(twist), q)
    return twist, swing
