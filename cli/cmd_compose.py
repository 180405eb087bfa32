"""`./reenact compose SCENE_FILE --out SCENE.blend`: build a shot from a scene file in Blender."""
import json
import os
import tempfile

from cli.common import ROOT, ReenactError, log, run_blender
from reenact.core import schedule as sch
from reenact.core import scene_file as sf

SCRIPT = os.path.join(ROOT, "jobs", "blender_scene.py")


def add_parser(sub):
    p = sub.add_parser("compose", help="build a scene .blend from a scene file (TOML/JSON)",
                       description="Places characters (rig, action library, schedule -> NLA strips), "
                                   "props, camera, floor, lights and render settings from a scene file, "
                                   "runs the interference check and saves SCENE.blend (atomically).")
    p.add_argument("scene_file", help="scene description (.toml or .json)")
    p.add_argument("--out", required=True, help="the .blend to write")
    return p


def check_inputs(scene_file):
    """Parse the scene file and its schedules in plain Python first: bad input fails in a
    fraction of a second, with file:line:column, before Blender starts."""

    try:
        spec = sf.parse_file(scene_file)
        for ch in spec.characters:
            if ch.schedule:
                sch.parse_file(ch.schedule)
    except sch.ScheduleError as exc:
        raise ReenactError(str(exc)) from None
    return spec


def run_scene_job(args_list, what):
    fd, result = tempfile.mkstemp(prefix="reenact-", suffix=".json")
    os.close(fd)
    try:
        rc, tail = run_blender(SCRIPT, [str(x) for x in (*args_list[:3], result, *args_list[3:])])
        try:
            with open(result) as f:
                out = json.load(f)
        except (OSError, ValueError):
            out = None
    finally:
        if os.path.exists(result):
            os.remove(result)
    if out is None:
        raise ReenactError(f"{what}: Blender stopped without a result (exit {rc}); "
                           f"rerun with --debug to see its output")
    if not out.get("ok"):
        raise ReenactError(out.get("error", f"{what} failed"))
    return out


def run(args):
    spec = check_inputs(args.scene_file)
    out = os.path.abspath(args.out)
    if not os.path.isdir(os.path.dirname(out)):
        raise ReenactError(f"{args.out}: the output folder does not exist")
    res = run_scene_job(["compose", os.path.abspath(args.scene_file), out], "compose")
    chars = ", ".join(f"{k} ({v} strips)" for k, v in res["characters"].items())
    log(f"reenact: composed {out} in {res['seconds']:.1f}s: {chars}; frames "
        f"{spec.frame_start}-{spec.frame_end}")
    if res["interference"]:
        log(f"reenact: {len(res['interference'])} interference(s) (see above); the scene is saved")
    else:
        log("reenact: no interference")
    print(out)
    return 0
