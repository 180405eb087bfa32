"""A schedule becomes NLA strips on a character (seed §5.2), with root motion carried over.

Design (why baked, and why one track per line):
- Root motion carries over: each line continues from where the character is at its start frame
  (horizontal position and heading), not from the action's own origin. Blender's NLA cannot
  rotate one strip's root trajectory (an additive offset track can shift, not turn, a path), so
  each line gets its own *derived action* `<character>.<NN>.<action>`: the source action sampled
  once per frame, mirrored if asked, repeated `repeat` times with the carry-over between repeats,
  and its root bone re-placed by the rigid motion (about +Z) that puts its start on the carried
  position and heading. The source action is never changed.
- Each line's strip sits on its own track, stacked in schedule order, blend type Replace,
  extrapolation Hold Forward: a later line covers the earlier ones, `blend=N` is the strip's
  blend-in (the previous line keeps playing, or holding its last pose, underneath during the
  cross-fade), and a gap holds the last pose. Speed is the strip's scale (1 / speed).
- In-place actions (`inplace` in the schedule or `action["reenact_inplace"]`) play with their
  root's horizontal travel removed (height and turning kept), so the next line starts where
  this one started.
- Everything is checked before anything is touched; a failure part-way removes what was built,
  and the previous schedule's tracks are removed only after the new ones are complete.
"""
import math

import bpy
from mathutils import Matrix, Quaternion, Vector

from ..core import schedule as sch
from ..core.timeline import fill_repeats, mirror_name
from ..core.errors import ReenactError
from . import actions as action_api  # (`actions` is a parameter name here)
from . import compat, library
from mathutils import Euler

TRACK_PREFIX = "reenact "
DERIVED_KEY = "reenact_schedule_line"   # on derived actions: "<object>:<line index>"
SOURCE_KEY = "reenact_source_action"
_S = Matrix.Diagonal((-1.0, 1.0, 1.0, 1.0))
_CHANNELS = (("location", 3), ("rotation_quaternion", 4), ("scale", 3))


class ScheduleBuildError(ReenactError):
    pass


def root_bone(arm):
    roots = [b for b in arm.bones if b.parent is None]
    if not roots:
        raise ScheduleBuildError(f"armature '{arm.name}' has no bones")
    return roots[0]


def _bone_of(data_path):
    if data_path.startswith('pose.bones["'):
        end = data_path.index('"]', 12)
        return data_path[12:end], data_path[end + 3:]
    return None, None


def _sample(action, bone_names, f0, f1):
    """{bone: {channel: [[v per frame] per index]}} for integer frames f0..f1 of the action."""
    out = {}
    frames = range(f0, f1 + 1)
    for fc in action_api.curves(action):
        bone, channel = _bone_of(fc.data_path)
        if bone is None or bone not in bone_names:
            continue
        if channel == "rotation_euler":
            channel = "_euler"
        if channel not in ("location", "rotation_quaternion", "scale", "_euler"):
            continue
        size = 3 if channel != "rotation_quaternion" else 4
        ch = out.setdefault(bone, {}).setdefault(channel, [None] * size)
        if fc.array_index < size:
            ch[fc.array_index] = [fc.evaluate(f) for f in frames]
    n = len(frames)
    defaults = {"location": (0, 0, 0), "rotation_quaternion": (1, 0, 0, 0), "scale": (1, 1, 1), "_euler": (0, 0, 0)}
    for bone, chans in out.items():
        if "_euler" in chans:
            eul = chans.pop("_euler")
            eul = [c if c is not None else [0.0] * n for c in eul]
            quats = [Euler((eul[0][i], eul[1][i], eul[2][i])).to_quaternion() for i in range(n)]
            chans.setdefault("rotation_quaternion", [[q[j] for q in quats] for j in range(4)])
        for channel, comps in chans.items():
            for j, c in enumerate(comps):
                if c is None:
                    comps[j] = [float(defaults[channel][j])] * n
    return out


def _basis(chans, i):
    loc = Vector([c[i] for c in chans["location"]]) if "location" in chans else Vector()
    q = (Quaternion([c[i] for c in chans["rotation_quaternion"]])
         if "rotation_quaternion" in chans else Quaternion())
    q.normalize()
    return Matrix.Translation(loc) @ q.to_matrix().to_4x4()


