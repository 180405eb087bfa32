"""The extension zip (issue 16): jobs/package_extension.py builds it with Blender's own builder,
Blender (4.2+) installs it from the file into a repository of the test's own, enables it, and
the native module inside the installed extension computes (Eigen + OpenCV selftest). On Blender
3.4 (no extension platform) the file skips with a message."""
import os
import shutil
import subprocess
import sys
import unittest
import zipfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

import addon_utils  # noqa: E402
import bpy  # noqa: E402

HAS_EXTENSIONS = bpy.app.version >= (4, 2, 0)
REPO = "reenact_test"
DIR = os.path.join(_harness.OUT, "extension")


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
        # The add-on from the source tree (enabled by the harness) would clash with the
        # installed copy's classes: only the extension may be registered here.
        addon_utils.disable("reenact", default_set=True)
        prefs = bpy.context.preferences.extensions
        old = prefs.repos.get(REPO)
        if old is not None:
            prefs.repos.remove(old)
        cls.repo = prefs.repos.new(name=REPO, module=REPO, custom_directory=os.path.join(DIR, "repo"),
                                   source='USER')
        cls.repo.use_custom_directory = True

    def test_zip_layout(self):
        with zipfile.ZipFile(self.zip_path) as z:
            names = z.namelist()
        self.assertIn("blender_manifest.toml", names)
        self.assertIn("__init__.py", names)
        self.assertTrue(any(n.startswith("_native.cpython-311") and n.endswith(".so") for n in names), names)
        self.assertFalse([n for n in names if n.startswith("cli/") or "__pycache__" in n])
        self.assertTrue(self.zip_path.endswith("-linux_x64.zip"), self.zip_path)

    def test_install_enable_native(self):
        r = bpy.ops.extensions.package_install_files(filepath=self.zip_path, repo=REPO, enable_on_install=True)
        self.assertEqual(r, {'FINISHED'})
        module = f"bl_ext.{REPO}.reenact"
        self.assertTrue(os.path.exists(os.path.join(DIR, "repo", "reenact", "blender_manifest.toml")))
        self.assertIn(module, bpy.context.preferences.addons.keys())
        self.assertIn("REENACT_PT", " ".join(dir(bpy.types)))  # the panels registered
        import importlib

        native = importlib.import_module(module + "._native")
        self.assertTrue(native.__file__.startswith(os.path.join(DIR, "repo")), native.__file__)
        residual = native.selftest_residual()
        print(f"extension {module}: {native.build_info()}, selftest residual {residual:.2e}")
        self.assertLess(residual, 1e-9)
        status = importlib.import_module(module + ".native").status()
        self.assertIn("OpenCV", status)
        addon_utils.disable(module, default_set=True)


if __name__ == "__main__":
    _harness.run()
