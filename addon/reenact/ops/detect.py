"""Detect Joints and Import Keypoints (Clip Editor › Sidebar › Reenact): a 2D joint detector's
output as one Clip Editor track per joint (blender/clip_tracks.py). The detector runs in its own
venv's python as a subprocess (core.keypoints.run_detector, cached), never in Blender's Python;
the modal operator polls it from a timer (ops/modal_job.py), Esc kills it and changes nothing.
Both operators are undoable (REGISTER, UNDO): the tracks are clip data, in Blender's undo like a hand-placed marker."""
import os

import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from . import modal_job, reported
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


def _detect_job(video, rng, roi, python):
    """run_detector as a modal_job.Job: progress "frame N/M", cancelled by the job's event."""
    def work(job):
        def progress(done, total):
            job.progress, job.status = done / max(1, total), f"frame {done}/{total}"

        if job.cancel.is_set():  # Esc before the first tick: the worker was never started
            raise K.DetectCancelled(f"{video}: detection cancelled")
        out = os.path.join(K.default_cache_dir(), f".blender-{os.getpid()}-{id(job)}.json")
        try:
            return K.run_detector(video, out, rng, roi, python=python, progress=progress,
                                  cancel=job.cancel.is_set)
        finally:
            if os.path.exists(out):
                os.remove(out)   # the cache keeps the result; this copy was only passed on
    return modal_job.Job(work, status=f"frame 0/{max(1, rng[1] - rng[0] + 1)}")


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
        gaps = K.gap_message(data, os.path.basename(clip_path(clip)), then="no markers written there")
        if gaps:  # the frames with the person are written all the same; the artist is told
            print(f"reenact: warning: {gaps}", flush=True)
            self.report({'WARNING'}, gaps)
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
        return modal_job.begin(self, context, _detect_job(path, rng, roi, python), "reenact_detect",
                               "starting the detector", redraw=('CLIP_EDITOR',))

    modal = modal_job.modal

    def job_ended(self, context, job, state):
        if isinstance(job.error, K.DetectCancelled):
            state.status = "cancelled; nothing changed"
            self.report({'WARNING'}, "Detect Joints cancelled; the tracks are unchanged")
            return {'CANCELLED'}
        if job.error is not None:
            state.status = f"failed: {str(job.error).splitlines()[0]}"
            self.report({'ERROR'}, str(job.error).splitlines()[0])
            return {'CANCELLED'}
        clip = bpy.data.movieclips.get(self._clip_name)
        if clip is None:
            self.report({'ERROR'}, f"clip '{self._clip_name}' was removed while detecting")
            return {'CANCELLED'}
        state.status = "done"
        return self._write(context, clip, job.result)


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
