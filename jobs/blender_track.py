# Runs inside Blender for `./reenact track SHOT.blend`: the Track Actor operator on the opened
# shot, then the .blend saved back (atomically) with the Action. Lines starting "reenact:" reach
# the terminal; "reenact: error: ..." becomes the command's one-line error.
import os
import sys

import bpy

from jobs.blender_scene import save_atomic
from reenact import native
from reenact.blender import compat, props
from reenact.core import shot as shotfmt


def fail(msg):
    print(f"reenact: error: {msg}", flush=True)
    sys.exit(1)


def main(argv):
    opts = dict(zip(argv[1::2], argv[2::2]))
    path = argv[0]
    if os.path.abspath(bpy.data.filepath or "") != os.path.abspath(path):
        # Blender as a Python module has no command line to open it with (`blender -b FILE`)
        bpy.ops.wm.open_mainfile(filepath=path)

    if not native.available():
        fail(native.status())
    name = opts.get("--armature")
    if name:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != 'ARMATURE':
            fail(f"{path}: no armature named '{name}'")
        if not obj.reenact.is_robot_model:
            fail(f"{path}: armature '{name}' is not a robot model (Add Robot Model or Map Rig in Blender)")
    else:
        actors = [o for o in bpy.context.scene.objects if o.type == 'ARMATURE' and o.reenact.is_robot_model]
        if not actors:
            fail(f"{path}: no robot-model armature in the scene")
        if len(actors) > 1:
            fail(f"{path}: several robot models ({', '.join(o.name for o in actors)}); choose one with --armature")
        obj = actors[0]
    for o in compat.view_layer_objects(bpy.context.view_layer):
        o.select_set(False)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    kw = {}
    if opts.get("--range"):
        kw["frame_start"], kw["frame_end"] = shotfmt.parse_range(opts["--range"])
    if opts.get("--library"):
        kw["library_path"] = opts["--library"]
    try:
        result = bpy.ops.reenact.track_actor(**kw)
    except RuntimeError as exc:  # the operator's self.report error
        msg = str(exc).splitlines()[0]
        fail(f"{path}: {msg.replace('Error: ', '', 1)}")
    if result != {'FINISHED'}:
        fail(f"{path}: Track Actor did not finish")
    if opts.get("--save", "1") == "1":
        try:
            save_atomic(path)
        except RuntimeError as exc:
            fail(str(exc))
        print(f"reenact: saved the Action '{obj.animation_data.action.name}' into {path}", flush=True)
    props.actor  # noqa: B018 - the add-on is loaded


argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
try:
    main(argv)
except SystemExit:
    raise
except Exception as exc:  # noqa: BLE001 - one line for the terminal, never a traceback
    if os.environ.get("REENACT_DEBUG"):
        import traceback

        traceback.print_exc()
    fail(f"{type(exc).__name__}: {exc}")
