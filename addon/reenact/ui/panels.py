"""Every panel of the add-on: a Reenact tab in the Clip Editor and 3D View sidebars (tracking,
action library, schedule and placement, modify motion), the UI lists, and menu entries (so F3
menu search finds every operator).

The status panel says whether the native core is there; the tracking workflow follows in the
artist's order (seed Fig. 5, DESIGN §1): Robot Model, Alignment, Scene Constraints, Track Actor.
Panels only lay out properties and operators; the work is in ops/, blender/ and core/."""
import bpy

from .. import native
from ..blender import props
from ..core import constraint_kinds
from ..blender import armature
from ..ops import track as ops_track


class _ReenactPanelBase:
    bl_region_type = 'UI'
    bl_category = "Reenact"
    bl_label = "Reenact"

    def draw(self, context):
        layout = self.layout
        if native.available():
            layout.label(text="Native core ready", icon='CHECKMARK')
            for line in _wrap(native.describe(), 40):
                layout.label(text=line)
        else:
            box = layout.box()
            box.alert = True
            for line in _wrap(native.status(), 40):
                box.label(text=line)


def _wrap(text, width):
    words, lines, line = text.split(), [], ""
    for w in words:
        if len(line) + len(w) + 1 > width and line:
            lines.append(line)
            line = w
        else:
            line = f"{line} {w}".strip()
    return lines + [line] if line else lines


class REENACT_PT_clip_status(_ReenactPanelBase, bpy.types.Panel):
    bl_space_type = 'CLIP_EDITOR'
    bl_idname = "REENACT_PT_clip_status"


class REENACT_PT_view3d_status(_ReenactPanelBase, bpy.types.Panel):
    bl_space_type = 'VIEW_3D'
    bl_idname = "REENACT_PT_view3d_status"


# -- lists -------------------------------------------------------------------------------------