def _mirror(samples, arm, n):
    """Mirror image of sampled pose curves across the character's YZ plane, left/right swapped.
    For bone b played by its partner b' (rest rotations R, R'), with S = diag(-1, 1, 1) and
    C = (S R S)^-1 R': basis' = C^-1 S basis S C (exact for a symmetric rest skeleton)."""
    names = {b.name for b in arm.bones}
    out = {}
    for bone, chans in samples.items():
        other = mirror_name(bone, names)
        rb = arm.bones[bone].matrix_local.to_3x3().to_4x4()
        ro = arm.bones[other].matrix_local.to_3x3().to_4x4()
        c = (_S @ rb @ _S).inverted() @ ro
        ci = c.inverted()
        new = {ch: [[0.0] * n for _ in range(size)] for ch, size in _CHANNELS if ch in chans}
        new.setdefault("location", [[0.0] * n for _ in range(3)])
        new.setdefault("rotation_quaternion", [[1.0] * n] + [[0.0] * n for _ in range(3)])
        prev = None
        for i in range(n):
            m = ci @ _S @ _basis(chans, i) @ _S @ c
            q = m.to_quaternion()
            if prev is not None and q.dot(prev) < 0:
                q.negate()
            prev = q
            for j in range(3):
                new["location"][j][i] = m.translation[j]
            for j in range(4):
                new["rotation_quaternion"][j][i] = q[j]
        if "scale" in chans:
            new["scale"] = [list(c) for c in chans["scale"]]
        out[other] = new
    return out


def _state(m, rest_rot_inv):
    """(x, y, yaw) of a root pose matrix (armature space): the head's floor position and the
    twist about +Z of its rotation from rest (additive under turns about +Z)."""
    q = (m.to_3x3() @ rest_rot_inv).to_quaternion()
    yaw = 2.0 * math.atan2(q.z, q.w)
    return (m.translation.x, m.translation.y, yaw)


def _carry(src, dst):
    """The rigid motion about +Z taking state src to state dst."""
    xs, ys, ws = src
    xd, yd, wd = dst
    return (Matrix.Translation((xd, yd, 0.0)) @ Matrix.Rotation(wd - ws, 4, 'Z')
            @ Matrix.Translation((-xs, -ys, 0.0)))


def _interp_matrix(mats, t):
    """A root matrix at fractional index t (clamped: past the end holds the last frame)."""
    t = min(max(t, 0.0), len(mats) - 1)
    i = int(math.floor(t))
    if i >= len(mats) - 1:
        return mats[-1]
    a, b, u = mats[i], mats[i + 1], t - i
    loc = a.translation.lerp(b.translation, u)
    q = a.to_quaternion().slerp(b.to_quaternion(), u)
    return Matrix.Translation(loc) @ q.to_matrix().to_4x4()


class _Line:
    """One schedule line, prepared: its source action's samples and its derived root path."""
    def __init__(self, line, action):
        self.line = line
        self.action = action
        self.f0, self.f1 = (int(math.floor(action.frame_range[0] + 1e-6)),
                            int(math.ceil(action.frame_range[1] - 1e-6)))
        if self.f1 <= self.f0:
            self.f1 = self.f0 + 1
        self.inplace = bool(line.inplace or action.get("reenact_inplace"))
        self.cyclic = bool(action.get("reenact_cyclic"))
        self.root_world = []   # carried root delta matrices (armature space) per derived frame


def _write_action(name, frames, per_bone):
    act = action_api.new_action(name)
    for bone, chans in per_bone.items():
        for channel, comps in chans.items():
            path = f'pose.bones["{bone}"].{channel}'
            for j, values in enumerate(comps):
                fc = action_api.new_fcurve(act, path, j, bone)
                fc.keyframe_points.add(len(values))
                co = [0.0] * (2 * len(values))
                co[0::2] = frames
                co[1::2] = values
                fc.keyframe_points.foreach_set("co", co)
                fc.keyframe_points.foreach_set("interpolation", [2] * len(values))  # BEZIER: smooth between frames at speed != 1
                fc.update()
    return act


def resolve_actions(schedule, library_path=None, link=False):
    """{name: Action} for every action the schedule names: from the library when given (loaded
    into the file), else from the file's own actions. Raises ScheduleError at the first unknown
    one before anything is loaded."""
    names = schedule.action_names()
    if library_path:
        have = set(library.library_names(library.resolve_path(library_path)))
        local = {a.name for a in bpy.data.actions if not a.get(DERIVED_KEY)}
        sch.check_actions(schedule, have | local, compat.id_name_max_bytes())
        from_lib = [n for n in names if n in have]
        found = library.load_actions(library_path, from_lib, link=link) if from_lib else {}
        for n in names:
            if n not in found:
                found[n] = bpy.data.actions[n]
        return found
    sch.check_actions(schedule, [a.name for a in bpy.data.actions if not a.get(DERIVED_KEY)],
                      compat.id_name_max_bytes())
    return {n: bpy.data.actions[n] for n in names}


