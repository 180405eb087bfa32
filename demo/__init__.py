"""The ./reenact demo: its steps (plain Python) and the monster's body (Blender-side)."""