class REENACT_UL_keyframes(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.label(text=f"{item.frame}", icon='KEYFRAME_HLT' if item.source == 'POSE' else 'TRACKER')
        row.label(text="posed" if item.source == 'POSE' else
                  (f"markers {item.error_px:.1f} px" if item.error_px >= 0 else "markers"))
        op = row.operator("reenact.jump_to_keyframe", text="", icon='TIME', emboss=False)
        op.index = index
        op = row.operator("reenact.remove_keyframe", text="", icon='X', emboss=False)
        op.index = index


class REENACT_UL_constraints(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.prop(item, "enabled", text="")
        row.label(text=item.name, icon=constraint_kinds.by_enum(item.kind).icon)


class REENACT_UL_bone_map(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        obj = data.id_data
        row = layout.row(align=True)
        row.label(text=item.name)
        row.prop_search(item, "bone", obj.data, "bones", text="")


# -- panels ------------------------------------------------------------------------------------

class _WorkflowPanel:
    bl_region_type = 'UI'
    bl_category = "Reenact"


class _ModelPanel(_WorkflowPanel):
    bl_label = "Robot Model"

    def draw(self, context):
        layout = self.layout
        obj = props.actor(context)
        row = layout.row(align=True)
        row.operator("reenact.add_robot_model", icon='ARMATURE_DATA')
        row.operator("reenact.map_rig", text="Map Rig", icon='GROUP_BONE')
        if obj is None:
            layout.label(text="No robot model in the scene", icon='INFO')
            return
        a = obj.reenact
        col = layout.column(align=True)
        col.label(text=f"{obj.name}: {len(a.bone_map)} segments", icon='OUTLINER_OB_ARMATURE')
        if obj.name + " Solids" in bpy.data.objects:
            col.operator("reenact.update_solids", icon='MESH_CYLINDER')
        box = layout.box()
        box.label(text="Bone Mapping (segment -> bone)")
        box.template_list("REENACT_UL_bone_map", "", a, "bone_map", a, "bone_map_index", rows=3)
        if any(not m.bone for m in a.bone_map):
            box.label(text="Unmapped segments follow their parent", icon='ERROR')


class _AlignPanel(_WorkflowPanel):
    bl_label = "Alignment"

    def draw(self, context):
        layout = self.layout
        clip = ops_track.context_clip(context)
        layout.operator("reenact.setup_from_clip", icon='CAMERA_DATA')
        if clip is not None:
            layout.label(text=f"{clip.name}: {clip.size[0]}x{clip.size[1]}, {clip.frame_duration} fr, "
                              f"{clip.fps:.3g} fps", icon='SEQUENCE')
            row = layout.row(align=True)
            row.operator("reenact.detect_joints", icon='OUTLINER_OB_ARMATURE')
            row.operator("reenact.import_keypoints", icon='IMPORT')
            state = context.window_manager.reenact_detect
            if state.running or state.status:
                layout.label(text=f"Detect Joints: {state.status}",
                             icon='SORTTIME' if state.running else 'INFO')
        obj = props.actor(context)
        if obj is None:
            return
        a = obj.reenact
        layout.label(text=f"Keyframes ({len(a.keyframes)})")
        layout.template_list("REENACT_UL_keyframes", "", a, "keyframes", a, "keyframe_index", rows=3)
        row = layout.row(align=True)
        row.operator("reenact.mark_keyframe", icon='DECORATE_KEYFRAME')
        row.operator("reenact.align_from_markers", icon='TRACKER')
        if 0 <= a.keyframe_index < len(a.keyframes):
            kf = a.keyframes[a.keyframe_index]
            if kf.source == 'MARKERS':
                op = layout.operator("reenact.align_from_markers", text=f"Re-align Frame {kf.frame}",
                                     icon='FILE_REFRESH')
                op.frame = kf.frame
        if clip is None:
            return
        frame = ops_track.video_frame(clip, context.scene.frame_current) - clip.frame_offset
        names = armature.landmark_names(obj)
        have = ops_track.joint_markers(clip, frame, names)
        missing = [n for n in names if n not in have]
        box = layout.box()
        box.label(text=f"Joint markers at this frame: {len(have)}/{len(names)}", icon='TRACKING')
        if missing:
            box.label(text="Missing (click to add):")
            grid = box.grid_flow(columns=2, align=True)
            for n in missing:
                op = grid.operator("reenact.add_joint_marker", text=n)
                op.joint = n


class _ConstraintPanel(_WorkflowPanel):
    bl_label = "Scene Constraints"

    def draw(self, context):
        layout = self.layout
        obj = props.actor(context)
        if obj is None:
            layout.label(text="Add a robot model first", icon='INFO')
            return
        a = obj.reenact
        row = layout.row()
        row.template_list("REENACT_UL_constraints", "", a, "constraints", a, "constraint_index", rows=3)
        layout.prop(context.scene, "reenact_show_constraints")
        col = row.column(align=True)
        col.operator_menu_enum("reenact.add_scene_constraint", "kind", text="", icon='ADD')
        col.operator("reenact.remove_scene_constraint", text="", icon='REMOVE')
        if 0 <= a.constraint_index < len(a.constraints):
            c = a.constraints[a.constraint_index]
            col = layout.column(align=True)
            col.prop(c, "kind")
            col.prop_search(c, "segment", obj.pose, "bones")
            row = col.row(align=True)
            row.prop(c, "frame_start")
            row.prop(c, "frame_end")
            if constraint_kinds.by_enum(c.kind).target:
                col.prop(c, "target")
            col.prop(c, "weight")


class _TrackPanel(_WorkflowPanel):
    bl_label = "Track Actor"

    def draw(self, context):
        layout = self.layout
        obj = props.actor(context)
        state = context.window_manager.reenact_track
        if obj is None:
            layout.label(text="Add a robot model first", icon='INFO')
            return
        a = obj.reenact
        col = layout.column(align=True)
        row = col.row(align=True)
        row.prop(context.scene, "frame_start", text="Start")
        row.prop(context.scene, "frame_end", text="End")
        col.prop(a, "mode")
        col.prop(a, "pyramid_levels")
        col.prop(a, "iterations")
        col.prop(a, "points_per_pixel")
        col.prop(a, "interval_start")
        col.prop(a, "silhouette")
        col.prop(a, "on_cancel")
        if state.running:
            layout.prop(state, "progress", text="Tracking", slider=True)
            layout.label(text=f"{state.status}  (Esc cancels)", icon='SORTTIME')
        else:
            layout.operator("reenact.track_actor", icon='PLAY')
            if state.status:
                for line in _wrap(state.status, 34):
                    layout.label(text=line)
        action = bpy.data.actions.get(a.last_action) if a.last_action else None
        if action is not None and "reenact" in action:
            meta = action["reenact"]
            res = list(meta.get("residuals", []))
            first = int(meta.get("frame_range", [0, 0])[0])
            if res:
                box = layout.box()
                box.label(text=f"Residual per frame ({action.name})", icon='GRAPH')
                _residual_bars(box, res)
                worst = sorted(range(len(res)), key=lambda i: -res[i])[:3]
                row = box.row(align=True)
                for i in worst:
                    op = row.operator("reenact.goto_frame", text=f"{first + i}: {res[i]:.3g}")
                    op.frame = first + i
                box.label(text="Curve: Graph Editor, armature property reenact_residual")
            if a.last_library_name:
                layout.label(text=f"In library as '{a.last_library_name}'", icon='ASSET_MANAGER')


def _residual_bars(layout, res, bins=12):
    """A coarse bar chart of the residual curve (max per bin), so bad frames stand out."""
    n = len(res)
    bins = min(bins, n)
    top = max(res) or 1.0
    col = layout.column(align=True)
    col.scale_y = 0.5
    levels = 4
    per_bin = [max(res[i * n // bins:max((i + 1) * n // bins, i * n // bins + 1)]) for i in range(bins)]
    for level in range(levels, 0, -1):
        row = col.row(align=True)
        for v in per_bin:
            row.label(text="", icon='SNAP_INCREMENT' if v / top >= (level - 0.5) / levels else 'BLANK1')


def _make(base, space, name):
    return type(name, (base, bpy.types.Panel), {"bl_space_type": space, "bl_idname": name})


_PANELS = []
for _space, _tag in (('CLIP_EDITOR', "clip"), ('VIEW_3D', "view3d")):
    for _base, _what in ((_ModelPanel, "model"), (_AlignPanel, "align"), (_ConstraintPanel, "constraints"),
                         (_TrackPanel, "track")):
        _PANELS.append(_make(_base, _space, f"REENACT_PT_{_tag}_{_what}"))


# -- menus (F3 menu search) ---------------------------------------------------------------------

class REENACT_MT_tracking(bpy.types.Menu):
    bl_idname = "REENACT_MT_tracking"
    bl_label = "Reenact"

    def draw(self, context):
        layout = self.layout
        layout.operator("reenact.setup_from_clip", icon='CAMERA_DATA')
        layout.operator("reenact.add_robot_model", icon='ARMATURE_DATA')
        layout.operator("reenact.map_rig", icon='GROUP_BONE')
        layout.operator("reenact.update_solids")
        layout.separator()
        layout.operator("reenact.mark_keyframe", icon='DECORATE_KEYFRAME')
        layout.operator("reenact.align_from_markers", icon='TRACKER')
        layout.operator("reenact.jump_to_keyframe")
        layout.operator("reenact.remove_keyframe")
        layout.operator_menu_enum("reenact.add_scene_constraint", "kind")
        layout.operator("reenact.remove_scene_constraint")
        layout.separator()
        layout.operator("reenact.track_actor", icon='PLAY')


def _menu_entry(self, context):
    self.layout.menu("REENACT_MT_tracking")


def _add_entry(self, context):
    self.layout.operator("reenact.add_robot_model", icon='ARMATURE_DATA')


_MENUS = ("VIEW3D_MT_object", "VIEW3D_MT_pose", "CLIP_MT_clip")

# -- the 3D View's library, schedule and modify panels (registered first: the sidebar keeps
# them above the tracking panels, as before) ---------------------------------------------

class REENACT_UL_library(bpy.types.UIList):
    """Library actions; the filter matches names and tags."""
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.label(text=item.name, icon='ACTION')
        row.label(text=item.tags)
        row.label(text=item.frames)

    def filter_items(self, context, data, propname):
        items = getattr(data, propname)
        needle = self.filter_name.lower()
        flags = [self.bitflag_filter_item if not needle or needle in it.name.lower()
                 or needle in it.tags.lower() else 0 for it in items]
        order = bpy.types.UI_UL_list.sort_items_by_name(items, "name") if self.use_filter_sort_alpha else []
        return flags, order


class REENACT_PT_library(bpy.types.Panel):
    bl_label = "Action Library"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Reenact"

    def draw(self, context):
        layout = self.layout
        state = context.scene.reenact_library
        layout.prop(state, "path")
        layout.operator("reenact.library_refresh", icon='FILE_REFRESH')
        layout.template_list("REENACT_UL_library", "", state, "items", state, "index", rows=5)
        row = layout.row(align=True)
        op = row.operator("reenact.library_load", text="Append", icon='APPEND_BLEND')
        op.link, op.assign = False, True
        op = row.operator("reenact.library_load", text="Link", icon='LINK_BLEND')
        op.link, op.assign = True, True
        row.operator("reenact.library_rename", text="Rename", icon='SORTALPHA')
        layout.operator("reenact.library_save", icon='EXPORT')
        row = layout.row(align=True)
        row.operator("reenact.import_bvh", text="Import BVH", icon='IMPORT')
        row.operator("reenact.export_bvh", text="Export BVH", icon='EXPORT')
        if 0 <= state.index < len(state.items) and state.items[state.index].source:
            layout.label(text=f"Source: {state.items[state.index].source}", icon='FILE_MOVIE')


class REENACT_PT_schedule(bpy.types.Panel):
    bl_label = "Schedule & Placement"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Reenact"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        if obj is not None and obj.type == 'ARMATURE':
            layout.label(text=f"Character: {obj.name}", icon='ARMATURE_DATA')
            if obj.get("reenact_schedule"):
                layout.label(text=str(obj["reenact_schedule"]), icon='FILE_TEXT')
        layout.operator("reenact.import_schedule", icon='NLA')
        layout.operator("reenact.check_interference", icon='MOD_PHYSICS')
        layout.prop(context.scene, "reenact_check_on_placement")
        for line in list(context.scene.get("reenact_interference", []))[:8]:
            layout.label(text=str(line), icon='ERROR')


class REENACT_PT_modify(bpy.types.Panel):
    bl_label = "Modify Motion"
    bl_idname = "REENACT_PT_modify"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Reenact"

    def draw(self, context):
        col = self.layout.column(align=True)
        col.operator("reenact.add_warp_key", icon='KEY_HLT')
        col.operator("reenact.warp_motion", icon='MOD_SIMPLEDEFORM')
        col.operator("reenact.join_action", icon='ACTION_TWEAK')
        col.operator("reenact.potential_field", icon='FORCE_CHARGE')
        col.operator("reenact.fix_foot_contact", icon='CON_FLOOR')
        o = context.active_object
        if o is not None and o.animation_data and o.animation_data.action:
            a = o.animation_data.action
            self.layout.label(text=f"Action: {a.name}")
            if a.get("reenact_modified_from"):
                self.layout.label(text=f"from: {a['reenact_modified_from']}")


classes = (REENACT_UL_library, REENACT_PT_library, REENACT_PT_schedule, REENACT_PT_modify,
           REENACT_PT_clip_status, REENACT_PT_view3d_status, REENACT_UL_keyframes, REENACT_UL_constraints,
           REENACT_UL_bone_map, *_PANELS, REENACT_MT_tracking)


def register_extra():
    for name in _MENUS:
        menu = getattr(bpy.types, name, None)
        if menu is not None:
            menu.append(_menu_entry)
    if hasattr(bpy.types, "VIEW3D_MT_armature_add"):
        bpy.types.VIEW3D_MT_armature_add.append(_add_entry)


def unregister_extra():
    for name in _MENUS:
        menu = getattr(bpy.types, name, None)
        if menu is not None:
            menu.remove(_menu_entry)
    if hasattr(bpy.types, "VIEW3D_MT_armature_add"):
        bpy.types.VIEW3D_MT_armature_add.remove(_add_entry)
