"""Issue 10 through the real CLI: each bad input makes `./reenact ...` exit non-zero with one
`reenact: error:` line on stderr that names the file (and line/column/frame where there is one),
prints no traceback, and leaves the action library (and any earlier output) byte-identical.

Each case runs `./reenact` as a subprocess, exactly as an artist would. The cases that fail in
plain Python (parsers, file checks) take a fraction of a second; the few that need Blender
(unknown action, corrupt library, missing rig object, a full disk) take ~10 s each.
"""
import hashlib
import os
import random
import shutil
import stat
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REENACT = os.path.join(ROOT, "reenact")
SAMPLE = os.path.join(ROOT, "sample_scenes", "two_walkers")

SCENE = """\
[scene]
frame_start = 1
frame_end = 40
fps = 24

[camera]
position = [0, -9, 1.6]
look_at = [0, 0, 0.9]

[[characters]]
name = "hero"
rig = "robot"
library = "actions.blend"
schedule = "hero.schedule"
"""

SCHEDULE = "# No.  Data   Option\n1      walk\n20     turn   blend=4\n30     stand  hold\n"

BVH = """\
HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0
0 90 1 0 5 0 10 0 0
0 90 2 0 10 0 20 0 0
"""


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def run_cli(*args, env=None, timeout=240, bootstrap=False):
    """The CLI as a subprocess. `bootstrap`: through the `./reenact` bash script (which checks
    the Debian packages, then execs `/usr/bin/python3 -m cli` with PYTHONPATH=addon:ROOT);
    otherwise that exec directly, to skip ~1 s of package checks per case."""
    e = {k: v for k, v in os.environ.items() if k not in ("REENACT_DEBUG", "REENACT_VERBOSE")}
    e.update(PYTHONPATH=os.pathsep.join((os.path.join(ROOT, "addon"), ROOT)), PYTHONDONTWRITEBYTECODE="1")
    e.update(env or {})
    cmd = [REENACT] if bootstrap else ["/usr/bin/python3", "-m", "cli"]
    proc = subprocess.run(["nice", "-n", "10", *cmd, *map(str, args)], cwd=ROOT, env=e,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def assert_one_line_error(rc, err, *needles, progress_ok=False):
    """Non-zero exit, no traceback, exactly one `reenact: error:` line naming each needle.
    `progress_ok`: Blender-side failures may be preceded by `reenact:` progress lines."""
    assert rc != 0, err
    assert "Traceback" not in err, err
    assert "internal error" not in err, f"bad input must give a specific message, got: {err}"
    lines = [l for l in err.splitlines() if l.strip()]
    errors = [l for l in lines if l.startswith("reenact: error:")]
    assert len(errors) == 1, err
    if not progress_ok:
        assert lines == errors, f"expected one line on stderr, got:\n{err}"
    assert all(l.startswith("reenact:") for l in lines), err
    for n in needles:
        assert str(n) in errors[0], f"{n!r} not in {errors[0]!r}"
    return errors[0]


@pytest.fixture
def shot(tmp_path):
    """A small valid shot: scene file, schedule and a copy of the sample action library."""
    shutil.copy(os.path.join(SAMPLE, "actions.blend"), tmp_path / "actions.blend")
    (tmp_path / "scene.toml").write_text(SCENE)
    (tmp_path / "hero.schedule").write_text(SCHEDULE)
    lib = tmp_path / "actions.blend"
    before = sha256(lib)
    yield tmp_path
    assert sha256(lib) == before, "the action library changed"


# -- schedule files (checked before Blender starts) ---------------------------------------

SCHEDULE_CASES = {
    "syntax": ("1 walk\n20 turn blend=\n", ":2:"),
    "unquoted": ('1 walk\n20 "turn\n', ":2:"),
    "zero_speed": ("1 walk\n20 turn 0\n", ":2:"),
    "negative_speed": ("1 walk\n20 turn -1.5\n", ":2:"),
    "nan_speed": ("1 walk nan\n", ":1:"),
    "overlap": ("1 walk\n30 turn\n20 stand\n", ":3:"),
    "same_start": ("1 walk\n1 turn\n", ":2:"),
    "unknown_option": ("1 walk fast=2\n", ":1:"),
    "empty": ("# nothing\n", ":1:"),
}


@pytest.mark.parametrize("case", sorted(SCHEDULE_CASES))
def test_bad_schedule_names_file_and_line(shot, case):
    text, where = SCHEDULE_CASES[case]
    (shot / "hero.schedule").write_text(text)
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, f"{shot / 'hero.schedule'}{where}")
    assert not (shot / "out.blend").exists()


