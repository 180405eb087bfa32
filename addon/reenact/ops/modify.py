"""Blender side of motion modification (seed §5.3): warp, potential field, foot contact.

Thin: an armature's action is read into the array Motion of core.motion, modified by core.warp /
core.potential / core.foot_contact, and written to a NEW action that is assigned to the armature
(the original keeps a fake user and is never changed). The result shows in the viewport at
once; the operator's redo panel (F9 / bottom-left) re-runs it with other settings and Ctrl+Z
takes it back, so every modification is previewed before it is kept.
"""
import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from . import reported
from ..core import quat
from ..core.motion import Motion, Skeleton
from ..core.errors import ReenactError
from ..blender import actions
from ..core.warp import KeyEdit
from ..core.foot_contact import ContactPhase
from ..core.motion import find_legs
from ..blender import armature
from ..core.warp import warp
from ..core.warp import transition
from ..core.potential import Agent, Prop, apply_path, bend_paths
from ..core.warp import align_to
from ..core.foot_contact import detect_contacts, fix_foot_contact, measures
from ..blender import nla as schedule_nla
from ..core.motion import heading

# -- action <-> Motion --------------------------------------------------------------------------


class ModifyError(ReenactError):
    """A one-line problem for the artist."""


def _bone_order(arm):
    """The bones of the largest tree, parents first."""
    bones = list(arm.data.bones)
    roots = [b for b in bones if b.parent is None]
    if not roots:
        raise ModifyError(f"armature '{arm.name}' has no bones")
    root = max(roots, key=lambda b: len(b.children_recursive))
    order, stack = [], [root]
    while stack:  # depth-first, children in the armature's order (as the robot model's segments)
        b = stack.pop()
        order.append(b)
        stack.extend(reversed(b.children))
    return order


def skeleton_from_armature(arm):
    bones = _bone_order(arm)
    index = {b.name: i for i, b in enumerate(bones)}
    parents, offsets, rests = [], [], []
    for b in bones:
        ml = np.array(b.matrix_local)
        if b.parent is None:
            parents.append(-1)
            offsets.append(np.zeros(3))
            rests.append(quat.from_matrix(ml[:3, :3]))
        else:
            rel = np.linalg.inv(np.array(b.parent.matrix_local)) @ ml
            parents.append(index[b.parent.name])
            offsets.append(rel[:3, 3])
            rests.append(quat.from_matrix(rel[:3, :3]))
    return Skeleton([b.name for b in bones], parents, np.array(offsets), np.array(rests))


def _curve(action, bone, prop, i):
    return actions.find_fcurve(action, f'pose.bones["{bone}"].{prop}', i)


def motion_from_action(arm, action, frame_start=None, frame_end=None):
    """The action's per-frame pose as a Motion (armature space)."""
    skel = skeleton_from_armature(arm)
    for name in skel.names:
        pb = arm.pose.bones[name]
        if pb.rotation_mode != 'QUATERNION':
            raise ModifyError(f"bone '{name}' of '{arm.name}' uses {pb.rotation_mode} rotation; "
                              "reenact actions use quaternions (set Rotation Mode to Quaternion)")
    a, b = action.frame_range if frame_start is None else (frame_start, frame_end)
    frames = np.arange(int(round(a)), int(round(b)) + 1)
    if len(frames) < 3:
        raise ModifyError(f"action '{action.name}' has only {len(frames)} frames")
    n = len(skel)
    rot = np.tile([1.0, 0.0, 0.0, 0.0], (len(frames), n, 1))
    for k, name in enumerate(skel.names):
        for i in range(4):
            fc = _curve(action, name, "rotation_quaternion", i)
            if fc is not None:
                rot[:, k, i] = [fc.evaluate(float(f)) for f in frames]
    root_bone = arm.data.bones[skel.names[0]]
    loc = np.zeros((len(frames), 3))
    for i in range(3):
        fc = _curve(action, skel.names[0], "location", i)
        if fc is not None:
            loc[:, i] = [fc.evaluate(float(f)) for f in frames]
    ml = np.array(root_bone.matrix_local)
    root = ml[:3, 3] + loc @ ml[:3, :3].T
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    return Motion(skel, root, rot, fps=fps, frame_start=int(frames[0]))


