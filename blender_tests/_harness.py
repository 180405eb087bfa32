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
# One output folder per Blender version: `./reenact test` runs two Blenders' files at once.
try:
    OUT = os.path.join(ROOT, "out", "tests", "blender-" + ".".join(str(v) for v in _bpy.app.version))
except NameError:
    OUT = os.path.join(ROOT, "out", "tests")


def _start_as_module():
    """Blender as a Python module: what `blender -b --factory-startup --addons reenact` does
    (jobs/bpy_module.py, shared with `./reenact` runs under bpy)."""
    if ROOT not in sys.path:
        sys.path.append(ROOT)
    from jobs import bpy_module

    bpy_module.start()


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
