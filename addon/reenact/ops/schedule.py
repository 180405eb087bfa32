"""Blender side of schedules and scene placement: import a schedule as NLA strips, check
interference (thin: the work is in blender/nla.py, blender/interference.py and core/)."""
import os

import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty

from ..core.library import LibraryError
from ..core.schedule import ScheduleError
from ..blender import library
from ..blender import interference
from ..blender import nla as schedule_nla


class REENACT_OT_import_schedule(bpy.types.Operator):
    """Lay out a schedule file (seed Fig. 10) as NLA strips on the active character; root
    motion carries over from strip to strip"""
    bl_idname = "reenact.import_schedule"
    bl_label = "Import Schedule"
    bl_options = {'REGISTER', 'UNDO'}

    filepath: StringProperty(name="Schedule", subtype='FILE_PATH')
    library: StringProperty(name="Action Library", subtype='FILE_PATH',
                            description="Library .blend the actions come from; empty: the "
                                        "preferences' library if it exists, else this file's actions")
    character: StringProperty(name="Character", description="Armature object (default: active)")
    link: BoolProperty(name="Link", description="Link the actions instead of appending them",
                       default=False)
    filter_glob: StringProperty(default="*.txt;*.schedule;*.sched", options={'HIDDEN'})

    @classmethod
    def poll(cls, context):
        return True

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def execute(self, context):
        obj = bpy.data.objects.get(self.character) if self.character else context.active_object
        if obj is None or obj.type != 'ARMATURE':
            self.report({'ERROR'}, "Import Schedule: select a character (an armature) first")
            return {'CANCELLED'}
        if not self.filepath:
            self.report({'ERROR'}, "Import Schedule: no schedule file given")
            return {'CANCELLED'}
        library = self.library or _default_library(context)
        try:
            tracks = schedule_nla.import_schedule(obj, bpy.path.abspath(self.filepath), library,
                                                  link=self.link)
        except (ScheduleError, LibraryError, schedule_nla.ScheduleBuildError) as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        end = schedule_nla.schedule_end(obj)
        self.report({'INFO'}, f"{obj.name}: {len(tracks)} schedule lines as NLA strips "
                              f"(to frame {end:.0f})")
        return {'FINISHED'}


def _default_library(context):
    try:
        path = library.resolve_path(None, context)
    except LibraryError:
        return ""
    return path if os.path.exists(path) else ""


class REENACT_OT_check_interference(bpy.types.Operator):
    """Check characters' body solids against each other and against props over the scene's
    frame range; report the first frame and pair of each interpenetration"""
    bl_idname = "reenact.check_interference"
    bl_label = "Check Interference"
    bl_options = {'REGISTER', 'UNDO'}

    frame_start: IntProperty(name="Start", default=-1, description="-1: the scene's start")
    frame_end: IntProperty(name="End", default=-1, description="-1: the scene's end")
    step: IntProperty(name="Step", default=1, min=1)
    tolerance: bpy.props.FloatProperty(name="Tolerance", default=0.0, min=0.0, unit='LENGTH',
                                       description="Penetration depth allowed without a report")
    self_collision: bpy.props.BoolProperty(
        name="Self-Collision", default=False,
        description="Also each body against itself (segments apart at rest that meet, deeper than 1 cm): "
                    "an arm through the chest after a motion edit")

    def execute(self, context):
        scene = context.scene
        a = scene.frame_start if self.frame_start < 0 else self.frame_start
        b = scene.frame_end if self.frame_end < 0 else self.frame_end
        if b < a:
            self.report({'ERROR'}, f"Check Interference: end frame {b} is before start frame {a}")
            return {'CANCELLED'}
        wm = context.window_manager
        wm.progress_begin(0, b - a + 1)
        try:
            found = interference.check(scene, range(a, b + 1, self.step), tolerance=self.tolerance,
                                       progress=lambda n, total: wm.progress_update(n),
                                       self_collision=self.self_collision)
        finally:
            wm.progress_end()
        scene["reenact_interference"] = [r.describe() for r in found]
        if not found:
            self.report({'INFO'}, f"No interference in frames {a}-{b}")
        else:
            for r in found:
                self.report({'WARNING'}, r.describe())
        return {'FINISHED'}


# -- interference at placement time: after the artist moves a character or prop (G/R in the
# viewport), a debounced check over the scene range (sub-sampled to at most ~60 frames).
_pending = {"scene": None, "running": False}


def _placement_check():
    scene = _pending["scene"]
    _pending["scene"] = None
    try:
        if scene is None or not getattr(scene, "reenact_check_on_placement", False):
            return None
        step = max(1, (scene.frame_end - scene.frame_start + 1) // 60)
        # the check steps through frames: its own pose updates must not queue another check
        _pending["running"] = True
        try:
            found = interference.check(scene, step=step)
        finally:
            _pending["running"] = False
        scene["reenact_interference"] = [r.describe() for r in found]
    except (ReferenceError, RuntimeError, ValueError) as exc:
        print(f"reenact: placement check skipped: {exc}")
    return None


def _on_depsgraph(scene, depsgraph):
    if (_pending["running"] or not getattr(scene, "reenact_check_on_placement", False)
            or bpy.context.screen is None):
        return
    if getattr(bpy.context.screen, "is_animation_playing", False):
        return
    moved = any(u.is_updated_transform and isinstance(u.id, bpy.types.Object)
                and u.id.type in ('ARMATURE', 'MESH') for u in depsgraph.updates)
    if moved and _pending["scene"] is None:
        _pending["scene"] = scene
        bpy.app.timers.register(_placement_check, first_interval=0.6)


classes = (REENACT_OT_import_schedule, REENACT_OT_check_interference)


def register_extra():
    bpy.types.Scene.reenact_check_on_placement = BoolProperty(
        name="Check While Placing",
        description="Run the interference check (sub-sampled frames) after a character or prop "
                    "is moved in the viewport")
    if _on_depsgraph not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(_on_depsgraph)


def unregister_extra():
    if _on_depsgraph in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph)
    del bpy.types.Scene.reenact_check_on_placement
