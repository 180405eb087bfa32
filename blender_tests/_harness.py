"""Shared by blender_tests/*: run a file's unittest cases inside Blender, report counts to the
test runner (REENACT_TEST_RESULT) and exit non-zero on failure (--python-exit-code 1).

The same files also run as plain scripts under Blender as a Python module (PyPI's bpy, in a
project venv: `.venv/bpy-4.5/bin/python blender_tests/test_x.py`); importing this module first
then does what `blender -b --factory-startup --addons reenact` does."""
import json
import os
import subprocess
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SHARED = os.path.normpath(os.path.join(ROOT, "..", "shared"))
OUT = os.path.join(ROOT, "out", "tests")
# The add-on's modules import as `reenact` even in a bare `blender -b --python FILE` run (the
# runner's scripts folder links the same directory).
if os.path.join(ROOT, "addon") not in sys.path:
    sys.path.append(os.path.join(ROOT, "addon"))
# Blender as a Python module has no binary (a test may have imported bpy before this module).
try:
    import bpy as _bpy
    AS_MODULE = not _bpy.app.binary_path
except ImportError:  # plain Python without bpy: nothing to run
    AS_MODULE = False


def _start_as_module():
    """Blender as a Python module: our add-on in a scripts folder of its own (as the runner's
    blender_user_scripts), no user config, factory settings, the add-on enabled or a clear stop."""
    scripts = os.path.join(ROOT, "build", "blender_scripts")
    link = os.path.join(scripts, "addons", "reenact")
    os.makedirs(os.path.dirname(link), exist_ok=True)
    if not os.path.lexists(link):
        os.symlink(os.path.join(ROOT, "addon", "reenact"), link)
    os.environ["BLENDER_USER_SCRIPTS"] = scripts
    # One config folder per venv (per Blender version), ours only; it holds the preferences
    # saved below so that a test's read_homefile() keeps the add-on enabled, as --addons does.
    config = os.path.join(ROOT, "build", "bpy_config", os.path.basename(sys.prefix))
    os.makedirs(config, exist_ok=True)
    os.environ["BLENDER_USER_CONFIG"] = config
    os.environ.setdefault("REENACT_ROOT", ROOT)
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


if AS_MODULE:
    _start_as_module()


def shared_path(*parts):
    """A file under ../shared, or None (tests then skip with a message)."""
    p = os.path.join(SHARED, *parts)
    return p if os.path.exists(p) else None


FIGURES = os.path.join(ROOT, "out", "test_figures")


def write_figures(name, figures):
    """A test's measured figures as out/test_figures/NAME (written whole, then renamed), so the
    README can cite a file a run wrote instead of a hand-typed number."""
    os.makedirs(FIGURES, exist_ok=True)
    path = os.path.join(FIGURES, name)
    with open(path + ".tmp", "w") as f:
        json.dump(figures, f, indent=1)
    os.replace(path + ".tmp", path)
    return path


def reenact_cli(*args, timeout=600):
    """`./reenact ARGS...` as a subprocess, as an artist would run it: (returncode, stdout,
    stderr). The child must not write this test's result file, so its path is not passed on."""
    env = {k: v for k, v in os.environ.items() if k != "REENACT_TEST_RESULT"}
    proc = subprocess.run([os.path.join(ROOT, "reenact"), *args], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, env=env, timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def run(module_name="__main__"):
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    suite = unittest.defaultTestLoader.loadTestsFromModule(sys.modules[module_name])
    if argv:
        suite = unittest.TestSuite(t for t in _flatten(suite) if any(a in t.id() for a in argv))
    result = unittest.TextTestRunner(stream=sys.stdout, verbosity=2).run(suite)
    failures = [t.id() for t, _ in result.failures + result.errors]
    report = {"passed": result.testsRun - len(failures) - len(result.skipped),
              "failed": len(failures), "skipped": len(result.skipped), "failures": failures}
    path = os.environ.get("REENACT_TEST_RESULT")
    if path:
        with open(path, "w") as f:
            json.dump(report, f)
    sys.stdout.flush()
    code = 1 if failures or result.testsRun == 0 else 0
    if AS_MODULE:
        # bpy 4.5 as a module was seen to hang at interpreter exit after test_library /
        # test_interference had passed (threads waiting on a futex): leave at once.
        sys.stderr.flush()
        os._exit(code)
    if code:
        sys.exit(1)


def _flatten(suite):
    for t in suite:
        if isinstance(t, unittest.TestSuite):
            yield from _flatten(t)
        else:
            yield t
