"""Build the reenact extension zip (Blender 4.2+) for linux-x64 with the native module inside.

    /usr/bin/python3 jobs/package_extension.py [--bpy-venv .venv/bpy-5.0] [--out out/package]

The zip is made by Blender's own extension builder (`blender --command extension build` runs
addons_core/bl_pkg/cli/blender_ext.py; Blender as a Python module has no `--command`, but the
same script ships inside PyPI's bpy and runs on a plain CPython 3.11), so the layout and the
manifest checks are Blender's. Prints the zip's path; one clear line and exit 2 on a problem.
"""
import argparse
import ast
import glob
import os
import subprocess
import sys
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon", "reenact")
PLATFORM = "linux-x64"


class PackageError(Exception):
    pass


def builder_script(venv=None):
    """Blender's blender_ext.py from a bpy venv (the given one, else the newest under .venv/)."""
    venvs = [venv] if venv else sorted(glob.glob(os.path.join(ROOT, ".venv", "bpy-*")), reverse=True)
    for v in venvs:
        found = sorted(glob.glob(os.path.join(v, "lib", "python3*", "site-packages", "bpy", "*",
                                              "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")))
        if found:
            return found[-1]
    raise PackageError("no bpy venv with Blender's extension builder; make one with: "
                       "requirements/ensure_venv.sh bpy-5.0")


def check_sources():
    """The manifest agrees with bl_info, and the native module built for CPython 3.11 is there."""
    manifest_path = os.path.join(ADDON, "blender_manifest.toml")
    with open(manifest_path, "rb") as f:
        manifest = tomllib.load(f)
    with open(os.path.join(ADDON, "__init__.py")) as f:
        tree = ast.parse(f.read())
    bl_info = next(ast.literal_eval(n.value) for n in tree.body if isinstance(n, ast.Assign)
                   and any(getattr(t, "id", None) == "bl_info" for t in n.targets))
    want = ".".join(str(x) for x in bl_info["version"])
    if manifest.get("version") != want:
        raise PackageError(f"{manifest_path}: version {manifest.get('version')!r} differs from "
                           f"bl_info['version'] {want!r} in addon/reenact/__init__.py")
    if PLATFORM not in manifest.get("platforms", []):
        raise PackageError(f"{manifest_path}: platforms does not list {PLATFORM}")
    native = glob.glob(os.path.join(ADDON, "_native.cpython-311-*.so"))
    if not native:
        raise PackageError(f"{ADDON}: no _native.cpython-311-*.so; build it with: ./reenact build")
    return manifest, native[0]


def build(out_dir, venv=None):
    manifest, native = check_sources()
    script = builder_script(venv)
    os.makedirs(out_dir, exist_ok=True)
    proc = subprocess.run([sys.executable, script, "build", "--source-dir", ADDON,
                           "--output-dir", out_dir, "--split-platforms"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if proc.returncode != 0:
        raise PackageError(f"Blender's extension builder failed ({script}):\n{proc.stdout.strip()}")
    zip_path = os.path.join(out_dir, f"{manifest['id']}-{manifest['version']}-{PLATFORM.replace('-', '_')}.zip")
    if not os.path.exists(zip_path):
        raise PackageError(f"Blender's extension builder wrote no {zip_path}:\n{proc.stdout.strip()}")
    return zip_path, os.path.basename(native)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bpy-venv", help="the bpy venv whose Blender builds the zip (default: newest .venv/bpy-*)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "package"))
    args = ap.parse_args(argv)
    try:
        zip_path, native = build(args.out, args.bpy_venv)
    except PackageError as exc:
        print(f"reenact: error: {exc}", file=sys.stderr)
        return 2
    print(f"reenact: extension {zip_path} (with {native})", file=sys.stderr)
    print(zip_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
