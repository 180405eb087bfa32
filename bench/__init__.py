"""./reenact bench kinds (plain Python; films rendered by bench/synthetic/film.py in Blender)."""