def write_action(arm, source, motion, suffix):
    """A copy of `source` named '<source>.<suffix>' whose skeleton curves are `motion` (one key
    per frame from motion.frame_start), assigned to the armature. Returns the new action."""
    new = source.copy()
    new.name = f"{source.name}.{suffix}"
    source.use_fake_user = True
    skel = motion.skeleton
    frames = motion.frame_start + np.arange(motion.n_frames, dtype=float)
    rot = quat.make_continuous(motion.rotations, axis=0)
    ml = np.array(arm.data.bones[skel.names[0]].matrix_local)
    loc = (motion.root_translation - ml[:3, 3]) @ ml[:3, :3]  # back into the root bone's frame

    def put(name, prop, i, values):
        path = f'pose.bones["{name}"].{prop}'
        fc = actions.find_fcurve(new, path, i)
        if fc is None:
            fc = actions.new_fcurve(new, path, i, name)
        fc.keyframe_points.clear()
        fc.keyframe_points.add(len(frames))
        co = np.empty(2 * len(frames))
        co[0::2] = frames
        co[1::2] = values
        fc.keyframe_points.foreach_set("co", co)
        fc.keyframe_points.foreach_set("interpolation", [1] * len(frames))  # LINEAR: one key a frame
        fc.update()

    for k, name in enumerate(skel.names):
        for i in range(4):
            put(name, "rotation_quaternion", i, rot[:, k, i])
    for i in range(3):
        put(skel.names[0], "location", i, loc[:, i])
    new["reenact_modified_from"] = source.name
    new.use_fake_user = True
    if arm.animation_data is None:
        arm.animation_data_create()
    actions.assign_action(arm, new)
    return new


def _active_armature(context):
    arm = context.active_object
    if arm is None or arm.type != 'ARMATURE':
        raise ModifyError("select the character's armature first")
    if arm.animation_data is None or arm.animation_data.action is None:
        # a character played by its schedule's NLA strips: bake them into one action first

        if arm.animation_data is not None and any(
                t.name.startswith(schedule_nla.TRACK_PREFIX) for t in arm.animation_data.nla_tracks):
            try:
                return arm, schedule_nla.bake(arm)
            except schedule_nla.ScheduleBuildError as e:
                raise ModifyError(str(e)) from None
        raise ModifyError(f"armature '{arm.name}' has no active action to modify")
    return arm, arm.animation_data.action


def _frames(text, what):
    out = []
    for part in text.replace(";", ",").split(","):
        part = part.strip()
        if not part:
            continue
        try:
            out.append(int(part))
        except ValueError:
            raise ModifyError(f"{what}: '{part}' is not a frame number") from None
    return out


def _pairs(text):
    out = []
    for part in text.replace(";", ",").split(","):
        part = part.strip()
        if not part:
            continue
        try:
            a, b = part.split(":")
            out.append((float(a), float(b)))
        except ValueError:
            raise ModifyError(f"time warp: '{part}' is not 'output_frame:source_frame'") from None
    return out


class _Modify:
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and o.type == 'ARMATURE'

    @reported
    def execute(self, context):
        self.report({'INFO'}, self.modify(context))
        return {'FINISHED'}


# -- warping ----------------------------------------------------------------------------------

EDITS_SUFFIX = ".edits"


def _warp_source(action):
    """The action Warp Motion starts from: re-run on its own result, the original again."""
    if action.get("reenact_modified_from") and action.name.endswith(".warp"):
        return bpy.data.actions.get(action["reenact_modified_from"], action)
    return action


def _edits_of(action):
    """The warp keyframe edits of `action`: those stored under the action warping starts from
    (so a key added while the warp result plays is not lost), else under its source's name."""
    source = _warp_source(action)
    return (bpy.data.actions.get(source.name + EDITS_SUFFIX)
            or bpy.data.actions.get(action.get("reenact_modified_from", action.name) + EDITS_SUFFIX))


