"""The extension zip (issue 16): jobs/package_extension.py builds it with Blender's own builder,
Blender (4.2+) installs it from the file into a repository of the test's own, enables it, and
the native module inside the installed extension computes (Eigen + OpenCV selftest). On Blender
3.4 (no extension platform) the file skips with a message."""
import json
import os
import shutil
import subprocess
import sys
import unittest
import zipfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

import bpy  # noqa: E402

HAS_EXTENSIONS = bpy.app.version >= (4, 2, 0)
REPO = "reenact_test"
# One folder per Blender version: the suites of two versions may run at once.
DIR = os.path.join(_harness.OUT, "extension-" + bpy.app.version_string.split()[0])


def _venv_of_this_python():
    """The venv this bpy runs from (its builder script is the one to use), else None."""
    return sys.prefix if sys.prefix != sys.base_prefix else None


@unittest.skipUnless(HAS_EXTENSIONS, f"Blender {bpy.app.version_string} has no extension platform (4.2+)")
class ExtensionTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        shutil.rmtree(DIR, ignore_errors=True)
        cmd = [sys.executable if _venv_of_this_python() else "/usr/bin/python3",
               os.path.join(_harness.ROOT, "jobs", "package_extension.py"), "--out", os.path.join(DIR, "zip")]
        if _venv_of_this_python():
            cmd += ["--bpy-venv", _venv_of_this_python()]
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if proc.returncode != 0:
            raise AssertionError(f"package_extension.py failed: {proc.stderr.strip()}")
        cls.zip_path = proc.stdout.strip().splitlines()[-1]

    def test_zip_layout(self):
        with zipfile.ZipFile(self.zip_path) as z:
            names = z.namelist()
        self.assertIn("blender_manifest.toml", names)
        self.assertIn("__init__.py", names)
        self.assertTrue(any(n.startswith("_native.cpython-311") and n.endswith(".so") for n in names), names)
        self.assertFalse([n for n in names if n.startswith("cli/") or "__pycache__" in n])
        self.assertTrue(self.zip_path.endswith("-linux_x64.zip"), self.zip_path)

    def test_install_enable_native(self):
        # A fresh Blender of the same build: this process already holds the source tree's
        # add-on and its native module (pybind11 registers a module's types once a process).
        env = dict(os.environ, BLENDER_USER_CONFIG=os.path.join(DIR, "config"),
                   BLENDER_USER_SCRIPTS=os.path.join(DIR, "scripts"), PYTHONNOUSERSITE="1")
        env.pop("REENACT_TEST_RESULT", None)
        proc = subprocess.run([sys.executable, os.path.join(_harness.HERE, "_extension_child.py"), self.zip_path, DIR], env=env, timeout=600,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("EXTENSION ")]
        self.assertEqual(proc.returncode, 0, proc.stdout[-3000:])
        got = json.loads(lines[-1][len("EXTENSION "):])
        print("extension:", got)
        self.assertEqual(got["install"], ["FINISHED"])
        self.assertTrue(got["manifest_installed"])
        self.assertTrue(got["enabled"])
        self.assertTrue(got["panels"])
        self.assertTrue(got["native_file"].startswith(os.path.join(DIR, "repo")), got["native_file"])
        self.assertLess(got["selftest_residual"], 1e-9)
        self.assertIn("OpenCV", got["status"])
        self.assertGreater(got["track_settings"], 0)
        # the add-on says which native module it loaded: the installed file, its ABI, its build
        self.assertIn(got["native_file"], got["describe"])
        self.assertIn("Python ABI cpython-311", got["describe"])
        self.assertIn("commit", got["describe"])
        # and the source tree's module loads beside it (py::module_local in native/python)
        self.assertIsInstance(got["source_native_too"], list, got["source_native_too"])
        self.assertNotEqual(got["source_native_too"][0], got["native_file"])
        self.assertLess(got["source_native_too"][1], 1e-9)


if __name__ == "__main__":
    _harness.run()
