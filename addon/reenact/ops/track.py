"""Tracking workflow operators: clip -> scene, keyframes, 2D joint markers, scene constraints,
Track Actor. Thin: the shot is exported to the same dict a shot file holds (core.shot) and run
by core.trackjob, the code `./reenact track --clip` runs too."""
import json
import math
import os
import time

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from .. import native
from ..blender import armature
from . import modal_job, reported, run_reported
from ..blender import props
from ..core import constraint_kinds, posecurve
from ..core import shot as shotfmt
from ..core.errors import ReenactError
from ..blender import actions
from mathutils import Vector
from ..core import trackjob
from ..blender import armature as om
from ..blender import library
from ..blender import clip_tracks

ACTION_PREFIX = "track"


class UserError(ReenactError):
    """A one-line message for self.report({'ERROR'})."""


# -- clip and camera -------------------------------------------------------------------------

def context_clip(context):
    space = getattr(context, "space_data", None)
    if space is not None and getattr(space, "type", "") == 'CLIP_EDITOR' and space.clip:
        return space.clip
    obj = props.actor(context)
    if obj is not None and obj.reenact.clip:
        return obj.reenact.clip
    return context.scene.active_clip


def clip_path(clip):
    return bpy.path.abspath(clip.filepath, library=clip.library)


def video_frame(clip, scene_frame):
    """Video frame number (1 = the file's first frame) shown at a scene frame."""
    return scene_frame - clip.frame_start + 1 + clip.frame_offset


def scene_frame(clip, video_frame_number):
    return video_frame_number - 1 - clip.frame_offset + clip.frame_start


def setup_scene_from_clip(context, clip):
    scene = context.scene
    w, h = clip.size
    if w <= 0 or h <= 0 or clip.frame_duration <= 0:
        raise UserError(f"{clip_path(clip)}: the clip has no readable frames")
    scene.active_clip = clip
    scene.frame_start = clip.frame_start
    scene.frame_end = clip.frame_start + clip.frame_duration - 1
    fps = clip.fps if clip.fps > 0 else 24.0
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0

    cam_obj = scene.camera
    if cam_obj is None or cam_obj.type != 'CAMERA':
        data = bpy.data.cameras.new("Clip Camera")
        cam_obj = bpy.data.objects.new("Clip Camera", data)
        scene.collection.objects.link(cam_obj)
        scene.camera = cam_obj
        # facing the standard actor (who faces -Y) from 6 m, lens at chest height
        cam_obj.location = (0.0, -6.0, 1.0)
        cam_obj.rotation_euler = (math.pi / 2, 0.0, 0.0)
    tc = clip.tracking.camera
    cam = cam_obj.data
    cam.sensor_fit = 'HORIZONTAL' if w >= h else 'VERTICAL'
    cam.sensor_width = tc.sensor_width
    cam.sensor_height = tc.sensor_width * h / w if w >= h else tc.sensor_width
    if cam.sensor_fit == 'VERTICAL':
        cam.sensor_height = tc.sensor_width
    cam.lens = tc.focal_length
    principal = getattr(tc, "principal", None)  # pixels from the bottom-left corner (3.4)
    if principal is not None and w > 0:
        side = max(w, h)
        cam.shift_x = (w / 2.0 - principal[0]) / side
        cam.shift_y = (h / 2.0 - principal[1]) / side
    cam.show_background_images = True
    bg = next((b for b in cam.background_images if b.source == 'MOVIE_CLIP' and b.clip == clip), None)
    if bg is None:
        bg = cam.background_images.new()
        bg.source = 'MOVIE_CLIP'
        bg.clip = clip
    bg.use_camera_clip = False
    bg.alpha = 1.0
    bg.frame_method = 'FIT'

    solved = clip.tracking.reconstruction.is_valid
    con = next((c for c in cam_obj.constraints if c.type == 'CAMERA_SOLVER'), None)
    if solved and con is None:
        con = cam_obj.constraints.new('CAMERA_SOLVER')
        con.use_active_clip = False
        con.clip = clip
    elif not solved and con is not None:
        cam_obj.constraints.remove(con)
    obj = props.actor(context)
    if obj is not None:
        obj.reenact.clip = clip
    return cam_obj, solved