class REENACT_OT_add_warp_key(bpy.types.Operator):
    """Store the armature's current pose at this frame as a motion-warping keyframe edit"""
    bl_idname = "reenact.add_warp_key"
    bl_label = "Add Warp Keyframe"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _Modify.poll(context)

    @reported
    def execute(self, context):
        arm, action = _active_armature(context)
        name = _warp_source(action).name + EDITS_SUFFIX
        edits = bpy.data.actions.get(name) or actions.new_action(name)
        edits.use_fake_user = True
        f = context.scene.frame_current
        root = _bone_order(arm)[0].name
        for pb in arm.pose.bones:
            for i in range(4):
                path = f'pose.bones["{pb.name}"].rotation_quaternion'
                fc = actions.ensure_fcurve(edits, path, i, pb.name)
                fc.keyframe_points.insert(f, pb.rotation_quaternion[i], options={'FAST'})
        for i in range(3):
            path = f'pose.bones["{root}"].location'
            fc = actions.ensure_fcurve(edits, path, i, root)
            fc.keyframe_points.insert(f, arm.pose.bones[root].location[i], options={'FAST'})
        self.report({'INFO'}, f"warp keyframe at frame {f} stored in '{name}'")
        return {'FINISHED'}


def _edits_from_action(arm, action, motion, edits_action, tol=1e-6):
    frames = sorted({int(round(k.co[0])) for fc in actions.curves(edits_action) for k in fc.keyframe_points})
    skel = motion.skeleton
    out = []
    for f in frames:
        t = f - motion.frame_start
        if not 0 <= t < motion.n_frames:
            raise ModifyError(f"warp keyframe at frame {f} is outside the action "
                              f"({motion.frame_start}..{motion.frame_start + motion.n_frames - 1})")
        rots = {}
        for k, name in enumerate(skel.names):
            q = [(_curve(edits_action, name, "rotation_quaternion", i) or None) for i in range(4)]
            if any(c is None for c in q):
                continue
            goal = quat.normalize(np.array([c.evaluate(f) for c in q]))
            if abs(abs(np.dot(goal, motion.rotations[t, k])) - 1.0) > tol:
                rots[k] = goal
        root = None
        lc = [_curve(edits_action, skel.names[0], "location", i) for i in range(3)]
        if all(c is not None for c in lc):
            ml = np.array(arm.data.bones[skel.names[0]].matrix_local)
            root = ml[:3, 3] + ml[:3, :3] @ np.array([c.evaluate(f) for c in lc])
            if np.linalg.norm(root - motion.root_translation[t]) < tol:
                root = None
        out.append(KeyEdit(t, rotations=rots, root_translation=root))
    return out


class REENACT_OT_warp_motion(_Modify, bpy.types.Operator):
    """Spread the warp keyframe edits over the action by motion warping (Witkin & Popovic): a new action passes exactly through the edited poses and keeps the tracked detail"""
    bl_idname = "reenact.warp_motion"
    bl_label = "Warp Motion"

    anchors: StringProperty(name="Anchors", default="",
                            description="Frames where the original is kept (comma separated); "
                                        "empty: the displacement is held beyond the outer edits")
    time_warp: StringProperty(name="Time Warp", default="",
                              description="Retime: 'output:source' frame pairs, e.g. '1:1, 60:40'")
    path_aware: BoolProperty(name="Turn Path", default=True,
                             description="A heading change also turns the direction of travel after it")

    def modify(self, context):
        arm, action = _active_armature(context)
        edits_action = _edits_of(action)
        action = _warp_source(action)  # re-running on our own result: start again from the original
        motion = motion_from_action(arm, action)
        edits = _edits_from_action(arm, action, motion, edits_action) if edits_action else []
        pairs = [(o - motion.frame_start, s - motion.frame_start) for o, s in _pairs(self.time_warp)]
        if not edits and not pairs:
            raise ModifyError("no warp keyframes: pose the character at a frame and use Add Warp Keyframe")
        anchors = [f - motion.frame_start for f in _frames(self.anchors, "anchors")]
        out = warp(motion, edits, anchors=anchors, time_pairs=pairs, path_aware=self.path_aware)
        new = write_action(arm, action, out, "warp")
        return f"'{new.name}': {len(edits)} keyframe edit(s), {out.n_frames} frames"


