"""Scripts Blender runs headless for ./reenact (compose, render, track, the demo, the self-test).
They import the add-on (`reenact`) and, through PYTHONPATH, the repository; the add-on never imports them."""