def build(obj, schedule, actions):
    """Replace `obj`'s schedule strips with the lines of `schedule` (actions: {name: Action}).
    Returns the new NLA tracks in schedule order."""
    if obj is None or obj.type != 'ARMATURE':
        raise ScheduleBuildError(f"'{getattr(obj, 'name', obj)}' is not an armature (a character)")
    sch.check_actions(schedule, actions.keys(), compat.id_name_max_bytes())
    arm = obj.data
    root = root_bone(arm)
    bone_names = {b.name for b in arm.bones}
    lines = [_Line(ln, actions[ln.action]) for ln in schedule.lines]
    for pl in lines:
        if not any(_bone_of(fc.data_path)[0] in bone_names for fc in action_api.curves(pl.action)):
            raise sch.ScheduleError(schedule.path, pl.line.line, pl.line.action_column,
                                    f"action '{pl.line.action}' animates no bone of "
                                    f"'{obj.name}' (made for another rig?)")

    old_tracks = [t for t in (obj.animation_data.nla_tracks if obj.animation_data else [])
                  if t.name.startswith(TRACK_PREFIX)]
    old_actions = [a for a in bpy.data.actions
                   if str(a.get(DERIVED_KEY, "")).startswith(obj.name + ":")]
    if obj.animation_data is None:
        obj.animation_data_create()
    ad = obj.animation_data
    created_tracks, created_actions = [], []
    rest_root = root.matrix_local
    rest_rot_inv = rest_root.to_3x3().inverted()
    try:
        state = (rest_root.translation.x, rest_root.translation.y, 0.0)
        for k, pl in enumerate(lines):
            ln = pl.line
            nxt = lines[k + 1].line if k + 1 < len(lines) else None
            length = pl.f1 - pl.f0
            repeats = fill_repeats(ln, nxt, length) if pl.cyclic else max(ln.repeat, 1)
            samples = _sample(pl.action, bone_names, pl.f0, pl.f1)
            n = length + 1
            if ln.mirror:
                samples = _mirror(samples, arm, n)
            samples.setdefault(root.name, {})
            samples[root.name].setdefault("location", [[0.0] * n for _ in range(3)])
            samples[root.name].setdefault("rotation_quaternion", [[1.0] * n] + [[0.0] * n for _ in range(3)])
            if k > 0:
                prev = lines[k - 1]
                t = (ln.start - prev.line.start) * prev.line.speed
                state = _state(_interp_matrix(prev.root_world, t), rest_rot_inv)
            root_src = [rest_root @ _basis(samples[root.name], i) for i in range(n)]
            if pl.inplace:
                # In place: the root keeps its height and turns, but does not travel.
                x0, y0 = root_src[0].translation.x, root_src[0].translation.y
                for m in root_src:
                    m.translation.x, m.translation.y = x0, y0
            frames, per_bone = [], {b: {c: [[] for _ in comps] for c, comps in ch.items()}
                                    for b, ch in samples.items()}
            cycle_state = state
            prev_q = None
            rest_inv = rest_root.inverted()
            for c in range(repeats):
                carry = _carry(_state(root_src[0], rest_rot_inv), cycle_state)
                first = 0 if c == 0 else 1   # a repeat's first frame is the last one's end
                for i in range(first, n):
                    frames.append(float(pl.f0 + c * length + i))
                    world = carry @ root_src[i]
                    pl.root_world.append(world)
                    basis = rest_inv @ world
                    loc, q = basis.translation, basis.to_quaternion()
                    if prev_q is not None and q.dot(prev_q) < 0:
                        q.negate()
                    prev_q = q
                    for bone, chans in samples.items():
                        for channel, comps in chans.items():
                            for j, values in enumerate(comps):
                                if bone == root.name and channel == "location":
                                    v = loc[j]
                                elif bone == root.name and channel == "rotation_quaternion":
                                    v = q[j]
                                else:
                                    v = values[i]
                                per_bone[bone][channel][j].append(v)
                cycle_state = _state(carry @ root_src[-1], rest_rot_inv)
            end = ln.start + (frames[-1] - frames[0]) / ln.speed
            if end > sch.FRAME_MAX:  # needs the action's length: not checkable in core/schedule.py
                raise sch.ScheduleError(schedule.path, ln.line, ln.start_column,
                                        f"this line ends at frame {end:.0f} (START + the action's "
                                        f"{frames[-1] - frames[0]:.0f} frames / speed), past Blender's "
                                        f"last frame {sch.FRAME_MAX}")
            # Blender cuts names to 63 bytes (NLA; IDs before 5.0): lookups go by DERIVED_KEY
            name = f"{obj.name}.{k:02d}.{ln.action}"
            act = _write_action(name, frames, per_bone)
            created_actions.append(act)
            act[DERIVED_KEY] = f"{obj.name}:{k}"
            act[SOURCE_KEY] = ln.action
            act["reenact_schedule"] = schedule.path
            act["reenact_line"] = ln.line
            act["reenact_speed"] = ln.speed
            act["reenact_repeat"] = repeats
            act["reenact_mirror"] = int(ln.mirror)
            act.use_fake_user = False
            track = ad.nla_tracks.new()
            created_tracks.append(track)
            track.name = f"{TRACK_PREFIX}{k:02d} {ln.action}"
            strip = compat.new_nla_strip(track, name, ln.start, act, owner=obj)
            strip.blend_type = 'REPLACE'
            strip.extrapolation = 'HOLD' if k == 0 else 'HOLD_FORWARD'
            strip.scale = 1.0 / ln.speed
            strip.use_auto_blend = False
            strip.blend_in = min(float(ln.blend), strip.frame_end - strip.frame_start)
        for t in old_tracks:
            ad.nla_tracks.remove(t)
        for a in old_actions:
            if a.users == 0:
                bpy.data.actions.remove(a)
        if ad.action is not None and not ad.action.get(DERIVED_KEY):
            ad.action.use_fake_user = True  # the artist's action stays in the file
        action_api.assign_action(obj, None)
        # Derived actions key quaternions (an Euler source is converted when sampled).
        for act in created_actions:
            for fc in action_api.curves(act):
                bone, channel = _bone_of(fc.data_path)
                pb = obj.pose.bones.get(bone)
                if channel == "rotation_quaternion" and pb and pb.rotation_mode != 'QUATERNION':
                    pb.rotation_mode = 'QUATERNION'
        obj["reenact_schedule"] = schedule.path
    except BaseException:
        for t in created_tracks:
            try:
                ad.nla_tracks.remove(t)
            except (RuntimeError, ReferenceError):
                pass
        for a in created_actions:
            try:
                bpy.data.actions.remove(a)
            except (RuntimeError, ReferenceError):
                pass
        raise
    return created_tracks


