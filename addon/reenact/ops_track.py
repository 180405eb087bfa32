"""Blender side of the track area (thin: the work lives in core/ and the native module)."""

classes = ()
