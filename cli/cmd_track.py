"""`./reenact track`: the Track Actor button, headless.

    ./reenact track SHOT.blend [--armature NAME] [--range A:B] [--library LIB.blend] [--no-save]
        runs reenact.track_actor in Blender on the artist's saved setup (clip, robot model,
        keyframes, scene constraints), saves the Action into SHOT.blend and the action library.
    ./reenact track --clip VIDEO --alignment ALIGN.json [--constraints FILE] [--range A:B] [--json OUT]
                    [--detect [--roi x,y,w,h] | --keypoints KP [--keypoints-format reenact|openpose|coco]]
        the same for a shot described by files (format: reenact/core/shot.py), without Blender;
        writes per-frame poses and 2D joint positions to JSON. --detect runs the joint detector
        (./reenact detect, cached) over the tracked frames and --keypoints imports a detector's
        output; either becomes the shot's "keypoints" (evidence at every frame). A shot without a
        camera gets one estimated from its keyframes' markers, printed.
"""
import json
import os
import shutil
import sys
import tempfile
import time
import subprocess

from reenact.core import fileio

from cli.common import (ROOT, ReenactError, blender_command, blender_env, ensure_built, log, parse_roi,
                        run_detection)
from reenact.core import keypoints as kpfmt
from reenact.core import shot as shotfmt
from reenact import native
from reenact.core import trackjob


def add_parser(sub):
    p = sub.add_parser(
        "track", help="track an actor: a saved shot .blend, or a clip + alignment file",
        description="Track an actor in a film clip into per-frame robot-model poses. Either a .blend "
                    "set up in Blender (clip, robot model, keyframes, scene constraints), or "
                    "--clip VIDEO --alignment ALIGN.json (shot format: addon/reenact/core/shot.py).")
    p.add_argument("shot", nargs="?", metavar="SHOT.blend", help="a .blend with the artist's setup")
    p.add_argument("--armature", help="robot-model armature in SHOT.blend (default: the only one)")
    p.add_argument("--range", dest="frame_range", metavar="A:B", help="frames to track (default: the scene's / shot's)")
    p.add_argument("--library", metavar="LIB.blend", help="action library to save into (default: the preferences')")
    p.add_argument("--no-save", action="store_true", help="do not write the Action back into SHOT.blend")
    p.add_argument("--clip", metavar="VIDEO", help="the film clip (with --alignment)")
    p.add_argument("--alignment", metavar="ALIGN.json", help="shot file: camera, keyframes or 2D joint markers")
    p.add_argument("--constraints", metavar="FILE", help="scene constraints JSON, added to the shot's")
    p.add_argument("--json", dest="json_out", metavar="OUT", help="write per-frame poses and 2D joints here")
    p.add_argument("--detect", action="store_true",
                   help="run the joint detector on the tracked frames (cached) and use its joints")
    p.add_argument("--roi", metavar="x,y,w,h", help="with --detect: box around the actor in the first frame")
    p.add_argument("--keypoints", metavar="KP", help="a detector's joints to use: KP.json, an OpenPose "
                                                     "folder or a COCO results JSON (--keypoints-format)")
    p.add_argument("--keypoints-format", choices=("reenact", "openpose", "coco"), default="reenact",
                   help="what --keypoints is (default: reenact's KP.json)")
    p.add_argument("--coco-first-image-id", type=int, default=0, metavar="N",
                   help="COCO image_id of the video's first frame (default 0)")
    return p


def run(args):
    if args.shot and (args.clip or args.alignment):
        raise ReenactError("give either SHOT.blend or --clip VIDEO --alignment ALIGN.json, not both")
    if args.shot:
        return _run_blend(args)
    if not args.clip and not args.alignment:
        raise ReenactError("nothing to track: give SHOT.blend, or --clip VIDEO --alignment ALIGN.json")
    return _run_files(args)


# -- a shot described by files ------------------------------------------------------------------