def bake(obj, frame_start=None, frame_end=None, name=None, replace=True):
    """One action with a key per frame holding what the schedule's NLA strips play (rotations of
    every bone, the root's location), for tools that work on a single action (motion warping,
    potential fields). With `replace` the schedule tracks are muted and the baked action becomes
    the character's active action (unmute the tracks or re-import the schedule to go back)."""
    scene = bpy.context.scene
    ad = obj.animation_data
    tracks = [t for t in (ad.nla_tracks if ad else []) if t.name.startswith(TRACK_PREFIX)]
    if not tracks:
        raise ScheduleBuildError(f"'{obj.name}' has no schedule strips to bake")
    a = int(frame_start if frame_start is not None else min(t.strips[0].frame_start for t in tracks))
    b = int(frame_end if frame_end is not None else math.ceil(schedule_end(obj)))
    root = root_bone(obj.data).name
    frames = list(range(a, b + 1))
    per_bone = {pb.name: {"rotation_quaternion": [[] for _ in range(4)]} for pb in obj.pose.bones}
    per_bone[root]["location"] = [[] for _ in range(3)]
    keep = scene.frame_current
    prev = {}
    try:
        for f in frames:
            scene.frame_set(f)
            for pb in obj.pose.bones:
                q = pb.matrix_basis.to_quaternion()
                if pb.name in prev and q.dot(prev[pb.name]) < 0:
                    q.negate()
                prev[pb.name] = q
                for j in range(4):
                    per_bone[pb.name]["rotation_quaternion"][j].append(q[j])
                if pb.name == root:
                    loc = pb.matrix_basis.translation
                    for j in range(3):
                        per_bone[root]["location"][j].append(loc[j])
    finally:
        scene.frame_set(keep)
    act = _write_action(name or f"{obj.name}.baked", [float(f) for f in frames], per_bone)
    act["reenact_baked_from"] = str(obj.get("reenact_schedule", ""))
    act.use_fake_user = True
    if replace:
        for t in tracks:
            t.mute = True
        action_api.assign_action(obj, act)
    return act


def schedule_end(obj):
    """Last scene frame the character's schedule strips cover."""
    ends = [s.frame_end for t in obj.animation_data.nla_tracks if t.name.startswith(TRACK_PREFIX)
            for s in t.strips] if obj.animation_data else []
    return max(ends) if ends else None


def import_schedule(obj, path, library_path=None, link=False):
    """Parse, check and build; the one entry point for the operator, compose and tests."""
    schedule = sch.parse_file(path)
    actions = resolve_actions(schedule, library_path, link=link)
    return build(obj, schedule, actions)
