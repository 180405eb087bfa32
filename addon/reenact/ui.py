"""Panels: a Reenact tab in the Clip Editor and 3D View sidebars.

Each area contributes draw functions through `SECTIONS`; the panels here only lay them out, so
area modules never fight over one draw() body."""
import bpy

from . import native


class _ReenactPanelBase:
    bl_region_type = 'UI'
    bl_category = "Reenact"
    bl_label = "Reenact"

    def draw(self, context):
        layout = self.layout
        if native.available():
            layout.label(text="Native core ready", icon='CHECKMARK')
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


classes = (REENACT_PT_clip_status, REENACT_PT_view3d_status)
