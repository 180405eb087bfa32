"""`./reenact package`: the add-on as files an artist installs.

- out/package/reenact-VERSION-linux_x64.zip: the extension (Blender 4.2+), with the native
  module inside, built by Blender's own extension builder (jobs/package_extension.py);
- out/package/reenact-VERSION-legacy.zip: one `reenact/` folder, for Blender 3.4's
  Preferences > Add-ons > Install (extensions do not exist there)."""
import os
import subprocess
import zipfile

from cli.common import ADDON_DIR, OUT_DIR, ROOT, SYSTEM_PYTHON, ReenactError, ensure_built, log

DEFAULT_OUT = os.path.join(OUT_DIR, "package")


def add_parser(sub):
    p = sub.add_parser("package", help="write the extension zip (4.2+) and the legacy add-on zip (3.4)",
                       description="Builds the native core, then writes the linux-x64 extension zip "
                                   "(with the native module) and a legacy add-on zip into --out.")
    p.add_argument("--out", default=DEFAULT_OUT, help="output folder (default: out/package)")
    return p


def _bpy_venv():
    """The bpy venv whose extension builder makes the zip (made if missing)."""
    proc = subprocess.run([os.path.join(ROOT, "requirements", "ensure_venv.sh"), "bpy-5.0"],
                          stdout=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        raise ReenactError("could not make .venv/bpy-5.0 (Blender's extension builder ships in it)")
    return os.path.dirname(os.path.dirname(proc.stdout.strip().splitlines()[-1]))


def legacy_zip(out_dir, version):
    """addon/reenact as Blender 3.4's Install wants it: one top folder `reenact/`; written to a
    temporary name and renamed, so a half-written zip never stands under the final name."""
    path = os.path.join(out_dir, f"reenact-{version}-legacy.zip")
    tmp = path + ".tmp"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for root, dirs, files in os.walk(ADDON_DIR):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for f in sorted(files):
                if not f.endswith(".pyc"):
                    full = os.path.join(root, f)
                    z.write(full, os.path.join("reenact", os.path.relpath(full, ADDON_DIR)))
    os.replace(tmp, path)
    return path


def run(args):
    ensure_built()
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    proc = subprocess.run([SYSTEM_PYTHON, os.path.join(ROOT, "jobs", "package_extension.py"),
                           "--bpy-venv", _bpy_venv(), "--out", out],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        raise ReenactError(proc.stderr.strip().splitlines()[-1].removeprefix("reenact: error: ")
                           if proc.stderr.strip() else f"jobs/package_extension.py exit {proc.returncode}")
    ext = proc.stdout.strip().splitlines()[-1]
    version = os.path.basename(ext).split("-")[1]
    legacy = legacy_zip(out, version)
    log(f"reenact: extension (Blender 4.2+): {os.path.relpath(ext)}")
    log(f"    install: blender --command extension install-file -r user_default -e {os.path.relpath(ext)}"
        f"   (or drag the zip into Blender)")
    log(f"reenact: legacy add-on (Blender 3.4): {os.path.relpath(legacy)}")
    log("    install: Preferences > Add-ons > Install... > pick the zip, then tick 'reenact'")
    print(ext)
    print(legacy)
    return 0
