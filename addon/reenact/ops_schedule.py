"""Blender side of the schedule area (thin: the work lives in core/ and the native module)."""

classes = ()
