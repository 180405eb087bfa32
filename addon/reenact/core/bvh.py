"""BVH motion capture files: our own reader and writer (numpy only, no bpy).

Blender's bundled BVH importer is broken on Python 3.11, and we need more than it gives: strict
errors naming file:line, resampling to another frame rate (slerp), forward kinematics to world
joint positions, unit detection, and a conversion to the robot model's Z-up metre world.

Conventions
- Channel order is the order the rotations are applied: for `Zrotation Xrotation Yrotation`,
  parent_from_joint rotation = Rz @ Rx @ Ry (the usual BVH reading, as MotionBuilder/Blender).
- Position channels, where a joint has them, replace that joint's OFFSET (all joints of Bandai
  Namco files carry them; for a root they are its world position).
- BVH is Y up. `Z_UP_FROM_BVH` maps it to the robot world (Z up, metres; a character facing +Z
  in the BVH faces -Y): (x, y, z) -> (x, -z, y), as Blender's own importer does.
- Quaternions are (w, x, y, z).
"""
import math
from dataclasses import dataclass, field

import numpy as np

from . import quat as Q
from .errors import ReenactError
from .fileio import atomic_write

ROT_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
POS_CHANNELS = ("Xposition", "Yposition", "Zposition")

Z_UP_FROM_BVH = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

# Metres per file unit that we recognise; CMU's ASF length unit is 1/0.45 inch (bvh11 keeps it).
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45, "dm": 0.1}


class BvhError(ReenactError):
    """Bad BVH input; the message names file:line."""


@dataclass
class Joint:
    name: str
    parent: int                       # index into Bvh.joints; -1 for a root
    offset: np.ndarray                # (3,) in the parent's frame, file units
    channels: tuple = ()              # e.g. ("Xposition", ..., "Zrotation", ...)
    channel_start: int = 0            # first column of this joint in Bvh.motion
    end_site: np.ndarray = None       # (3,) End Site offset, or None
    line: int = 0                     # line of the JOINT/ROOT keyword

    @property
    def rotation_order(self):
        """'ZXY' etc. from the rotation channels, in the order they appear."""
        return "".join(c[0] for c in self.channels if c in ROT_CHANNELS)


