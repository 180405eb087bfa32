"""Blender side of the modify area (thin: the work lives in core/ and the native module)."""

classes = ()
