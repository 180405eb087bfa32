"""Blender side of the action library: browse, filter, rename, link/append, save (thin over
blender/library.py)."""
import os

import bpy
from bpy.props import BoolProperty, CollectionProperty, IntProperty, PointerProperty, StringProperty

from . import run_reported
from ..core.library import LibraryError
from ..blender import actions
from ..blender import library
from ..blender import action_bvh
from ..core.bvh import BvhError
from ..blender import action_bvh, library


class REENACT_PG_library_item(bpy.types.PropertyGroup):
    name: StringProperty()
    tags: StringProperty()
    frames: StringProperty()
    source: StringProperty()


class REENACT_PG_library(bpy.types.PropertyGroup):
    items: CollectionProperty(type=REENACT_PG_library_item)
    index: IntProperty()
    path: StringProperty(name="Library", subtype='FILE_PATH',
                         description="Library .blend shown here (empty: the preferences' library)")


class _NoLibrary:
    """For operators without their own library property: the panel's or preferences' library."""
    library = ""


def _path(op, context):
    return library.resolve_path(op.library or context.scene.reenact_library.path or None, context)


def _refresh(context, path):
    state = context.scene.reenact_library
    infos = library.list_actions(path) if os.path.exists(path) else []
    state.items.clear()
    for info in infos:
        item = state.items.add()
        item.name = info.name
        item.tags = ", ".join(info.tags)
        item.frames = f"{info.frame_range[0]:.0f}-{info.frame_range[1]:.0f}"
        item.source = str(info.metadata.get("source_clip", ""))
    state.index = min(state.index, max(len(state.items) - 1, 0))
    return infos


class _LibraryOp:
    library: StringProperty(name="Library", subtype='FILE_PATH',
                            description="Library .blend (empty: the panel's or preferences' library)")

    def run(self, context, fn):
        return run_reported(self, lambda: fn(_path(self, context)))


class REENACT_OT_library_refresh(_LibraryOp, bpy.types.Operator):
    """Read the action library's contents into the panel"""
    bl_idname = "reenact.library_refresh"
    bl_label = "Refresh Library"
    bl_options = {'REGISTER'}

    def execute(self, context):
        def go(path):
            infos = _refresh(context, path)
            self.report({'INFO'}, f"{len(infos)} actions in {path}")
            return {'FINISHED'}
        return self.run(context, go)


class REENACT_OT_library_load(_LibraryOp, bpy.types.Operator):
    """Append (or link) an action from the library into this file"""
    bl_idname = "reenact.library_load"
    bl_label = "Load Action"
    bl_options = {'REGISTER', 'UNDO'}

    name: StringProperty(name="Action")
    link: BoolProperty(name="Link", default=False)
    assign: BoolProperty(name="Assign", default=False,
                         description="Make it the active action of the selected armature")

    def execute(self, context):
        def go(path):
            name = self.name or _selected(context)
            if not name:
                raise LibraryError(f"{path}: choose an action in the list first")
            act = library.load_actions(path, [name], link=self.link)[name]
            obj = context.active_object
            if self.assign and obj is not None and obj.type == 'ARMATURE':
                obj.animation_data_create()
                actions.assign_action(obj, act)
            self.report({'INFO'}, f"{'Linked' if self.link else 'Appended'} '{act.name}' from {path}")
            return {'FINISHED'}
        return self.run(context, go)


class REENACT_OT_library_save(_LibraryOp, bpy.types.Operator):
    """Save the active armature's action into the library (a new version if the name is taken)"""
    bl_idname = "reenact.library_save"
    bl_label = "Save Action to Library"
    bl_options = {'REGISTER', 'UNDO'}

    name: StringProperty(name="Name", description="Stored name (empty: the action's name)")
    tags: StringProperty(name="Tags", description="Comma-separated asset tags")

    def execute(self, context):
        obj = context.active_object
        act = obj.animation_data.action if obj is not None and obj.animation_data else None
        if act is None:
            self.report({'ERROR'}, "Save Action: the active object has no action")
            return {'CANCELLED'}

        def go(path):
            tags = [t.strip() for t in self.tags.split(",") if t.strip()]
            meta = act.get(library.META_KEY)
            meta = meta.to_dict() if hasattr(meta, "to_dict") else {}
            stored = library.save_action(act, path, meta, tags=tags, name=self.name or None)
            _refresh(context, path)
            self.report({'INFO'}, f"Saved '{act.name}' as '{stored}' in {path}")
            return {'FINISHED'}
        return self.run(context, go)


