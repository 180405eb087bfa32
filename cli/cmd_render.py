"""`./reenact render SCENE.blend|SCENE_FILE --out DIR [--frames A:B] [--samples N]
[--resolution WxH]`: Cycles on the CPU (denoising off where the build lacks OpenImageDenoise),
PNG frames DIR/frame_NNNN.png and DIR/<name>.mp4, progress per frame, resumable."""
import os
import re
import shutil
import subprocess

from reenact.core import fileio

from cli.cmd_compose import check_inputs, run_scene_job
from cli.common import ReenactError, log


def add_parser(sub):
    p = sub.add_parser("render", help="render a scene (.blend or scene file) to PNG frames + MP4",
                       description="Renders with Cycles on the CPU. Frames already in DIR are skipped, "
                                   "so an interrupted render resumes. Without overrides the scene's own "
                                   "settings are used (as `blender -b SCENE.blend -a`).")
    p.add_argument("scene", help="SCENE.blend, or a scene file (.toml/.json) composed on the fly")
    p.add_argument("--out", required=True, help="output folder for frame_NNNN.png and the MP4")
    p.add_argument("--frames", help="A:B inclusive (default: the scene's range)")
    p.add_argument("--samples", type=int, help="Cycles samples")
    p.add_argument("--resolution", help="WxH in pixels, e.g. 640x360")
    p.add_argument("--no-video", action="store_true", help="PNG frames only")
    return p


def _frames(text):
    m = re.fullmatch(r"\s*(-?\d+)\s*:\s*(-?\d+)\s*", text or "")
    if not m or int(m.group(2)) < int(m.group(1)):
        raise ReenactError(f"--frames {text!r}: expected A:B with A <= B, e.g. 1:48")
    return int(m.group(1)), int(m.group(2))


def _resolution(text):
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m or not (4 <= int(m.group(1)) <= 16384 and 4 <= int(m.group(2)) <= 16384):
        raise ReenactError(f"--resolution {text!r}: expected WxH in pixels, e.g. 640x360")
    return int(m.group(1)), int(m.group(2))


def encode_mp4(out_dir, first, last, fps, path):
    """PNG frames first..last -> H.264 MP4 (even size, yuv420p: plays everywhere), atomically."""
    if shutil.which("ffmpeg") is None:
        raise ReenactError("ffmpeg not found (apt-get install ffmpeg); the PNG frames are in " + out_dir)
    with fileio.atomic_path(path, ".mp4") as tmp:
        cmd = ["ffmpeg", "-y", "-loglevel", "error", "-framerate", f"{fps:g}", "-start_number", str(first),
               "-i", os.path.join(out_dir, "frame_%04d.png"), "-frames:v", str(last - first + 1),
               "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
               "-preset", "veryfast", "-crf", "20", tmp]
        proc = subprocess.run(["nice", "-n", "10", *cmd], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if proc.returncode != 0:
            raise ReenactError(f"ffmpeg failed: {proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.returncode}")


def run(args):
    source = os.path.abspath(args.scene)
    if not os.path.exists(source):
        raise ReenactError(f"{args.scene}: file not found")
    if not source.lower().endswith(".blend"):
        check_inputs(source)
    a, b = _frames(args.frames) if args.frames else (-1, -1)
    w, h = _resolution(args.resolution) if args.resolution else (-1, -1)
    if args.samples is not None and args.samples < 1:
        raise ReenactError(f"--samples {args.samples}: expected at least 1")
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    res = run_scene_job(["render", source, out, a, b, args.samples or -1, w, h], "render")
    first, last = res["frames"]
    log(f"reenact: {len(res['rendered'])} frames rendered, {len(res['skipped'])} already there "
        f"({res['resolution'][0]}x{res['resolution'][1]}, {res['samples']} samples, "
        f"denoising {'on' if res['denoising'] else 'off'})")
    if not args.no_video:
        name = os.path.splitext(os.path.basename(source))[0] + ".mp4"
        mp4 = os.path.join(out, name)
        encode_mp4(out, first, last, res["fps"], mp4)
        log(f"reenact: video {mp4} ({last - first + 1} frames at {res['fps']:g} fps)")
    print(out)
    return 0