def _run_files(args):
    if not args.clip:
        raise ReenactError("--alignment needs --clip VIDEO")
    if not args.alignment:
        raise ReenactError(f"{args.clip}: --clip needs --alignment ALIGN.json (camera and keyframes)")
    clip_path = os.path.abspath(args.clip)
    # the video is checked first: a bad clip is named before anything else
    if not os.path.isfile(clip_path):
        raise ReenactError(f"{args.clip}: clip file not found")
    ensure_built(quiet=True)

    if args.detect and args.keypoints:
        raise ReenactError("give --detect or --keypoints, not both")
    if args.roi and not args.detect:
        raise ReenactError("--roi is for --detect (the box the detector starts from)")
    roi = parse_roi(args.roi) if args.roi else None
    try:
        native.require()
        video = trackjob.open_clip(clip_path, 1)
    except native.NativeMissing as exc:
        raise ReenactError(str(exc)) from None
    except (RuntimeError, ValueError, IndexError) as exc:
        msg = str(exc).splitlines()[0]
        raise ReenactError(msg if args.clip in msg or clip_path in msg else f"{args.clip}: {msg}") from None
    if args.json_out and not os.path.isdir(os.path.dirname(os.path.abspath(args.json_out))):
        raise ReenactError(f"{args.json_out}: the output folder does not exist")
    try:
        shot = shotfmt.load(args.alignment, clip=clip_path, constraints_path=args.constraints,
                            keypoints_given=bool(args.detect or args.keypoints))
        rng = shotfmt.parse_range(args.frame_range) if args.frame_range else None
    except shotfmt.ShotError as exc:
        raise ReenactError(str(exc)) from None
    if args.keypoints or args.detect:
        shot["keypoints"] = _keypoints(args, clip_path, rng or shot.get("frame_range"), roi,
                                       (video.width, video.height))
    if shot.get("keypoints"):
        kp, size = shot["keypoints"], (video.width, video.height)
        if kp.get("resolution") and tuple(kp["resolution"]) != size:
            raise ReenactError(f"{args.keypoints or kp.get('path') or args.alignment}: keypoints are for "
                               f"{kp['resolution'][0]}x{kp['resolution'][1]} pixels but the clip is "
                               f"{size[0]}x{size[1]}")
        log(f"reenact: keypoints: {sum(1 for j in kp['frames'].values() if j)} frames with joints "
            f"({(kp.get('detector') or {}).get('name', 'detector')})")

    t0 = time.monotonic()
    last = [0.0]

    def progress(fraction, message):
        now = time.monotonic()
        if now - last[0] > 0.5 or fraction >= 1.0:
            log(f"reenact: track {100 * fraction:5.1f}% {message}")
            last[0] = now
        return True

    try:
        result = trackjob.track(shot, rng, progress=progress)
    except (ValueError, RuntimeError, IndexError) as exc:
        msg = str(exc).splitlines()[0]
        named = clip_path in msg or args.alignment in msg or msg.startswith(os.path.basename(clip_path) + ":")
        raise ReenactError(msg if named else f"{args.alignment}: {msg}") from None
    seconds = time.monotonic() - t0
    frames = result["frames"]
    res = [f["residual"] for f in frames if f["residual"] == f["residual"]]
    summary = (f"tracked {len(frames)} frames ({frames[0]['frame']}-{frames[-1]['frame']}) in {seconds:.1f} s, "
               f"status {result['status']}, mean residual {sum(res) / max(1, len(res)):.4g}" if frames
               else f"no frames tracked, status {result['status']}")
    if args.json_out:
        out = {"reenact_track": 1, "clip": clip_path, "fps": shot.get("fps"),
               "frame_range": [frames[0]["frame"], frames[-1]["frame"]] if frames else None,
               "status": result["status"], "error": result["error"], "warnings": result.get("warnings", []),
               "damage": result.get("damage", []),
               "keyframes": result["keyframes"],
               "settings": shot["settings"], "seconds": seconds, "frames": frames,
               "camera_estimate": result.get("camera_estimate"),
               "keypoints": {k: shot["keypoints"].get(k) for k in ("detector", "settings", "cache_key")}
               if shot.get("keypoints") else None}
        with fileio.atomic_write(args.json_out) as f:  # a full disk: one line, old file kept
            json.dump(_finite(out), f, indent=1, allow_nan=False)
        summary += f"; wrote {args.json_out}"
    print(f"reenact: {summary}")
    est = result.get("camera_estimate")
    if est:
        print(f"reenact: camera estimated: f = {est['focal_px']:.0f} px, {est['height_m']:.1f} m above "
              f"the floor, tilt {est['tilt_deg']:.1f} deg, from keyframes "
              f"{', '.join(str(f) for f in est['keyframes'])}")
    if result["error"]:
        log(f"reenact: warning: {result['error']}")
    for w in result.get("warnings", []):
        log(f"reenact: warning: {w}")
    for d in result.get("damage", []):
        print(f"reenact: damage: {d}")
    return 0 if frames and result["status"] in ("ok", "diverged") else 1