class REENACT_OT_library_rename(_LibraryOp, bpy.types.Operator):
    """Rename an action inside the library (never over another one)"""
    bl_idname = "reenact.library_rename"
    bl_label = "Rename Library Action"
    bl_options = {'REGISTER', 'UNDO'}

    name: StringProperty(name="Action")
    new_name: StringProperty(name="New Name")

    def invoke(self, context, event):
        self.name = self.name or _selected(context)
        self.new_name = self.new_name or self.name
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        def go(path):
            library.rename_action(path, self.name or _selected(context), self.new_name)
            _refresh(context, path)
            return {'FINISHED'}
        return self.run(context, go)


def _selected(context):
    state = context.scene.reenact_library
    if 0 <= state.index < len(state.items):
        return state.items[state.index].name
    return ""


class REENACT_OT_export_bvh(bpy.types.Operator):
    """Export the active armature's action as BVH (for MotionBuilder, game engines, other rigs)"""
    bl_idname = "reenact.export_bvh"
    bl_label = "Export Action as BVH"
    bl_options = {'REGISTER'}

    filepath: StringProperty(name="BVH File", subtype='FILE_PATH')
    action: StringProperty(name="Action", description="Action to export (default: the active one)")
    filter_glob: StringProperty(default="*.bvh", options={'HIDDEN'})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def execute(self, context):
        obj = context.active_object
        act = bpy.data.actions.get(self.action) if self.action else (
            obj.animation_data.action if obj is not None and obj.animation_data else None)
        if obj is None or obj.type != 'ARMATURE' or act is None:
            self.report({'ERROR'}, "Export BVH: select an armature with an action (or name one)")
            return {'CANCELLED'}
        if not self.filepath:
            self.report({'ERROR'}, "Export BVH: no file given")
            return {'CANCELLED'}
        try:
            n = action_bvh.export_bvh(obj, act, bpy.path.abspath(self.filepath))
        except (BvhError, action_bvh.BvhExchangeError, OSError) as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        self.report({'INFO'}, f"Exported '{act.name}' ({n} frames) to {self.filepath}")
        return {'FINISHED'}


class REENACT_OT_import_bvh(bpy.types.Operator):
    """Import a BVH file as an action on the active armature (retargeted onto a robot model when
    the skeleton differs); optionally store it in the action library"""
    bl_idname = "reenact.import_bvh"
    bl_label = "Import BVH as Action"
    bl_options = {'REGISTER', 'UNDO'}

    filepath: StringProperty(name="BVH File", subtype='FILE_PATH')
    mapping: StringProperty(name="Joint Mapping", subtype='FILE_PATH',
                            description="Optional mapping file 'robot_joint = BvhJoint' lines")
    name: StringProperty(name="Action Name", description="Default: the file's name")
    to_library: BoolProperty(name="Save to Library", default=False)
    filter_glob: StringProperty(default="*.bvh", options={'HIDDEN'})

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {'RUNNING_MODAL'}

    def execute(self, context):
        obj = context.active_object
        if obj is None or obj.type != 'ARMATURE':
            self.report({'ERROR'}, "Import BVH: select an armature (a character) first")
            return {'CANCELLED'}
        try:
            act = action_bvh.import_bvh(obj, bpy.path.abspath(self.filepath), self.name or None,
                                        bpy.path.abspath(self.mapping) if self.mapping else None)
            obj.animation_data_create()
            actions.assign_action(obj, act)
            stored = ""
            if self.to_library:
                meta = act["reenact"].to_dict()
                # the library the panel shows, as every other library operator uses
                stored = library.save_action(act, _path(_NoLibrary, context), meta, tags=("bvh",))
        except (BvhError, ValueError, LibraryError, OSError) as exc:
            self.report({'ERROR'}, str(exc).splitlines()[0])
            return {'CANCELLED'}
        self.report({'INFO'}, f"Imported '{act.name}' ({act['reenact']['frames']} frames)"
                              + (f", stored as '{stored}'" if stored else ""))
        return {'FINISHED'}


classes = (REENACT_PG_library_item, REENACT_PG_library, REENACT_OT_library_refresh,
           REENACT_OT_library_load, REENACT_OT_library_save, REENACT_OT_library_rename,
           REENACT_OT_export_bvh, REENACT_OT_import_bvh)


def register_extra():
    bpy.types.Scene.reenact_library = PointerProperty(type=REENACT_PG_library)


def unregister_extra():
    del bpy.types.Scene.reenact_library
