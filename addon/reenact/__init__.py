# reenact: capture an actor's performance from a film clip and re-enact it in a new animation.
bl_info = {
    "name": "reenact",
    "author": "reenact developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Clip Editor > Sidebar > Reenact; 3D View > Sidebar > Reenact",
    "description": "Track actors in film clips into Actions and re-enact them (Yagishita et al.)",
    "category": "Animation",
}

import importlib

from . import native

# core/ imports without bpy (pytest, the CLI); only register() needs Blender.
try:
    import bpy  # noqa: F401
except ImportError:  # plain Python: pytest, the CLI
    bpy = None

# Area modules, each ending with `classes = (...)` in Blender's style. Order matters: property
# groups before the operators and panels that use them.
_MODULE_NAMES = (
    "blender.prefs",
    "blender.props",
    "ops.model",
    "ops.track",
    "ops.detect",
    "ops.library",
    "ops.schedule",
    "ops.modify",
    "ui.overlay",
    "ui.panels",
)


def _modules():
    return [importlib.import_module(f".{name}", __name__) for name in _MODULE_NAMES]


def register():
    native.report_status_to_console()
    for module in _modules():
        for cls in getattr(module, "classes", ()):
            bpy.utils.register_class(cls)
        if hasattr(module, "register_extra"):
            module.register_extra()


def unregister():
    for module in reversed(_modules()):
        if hasattr(module, "unregister_extra"):
            module.unregister_extra()
        for cls in reversed(getattr(module, "classes", ())):
            bpy.utils.unregister_class(cls)
