# Runs inside `blender -b` for `./reenact compose` and `./reenact render`:
#   ... --python blender_scene.py -- compose SCENE_FILE OUT.blend RESULT.json
#   ... --python blender_scene.py -- render SCENE.blend|SCENE_FILE OUT_DIR RESULT.json A B SAMPLES W H
# (A/B/SAMPLES/W/H: -1 = keep the scene's). Progress lines start with "reenact:"; the outcome
# (or the one-line error) goes to RESULT.json for the CLI.
import json
import os
import sys
import time
import traceback

import bpy

from reenact.core import fileio
from reenact.core.errors import ReenactError
from reenact.blender import compose as comp


def _say(msg):
    print(f"reenact: {msg}", flush=True)


def save_atomic(path):
    """Save the open file as `path` through core.fileio (the previous file stays on failure)."""
    try:
        with fileio.atomic_path(path, ".blend") as tmp:
            bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, compress=False, relative_remap=True)
    except (RuntimeError, ReenactError) as exc:
        # Blender's own message names neither file (e.g. a full disk says "No such file"):
        # name the target and say that the previous file is untouched.
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        why = why.removeprefix(f"{path}: ").removeprefix("writing failed (").removesuffix(
            "); the previous file is unchanged")
        raise RuntimeError(f"{path}: saving failed ({why.removeprefix('Error: ')}); "
                           f"the previous file is unchanged") from None


def _png_complete(path):
    """A finished PNG ends with the IEND chunk (a render killed mid-write does not)."""
    try:
        size = os.path.getsize(path)
        if size < 60:
            return False
        with open(path, "rb") as f:
            head = f.read(8)
            f.seek(size - 12)
            tail = f.read(12)
        return head == b"\x89PNG\r\n\x1a\n" and tail[4:8] == b"IEND"
    except OSError:
        return False


def compose(scene_path, out_blend):
    t0 = time.monotonic()
    summary = comp.compose_file(scene_path)
    save_atomic(out_blend)
    summary["seconds"] = time.monotonic() - t0
    summary["blend"] = out_blend
    return summary


def render(source, out_dir, a, b, samples, width, height):
    try:
        os.nice(10)  # two cores shared: renders yield to interactive work
    except OSError:
        pass
    if source.lower().endswith(".blend"):
        bpy.ops.wm.open_mainfile(filepath=source)
    else:
        comp.compose_file(source, check=False)
    scene = bpy.context.scene
    if scene.camera is None:
        raise ValueError(f"{source}: the scene has no camera to render from")
    a = scene.frame_start if a < 0 else a
    b = scene.frame_end if b < 0 else b
    if b < a:
        raise ValueError(f"--frames {a}:{b}: the end is before the start")
    comp.apply_render_settings(scene, resolution=(width, height) if width > 0 else None,
                               samples=samples if samples > 0 else None, output=out_dir)
    os.makedirs(out_dir, exist_ok=True)
    done, skipped, times = [], [], []
    total = b - a + 1
    for i, frame in enumerate(range(a, b + 1)):
        final = os.path.join(out_dir, f"frame_{frame:04d}.png")
        if _png_complete(final):
            skipped.append(frame)
            _say(f"frame {frame} ({i + 1}/{total}) already rendered, skipped")
            continue
        t0 = time.monotonic()
        scene.frame_set(frame)
        # a failed or interrupted frame leaves no hidden half-written file behind (core.fileio)
        with fileio.atomic_path(final, ".png") as tmp:
            scene.render.filepath = tmp
            scene.render.use_file_extension = False
            bpy.ops.render.render(write_still=True)
            if not _png_complete(tmp):
                raise RuntimeError(f"frame {frame}: Blender wrote no complete image to {out_dir} (disk full?)")
        done.append(frame)
        times.append(time.monotonic() - t0)
        left = sum(times) / len(times) * (total - i - 1)
        _say(f"frame {frame} ({i + 1}/{total}) rendered in {times[-1]:.1f}s"
             + (f", about {left:.0f}s left" if i + 1 < total else ""))
    return {"frames": [a, b], "rendered": done, "skipped": skipped, "fps": scene.render.fps / scene.render.fps_base,
            "resolution": [scene.render.resolution_x, scene.render.resolution_y],
            "samples": scene.cycles.samples, "denoising": scene.cycles.use_denoising}


def run_and_report(job, result_path):
    """Run `job()` (a dict back) inside Blender and leave its outcome where the CLI reads it:
    {"ok": true, ...} or {"ok": false, "error": one line}; exit 0 or 2. Tracebacks only with
    REENACT_DEBUG."""
    try:
        result = job()
        result["ok"] = True
    except Exception as exc:  # noqa: BLE001 - reported as one line by the CLI
        if os.environ.get("REENACT_DEBUG"):
            traceback.print_exc()
        result = {"ok": False, "error": str(exc).splitlines()[0] if str(exc) else type(exc).__name__}
    with open(result_path, "w") as f:
        json.dump(result, f)
    sys.exit(0 if result["ok"] else 2)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:]
    job, result_path = argv[0], argv[3]
    if job == "compose":
        run_and_report(lambda: compose(argv[1], argv[2]), result_path)
    a, b, samples, w, h = (int(x) for x in argv[4:9])
    run_and_report(lambda: render(argv[1], argv[2], a, b, samples, w, h), result_path)


if __name__ == "__main__":  # run by `blender --python`; importable for tests
    main()