class REENACT_OT_join_action(_Modify, bpy.types.Operator):
    """Join another action (e.g. a fall made from keyframes) onto the active one at a frame: placed where the character is, facing its way, and warped into it over the blend frames"""
    bl_idname = "reenact.join_action"
    bl_label = "Join Action"

    action: StringProperty(name="Then", description="Action that follows (same armature)")
    frame: IntProperty(name="At Frame", default=0, description="Last frame of the active action kept (0: current frame)")
    start: IntProperty(name="From Frame", default=0, description="First frame of the joined action (0: its first)")
    blend: IntProperty(name="Blend Frames", default=10, min=1)

    def modify(self, context):
        arm, first_action = _active_armature(context)
        second_action = bpy.data.actions.get(self.action)
        if second_action is None:
            raise ModifyError(f"no action named '{self.action}' to join")
        first = motion_from_action(arm, first_action)
        second = motion_from_action(arm, second_action)
        at = (self.frame or context.scene.frame_current) - first.frame_start
        start = (self.start or second.frame_start) - second.frame_start
        out = transition(first, second, at, blend=self.blend, second_start=start)
        new = write_action(arm, first_action, out, "join")
        new["reenact_joined"] = second_action.name
        return f"'{new.name}': '{first_action.name}' to frame {at + first.frame_start}, then '{second_action.name}'"


# -- potential field ----------------------------------------------------------------------------

def _world_root_paths(objects, frames, context):
    """World XY of each object's root bone head (or origin) at scene frames, as the scene
    evaluates them (NLA strips included); one scene evaluation per frame for all of them."""
    scene = context.scene
    keep = scene.frame_current
    roots = [_bone_order(o)[0].name if o.type == 'ARMATURE' else None for o in objects]
    out = [[] for _ in objects]
    try:
        for f in frames:
            scene.frame_set(int(f))
            for i, (o, root) in enumerate(zip(objects, roots)):
                p = o.matrix_world @ o.pose.bones[root].head if root else o.matrix_world.translation
                out[i].append((p[0], p[1]))
    finally:
        scene.frame_set(keep)
    return [np.array(p) for p in out]