def test_schedule_non_utf8(shot):
    (shot / "hero.schedule").write_bytes(b"1 walk\n20 t\xffrn\n")
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend", bootstrap=True)
    assert_one_line_error(rc, err, "hero.schedule:2:5", "UTF-8")


def test_schedule_huge(shot):
    with open(shot / "hero.schedule", "w") as f:
        f.write("".join(f"{i} walk\n" for i in range(1, 700000)))
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, "hero.schedule", "too large")


def test_schedule_binary(shot):
    (shot / "hero.schedule").write_bytes(random.Random(10).randbytes(3000))
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, "hero.schedule:")


def test_schedule_unreadable_folder(shot):
    os.remove(shot / "hero.schedule")
    os.mkdir(shot / "hero.schedule")
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, "hero.schedule")


# -- scene files --------------------------------------------------------------------------

SCENE_CASES = {
    "toml_syntax": (SCENE.replace("fps = 24", "fps = = 24"), ":4:"),
    "unknown_key": (SCENE.replace("fps = 24", "fps = 24\nspeed = 2"), ":5:"),
    "unknown_rig": (SCENE.replace('rig = "robot"', 'rig = "giant"'), ":12:"),
    "duplicate_character": (SCENE + '\n[[characters]]\nname = "hero"\n', ":17:"),
    "no_character": (SCENE.split("[[characters]]")[0], ""),
    "missing_library": (SCENE.replace('"actions.blend"', '"nope.blend"'), ":13:"),
    "missing_schedule": (SCENE.replace('"hero.schedule"', '"nope.schedule"'), ":14:"),
    "negative_range": (SCENE.replace("frame_end = 40", "frame_end = -5"), ":3:"),
    "nan_position": (SCENE.replace('rig = "robot"', 'rig = "robot"\nposition = [nan, 0, 0]'), ":13:"),
    "json_syntax": ('{"characters": [{"name": "a",}]}', ":1:"),
}


@pytest.mark.parametrize("case", sorted(SCENE_CASES))
def test_bad_scene_names_file_and_line(shot, case):
    text, where = SCENE_CASES[case]
    name = "scene.json" if case.startswith("json") else "scene.toml"
    (shot / name).write_text(text)
    rc, _, err = run_cli("compose", shot / name, "--out", shot / "out.blend")
    assert_one_line_error(rc, err, f"{shot / name}{where}")
    assert not (shot / "out.blend").exists()


def test_scene_missing_non_utf8_huge(shot):
    rc, _, err = run_cli("compose", shot / "absent.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, "absent.toml", "not found")
    (shot / "scene.toml").write_bytes(SCENE.encode().replace(b"hero", b"h\xe9ro", 1))
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, "scene.toml:11:10", "UTF-8")
    with open(shot / "scene.toml", "w") as f:
        f.write(SCENE + "#" * (5 * 1024 * 1024))
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, "scene.toml", "too large")


def test_output_folder_missing(shot):
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "no" / "out.blend")
    assert_one_line_error(rc, err, "out.blend", "folder")


def test_render_missing_and_bad_options(shot):
    rc, _, err = run_cli("render", shot / "absent.blend", "--out", shot / "frames")
    assert_one_line_error(rc, err, "absent.blend", "not found")
    rc, _, err = run_cli("render", shot / "scene.toml", "--out", shot / "frames", "--frames", "9:3")
    assert_one_line_error(rc, err, "--frames")
    rc, _, err = run_cli("render", shot / "scene.toml", "--out", shot / "frames", "--resolution", "0x0")
    assert_one_line_error(rc, err, "--resolution")


# -- BVH (the benchmark reads mocap through core/bvh) -------------------------------------

