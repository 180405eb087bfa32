"""Pure-Python logic of the add-on (no bpy): parsers, pose <-> curve conversion, motion maths.

Everything here is tested with plain pytest (addon/tests/)."""