@dataclass
class Bvh:
    joints: list
    motion: np.ndarray                # (n_frames, n_channels), file units and degrees
    frame_time: float
    path: str = "<string>"
    children: list = field(default_factory=list)

    def __post_init__(self):
        self.children = [[] for _ in self.joints]
        for i, j in enumerate(self.joints):
            if j.parent >= 0:
                self.children[j.parent].append(i)

    # --- basic facts -------------------------------------------------------------------------
    @property
    def n_frames(self):
        return int(self.motion.shape[0])

    @property
    def n_channels(self):
        return int(sum(len(j.channels) for j in self.joints))

    @property
    def fps(self):
        return 1.0 / self.frame_time

    @property
    def names(self):
        return [j.name for j in self.joints]

    def joint_index(self, name):
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(f"{self.path}: no joint named {name!r}")

    # --- local transforms ----------------------------------------------------------------
    def local_rotations(self):
        """parent_from_joint rotations per frame, (n_frames, n_joints, 3, 3)."""
        n, J = self.n_frames, len(self.joints)
        R = np.tile(np.eye(3), (n, J, 1, 1))
        for k, j in enumerate(self.joints):
            cols = [j.channel_start + c for c, name in enumerate(j.channels) if name in ROT_CHANNELS]
            if cols:
                R[:, k] = Q.matrix_from_euler(np.radians(self.motion[:, cols]), j.rotation_order)
        return R

    def local_translations(self):
        """parent_from_joint translations per frame (file units), (n_frames, n_joints, 3)."""
        n = self.n_frames
        T = np.empty((n, len(self.joints), 3))
        for k, j in enumerate(self.joints):
            T[:, k] = j.offset
            for c, name in enumerate(j.channels):
                if name in POS_CHANNELS:
                    T[:, k, POS_CHANNELS.index(name)] = self.motion[:, j.channel_start + c]
        return T

    def forward_kinematics(self, frames=None):
        """World (BVH frame, file units) joint rotations (n, J, 3, 3), positions (n, J, 3) and
        End Site positions (n, J, 3; NaN where a joint has no End Site)."""
        Rl = self.local_rotations()
        Tl = self.local_translations()
        if frames is not None:
            Rl, Tl = Rl[frames], Tl[frames]
        n, J = Rl.shape[:2]
        Rw = np.empty_like(Rl)
        Pw = np.empty_like(Tl)
        for k, j in enumerate(self.joints):
            if j.parent < 0:
                Rw[:, k] = Rl[:, k]
                Pw[:, k] = Tl[:, k]
            else:
                p = j.parent
                Rw[:, k] = Rw[:, p] @ Rl[:, k]
                Pw[:, k] = Pw[:, p] + np.einsum("nij,nj->ni", Rw[:, p], Tl[:, k])
        End = np.full((n, J, 3), np.nan)
        for k, j in enumerate(self.joints):
            if j.end_site is not None:
                End[:, k] = Pw[:, k] + np.einsum("nij,j->ni", Rw[:, k], j.end_site)
        return Rw, Pw, End

    def rest_positions(self):
        """Joint positions (file units) with every channel zero and offsets only, (J, 3)."""
        P = np.zeros((len(self.joints), 3))
        for k, j in enumerate(self.joints):
            P[k] = j.offset if j.parent < 0 else P[j.parent] + j.offset
        return P

    # --- units -------------------------------------------------------------------------------
    def detect_unit(self, leg_length=None):
        """(name, metres per unit) from the leg length in file units (hip -> knee -> ankle, about
        0.8 m for an adult; skeleton_map.detect_unit finds the leg by its joint names), picking
        the nearest known unit on a log scale."""
        length = leg_length
        if length is None or length <= 0:
            # no recognisable leg: the whole skeleton's extent, about 1.7 m
            P = self.rest_positions()
            length = float(np.max(np.ptp(P, axis=0))) * 0.8 / 1.7
        if length <= 0:
            raise BvhError(f"{self.path}: cannot detect units (empty skeleton)")
        best = min(UNITS.items(), key=lambda kv: abs(math.log(length * kv[1] / 0.8)))
        return best

    # --- editing -----------------------------------------------------------------------------
    def slice(self, start, stop):
        return Bvh(self.joints, self.motion[start:stop].copy(), self.frame_time, self.path)

    def resample(self, fps):
        """A new Bvh at `fps` over the same duration: rotations slerped per joint, positions
        interpolated linearly. Euler angles are re-derived in each joint's channel order."""
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        duration = (self.n_frames - 1) * self.frame_time
        n_new = int(math.floor(duration * fps + 1e-6)) + 1
        t = np.arange(n_new) / fps / self.frame_time          # in source frames
        i0 = np.clip(np.floor(t).astype(int), 0, self.n_frames - 1)
        i1 = np.clip(i0 + 1, 0, self.n_frames - 1)
        w = (t - i0)[:, None]
        motion = (1 - w) * self.motion[i0] + w * self.motion[i1]  # positions (rotations replaced)
        Rl = self.local_rotations()
        for k, j in enumerate(self.joints):
            cols = [j.channel_start + c for c, name in enumerate(j.channels) if name in ROT_CHANNELS]
            if not cols:
                continue
            q = Q.quat_from_matrix(Rl[:, k])
            qi = Q.slerp(q[i0], q[i1], w[:, 0])
            if len(cols) == 3:
                eul = np.degrees(Q.euler_from_matrix(Q.matrix_from_quat(qi), j.rotation_order))
                motion[:, cols] = _unwrap_like(eul, self.motion[i0][:, cols])
        return Bvh(self.joints, motion, 1.0 / fps, self.path)

    @classmethod
    def from_rotations(cls, joints, rotations, root_positions, frame_time, order="ZXY"):
        """Build a Bvh from per-frame local rotations (n, J, 4) quaternions (w, x, y, z) and the
        root position (n, 3), file units. `joints` are Joint objects whose channels are replaced:
        the roots get 6 channels, the others 3, in `order`."""
        rot_names = tuple(a + "rotation" for a in order)
        new, start = [], 0
        for j in joints:
            ch = (POS_CHANNELS + rot_names) if j.parent < 0 else rot_names
            new.append(Joint(j.name, j.parent, np.asarray(j.offset, float), ch, start,
                             None if j.end_site is None else np.asarray(j.end_site, float)))
            start += len(ch)
        rotations = np.asarray(rotations, float)
        n = rotations.shape[0]
        motion = np.zeros((n, start))
        for k, j in enumerate(new):
            eul = np.degrees(Q.euler_from_matrix(Q.matrix_from_quat(rotations[:, k]), order))
            if j.parent < 0:
                motion[:, j.channel_start:j.channel_start + 3] = root_positions
                motion[:, j.channel_start + 3:j.channel_start + 6] = _unwrap(eul)
            else:
                motion[:, j.channel_start:j.channel_start + 3] = _unwrap(eul)
        return cls(new, motion, float(frame_time))


def _unwrap(eul):
    return np.degrees(np.unwrap(np.radians(eul), axis=0))


def _unwrap_like(eul, ref):
    """Shift each angle by multiples of 360 to lie nearest the reference (source) value."""
    return eul + 360.0 * np.round((ref - eul) / 360.0)


