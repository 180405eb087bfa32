"""The add-on registers in Blender and its native core computes there."""
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

import addon_utils  # noqa: E402
import bpy  # noqa: E402


class AddonLoads(unittest.TestCase):
    def test_enabled(self):
        enabled, loaded = addon_utils.check("reenact")
        self.assertTrue(enabled and loaded, "reenact add-on not enabled by --addons reenact")

    def test_native_computes_inside_blender(self):
        import reenact.native as native

        self.assertTrue(native.available(), native.status())
        self.assertLess(native.require().selftest_residual(), 1e-9)
        self.assertEqual(native.require().python_version,
                         "%d.%d" % sys.version_info[:2])

    def test_preferences_registered(self):
        prefs = bpy.context.preferences.addons["reenact"].preferences
        self.assertEqual(prefs.tracker_mode, 'FULL')

    def test_panels_registered(self):
        self.assertTrue(hasattr(bpy.types, "REENACT_PT_clip_status"))

    def test_missing_native_is_reported_not_raised(self):
        import importlib

        import reenact.native as native

        saved = (native._module, native._error)
        try:
            native._module, native._error = None, None
            real_import = __builtins__["__import__"] if isinstance(__builtins__, dict) else __builtins__.__import__

            def fake_import(name, *a, **k):
                if name == "_native" or name.endswith("._native"):
                    raise ImportError("simulated: built for another Python")
                if a and len(a) >= 3 and a[2] and "_native" in a[2]:
                    raise ImportError("simulated: built for another Python")
                return real_import(name, *a, **k)

            import builtins
            builtins.__import__ = fake_import
            try:
                self.assertFalse(native.available())
                self.assertIn("./reenact build", native.status())
                with self.assertRaises(native.NativeMissing):
                    native.require()
            finally:
                builtins.__import__ = real_import
        finally:
            native._module, native._error = saved
        importlib.invalidate_caches()


if __name__ == "__main__":
    _harness.run()
