"""Blender side of the model area (thin: the work lives in core/ and the native module)."""

classes = ()