def shot_camera(context, clip, arm_obj, frames):
    """The shot's camera dict (OpenCV convention, tracker world = armature space): a per-frame
    pose when the camera moves (solved, constrained or animated)."""
    scene = context.scene
    cam_obj = scene.camera
    if cam_obj is None or cam_obj.type != 'CAMERA':
        raise UserError("the scene has no camera; run Set Up from Clip first")
    w, h = clip.size
    cam = cam_obj.data
    if cam.type != 'PERSP':
        raise UserError(f"camera '{cam_obj.name}' is not a perspective camera")
    f_px = shotfmt.focal_px(cam.lens, cam.sensor_height if cam.sensor_fit == 'VERTICAL' else cam.sensor_width,
                            cam.sensor_fit, w, h)
    moving = bool(cam_obj.constraints) or bool(cam_obj.animation_data and cam_obj.animation_data.action) \
        or cam_obj.parent is not None
    world_from_arm = _world_from_armature(arm_obj)
    out = {"focal_px": f_px, "size": [w, h], "principal": shotfmt.principal_px(cam.shift_x, cam.shift_y, w, h),
           "cam_from_world": shotfmt.opencv_from_blender_camera(_matrix(cam_obj.matrix_world), world_from_arm),
           "cam_from_world_per_frame": {}}
    if moving:
        keep = scene.frame_current
        for f in frames:
            scene.frame_set(f)
            out["cam_from_world_per_frame"][video_frame(clip, f)] = shotfmt.opencv_from_blender_camera(
                _matrix(cam_obj.matrix_world), _world_from_armature(arm_obj))
        scene.frame_set(keep)
    return out


def _matrix(m):
    return [list(row) for row in m]


def _world_from_armature(obj):
    loc, rot, scale = obj.matrix_world.decompose()
    if max(abs(s - 1.0) for s in scale) > 1e-4:
        raise UserError(f"armature '{obj.name}' is scaled ({scale.x:.3g}, {scale.y:.3g}, {scale.z:.3g}); "
                        "apply its scale (Ctrl+A) or resize with Add Robot Model's height")
    return _matrix(obj.matrix_world)


def joint_markers(clip, frame, landmark_names):
    """{landmark: [x, y] pixels, y down} for the clip's tracks named after landmarks that have
    an enabled marker exactly at the clip frame."""
    w, h = clip.size
    lower = {n.lower(): n for n in landmark_names}
    out = {}
    for track in clip.tracking.tracks:
        name = lower.get(track.name.strip().lower())
        if name is None:
            continue
        marker = track.markers.find_frame(frame, exact=True)
        if marker is None or marker.mute:
            continue
        out[name] = [marker.co[0] * w, (1.0 - marker.co[1]) * h]
    return out


def all_joint_markers(clip, landmark_names):
    """[{frame (video), joints}] for every frame that has joint markers: the artist's trusted
    ones. A detector's marker still where it put it is a detection (clip_tracks.shot_keypoints),
    not a marker; one the artist moved or added is theirs."""
    frames = {}
    lower = {n.lower(): n for n in landmark_names}
    w, h = clip.size
    detected = clip_tracks.detections(clip)
    for track in clip.tracking.tracks:
        name = lower.get(track.name.strip().lower())
        if name is None:
            continue
        for marker in track.markers:
            if marker.mute:
                continue
            vf = marker.frame + clip.frame_offset  # clip frames start at 1 with the file
            if detected and clip_tracks.is_detection(detected, track.name, vf, marker.co):
                continue
            frames.setdefault(vf, {})[name] = [marker.co[0] * w, (1.0 - marker.co[1]) * h]
    return [{"frame": f, "joints": j} for f, j in sorted(frames.items())]


# -- keyframes -------------------------------------------------------------------------------

def upsert_keyframe(obj, frame, pose, source='POSE', error_px=-1.0):
    kfs = obj.reenact.keyframes
    item = next((k for k in kfs if k.frame == frame), None)
    if item is None:
        item = kfs.add()
        # keep the list sorted by frame
        index = len(kfs) - 1
        target = sum(1 for k in kfs if k.frame < frame and k != item)
        kfs.move(index, target)
        item = kfs[target]
    item.frame = frame
    item.name = f"Frame {frame}"
    item.source = source
    item.pose_json = json.dumps(pose)
    item.error_px = error_px
    obj.reenact.keyframe_index = list(kfs).index(item)
    armature.key_pose(obj, frame)
    return item


def _need_actor(context):
    obj = props.actor(context)
    if obj is None:
        raise UserError("no robot model: add one (Add Robot Model) or map an armature (Map Rig)")
    return obj


