"""Run by test_extension.py in a fresh bpy process (no source-tree add-on loaded): make a
repository of its own, install the extension zip, enable it, use the native core inside it, and
print one line `EXTENSION {json}`.   python _extension_child.py ZIP DIR"""
import importlib
import json
import os
import sys

import bpy

REPO = "reenact_test"


def main(zip_path, DIR):
    """A repository of our own, install the zip, enable, use the native core."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    repos = bpy.context.preferences.extensions.repos
    repo = repos.new(name=REPO, module=REPO, custom_directory=os.path.join(DIR, "repo"), source='USER')
    repo.use_custom_directory = True
    r = bpy.ops.extensions.package_install_files(filepath=zip_path, repo=REPO, enable_on_install=True)
    module = f"bl_ext.{REPO}.reenact"
    native = importlib.import_module(module + "._native")
    out = {"install": sorted(r), "module": module,
           "manifest_installed": os.path.exists(os.path.join(DIR, "repo", "reenact", "blender_manifest.toml")),
           "enabled": module in bpy.context.preferences.addons.keys(),
           "panels": [n for n in dir(bpy.types) if n.startswith("REENACT_PT")][:3],
           "native_file": native.__file__, "build_info": native.build_info(),
           "selftest_residual": native.selftest_residual(),
           "track_settings": len(native.default_track_settings()),
           "status": importlib.import_module(module + ".native").status(),
           "describe": importlib.import_module(module + ".native").describe()}
    # The source tree's module in the same process (an artist who had the legacy add-on enabled):
    # pybind11 types are module-local, so the second module loads beside the first.
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "addon"))
    try:
        source = importlib.import_module("reenact._native")
        out["source_native_too"] = [source.__file__, source.selftest_residual()]
    except ImportError as exc:
        out["source_native_too"] = str(exc)
    print("EXTENSION " + json.dumps(out), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
