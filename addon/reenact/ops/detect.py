"""Detect Joints and Import Keypoints (Clip Editor › Sidebar › Reenact): a 2D joint detector's
output as one Clip Editor track per joint (blender/clip_tracks.py). The detector runs in its own
venv's python as a subprocess (core.keypoints.run_detector, cached), never in Blender's Python;
the modal operator polls it from a timer, Esc kills it and changes nothing. Both operators are
undoable (REGISTER, UNDO): the tracks are clip data, in Blender's undo like a hand-placed marker."""
import os
import threading

import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from . import reported
from .track import UserError, clip_path, context_clip, video_frame
from ..blender import clip_tracks, prefs
from ..core import keypoints as K

HOW_TO_INSTALL = ("no detector python set: run `requirements/ensure_venv.sh detect` and then "
                  "`./reenact install-addon` in the reenact folder (or set Preferences › Add-ons › "
                  "Reenact › Detector Python to its .venv/detect/bin/python)")


def detector_python(context):
    p = prefs.get(context)
    path = bpy.path.abspath(p.detector_python) if p and p.detector_python else ""
    if not path:
        raise UserError(HOW_TO_INSTALL)
    if not os.path.isfile(path):
        raise UserError(f"{path}: the detector python does not exist; {HOW_TO_INSTALL}")
    return path


def clip_video_range(context, clip, first=-1, last=-1):
    """Video frames to detect: the given ones, else the scene's range, within the clip."""
    scene = context.scene
    a = video_frame(clip, scene.frame_start) if first < 0 else first
    b = video_frame(clip, scene.frame_end) if last < 0 else last
    lo, hi = 1 + clip.frame_offset, clip.frame_duration + clip.frame_offset
    a, b = max(a, lo), min(b, hi)
    if b < a:
        raise UserError(f"clip '{clip.name}': no frames of it in the range {first}-{last}")
    return a, b


def _need_clip(context):
    clip = context_clip(context)
    if clip is None:
        raise UserError("no clip: open one in the Clip Editor")
    path = clip_path(clip)
    if clip.source != 'MOVIE' or not os.path.isfile(path):
        raise UserError(f"clip '{clip.name}': {path}: the detector needs a movie file")
    return clip, path


def _report_written(op, clip, counts, how):
    tracks, markers, muted = counts
    text = (f"{how}: {tracks} joint tracks, {markers} markers ({muted} muted below the threshold) "
            f"in clip '{clip.name}'")
    print(f"reenact: {text}", flush=True)
    op.report({'INFO'}, text)


class _DetectRun:
    """run_detector on a worker thread; the modal operator polls it."""
    def __init__(self, video, rng, roi, python):
        self.args = (video, rng, roi, python)
        self.cancel = threading.Event()
        self.done, self.total = 0, max(1, rng[1] - rng[0] + 1)
        self.result = self.error = None
        self.thread = threading.Thread(target=self._work, daemon=True)

    def _progress(self, done, total):
        self.done, self.total = done, total

    def _work(self):
        video, rng, roi, python = self.args
        out = os.path.join(K.default_cache_dir(), f".blender-{os.getpid()}-{id(self)}.json")
        try:
            self.result = K.run_detector(video, out, rng, roi, python=python, progress=self._progress,
                                         cancel=self.cancel.is_set)
        except Exception as exc:  # noqa: BLE001 - reported on the main thread
            self.error = exc
        finally:
            if os.path.exists(out):
                os.remove(out)   # the cache keeps the result; this copy was only passed on


