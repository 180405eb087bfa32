"""Blender side of the library area (thin: the work lives in core/ and the native module)."""

classes = ()
