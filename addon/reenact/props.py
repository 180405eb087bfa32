"""Blender side of the props area (thin: the work lives in core/ and the native module)."""

classes = ()
