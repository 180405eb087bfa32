"""Add-on preferences: where the action library lives and the tracker's default settings."""
import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from .. import native

ADDON_ID = __package__.split(".")[0]  # the add-on's module name ("reenact")


class REENACT_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    library_path: StringProperty(
        name="Action Library",
        description="Library .blend holding tracked actions; empty means "
                    "'reenact_actions.blend' beside the current .blend (per project)",
        subtype='FILE_PATH',
        default="",
    )
    tracker_mode: EnumProperty(
        name="Keyframe Mode",
        items=[('FULL', "Full", "All poses of a keyframe interval solved jointly (recommended)"),
               ('PAPER', "Paper", "The seed's linearised keyframe constraint (eq. 13), for comparison")],
        default='FULL',
    )
    pyramid_levels: IntProperty(name="Pyramid Levels", default=3, min=1, max=6)
    points_per_pixel: FloatProperty(
        name="Point Density", description="Sample points per pixel of projected body area",
        default=0.05, min=0.001, max=1.0)
    iterations: IntProperty(name="Iterations", description="Gauss-Newton iterations per level",
                            default=4, min=1, max=50)
    detector_python: StringProperty(
        name="Detector Python",
        description="The joint detector's own Python (the project's .venv/detect/bin/python, set by "
                    "./reenact install-addon); Detect Joints runs it as a subprocess, never inside "
                    "Blender's Python",
        subtype='FILE_PATH', default="")

    def draw(self, context):
        layout = self.layout
        if not native.available():
            layout.label(text=native.status(), icon='ERROR')
        layout.prop(self, "library_path")
        layout.prop(self, "detector_python")
        col = layout.column(heading="Tracker defaults")
        col.prop(self, "tracker_mode")
        col.prop(self, "pyramid_levels")
        col.prop(self, "points_per_pixel")
        col.prop(self, "iterations")


def get(context=None):
    """The add-on preferences (always present once registered)."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON_ID)
    return addon.preferences if addon else None


classes = (REENACT_AP_preferences,)


def register_extra():
    # `blender --addons reenact` enables the add-on without a preferences entry; add one so the
    # settings exist headless too (a normal enable from Preferences already has it).
    addons = bpy.context.preferences.addons
    if ADDON_ID not in addons:
        try:
            addons.new().module = ADDON_ID
        except (AttributeError, RuntimeError) as exc:
            print(f"reenact: could not add preferences entry: {exc}")