def _keypoints(args, clip_path, frame_range, roi, size):
    """The shot's "keypoints" from --detect (the detector over the tracked frames, cached) or
    --keypoints (a KP.json, an OpenPose folder or a COCO results JSON)."""
    if args.detect:
        tmp = tempfile.mkdtemp(prefix="reenact-kp-")
        try:  # the result stays in the detector's cache; this copy only passes it on
            data = run_detection(clip_path, os.path.join(tmp, "kp.json"), frame_range, roi)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        log(f"reenact: keypoints {'cached' if data.get('cached') else 'detected'} "
            f"({data['detector']['name']} {data['detector']['version']})")
        return data
    src = args.keypoints
    if not os.path.exists(src):
        raise ReenactError(f"{src}: no such keypoints file or folder")
    try:
        if args.keypoints_format == "openpose":
            if not os.path.isdir(src):
                raise ReenactError(f"{src}: --keypoints-format openpose expects a folder of *_keypoints.json")
            return kpfmt.import_openpose(src, video=clip_path, resolution=size)
        if args.keypoints_format == "coco":
            return kpfmt.import_coco(src, first_image_id=args.coco_first_image_id, video=clip_path,
                                     resolution=size)
        if os.path.isdir(src):
            raise ReenactError(f"{src}: a folder; for OpenPose output add --keypoints-format openpose")
        return kpfmt.read_keypoints(src)
    except kpfmt.KeypointError as exc:
        raise ReenactError(str(exc)) from None


def _finite(x):
    """NaN/inf (unsolved frames' residuals) -> null, so the JSON is standard."""
    if isinstance(x, float):
        return x if x == x and abs(x) != float("inf") else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


# -- a saved .blend -----------------------------------------------------------------------------

def _run_blend(args):
    path = os.path.abspath(args.shot)
    if not os.path.isfile(path):
        raise ReenactError(f"{args.shot}: file not found")
    if not path.endswith(".blend"):
        raise ReenactError(f"{args.shot}: expected a .blend (or use --clip VIDEO --alignment ALIGN.json)")
    with open(path, "rb") as f:
        magic = f.read(7)
    # A .blend starts "BLENDER", or is gzip / zstd compressed; Blender itself only says "exit 1".
    if not (magic.startswith(b"BLENDER") or magic[:2] == b"\x1f\x8b" or magic[:4] == b"\x28\xb5\x2f\xfd"):
        raise ReenactError(f"{args.shot}: not a readable .blend file (corrupt or another format)")
    if args.frame_range:
        try:
            shotfmt.parse_range(args.frame_range)
        except shotfmt.ShotError as exc:
            raise ReenactError(str(exc)) from None
    ensure_built(quiet=True)

    script = os.path.join(ROOT, "jobs", "blender_track.py")
    script_args = [path, "--range", args.frame_range or "", "--armature", args.armature or "",
                   "--library", os.path.abspath(args.library) if args.library else "",
                   "--save", "0" if args.no_save else "1"]
    cmd = blender_command(script, script_args)
    if "-b" in cmd:  # a Blender binary opens the shot itself; bpy's job script opens it
        cmd.insert(cmd.index("-b") + 1, path)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=blender_env(), bufsize=1)
    error, tail = None, []
    for line in proc.stdout:
        tail = (tail + [line])[-60:]
        if line.startswith("reenact: error: "):
            error = line[len("reenact: error: "):].strip()
        elif line.startswith("reenact:") or os.environ.get("REENACT_VERBOSE"):
            sys.stderr.write(line)
    rc = proc.wait()
    if error:
        raise ReenactError(error)
    if rc != 0:
        if os.environ.get("REENACT_DEBUG"):
            sys.stderr.write("".join(tail))
        raise ReenactError(f"{args.shot}: Blender failed (exit {rc}); rerun with --debug for its output")
    return 0