class REENACT_OT_setup_from_clip(bpy.types.Operator):
    """Set the scene's frame range, fps and resolution from the clip; a camera with the clip's
    focal length and sensor and the clip as its background (and solved motion if present)"""
    bl_idname = "reenact.setup_from_clip"
    bl_label = "Set Up Scene from Clip"
    bl_options = {'REGISTER', 'UNDO'}

    filepath: StringProperty(name="Clip File", subtype='FILE_PATH', default="",
                             description="Load this video first (empty: the Clip Editor's clip)")

    @reported
    def execute(self, context):
        if self.filepath:

            path = bpy.path.abspath(self.filepath)
            if not os.path.isfile(path):
                raise UserError(f"{path}: clip file not found")
            known = set(bpy.data.movieclips)
            try:
                clip = bpy.data.movieclips.load(path, check_existing=True)
            except RuntimeError:
                raise UserError(f"{path}: Blender cannot read this file as a clip") from None
            w, h = clip.size
            if clip not in known and (w <= 0 or h <= 0 or clip.frame_duration <= 0):
                # Blender "loads" any bytes; an unreadable file must not stay behind as a clip.
                bpy.data.movieclips.remove(clip)
                raise UserError(f"{path}: the clip has no readable frames")
        else:
            clip = context_clip(context)
        if clip is None:
            raise UserError("no clip: open one in the Clip Editor or give a file")
        space = getattr(context, "space_data", None)
        if space is not None and getattr(space, "type", "") == 'CLIP_EDITOR':
            space.clip = clip
        cam_obj, solved = setup_scene_from_clip(context, clip)
        w, h = clip.size
        self.report({'INFO'}, f"Scene set from '{clip.name}': {w}x{h}, {clip.frame_duration} frames at "
                              f"{clip.fps:.3g} fps; camera '{cam_obj.name}'"
                              + (" follows the solved camera motion" if solved else ""))
        return {'FINISHED'}


class REENACT_OT_mark_keyframe(bpy.types.Operator):
    """Store the armature's current pose as a keyframe (an alignment with the clip) at this frame"""
    bl_idname = "reenact.mark_keyframe"
    bl_label = "Mark Keyframe"
    bl_options = {'REGISTER', 'UNDO'}

    @reported
    def execute(self, context):
        obj = _need_actor(context)
        frame = context.scene.frame_current
        upsert_keyframe(obj, frame, armature.read_pose(obj))
        self.report({'INFO'}, f"Keyframe at frame {frame} ({len(obj.reenact.keyframes)} keyframes)")
        return {'FINISHED'}


class _KeyframeOp:
    """An operator on one of the armature's keyframes: `index`, or the selected one."""
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(default=-1, description="Keyframe index (-1: the selected one)")

    def chosen(self, context):
        """(armature, its keyframes, the index acted on)."""
        obj = _need_actor(context)
        kfs = obj.reenact.keyframes
        i = obj.reenact.keyframe_index if self.index < 0 else self.index
        if not 0 <= i < len(kfs):
            raise UserError("no such keyframe")
        return obj, kfs, i


class REENACT_OT_jump_to_keyframe(_KeyframeOp, bpy.types.Operator):
    """Go to this keyframe's frame and show its aligned pose"""
    bl_idname = "reenact.jump_to_keyframe"
    bl_label = "Jump to Keyframe"

    @reported
    def execute(self, context):
        obj, kfs, i = self.chosen(context)
        obj.reenact.keyframe_index = i
        context.scene.frame_set(kfs[i].frame)
        armature.apply_pose(obj, json.loads(kfs[i].pose_json))
        return {'FINISHED'}


class REENACT_OT_remove_keyframe(_KeyframeOp, bpy.types.Operator):
    """Remove this keyframe (the tracked motion is kept until the next track)"""
    bl_idname = "reenact.remove_keyframe"
    bl_label = "Remove Keyframe"

    @reported
    def execute(self, context):
        obj, kfs, i = self.chosen(context)
        frame = kfs[i].frame
        kfs.remove(i)
        obj.reenact.keyframe_index = min(i, len(kfs) - 1)
        self.report({'INFO'}, f"Removed the keyframe at frame {frame}")
        return {'FINISHED'}


