"""The add-on ships alone: a zip of addon/reenact (nothing else from the repository) installs and
enables in a fresh Blender (legacy Preferences > Install on 3.4) and its operators run there.

The fresh Blender gets its own user scripts folder, no PYTHONPATH and a temporary working
directory, so the repository cannot be reached by accident; it reports where `reenact` was loaded
from and which modules it imported."""
import json
import os
import subprocess
import sys
import tempfile
import unittest
import zipfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

ADDON = os.path.join(_harness.ROOT, "addon", "reenact")

INSIDE = r'''
import json, sys, bpy, addon_utils
zip_path, out = sys.argv[sys.argv.index("--") + 1:]
r = {}
r["install"] = sorted(bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True))
r["enable"] = sorted(bpy.ops.preferences.addon_enable(module="reenact"))
import reenact, reenact.native
r["file"] = reenact.__file__
r["native"] = reenact.native.status()
r["add_robot_model"] = sorted(bpy.ops.reenact.add_robot_model(height=1.6))
arm = bpy.context.active_object
r["bones"] = len(arm.data.bones) if arm is not None and arm.type == 'ARMATURE' else 0
r["modules"] = sorted(m for m in sys.modules if m.split(".")[0] in ("cli", "jobs", "demo", "bench"))
with open(out, "w") as f:
    json.dump(r, f)
'''


def zip_addon(folder, path):
    """addon/reenact as Preferences > Install wants it: one top folder `reenact/`."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for root, dirs, files in os.walk(folder):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            for f in files:
                full = os.path.join(root, f)
                z.write(full, os.path.join("reenact", os.path.relpath(full, folder)))


class AddonFromZip(unittest.TestCase):
    @unittest.skipUnless(any(f.startswith("_native") for f in os.listdir(ADDON)),
                         "native module not built (./reenact build)")
    def test_zip_of_addon_alone_installs_and_runs(self):
        with tempfile.TemporaryDirectory(prefix="reenact-zip-") as tmp:
            zpath = os.path.join(tmp, "reenact.zip")
            zip_addon(ADDON, zpath)
            with zipfile.ZipFile(zpath) as z:
                tops = {n.split("/")[0] for n in z.namelist()}
            self.assertEqual(tops, {"reenact"})
            script, out = os.path.join(tmp, "inside.py"), os.path.join(tmp, "result.json")
            with open(script, "w") as f:
                f.write(INSIDE)
            env = {k: v for k, v in os.environ.items()
                   if k not in ("PYTHONPATH", "BLENDER_USER_SCRIPTS", "REENACT_ROOT", "REENACT_TEST_RESULT")}
            env["BLENDER_USER_SCRIPTS"] = os.path.join(tmp, "scripts")
            env["BLENDER_USER_CONFIG"] = os.path.join(tmp, "config")
            # the same Blender as this test's: a fresh bpy process, or a fresh `blender -b`
            cmd = ([sys.executable, script] if _harness.AS_MODULE else
                   [os.environ.get("REENACT_BLENDER", "blender"), "-b", "--factory-startup",
                    "--python-exit-code", "1", "--python", script])
            proc = subprocess.run(cmd + ["--", zpath, out],
                                  cwd=tmp, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True, timeout=300)
            self.assertEqual(proc.returncode, 0, proc.stdout[-3000:])
            with open(out) as f:
                r = json.load(f)
            self.assertEqual(r["install"], ["FINISHED"])
            self.assertEqual(r["enable"], ["FINISHED"])
            # loaded from the installed copy, not from the repository
            self.assertTrue(r["file"].startswith(os.path.join(tmp, "scripts")), r["file"])
            self.assertNotIn("not built", r["native"])
            self.assertEqual(r["add_robot_model"], ["FINISHED"])
            self.assertEqual(r["bones"], 17)
            self.assertEqual(r["modules"], [])


if __name__ == "__main__":
    _harness.run()
