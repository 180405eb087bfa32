"""`./reenact install-addon`: link the add-on into the user's Blender and enable it."""
import os
import subprocess

from cli.common import ADDON_DIR, BLENDER, ReenactError, detector_python, ensure_built, log

ENABLE = ("import bpy, addon_utils; addon_utils.enable('reenact', default_set=True, persistent=True); "
          "p = bpy.context.preferences.addons['reenact'].preferences; "
          "p.detector_python = p.detector_python if not {python!r} else {python!r}; "
          "bpy.ops.wm.save_userpref(); import reenact.native as n; print('REENACT_STATUS', n.status())")


def add_parser(sub):
    p = sub.add_parser("install-addon", help="link the add-on into your Blender and enable it",
                       description="Builds the native core, links addon/reenact into Blender's user "
                                   "scripts folder (scripts/addons/reenact) and enables it in your "
                                   "preferences.")
    p.add_argument("--scripts-dir", help="user scripts folder (default: asked from Blender)")
    return p


def _user_addons_dir():
    out = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-expr",
                          "import bpy; print('REENACT_DIR', bpy.utils.user_resource('SCRIPTS', path='addons'))"],
                         capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.startswith("REENACT_DIR "):
            return line.split(" ", 1)[1].strip()
    raise ReenactError("could not ask Blender for its user scripts folder; pass --scripts-dir")


def run(args):
    ensure_built()
    addons = os.path.join(args.scripts_dir, "addons") if args.scripts_dir else _user_addons_dir()
    os.makedirs(addons, exist_ok=True)
    link = os.path.join(addons, "reenact")
    if os.path.lexists(link):
        if os.path.islink(link):
            os.remove(link)
        else:
            raise ReenactError(f"{link} exists and is not our link; move it away first")
    os.symlink(ADDON_DIR, link)
    env = dict(os.environ)
    if args.scripts_dir:
        env["BLENDER_USER_SCRIPTS"] = args.scripts_dir
    try:  # Detect Joints runs the detector venv's python (made here if missing)
        python = detector_python()
    except ReenactError as exc:
        python = ""
        log(f"reenact: warning: no joint detector ({exc}); Detect Joints will say what to run")
    out = subprocess.run([BLENDER, "-b", "--python-expr", ENABLE.format(python=python)],
                         capture_output=True, text=True, env=env)
    status = [l for l in out.stdout.splitlines() if l.startswith("REENACT_STATUS")]
    if out.returncode != 0 or not status:
        raise ReenactError(f"enabling the add-on failed: {out.stderr.strip().splitlines()[-1:] or out.stdout[-300:]}")
    log(f"reenact: linked {link} -> {ADDON_DIR}")
    log(f"reenact: enabled in Blender ({status[0].split(' ', 1)[1]})")
    if python:
        log(f"reenact: Detect Joints runs {python}")
    return 0