BVH_CASES = {
    "truncated_hierarchy": (BVH[:BVH.index("End Site")], "bad.bvh"),
    "truncated_motion": (BVH[:-12], "bad.bvh:"),
    "channel_count": (BVH.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), "bad.bvh:10"),
    "motion_row_short": (BVH.replace("0 90 1 0 5 0 10 0 0", "0 90 1 0 5 0 10"), "bad.bvh:20"),
    "bad_number": (BVH.replace("0 90 2 0", "0 ninety 2 0"), "bad.bvh:21"),
    "frames_missing": (BVH.replace("Frames: 3", "Frames: x"), "bad.bvh:17"),
    "no_motion": (BVH.split("MOTION")[0], "bad.bvh"),
    "unmappable": (BVH, "bad.bvh"),
}


@pytest.mark.parametrize("case", sorted(BVH_CASES))
def test_bad_bvh_names_file_and_line(tmp_path, case):
    text, where = BVH_CASES[case]
    (tmp_path / "bad.bvh").write_text(text)
    rc, _, err = run_cli("bench", "synthetic", "--bvh", tmp_path / "bad.bvh", "--json", tmp_path / "o.json")
    assert_one_line_error(rc, err, where)


def test_bvh_missing_and_binary(tmp_path):
    rc, _, err = run_cli("bench", "synthetic", "--bvh", tmp_path / "absent.bvh", "--json", tmp_path / "o.json")
    assert_one_line_error(rc, err, "absent.bvh")
    (tmp_path / "noise.bvh").write_bytes(random.Random(3).randbytes(5000))
    rc, _, err = run_cli("bench", "synthetic", "--bvh", tmp_path / "noise.bvh", "--json", tmp_path / "o.json")
    assert_one_line_error(rc, err, "noise.bvh")


# -- film clips: `./reenact track --clip FILE` names the clip before anything else --------

def _bad_clips(folder):
    folder.mkdir(exist_ok=True)
    rng = random.Random(7)
    clips = {"missing": folder / "absent.mp4"}
    for ext in ("mp4", "avi"):
        p = folder / f"noise.{ext}"
        p.write_bytes(rng.randbytes(20000))
        clips[f"corrupt_{ext}"] = p
    empty = folder / "empty.avi"
    empty.write_bytes(b"")
    clips["empty_file"] = empty
    # A real AVI container holding no frames (writer opened and closed without a frame).
    import cv2

    zero = folder / "zero_frames.avi"
    w = cv2.VideoWriter(str(zero), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    w.release()
    clips["zero_frames"] = zero
    return clips


def test_track_bad_clip_named_first(tmp_path):
    for case, clip in _bad_clips(tmp_path / "clips").items():
        # Everything else is wrong too (no shot, no model): the clip must be named first.
        rc, _, err = run_cli("track", "--clip", clip, "--alignment", tmp_path / "absent.json",
                             "--json", tmp_path / "o.json", bootstrap=(case == "missing"))
        line = assert_one_line_error(rc, err, clip.name, progress_ok=True)
        assert line.removeprefix("reenact: error: ").startswith(str(clip)), f"{case}: not named first: {line}"


def test_track_bad_shot_files(tmp_path):
    import cv2

    clip = tmp_path / "walk.avi"
    w = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    for i in range(4):
        w.write(np.full((48, 64, 3), 40 * i, np.uint8))
    w.release()
    align = tmp_path / "align.json"
    align.write_text('{"camera": {"focal_px": 100, "cam_from_world": [[1,0,0,0],[0,0,-1,1],[0,1,0,4],[0,0,0,1]]},'
                     ' "keyframes": [{"frame": 1, "root_translation": [0,0,0], "rotations": {}}]}')
    bad_json = tmp_path / "bad.json"
    bad_json.write_text('{"camera": {\n  "focal_px": 100,\n}')
    fly = tmp_path / "fly.json"
    fly.write_text('{"constraints": [{"type": "fly", "segment": "pelvis", "frames": [1, 2]}]}')
    corrupt = tmp_path / "shot.blend"
    corrupt.write_bytes(random.Random(8).randbytes(5000))
    cases = [
        (("track", corrupt), f"{corrupt}: not a readable .blend"),
        (("track", tmp_path / "absent.blend"), "absent.blend: file not found"),
        (("track", "--clip", clip, "--alignment", bad_json), f"{bad_json}:3:1"),
        (("track", "--clip", clip, "--alignment", align, "--constraints", bad_json), f"{bad_json}:3:1"),
        (("track", "--clip", clip, "--alignment", align, "--constraints", fly), f"{fly}: constraints[0].type"),
        (("track", "--clip", clip, "--alignment", align, "--range", "1:500"), "frames 1-500"),
        (("track", "--clip", clip, "--alignment", align, "--json", tmp_path / "no" / "o.json"), "o.json: the output folder"),
    ]
    for args, needle in cases:
        rc, _, err = run_cli(*args)
        assert_one_line_error(rc, err, needle)


# -- Blender-side failures (one Blender run each) -----------------------------------------

def test_unknown_action_names_schedule_line(shot):
    (shot / "hero.schedule").write_text("1 walk\n20 moonwalk 1.2\n")
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, f"{shot / 'hero.schedule'}:2:4", "moonwalk", progress_ok=True)
    assert not (shot / "out.blend").exists()