class REENACT_OT_detect_joints(bpy.types.Operator):
    """Detect the actor's 2D joints in the clip's frames (a keypoint network run outside Blender)
    and write one track per joint, muted where the network is unsure. Esc cancels"""
    bl_idname = "reenact.detect_joints"
    bl_label = "Detect Joints"
    bl_options = {'REGISTER', 'UNDO'}

    frame_start: IntProperty(name="Start", default=-1, description="Video frame; -1: the scene's start")
    frame_end: IntProperty(name="End", default=-1, description="Video frame; -1: the scene's end")
    roi: EnumProperty(name="Person", items=[
        ('AUTO', "Found by the Network", "The network's person detector on the first frame"),
        ('SELECTED', "Selected Markers' Box", "The box around the selected tracks' markers at the "
                                              "first frame (with several people in the shot)")],
        default='AUTO')
    threshold: FloatProperty(name="Confidence Threshold", default=0.5, min=0.0, max=1.0,
                             description="Markers below this confidence are muted")

    _run = None
    _timer = None

    @classmethod
    def poll(cls, context):
        return not context.window_manager.reenact_detect.running

    def _prepare(self, context):
        clip, path = _need_clip(context)
        python = detector_python(context)
        rng = clip_video_range(context, clip, self.frame_start, self.frame_end)
        roi = None
        if self.roi == 'SELECTED':
            roi = clip_tracks.roi_from_selected(clip, rng[0])
            if roi is None:
                raise UserError(f"frame {rng[0]}: select at least two tracks with markers around the "
                                "actor for the Selected Markers' Box")
        return clip, path, rng, roi, python

    def _write(self, context, clip, data):
        if data.get("cached"):
            how = "Detect Joints (cached)"
        else:
            how = "Detect Joints"
        counts = clip_tracks.write_tracks(clip, data, self.threshold)
        _report_written(self, clip, counts, how)
        return {'FINISHED'}

    @reported
    def execute(self, context):
        """Blocking run (headless, scripts)."""
        clip, path, rng, roi, python = self._prepare(context)
        try:
            data = K.run_detector(path, os.path.join(K.default_cache_dir(), f".blender-{os.getpid()}.json"),
                                  rng, roi, python=python,
                                  progress=lambda d, t: print(f"reenact: detect frame {d}/{t}", flush=True))
        finally:
            junk = os.path.join(K.default_cache_dir(), f".blender-{os.getpid()}.json")
            if os.path.exists(junk):
                os.remove(junk)
        return self._write(context, clip, data)

    @reported
    def invoke(self, context, event):
        clip, path, rng, roi, python = self._prepare(context)
        self._clip_name = clip.name
        self._run = _DetectRun(path, rng, roi, python)
        state = context.window_manager.reenact_detect
        state.running, state.progress, state.status = True, 0.0, "starting the detector"
        self._run.thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.2, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 100)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        run, state = self._run, context.window_manager.reenact_detect
        if event.type == 'ESC' and event.value == 'PRESS':
            run.cancel.set()
            state.status = "cancelling ..."
            return {'RUNNING_MODAL'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        state.progress = 100.0 * run.done / run.total
        state.status = f"frame {run.done}/{run.total}"
        context.window_manager.progress_update(int(state.progress))
        for area in context.screen.areas if context.screen else ():
            if area.type == 'CLIP_EDITOR':
                area.tag_redraw()
        if run.thread.is_alive():
            return {'RUNNING_MODAL'}
        return self._end(context)

    def _end(self, context):
        run = self._run
        run.thread.join()
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        state = wm.reenact_detect
        state.running = False
        if isinstance(run.error, K.DetectCancelled):
            state.status = "cancelled; nothing changed"
            self.report({'WARNING'}, "Detect Joints cancelled; the tracks are unchanged")
            return {'CANCELLED'}
        if run.error is not None:
            state.status = f"failed: {str(run.error).splitlines()[0]}"
            self.report({'ERROR'}, str(run.error).splitlines()[0])
            return {'CANCELLED'}
        clip = bpy.data.movieclips.get(self._clip_name)
        if clip is None:
            self.report({'ERROR'}, f"clip '{self._clip_name}' was removed while detecting")
            return {'CANCELLED'}
        state.status = "done"
        return self._write(context, clip, run.result)


def read_any(path, fmt, first_image_id=0):
    """A KP.json, an OpenPose folder or a COCO results JSON (fmt AUTO: told apart by shape)."""
    if fmt == 'AUTO':
        if os.path.isdir(path):
            fmt = 'OPENPOSE'
        else:
            import json
            try:
                with open(path) as f:
                    head = json.load(f)
            except (OSError, ValueError) as exc:
                raise K.KeypointError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
            fmt = 'REENACT' if isinstance(head, dict) and "reenact_keypoints" in head else 'COCO'
    if fmt == 'OPENPOSE':
        return K.import_openpose(path)
    if fmt == 'COCO':
        return K.import_coco(path, first_image_id=first_image_id)
    return K.read_keypoints(path)


class REENACT_OT_import_keypoints(bpy.types.Operator):
    """Import a 2D joint detector's output (reenact KP.json, an OpenPose JSON folder or COCO
    keypoint results) as one track per joint in the clip"""
    bl_idname = "reenact.import_keypoints"
    bl_label = "Import Keypoints"
    bl_options = {'REGISTER', 'UNDO'}

    filepath: StringProperty(subtype='FILE_PATH', default="")
    directory: StringProperty(subtype='DIR_PATH', default="")
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})
    format: EnumProperty(name="Format", items=[
        ('AUTO', "Automatic", "A folder is OpenPose's; a file is KP.json or COCO results by content"),
        ('REENACT', "reenact KP.json", "./reenact detect's output"),
        ('OPENPOSE', "OpenPose Folder", "One *_keypoints.json per frame (BODY_25 or COCO-18)"),
        ('COCO', "COCO Results", "A JSON list of {image_id, keypoints: 17 x 3}")], default='AUTO')
    first_image_id: IntProperty(name="First Image Id", default=0,
                                description="COCO image_id of the video's first frame")
    threshold: FloatProperty(name="Confidence Threshold", default=0.5, min=0.0, max=1.0,
                             description="Markers below this confidence are muted")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    @reported
    def execute(self, context):
        clip = context_clip(context)
        if clip is None:
            raise UserError("no clip: open one in the Clip Editor")
        path = bpy.path.abspath(self.filepath) if self.filepath else ""
        if not os.path.isfile(path) and self.directory:   # a folder chosen (OpenPose's)
            path = bpy.path.abspath(self.directory)
        if not path or not os.path.exists(path):
            raise UserError(f"{path or self.filepath}: no such keypoints file or folder")
        data = read_any(path, self.format, self.first_image_id)
        counts = clip_tracks.write_tracks(clip, data, self.threshold)
        _report_written(self, clip, counts, f"Imported {os.path.basename(path.rstrip(os.sep))}")
        return {'FINISHED'}


classes = (REENACT_OT_detect_joints, REENACT_OT_import_keypoints)