class REENACT_OT_add_joint_marker(bpy.types.Operator):
    """Add a Clip Editor track named after a joint at this frame, placed where the armature's
    joint projects, ready to be dragged onto the actor's joint"""
    bl_idname = "reenact.add_joint_marker"
    bl_label = "Add Joint Marker"
    bl_options = {'REGISTER', 'UNDO'}

    joint: StringProperty(name="Joint")

    @reported
    def execute(self, context):
        obj = _need_actor(context)
        clip = context_clip(context)
        if clip is None:
            raise UserError("no clip: run Set Up from Clip first")
        names = armature.landmark_names(obj)
        if self.joint not in names:
            raise UserError(f"'{self.joint}' is not a joint of the robot model "
                            f"(joints: {', '.join(names)})")
        frame = context.scene.frame_current
        cf = video_frame(clip, frame) - clip.frame_offset
        camera = shot_camera(context, clip, obj, [frame])
        cam_from_world = shotfmt.cam_from_world_at(camera, video_frame(clip, frame))
        xy = armature.project_landmarks(obj, camera, cam_from_world).get(self.joint)
        w, h = clip.size
        co = (0.5, 0.5) if xy is None else (min(max(xy[0] / w, 0.0), 1.0), min(max(1.0 - xy[1] / h, 0.0), 1.0))
        track = clip.tracking.tracks.get(self.joint) or clip.tracking.tracks.new(name=self.joint, frame=cf)
        track.markers.insert_frame(cf, co=co)
        for t in clip.tracking.tracks:
            t.select = t == track
        clip.tracking.tracks.active = track
        return {'FINISHED'}


class REENACT_OT_align_from_markers(bpy.types.Operator):
    """Solve the armature's 3D pose at this frame from Clip Editor markers named after joints
    (starting from the current pose) and mark it as a keyframe"""
    bl_idname = "reenact.align_from_markers"
    bl_label = "Align from Markers"
    bl_options = {'REGISTER', 'UNDO'}

    frame: IntProperty(default=-1, description="Scene frame (-1: the current frame)")

    @reported
    def execute(self, context):
        obj = _need_actor(context)
        clip = context_clip(context)
        if clip is None:
            raise UserError("no clip: run Set Up from Clip first")
        scene = context.scene
        frame = scene.frame_current if self.frame < 0 else self.frame
        if frame != scene.frame_current:
            scene.frame_set(frame)
        names = armature.landmark_names(obj)
        markers = joint_markers(clip, video_frame(clip, frame) - clip.frame_offset, names)
        if len(markers) < trackjob.MIN_ALIGN_MARKERS:
            raise UserError(f"frame {frame}: {len(markers)} joint markers; alignment needs at least "
                            f"{trackjob.MIN_ALIGN_MARKERS} (tracks named after joints, e.g. "
                            f"{', '.join(names[:4])}, ...)")
        camera = shot_camera(context, clip, obj, [frame])
        cam_from_world = shotfmt.cam_from_world_at(camera, video_frame(clip, frame))
        model = armature.model_description(obj)
        pose, err = trackjob.align(model, camera, cam_from_world, markers, armature.read_pose(obj))
        armature.apply_pose(obj, pose)
        upsert_keyframe(obj, frame, pose, source='MARKERS', error_px=err)
        self.report({'INFO'}, f"Aligned frame {frame} from {len(markers)} joint markers: "
                              f"mean error {err:.2f} px")
        return {'FINISHED'}


# -- scene constraints -----------------------------------------------------------------------

CONSTRAINT_COLLECTION = "Reenact Scene Constraints"