def test_corrupt_library_is_named(shot):
    lib = shot / "actions.blend"
    original = lib.read_bytes()
    lib.write_bytes(random.Random(5).randbytes(4096))
    try:
        rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
        assert_one_line_error(rc, err, "actions.blend", progress_ok=True)
    finally:
        lib.write_bytes(original)


def test_read_only_library_is_read_and_kept(shot):
    """A read-only library is fine to read from; compose works and leaves it as it was."""
    lib = shot / "actions.blend"
    os.chmod(lib, stat.S_IRUSR | stat.S_IRGRP)
    (shot / "out.blend").write_bytes(b"previous")
    try:
        rc, out, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
        assert rc == 0, err
        assert "Traceback" not in err
        with open(shot / "out.blend", "rb") as f:
            assert f.read(7) == b"BLENDER"
        assert stat.S_IMODE(os.stat(lib).st_mode) == stat.S_IRUSR | stat.S_IRGRP
    finally:
        os.chmod(lib, 0o644)


def test_disk_full_keeps_previous_output(shot, tmp_path_factory):
    """Blender runs with a 200 KB file-size limit and SIGXFSZ ignored, so every write past it
    fails as on a full disk (the CLI honours REENACT_BLENDER). The earlier .blend stays
    byte-identical, no temporary file is left, and the error names the file."""
    wrapper = tmp_path_factory.mktemp("bin") / "blender_disk_full"
    real = shutil.which(os.environ.get("REENACT_BLENDER", "blender"))
    wrapper.write_text(f"#!/bin/bash\ntrap '' XFSZ\nulimit -f 200\nexec {real} \"$@\"\n")
    os.chmod(wrapper, 0o755)
    previous = shot / "out.blend"
    previous.write_bytes(b"BLENDER-previous-shot" + bytes(1000))
    before = sha256(previous)
    listing = sorted(os.listdir(shot))
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", previous, env={"REENACT_BLENDER": str(wrapper)},
                         bootstrap=True)
    assert_one_line_error(rc, err, str(previous), "unchanged", progress_ok=True)
    assert sha256(previous) == before
    assert sorted(os.listdir(shot)) == listing, "a temporary file was left behind"


def test_missing_rig_object_is_named(shot):
    shutil.copy(shot / "actions.blend", shot / "rigs.blend")
    (shot / "scene.toml").write_text(SCENE.replace('rig = "robot"', 'rig = {blend = "rigs.blend", object = "Nobody"}'))
    rc, _, err = run_cli("compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert_one_line_error(rc, err, "Nobody", progress_ok=True)


def test_debug_shows_traceback_only_on_request(shot):
    """--debug is the one way to see a traceback (here for a Python-side user error: none)."""
    (shot / "hero.schedule").write_text("1 walk 0\n")
    rc, _, err = run_cli("--debug", "compose", shot / "scene.toml", "--out", shot / "out.blend")
    assert rc != 0 and "hero.schedule:1:8" in err
