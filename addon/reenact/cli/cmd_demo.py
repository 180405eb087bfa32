"""`./reenact demo`: the main job, the sample scene end to end."""
import os

from .common import ADDON_DIR, ReenactError, ensure_built, log, run_blender


def add_parser(sub):
    p = sub.add_parser("demo", help="run the sample scene end to end",
                       description="Track, compose and render the seed's demo "
                                   "(sample_scenes/monster_and_heroine).")
    p.add_argument("--quick", action="store_true", help="short, small render (minutes)")
    return p


def run(args):
    ensure_built()
    script = os.path.join(ADDON_DIR, "cli", "blender_selftest.py")
    rc, tail = run_blender(script)
    if rc != 0:
        raise ReenactError("the native core does not run inside Blender:\n" + tail)
    log("reenact: demo: native core verified inside Blender (the rest of the demo is not built yet)")
    return 0