# --- reading ---------------------------------------------------------------------------------
def _shown(tok):
    """A token for an error message: quoted, shortened, and never raw binary in the terminal."""
    if not tok.isprintable() or "\ufffd" in tok:
        return "binary data (not a BVH text file)"
    return repr(tok if len(tok) <= 40 else tok[:37] + "...")


class _Tokens:
    def __init__(self, text, path):
        self.path = path
        self.items = []
        self.lines = text.splitlines()
        for n, line in enumerate(self.lines, 1):
            for tok in line.replace("{", " { ").replace("}", " } ").split():
                self.items.append((tok, n))
        self.i = 0

    def error(self, msg, line=None):
        if line is None:
            line = self.items[min(self.i, len(self.items) - 1)][1] if self.items else 1
        return BvhError(f"{self.path}:{line}: {msg}")

    def peek(self):
        return self.items[self.i][0] if self.i < len(self.items) else None

    def next(self, what):
        if self.i >= len(self.items):
            raise self.error(f"unexpected end of file, expected {what}",
                             line=len(self.lines))
        tok = self.items[self.i]
        self.i += 1
        return tok

    def expect(self, word):
        tok, line = self.next(repr(word))
        if tok.lower() != word.lower():
            raise self.error(f"expected {word!r}, found {_shown(tok)}", line)
        return line

    def number(self, what):
        tok, line = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            raise self.error(f"expected a number for {what}, found {_shown(tok)}", line) from None
        if not math.isfinite(value):  # nan/inf would reach int() and the FK
            raise self.error(f"expected a finite number for {what}, found {_shown(tok)}", line)
        return value, line


def loads(text, path="<string>"):
    """Parse BVH text. Raises BvhError with 'path:line: message' on bad input."""
    tk = _Tokens(text, path)
    tk.expect("HIERARCHY")
    joints = []
    start = 0
    if tk.peek() is None or tk.peek().upper() != "ROOT":
        raise tk.error("expected 'ROOT' after HIERARCHY")
    while tk.peek() is not None and tk.peek().upper() == "ROOT":
        start = _parse_joint(tk, joints, -1, start)
    if not joints:
        raise tk.error("no joints in HIERARCHY")
    motion_line = tk.expect("MOTION")
    tk.expect("Frames:")
    nf, line = tk.number("the frame count")
    if nf < 0 or nf != int(nf):
        raise tk.error(f"bad frame count {nf}", line)
    nf = int(nf)
    tok, line = tk.next("'Frame Time:'")
    if tok.lower() == "frame" and (tk.peek() or "").lower() == "time:":
        tk.next("'Time:'")
    elif tok.lower() != "frametime:":
        raise tk.error(f"expected 'Frame Time:', found {_shown(tok)}", line)
    ft, ft_line = tk.number("the frame time")
    if not ft > 0:
        raise tk.error(f"frame time must be positive, found {ft}", ft_line)
    n_ch = sum(len(j.channels) for j in joints)
    data_lines = [(n, l) for n, l in enumerate(tk.lines[ft_line:], ft_line + 1) if l.strip()]
    if len(data_lines) < nf:
        last = data_lines[-1][0] if data_lines else ft_line
        raise BvhError(f"{path}:{last}: truncated: 'Frames: {nf}' declared (line "
                       f"{motion_line + 1}) but only {len(data_lines)} frame lines follow")
    motion = np.zeros((nf, n_ch))  # after the check: 'Frames: 1e12' must not allocate first
    for f in range(nf):
        n, l = data_lines[f]
        vals = l.split()
        if len(vals) != n_ch:
            raise BvhError(f"{path}:{n}: frame {f} has {len(vals)} values, the hierarchy "
                           f"declares {n_ch} channels")
        try:
            motion[f] = [float(v) for v in vals]
        except ValueError:
            bad = next(v for v in vals if not _is_float(v))
            raise BvhError(f"{path}:{n}: frame {f}: not a number: {bad!r}") from None
    if not np.all(np.isfinite(motion)):
        f = int(np.argwhere(~np.isfinite(motion))[0, 0])
        raise BvhError(f"{path}:{data_lines[f][0]}: frame {f} holds a non-finite value")
    extra = len(data_lines) - nf
    if extra > 0:
        n = data_lines[nf][0]
        raise BvhError(f"{path}:{n}: {extra} more frame lines than 'Frames: {nf}' declares")
    return Bvh(joints, motion, ft, path)


def _is_float(v):
    try:
        float(v)
        return True
    except ValueError:
        return False


