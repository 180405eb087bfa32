"""The `./reenact` command line (plain Python; runs Blender headless where Blender is needed)."""