class REENACT_OT_potential_field(_Modify, bpy.types.Operator):
    """Bend the character's path over a frame range by Coulomb-law forces from the other characters and props: repulsive to avoid, attractive to chase a target; the body turns to the new heading and the gait is retimed"""
    bl_idname = "reenact.potential_field"
    bl_label = "Potential Field"

    mode: EnumProperty(name="Mode", items=[('AVOID', "Avoid", "Keep away from the others, return to the path"),
                                           ('CHASE', "Chase", "Head for the target character")], default='AVOID')
    target: StringProperty(name="Target", default="", description="Character (armature object) to chase")
    frame_start: IntProperty(name="Start", default=0, description="First frame bent (0: the action's first)")
    frame_end: IntProperty(name="End", default=0, description="Last frame bent (0: the action's last)")
    strength: FloatProperty(name="k", default=1.0, min=0.0, description="Coulomb constant k (m^2 at unit charges)")
    charge: FloatProperty(name="Charge", default=1.0, min=0.0)
    radius: FloatProperty(name="Body Radius", default=0.3, min=0.05, unit='LENGTH')
    prop_radius: FloatProperty(name="Prop Radius", default=0.5, min=0.0, unit='LENGTH',
                               description="Radius of every selected non-armature object (a prop)")

    def modify(self, context):
        arm, action = _active_armature(context)
        full = motion_from_action(arm, action)
        a = self.frame_start or full.frame_start
        b = self.frame_end or full.frame_start + full.n_frames - 1
        if not full.frame_start <= a < b <= full.frame_start + full.n_frames - 1:
            raise ModifyError(f"frame range {a}..{b} is outside the action "
                              f"({full.frame_start}..{full.frame_start + full.n_frames - 1})")
        i0, i1 = a - full.frame_start, b - full.frame_start
        part = full.copy(root_translation=full.root_translation[i0:i1 + 1], rotations=full.rotations[i0:i1 + 1])
        mw = np.array(arm.matrix_world)
        path = (part.root_translation @ mw[:3, :3].T + mw[:3, 3])[:, :2]
        frames = np.arange(a, b + 1)
        agents = [Agent(path, "avoid" if self.mode == 'AVOID' else "chase", charge=self.charge,
                        radius=self.radius, target=1 if self.mode == 'CHASE' else -1, name=arm.name)]
        others = [o for o in context.scene.objects if o.type == 'ARMATURE' and o is not arm]
        if self.mode == 'CHASE':
            tgt = bpy.data.objects.get(self.target)
            if tgt is None or tgt.type != 'ARMATURE':
                raise ModifyError(f"chase: set Target to another character's armature (got '{self.target}')")
            others = [tgt] + [o for o in others if o is not tgt]
        # the others keep playing past the range: give them room to be where they will be
        extra = np.arange(b + 1, b + 1 + 2 * len(frames))
        for o, p in zip(others, _world_root_paths(others, np.concatenate([frames, extra]), context)):
            agents.append(Agent(p, "fixed", charge=self.charge, radius=self.radius, name=o.name))
        props = [Prop(np.array(o.matrix_world.translation)[:2], radius=self.prop_radius, charge=self.charge, name=o.name)
                 for o in context.selected_objects if o.type != 'ARMATURE']
        bent = bend_paths(agents, props, k=self.strength, fps=part.fps)[0]
        # back into armature space (planar part of the object's transform)
        inv = np.linalg.inv(mw)
        bent_local = bent
        p3 = np.column_stack([bent.path, np.zeros(len(bent.path))])
        bent_local.path = (p3 @ inv[:3, :3].T + inv[:3, 3])[:, :2]
        seg = apply_path(part, bent_local)
        # splice: before the range as it was, the tail moved on from the new end
        pieces_rot = [full.rotations[:i0], seg.rotations]
        pieces_root = [full.root_translation[:i0], seg.root_translation]
        if i1 + 1 < full.n_frames:
            tail = full.copy(root_translation=full.root_translation[i1:], rotations=full.rotations[i1:])
            turn = heading(seg)[-1] - heading(part)[-1]
            tail = align_to(tail, 0, seg.root_translation[-1], heading(tail)[0] + turn)
            pieces_rot.append(tail.rotations[1:])
            pieces_root.append(tail.root_translation[1:])
        out = full.copy(root_translation=np.concatenate(pieces_root), rotations=np.concatenate(pieces_rot))
        new = write_action(arm, action, out, "avoid" if self.mode == 'AVOID' else "chase")
        state = "reached its goal" if bent.reached else ("caught the target" if self.mode == 'CHASE' else "did NOT reach its goal")
        return (f"'{new.name}': {len(others)} character(s), {len(props)} prop(s); {state}; "
                f"clearance {bent.min_clearance:.2f} m; range {len(frames)} -> {len(bent.path)} frames")


# -- foot contact --------------------------------------------------------------------------------

def _constraint_phases(arm, motion):
    """Contact phases from the actor's enabled Floor Contact scene constraints (ops/track.py /
    props: segment -> bone through the bone map, scene frame range); (phases, None)."""

    actor = getattr(arm, "reenact", None)
    if actor is None or not len(getattr(actor, "constraints", ())):
        return [], None
    bone_of = {m.name: m.bone for m in actor.bone_map if m.bone}
    legs = find_legs(motion.skeleton)
    foot_leg = {motion.skeleton.names[l.foot]: i for i, l in enumerate(legs)}
    phases = []
    last = motion.frame_start + motion.n_frames - 1
    for c in actor.constraints:
        if not c.enabled or c.kind != 'FLOOR_CONTACT':
            continue
        bone = bone_of.get(c.segment, c.segment)
        if bone not in foot_leg:
            continue
        a, b = max(c.frame_start, motion.frame_start), min(c.frame_end, last)
        if a > b:
            continue
        phases.append(ContactPhase(foot_leg[bone], "ankle", a - motion.frame_start, b - motion.frame_start))
    # the tracked floor stays where the tracking put it; Move to Floor sets another one
    return phases, None