def _parse_joint(tk, joints, parent, start):
    kw, line = tk.next("ROOT or JOINT")
    name_parts = []
    while tk.peek() is not None and tk.peek() != "{":
        name_parts.append(tk.next("joint name")[0])
    if not name_parts:
        raise tk.error(f"{kw} without a name", line)
    name = " ".join(name_parts)
    tk.expect("{")
    tk.expect("OFFSET")
    off = [tk.number(f"OFFSET of {name}")[0] for _ in range(3)]
    channels = ()
    if (tk.peek() or "").upper() == "CHANNELS":
        _, cline = tk.next("CHANNELS")
        n, nline = tk.number(f"channel count of {name}")
        if n != int(n) or not 0 <= n <= 6:
            raise tk.error(f"joint {name}: channel count must be 0..6, found {n:g}", nline)
        chans = []
        for _ in range(int(n)):
            c, l2 = tk.next(f"a channel name of {name}")
            canon = next((x for x in ROT_CHANNELS + POS_CHANNELS if x.lower() == c.lower()), None)
            if canon is None:
                raise tk.error(f"joint {name}: unknown channel {c!r} (or fewer channels than "
                               f"CHANNELS {int(n)} declares)", l2)
            if canon in chans:
                raise tk.error(f"joint {name}: channel {canon} repeated", l2)
            chans.append(canon)
        if sum(c in ROT_CHANNELS for c in chans) not in (0, 3):
            raise tk.error(f"joint {name}: needs 0 or 3 rotation channels, found "
                           f"{sum(c in ROT_CHANNELS for c in chans)}", cline)
        channels = tuple(chans)
    index = len(joints)
    joints.append(Joint(name, parent, np.array(off), channels, start, None, line))
    start += len(channels)
    while True:
        tok = tk.peek()
        if tok is None:
            raise tk.error(f"unexpected end of file inside joint {name} (missing '}}')",
                           line=len(tk.lines))
        up = tok.upper()
        if up == "JOINT":
            start = _parse_joint(tk, joints, index, start)
        elif up == "END":
            tk.next("End")
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            end = [tk.number(f"End Site OFFSET of {name}")[0] for _ in range(3)]
            tk.expect("}")
            joints[index].end_site = np.array(end)
        elif tok == "}":
            tk.next("}")
            return start
        else:
            raise tk.error(f"unexpected {_shown(tok)} inside joint {name}")


def load(path):
    """Read a BVH file (see loads)."""
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError as exc:
        raise BvhError(f"{path}: cannot read: {exc.strerror}") from None
    return loads(text, path)


# --- writing ---------------------------------------------------------------------------------
def _fmt(x):
    s = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def dumps(bvh):
    out = ["HIERARCHY"]

    def emit(k, depth):
        j = bvh.joints[k]
        ind = "  " * depth
        out.append(f"{ind}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        out.append(ind + "{")
        out.append(f"{ind}  OFFSET {' '.join(_fmt(v) for v in j.offset)}")
        if j.channels:
            out.append(f"{ind}  CHANNELS {len(j.channels)} {' '.join(j.channels)}")
        for c in bvh.children[k]:
            emit(c, depth + 1)
        if j.end_site is not None:
            out.append(f"{ind}  End Site")
            out.append(ind + "  {")
            out.append(f"{ind}    OFFSET {' '.join(_fmt(v) for v in j.end_site)}")
            out.append(ind + "  }")
        out.append(ind + "}")

    # the motion columns must follow the hierarchy's depth-first order: check it
    order = []

    def walk(k):
        order.append(k)
        for c in bvh.children[k]:
            walk(c)

    for k, j in enumerate(bvh.joints):
        if j.parent < 0:
            walk(k)
    cols = []
    for k in order:
        j = bvh.joints[k]
        cols += list(range(j.channel_start, j.channel_start + len(j.channels)))
    for k, j in enumerate(bvh.joints):
        if j.parent < 0:
            emit(k, 0)
    out.append("MOTION")
    out.append(f"Frames: {bvh.n_frames}")
    out.append(f"Frame Time: {bvh.frame_time:.7f}")
    m = bvh.motion[:, cols]
    for row in m:
        out.append(" ".join(_fmt(v) for v in row))
    return "\n".join(out) + "\n"


def dump(bvh, path):
    """Write atomically (core.fileio)."""
    text = dumps(bvh)
    with atomic_write(path, error=BvhError) as f:
        f.write(text)


# --- robot world -----------------------------------------------------------------------------
def world_positions(bvh, unit=None, frames=None):
    """FK in the robot world (Z up, metres): (positions (n, J, 3), end sites (n, J, 3),
    world rotations (n, J, 3, 3) of each joint frame in Z-up coordinates, metres per unit)."""
    scale = bvh.detect_unit()[1] if unit is None else (UNITS[unit] if isinstance(unit, str) else float(unit))
    Rw, Pw, End = bvh.forward_kinematics(frames)
    C = Z_UP_FROM_BVH
    P = np.einsum("ij,nkj->nki", C, Pw) * scale
    E = np.einsum("ij,nkj->nki", C, End) * scale
    R = np.einsum("ij,nkjl,ml->nkim", C, Rw, C)  # C Rw C^T
    return P, E, R, scale
