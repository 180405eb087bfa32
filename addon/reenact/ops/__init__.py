"""Operators only: thin over blender/ and core/."""
