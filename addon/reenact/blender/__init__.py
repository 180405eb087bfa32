"""The Blender adapter layer: every bpy detail the operators and panels need (armatures, Actions,
NLA, the action library, interference, composing a scene). Imports core/, never ops/ or ui/."""