def sole_offset(arm, motion):
    """How high the joint the floor is found by (the toe, or the ankle on a rig without toes)
    stands over its sole at rest, in armature space: Move to Floor puts the soles on the floor,
    not the joints. A robot model (or a rig mapped to one) has foot solids to tell; another rig
    is taken to have its toe joints on the sole (0)."""

    try:
        desc = armature.model_description(arm)
    except armature.RigError:
        return 0.0
    seg_of_bone = {s["bone"]: s for s in desc["segments"] if s.get("bone")}
    offsets = []
    for leg in find_legs(motion.skeleton):
        name = motion.skeleton.names[leg.toe if leg.toe >= 0 else leg.foot]
        s = seg_of_bone.get(name)
        if s is None:
            return 0.0
        rest = np.asarray(s["world_from_segment_rest"], float)
        sole = rest[:3, :3] @ np.asarray(armature.contact_point(arm, s["name"])) + rest[:3, 3]
        offsets.append(arm.data.bones[name].head_local.z - sole[2])
    return max(0.0, float(min(offsets)))


class REENACT_OT_fix_foot_contact(_Modify, bpy.types.Operator):
    """Hold planted feet on the floor (Kovar et al. 2002): contacts from foot height and speed, analytic two-bone leg IK, corrections blended, hips lowered where a leg would over-stretch"""
    bl_idname = "reenact.fix_foot_contact"
    bl_label = "Fix Foot Contact"

    use_floor: BoolProperty(name="Move to Floor", default=False,
                            description="Put the soles on a floor at Floor Height (else the feet stay on the "
                                        "tracked floor)")
    floor_height: FloatProperty(name="Floor Height", default=0.0, unit='LENGTH')
    height_tol: FloatProperty(name="Height Tolerance", default=0.03, min=0.0, unit='LENGTH',
                              description="A foot within this of its contact height may be planted")
    speed_tol: FloatProperty(name="Speed Tolerance", default=0.5, min=0.0,
                             description="A foot slower than this (m/s) may be planted")
    blend: IntProperty(name="Blend Frames", default=0, min=0, description="0: a quarter of a second")
    max_stretch: FloatProperty(name="Max Stretch", default=0.98, min=0.8, max=1.0,
                               description="Longest hip-ankle distance as a fraction of the leg")
    use_scene_constraints: BoolProperty(
        name="Use Scene Constraints", default=True,
        description="Take the contacts from the actor's Floor Contact scene constraints (those used "
                    "when tracking) where it has any; else detect them from foot height and speed")

    def modify(self, context):
        arm, action = _active_armature(context)
        if action.get("reenact_modified_from") and action.name.endswith(".feet"):
            action = bpy.data.actions.get(action["reenact_modified_from"], action)
        motion = motion_from_action(arm, action)
        phases, floor = (_constraint_phases(arm, motion) if self.use_scene_constraints else ([], None))
        source = "scene constraints"
        if not phases:
            phases = detect_contacts(motion, height_tol=self.height_tol, speed_tol=self.speed_tol)
            source = "detected"
        if not phases:
            raise ModifyError(f"no foot contacts found in '{action.name}' (raise the tolerances)")
        if self.use_floor:
            # the world floor z = h in armature space (a moved and scaled rig; turns about Z only)
            inv = np.linalg.inv(np.array(arm.matrix_world))
            floor = float(inv[2, :3] @ np.array([*arm.matrix_world.translation[:2], self.floor_height]) + inv[2, 3])
            floor += sole_offset(arm, motion)  # the joint stands that high when its sole is down
        out, _ = fix_foot_contact(motion, phases, floor_height=floor, blend=self.blend or None,
                                  max_stretch=self.max_stretch)
        before, after = measures(motion, phases), measures(out, phases)
        new = write_action(arm, action, out, "feet")
        new["reenact_foot_slide_cm"] = [before["slide_max"] * 100, after["slide_max"] * 100]
        return (f"'{new.name}': {len(phases)} contacts ({source}); foot slide max {before['slide_max'] * 100:.1f} cm -> "
                f"{after['slide_max'] * 100:.2f} cm, mean {before['slide_mean'] * 100:.1f} -> "
                f"{after['slide_mean'] * 100:.2f} cm; hips lowered up to "
                f"{out.meta['foot_contact']['max_hip_drop'] * 100:.1f} cm")


classes = (
    REENACT_OT_add_warp_key,
    REENACT_OT_warp_motion,
    REENACT_OT_join_action,
    REENACT_OT_potential_field,
    REENACT_OT_fix_foot_contact,
)