def _constraint_collection(scene):
    coll = bpy.data.collections.get(CONSTRAINT_COLLECTION)
    if coll is None:
        coll = bpy.data.collections.new(CONSTRAINT_COLLECTION)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def _plane_object(scene, name, location=(0, 0, 0), size=6.0):
    obj = bpy.data.objects.get(name)
    if obj is not None:
        return obj
    mesh = bpy.data.meshes.new(name)
    s = size / 2
    mesh.from_pydata([(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    obj.display_type = 'WIRE'
    obj.show_name = True
    obj.hide_render = True  # stands for the filmed floor, not part of a render
    _constraint_collection(scene).objects.link(obj)
    return obj


def _direction_empty(scene, name, location, direction):
    obj = bpy.data.objects.new(name, None)
    obj.empty_display_type = 'SINGLE_ARROW'
    obj.empty_display_size = 0.8
    obj.show_name = True
    obj.location = location
    # the arrow is the empty's local Z
    obj.rotation_mode = 'QUATERNION'
    obj.rotation_quaternion = Vector((0, 0, 1)).rotation_difference(Vector(direction))
    _constraint_collection(scene).objects.link(obj)
    return obj


def default_segment(obj, kind):
    segs = armature.segment_names(obj)
    if constraint_kinds.by_enum(kind).contact:
        return next((s for s in segs if s.startswith("foot")), segs[-1] if segs else "")
    return segs[0] if segs else ""


class REENACT_OT_add_scene_constraint(bpy.types.Operator):
    """Add a scene constraint for the tracker (seed §3.2): floor contact, foot plant, straight
    walk, constant speed or a custom plane, over a frame range"""
    bl_idname = "reenact.add_scene_constraint"
    bl_label = "Add Scene Constraint"
    bl_options = {'REGISTER', 'UNDO'}

    kind: EnumProperty(name="Type", items=props.CONSTRAINT_KINDS, default='FLOOR_CONTACT')
    segment: StringProperty(name="Segment", description="Robot-model segment (empty: a foot for contacts, "
                                                        "the pelvis otherwise)")
    frame_start: IntProperty(name="Start", default=-1, description="-1: the current frame")
    frame_end: IntProperty(name="End", default=-1, description="-1: the scene's end frame")
    target: StringProperty(name="Object", description="Plane or direction object (empty: create one)")

    def invoke(self, context, event):
        obj = props.actor(context)
        if obj is not None and not self.segment:
            self.segment = default_segment(obj, self.kind)
        if self.frame_start < 0:
            self.frame_start = context.scene.frame_current
        if self.frame_end < 0:
            self.frame_end = context.scene.frame_end
        return context.window_manager.invoke_props_dialog(self)

    @reported
    def execute(self, context):
        obj = _need_actor(context)
        scene = context.scene
        segment = self.segment or default_segment(obj, self.kind)
        if segment not in armature.segment_names(obj):
            raise UserError(f"'{segment}' is not a segment of the robot model "
                            f"(segments: {', '.join(armature.segment_names(obj))})")
        start = scene.frame_current if self.frame_start < 0 else self.frame_start
        end = scene.frame_end if self.frame_end < 0 else self.frame_end
        if end < start:
            raise UserError(f"frame range {start}-{end} is empty")
        target = None
        if self.target:
            target = bpy.data.objects.get(self.target)
            if target is None:
                raise UserError(f"no object named '{self.target}'")
        else:  # the scene object the kind reads, made for the artist to move
            kind = constraint_kinds.by_enum(self.kind)
            if kind.target == "floor":
                target = _plane_object(scene, "Floor")
            elif kind.target == "plane":
                target = _plane_object(scene, f"Plane {segment} {start}-{end}", armature.segment_head(obj, segment), 1.0)
            elif kind.target == "direction":
                direction = armature.walking_direction(obj)
                target = _direction_empty(scene, f"Walk {start}-{end}", armature.segment_head(obj, segment), direction)
        c = obj.reenact.constraints.add()
        c.kind, c.segment, c.frame_start, c.frame_end, c.target = self.kind, segment, start, end, target
        c.name = f"{constraint_kinds.by_enum(self.kind).label}: {segment} {start}-{end}"
        obj.reenact.constraint_index = len(obj.reenact.constraints) - 1
        self.report({'INFO'}, f"Added scene constraint {c.name}")
        return {'FINISHED'}


class REENACT_OT_remove_scene_constraint(bpy.types.Operator):
    """Remove the selected scene constraint"""
    bl_idname = "reenact.remove_scene_constraint"
    bl_label = "Remove Scene Constraint"
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(default=-1)

    @reported
    def execute(self, context):
        obj = _need_actor(context)
        cs = obj.reenact.constraints
        i = obj.reenact.constraint_index if self.index < 0 else self.index
        if not 0 <= i < len(cs):
            raise UserError("no such scene constraint")
        cs.remove(i)
        obj.reenact.constraint_index = min(i, len(cs) - 1)
        return {'FINISHED'}


def constraints_for_shot(obj, clip):
    out = []
    world_from_arm = None
    for c in obj.reenact.constraints:
        if not c.enabled:
            continue
        kind = constraint_kinds.by_enum(c.kind)
        d = {"type": kind.name, "segment": c.segment, "weight": c.weight,
             "frames": [video_frame(clip, c.frame_start), video_frame(clip, c.frame_end)]}
        if kind.plane:
            if c.target is None:
                raise UserError(f"scene constraint '{c.name}' has no plane object")
            d["plane"] = armature.plane_in_armature_space(obj, c.target)
        if kind.contact:
            d["point"] = armature.contact_point(obj, c.segment)
        if kind.direction:
            d["direction"] = armature.direction_in_armature_space(obj, c.target) if c.target else [0, -1, 0]
        out.append(d)
    del world_from_arm
    return out


# -- the shot --------------------------------------------------------------------------------

def shot_from_scene(context, obj, frame_range=None):
    """The shot dict (core.shot format, video frame numbers) for an armature in this scene."""
    clip = obj.reenact.clip or context.scene.active_clip
    if clip is None:
        raise UserError(f"armature '{obj.name}' has no clip: run Set Up from Clip")
    scene = context.scene
    first, last = frame_range or (scene.frame_start, scene.frame_end)
    keyframes = [dict(json.loads(k.pose_json), frame=video_frame(clip, k.frame)) for k in obj.reenact.keyframes]
    markers = all_joint_markers(clip, armature.landmark_names(obj))
    if not keyframes:
        raise UserError("no keyframes: pose the armature over the clip and Mark Keyframe, "
                        "or Align from Markers")
    frames = range(first, last + 1)
    a = obj.reenact
    shot = {"reenact_shot": 1, "clip": clip_path(clip),
            "frame_range": [video_frame(clip, first), video_frame(clip, last)],
            "fps": clip.fps if clip.fps > 0 else scene.render.fps / scene.render.fps_base,
            "camera": shot_camera(context, clip, obj, frames),
            "model": trackjob.model_spec(armature.model_description(obj)),
            "keyframes": keyframes, "markers": markers,
            "constraints": constraints_for_shot(obj, clip),
            # Detect Joints' / Import Keypoints' tracks: evidence at every frame, not keyframes
            "keypoints": clip_tracks.shot_keypoints(clip, armature.landmark_names(obj)),
            "settings": {"mode": a.mode, "pyramid_levels": a.pyramid_levels,
                         "points_per_pixel": a.points_per_pixel, "iterations": a.iterations,
                         "interval_start": a.interval_start, "silhouette": a.silhouette}}
    return shotfmt.validate(shot, f"armature '{obj.name}'")


def add_boundary_keyframes(obj, clip, shot, scene_range):
    """Re-tracking a sub-range: where no keyframe sits at the range's ends, the poses already
    tracked there hold them, so the new stretch joins the old motion without a jump."""
    action = obj.animation_data.action if obj.animation_data else None
    if action is None or not action.get("reenact_tracked"):
        return
    have = {k["frame"] for k in shot["keyframes"]}
    samples = None
    for f in scene_range:
        vf = video_frame(clip, f)
        if vf in have:
            continue
        samples = samples if samples is not None else armature.action_samples(obj, action)
        if f in samples:
            shot["keyframes"].append(dict(samples[f]["pose"], frame=vf))
    shot["keyframes"].sort(key=lambda k: k["frame"])


# -- writing the result ----------------------------------------------------------------------

def write_action(context, obj, clip, result, shot, replace_range):
    """Write per-frame poses into the armature's tracked Action (created, or the current tracked
    one with only `replace_range` (scene frames) replaced). Returns the action."""

    first, last = replace_range
    old = obj.animation_data.action if obj.animation_data else None
    previous = om.action_samples(obj, old) if old is not None and old.get("reenact_tracked") else {}
    new = {}
    for fr in result["frames"]:
        f = scene_frame(clip, fr["frame"])
        res = fr.get("residual", 0.0)
        new[f] = {"pose": {"root_translation": fr["root_translation"], "rotations": fr["rotations"]},
                  "residual": res if res == res else 0.0}  # NaN (keyframe rows) -> 0
    merged = posecurve.replace_range(previous, new, first, last)
    action = om.action_from_samples(obj, merged, name=f"{ACTION_PREFIX}_{obj.name}")
    residuals = [merged[f]["residual"] for f in sorted(merged)]
    frames = sorted(merged)
    action["reenact_tracked"] = True
    meta = {"source_clip": clip_path(clip), "frame_range": [frames[0], frames[-1]],
            "fps": float(shot.get("fps", 24.0)), "keyframes": [k["frame"] for k in shot["keyframes"]],
            "settings": dict(shot["settings"]), "residuals": residuals,
            "constraints": [c["type"] + ":" + c["segment"] for c in shot["constraints"]]}
    action["reenact"] = meta
    if obj.animation_data is None:
        obj.animation_data_create()
    actions.assign_action(obj, action)
    obj.reenact.last_action = action.name
    return action


def save_to_library(context, action, meta):
    """Save to the action library; returns (stored name, error message or None)."""
    try:
        return library.save_action(action, metadata=meta, tags=("tracked",)), None
    except Exception as exc:  # noqa: BLE001 - any library failure must not lose the tracked action
        return None, str(exc).splitlines()[0]


# -- Track Actor -----------------------------------------------------------------------------

def _track_job(shot, video_range, stop_after=0):
    """trackjob.track as a modal_job.Job: its progress and message, cancelled by the job's event."""
    def work(job):
        def progress(fraction, message, frames=None):
            job.progress, job.status = fraction, message
            return not job.cancel.is_set()

        if job.cancel.is_set():  # Esc before the first tick: nothing was started
            return {"frames": [], "cancelled": True, "status": "cancelled", "error": None, "warnings": []}
        return trackjob.track(shot, video_range, progress=progress, stop_after=stop_after)
    return modal_job.Job(work, status="starting")


class REENACT_OT_track_actor(bpy.types.Operator):
    """Track the actor over the frame range between the keyframes, with the scene constraints;
    the result is an Action on the armature, saved to the action library. Esc cancels"""
    bl_idname = "reenact.track_actor"
    bl_label = "Track Actor"
    bl_options = {'REGISTER', 'UNDO'}

    frame_start: IntProperty(name="Start", default=-1, description="-1: the scene's start frame")
    frame_end: IntProperty(name="End", default=-1, description="-1: the scene's end frame")
    save_library: BoolProperty(name="Save to Library", default=True)
    library_path: StringProperty(name="Library", subtype='FILE_PATH', default="",
                                 description="Action library .blend (empty: the add-on preferences')")
    on_cancel: EnumProperty(name="On Cancel", items=[
        ('ACTOR', "Actor's Setting", "As set on the armature"),
        ('DISCARD', "Keep Nothing", "Esc leaves the animation as it was"),
        ('KEEP', "Keep Frames Done", "Esc keeps the frames tracked so far")], default='ACTOR')

    stop_after_frames: IntProperty(
        name="Stop After", default=0, min=0, options={'HIDDEN', 'SKIP_SAVE'},
        description="Cancel after this many tracked frames, as Esc would (scripts and tests)")

    @classmethod
    def poll(cls, context):
        return not context.window_manager.reenact_track.running

    def _prepare(self, context):
        obj = _need_actor(context)
        scene = context.scene
        first = scene.frame_start if self.frame_start < 0 else self.frame_start
        last = scene.frame_end if self.frame_end < 0 else self.frame_end
        if last <= first:
            raise UserError(f"frame range {first}-{last} has fewer than two frames")
        native.require()
        shot = shot_from_scene(context, obj, (first, last))
        clip = obj.reenact.clip or scene.active_clip
        add_boundary_keyframes(obj, clip, shot, (first, last))
        return obj, clip, shot, (first, last)

    def execute(self, context):
        """Blocking run (headless, scripts): prints progress."""
        try:
            obj, clip, shot, rng = self._prepare(context)
        except Exception as exc:  # noqa: BLE001
            return run_reported(self, lambda: (_ for _ in ()).throw(exc))

        t0 = time.monotonic()
        last_print = [0.0]

        def progress(fraction, message, frames=None):
            now = time.monotonic()
            if now - last_print[0] > 0.5 or fraction >= 1.0:
                print(f"reenact: track {100 * fraction:5.1f}% {message}", flush=True)
                last_print[0] = now
            return True

        try:
            result = trackjob.track(shot, (video_frame(clip, rng[0]), video_frame(clip, rng[1])), progress=progress,
                                    stop_after=self.stop_after_frames)
        except (ValueError, RuntimeError, IndexError, shotfmt.ShotError) as exc:
            self.report({'ERROR'}, f"tracking failed: {str(exc).splitlines()[0]}")
            return {'CANCELLED'}
        if result.get("cancelled"):
            mode = obj.reenact.on_cancel if self.on_cancel == 'ACTOR' else self.on_cancel
            if mode == 'DISCARD' or not result["frames"]:
                self.report({'WARNING'}, "Track Actor cancelled; the animation is unchanged")
                return {'CANCELLED'}
        return self._finish(context, obj, clip, shot, rng, result, time.monotonic() - t0)

    def invoke(self, context, event):
        try:
            obj, clip, shot, rng = self._prepare(context)
        except Exception as exc:  # noqa: BLE001
            return run_reported(self, lambda: (_ for _ in ()).throw(exc))
        self._obj_name, self._clip_name, self._shot, self._rng = obj.name, clip.name, shot, rng
        self._t0 = time.monotonic()
        job = _track_job(shot, (video_frame(clip, rng[0]), video_frame(clip, rng[1])), self.stop_after_frames)
        return modal_job.begin(self, context, job, "reenact_track", "starting",
                               redraw=('CLIP_EDITOR', 'VIEW_3D'))

    modal = modal_job.modal

    def job_ended(self, context, job, state):
        obj = bpy.data.objects.get(self._obj_name)
        clip = bpy.data.movieclips.get(self._clip_name)
        if job.error is not None:
            state.status = f"failed: {str(job.error).splitlines()[0]}"
            self.report({'ERROR'}, f"tracking failed: {str(job.error).splitlines()[0]}")
            return {'CANCELLED'}
        result = job.result
        if result.get("cancelled"):
            mode = obj.reenact.on_cancel if self.on_cancel == 'ACTOR' else self.on_cancel
            if mode == 'DISCARD' or not result["frames"]:
                state.status = "cancelled; nothing changed"
                self.report({'WARNING'}, "Track Actor cancelled; the animation is unchanged")
                return {'CANCELLED'}
        done = self._finish(context, obj, clip, self._shot, self._rng, result, time.monotonic() - self._t0)
        state.status = self._summary
        return done

    def _finish(self, context, obj, clip, shot, rng, result, seconds):
        frames = result["frames"]
        if not frames:
            self.report({'ERROR'}, "the tracker returned no frames")
            return {'CANCELLED'}
        done_range = (scene_frame(clip, frames[0]["frame"]), scene_frame(clip, frames[-1]["frame"]))
        if result.get("cancelled"):
            rng = (rng[0], max(rng[0], done_range[1]))
        action = write_action(context, obj, clip, result, shot, rng)
        stored, err = (None, None)
        if self.save_library:
            meta = dict(action["reenact"].to_dict()) if hasattr(action["reenact"], "to_dict") else {}
            if self.library_path:
                try:

                    stored = library.save_action(action, library_path=bpy.path.abspath(self.library_path),
                                                 metadata=meta, tags=("tracked",))
                except Exception as exc:  # noqa: BLE001
                    err = str(exc).splitlines()[0]
            else:
                stored, err = save_to_library(context, action, meta)
            if stored:
                obj.reenact.last_library_name = stored
        res = [f.get("residual", 0.0) for f in frames]
        worst = max(range(len(res)), key=lambda i: res[i]) if res else 0
        tail = " (cancelled: frames done kept)" if result.get("cancelled") else ""
        self._summary = (f"tracked {len(frames)} frames in {seconds:.1f} s; mean residual "
                         f"{sum(res) / max(1, len(res)):.3g}, worst frame {done_range[0] + worst}{tail}")
        print(f"reenact: {self._summary}; action '{action.name}'" + (f", library '{stored}'" if stored else ""))
        if err:
            self.report({'WARNING'}, f"Action '{action.name}' kept on the armature but not saved to the "
                                     f"library: {err}")
        else:
            self.report({'INFO'}, self._summary)
        if result.get("error"):
            self.report({'WARNING'}, result["error"])
        for w in result.get("warnings") or []:
            self.report({'WARNING'}, w)
        damage = result.get("damage") or []
        if damage:  # old-film damage, by frame: what the tracker bridged, compensated or split
            self.report({'WARNING'}, f"{len(damage)} damaged frames handled: " + "; ".join(damage[:8])
                        + (" ..." if len(damage) > 8 else ""))
            for d in damage:
                print(f"reenact: damage: {d}")
        return {'FINISHED'}


class REENACT_OT_goto_frame(bpy.types.Operator):
    """Go to a frame (e.g. a badly tracked one)"""
    bl_idname = "reenact.goto_frame"
    bl_label = "Go to Frame"
    bl_options = {'REGISTER'}

    frame: IntProperty(name="Frame")

    def execute(self, context):
        context.scene.frame_set(self.frame)
        return {'FINISHED'}


classes = (REENACT_OT_goto_frame, REENACT_OT_setup_from_clip, REENACT_OT_mark_keyframe, REENACT_OT_jump_to_keyframe,
           REENACT_OT_remove_keyframe, REENACT_OT_add_joint_marker, REENACT_OT_align_from_markers,
           REENACT_OT_add_scene_constraint, REENACT_OT_remove_scene_constraint, REENACT_OT_track_actor)
