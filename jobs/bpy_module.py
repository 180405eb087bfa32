"""Blender as a Python module (PyPI's bpy in a project venv) made to behave like
`blender -b --factory-startup --addons reenact --python SCRIPT -- ARGS`:

    .venv/bpy-5.0/bin/python jobs/bpy_module.py SCRIPT [-- ARGS...]

`start()` is also what blender_tests/_harness.py runs when a test file is run under bpy.
The script's exit status is the process's (a raised exception exits 1, as --python-exit-code 1)."""
import os
import runpy
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def start():
    """Our add-on in a scripts folder of its own (as the runner's blender_user_scripts), a
    config folder per venv, factory settings, the add-on enabled or a clear stop."""
    scripts = os.path.join(ROOT, "build", "blender_scripts")
    link = os.path.join(scripts, "addons", "reenact")
    os.makedirs(os.path.dirname(link), exist_ok=True)
    if not os.path.lexists(link):
        os.symlink(os.path.join(ROOT, "addon", "reenact"), link)
    os.environ["BLENDER_USER_SCRIPTS"] = scripts
    # One config folder per venv (per Blender version), ours only; it holds the preferences
    # saved below so that a read_homefile() keeps the add-on enabled, as --addons does.
    config = os.path.join(ROOT, "build", "bpy_config", os.path.basename(sys.prefix))
    os.makedirs(config, exist_ok=True)
    os.environ["BLENDER_USER_CONFIG"] = config
    os.environ.setdefault("REENACT_ROOT", ROOT)
    # `./reenact` run from inside (tests call the CLI) uses this same Blender
    os.environ["REENACT_BLENDER"] = sys.executable
    for p in (os.path.join(ROOT, "addon"), ROOT):
        if p not in sys.path:
            sys.path.append(p)
    import bpy
    import addon_utils  # on sys.path once bpy is imported

    bpy.ops.wm.read_factory_settings(use_empty=False)
    errors = []
    if addon_utils.enable("reenact", default_set=True, handle_error=errors.append) is None or errors:
        sys.exit(f"reenact: error: the add-on does not enable in bpy {bpy.app.version_string}: {errors}")
    bpy.ops.wm.save_userpref()

    # read_factory_settings() resets the preferences, unloading the add-on; `blender --addons`
    # keeps it, so do the same here.
    @bpy.app.handlers.persistent
    def _keep_enabled(*_args):
        if not addon_utils.check("reenact")[1]:
            addon_utils.enable("reenact", default_set=True)

    bpy.app.handlers.load_factory_preferences_post.append(_keep_enabled)


def main():
    if len(sys.argv) < 2:
        sys.exit("usage: python jobs/bpy_module.py SCRIPT [-- ARGS...]")
    script = os.path.abspath(sys.argv[1])
    start()
    # the script reads its arguments after "--", as under `blender --python SCRIPT -- ARGS`
    sys.argv = [script] + sys.argv[2:]
    code = 0
    try:
        runpy.run_path(script, run_name="__main__")
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, (int, type(None))):
            print(exc.code, file=sys.stderr)
    except BaseException:  # noqa: BLE001 - as Blender's --python-exit-code 1: print, exit 1
        import traceback
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # bpy was seen to hang at interpreter exit (threads on a futex)


if __name__ == "__main__":
    main()
