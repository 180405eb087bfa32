"""Issue 10 for the file formats: seeded random-mutation fuzzing of the Python parsers (BVH
reader, shot/alignment file, joint-mapping file, scene file by value, schedule by line), and
the writers under a full disk.

Every fuzz outcome must be a parse or the parser's own error (a ValueError subclass) whose one
line starts with the file name; any other exception (TypeError, KeyError, IndexError,
RecursionError, ...) is a bug. The bounded run takes a few seconds per parser; the longer run:

    REENACT_FUZZ_ITERATIONS=200000 ./reenact test --only pytest -k fuzz

(the schedule and scene-file character-level fuzzers in test_schedule.py / test_scene_file.py
follow the same variable).
"""
import copy
import json
import math
import os
import random
import subprocess
import sys
import textwrap
import time

import pytest

from reenact.core import bvh as B
from reenact.core import scene_file as sf
from reenact.core import schedule as sch
from reenact.core import shot as S
from reenact.core import skeleton_map as sm

ITERATIONS = os.environ.get("REENACT_FUZZ_ITERATIONS")
SECONDS = float(os.environ.get("REENACT_FUZZ_SECONDS", "2.5"))

BVH_TEXT = """\
HIERARCHY
ROOT Hips
{
  OFFSET 0.0 90.0 0.0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0.0 10.0 0.0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Head
    {
      OFFSET 0.0 40.0 0.0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0.0 15.0 0.0
      }
    }
  }
  JOINT LeftUpLeg
  {
    OFFSET 10.0 -5.0 0.0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0.0 -40.0 0.0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0 1 2 3 4 5 6
0 90 1 0 5 0 10 0 0 2 3 4 5 6 7
0 90 2 0 10 0 20 0 0 3 4 5 6 7 8
"""

SHOT = {
    "reenact_shot": 1,
    "clip": "walk.mp4",
    "frame_range": [1, 40],
    "fps": 24,
    "camera": {"focal_px": 800.0, "principal": [320, 240], "size": [640, 480],
               "cam_from_world": [[1, 0, 0, 0], [0, 0, -1, 1], [0, 1, 0, 4], [0, 0, 0, 1]],
               "cam_from_world_per_frame": {"12": [[1, 0, 0, 0], [0, 0, -1, 1], [0, 1, 0, 4], [0, 0, 0, 1]]}},
    "model": {"height": 1.75, "solids": {"thigh.L": {"type": "tapered_cylinder", "length": 0.4,
                                                     "radii_base": [0.08, 0.08], "radii_tip": [0.05, 0.05]}}},
    "keyframes": [{"frame": 1, "root_translation": [0, 0, 1], "rotations": {"pelvis": [1, 0, 0, 0]}}],
    "markers": [{"frame": 1, "joints": {"left_knee": [412.0, 300.5], "head": [400, 100]}}],
    "constraints": [
        {"type": "floor_contact", "segment": "foot.L", "frames": [5, 14],
         "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}},
        {"type": "straight_walk", "segment": "pelvis", "frames": [1, 40], "direction": [0, -1, 0]},
        {"type": "constant_speed", "segment": "pelvis", "frames": [1, 40]},
    ],
    "settings": {"mode": "FULL", "pyramid_levels": 3, "points_per_pixel": 0.05, "iterations": 4},
}

MAPPING_TEXT = "# robot = bvh\npelvis = Hips\nhead = Head\nhead_top = Head:end\nleft_hip = LeftUpLeg\n"

SCENE = {
    "scene": {"frame_start": 1, "frame_end": 90, "fps": 24},
    "render": {"resolution": [640, 360], "samples": 16, "output": "out"},
    "floor": {"size": 16.0, "color": [0.4, 0.4, 0.4]},
    "lights": [{"type": "SUN", "rotation": [45, 0, 35], "strength": 3.5}],
    "camera": {"position": [0.5, -9.0, 2.0], "look_at": [0.5, 0.0, 0.9], "lens": 35,
               "keys": [{"frame": 1, "position": [0, -9, 2], "look_at": [0, 0, 1]}]},
    "characters": [{"name": "hero", "rig": "robot", "height": 1.65, "library": "actions.blend",
                    "schedule": "hero.schedule", "position": [-2.0, 1.0, 0.0], "heading": 90}],
    "props": [{"name": "crate", "primitive": "cube", "size": 0.6, "position": [0.5, 2.5, 0.3]},
              {"name": "set", "blend": "actions.blend", "object": "Table", "link": True}],
}

SCHEDULE = "# No.  Data   Option\n0 walk 1.2\n50 stand hold\n70 hit blend=8\n85 turn\n100 walk 0.8 repeat=2 mirror\n"

# Values that break naive code: wrong types, non-finite, huge, negative, empty, nested.
NASTY = [float("nan"), float("inf"), -float("inf"), -1, 0, 1, -1e308, 1e308, 2 ** 63, 0.5, True, None, "",
         "x", "pelvis", "foot.L", "FULL", "\x00", "é" * 3, [], {}, [1], [1, 2], [1, 2, 3], [0, 0, 0, 0],
         [[1, 0, 0, 0]] * 4, [[None] * 4] * 4, [float("nan")] * 3, {"a": 1}, [[]], [{}], [1, "a"],
         list(range(10)), "../../etc/passwd", "%s%n", "1e999"]


def _budget(default_iterations):
    """(iterations, deadline): the env var fixes the count; otherwise a time budget bounds it."""
    if ITERATIONS:
        return int(ITERATIONS), float("inf")
    return default_iterations, time.monotonic() + SECONDS


def mutate_text(rng, text, alphabet):
    chars = list(text)
    for _ in range(rng.randint(1, 10)):
        op = rng.random()
        pos = rng.randrange(len(chars) + 1)
        if op < 0.3 and chars:
            del chars[min(pos, len(chars) - 1)]
        elif op < 0.6:
            chars.insert(pos, rng.choice(alphabet))
        elif op < 0.75 and chars:
            chars[min(pos, len(chars) - 1)] = rng.choice(alphabet)
        elif op < 0.85:
            lines = "".join(chars).split("\n")
            i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
            lines.insert(j, lines[i]) if rng.random() < 0.5 else lines.pop(i)
            chars = list("\n".join(lines))
        elif op < 0.95:
            chars = chars[: rng.randrange(len(chars) + 1)]  # truncation
        else:
            a, b = sorted((rng.randrange(len(chars) + 1), rng.randrange(len(chars) + 1)))
            chars[a:b] = chars[a:b] * rng.randint(2, 4)  # repetition
    return "".join(chars)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


def mutate_structure(rng, doc):
    """Replace, delete or add values at random places of a JSON-like document."""
    doc = copy.deepcopy(doc)
    for _ in range(rng.randint(1, 4)):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            return rng.choice(NASTY)
        path = rng.choice(paths)
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        op = rng.random()
        if op < 0.6:
            parent[key] = copy.deepcopy(rng.choice(NASTY))
        elif op < 0.8:
            del parent[key]
        elif isinstance(parent, dict):
            parent[rng.choice(["extra", "frames", "type", "segment", "plane", str(rng.random())])] = \
                copy.deepcopy(rng.choice(NASTY))
        else:
            parent.append(copy.deepcopy(rng.choice(NASTY)))
    return doc


def _check_error(exc, name):
    text = str(exc)
    assert text.startswith(name), f"error does not start with the file: {text!r}"
    assert "\n" not in text, f"error is more than one line: {text!r}"


# -- fuzzers --------------------------------------------------------------------------------

def test_fuzz_bvh_reader():
    rng = random.Random(20261213)
    alphabet = list(" \t\n{}0123456789.-+eE:") + ["ROOT", "JOINT", "End Site", "CHANNELS", "OFFSET",
                                                 "MOTION", "Frames:", "Frame Time:", "Xrotation", "nan", "inf"]
    iterations, deadline = _budget(100000)
    done = parsed = 0
    for i in range(iterations):
        if time.monotonic() > deadline:
            break
        text = mutate_text(rng, BVH_TEXT, alphabet)
        try:
            b = B.loads(text, "fuzz.bvh")
        except B.BvhError as exc:
            _check_error(exc, "fuzz.bvh")
        else:
            parsed += 1
            # What parsed must be usable: rotations and FK without exceptions.
            if b.n_frames and b.joints:
                b.local_rotations()
                b.forward_kinematics()
                sm.detect_unit(b)
        done += 1
    assert done >= min(iterations, 300) and parsed > 0
    print(f"bvh fuzz: {done} inputs, {parsed} parsed, no crash")


def test_fuzz_shot_file(tmp_path):
    rng = random.Random(5)
    path = tmp_path / "fuzz_shot.json"
    iterations, deadline = _budget(100000)
    done = ok = 0
    for i in range(iterations):
        if time.monotonic() > deadline:
            break
        if rng.random() < 0.7:
            text = json.dumps(mutate_structure(rng, SHOT))
        else:
            text = mutate_text(rng, json.dumps(SHOT, indent=1), list(' {}[],:"0123456789.-eE\n') + ["null", "NaN"])
        path.write_text(text, encoding="utf-8")
        try:
            S.load(str(path))
            ok += 1
        except S.ShotError as exc:
            _check_error(exc, str(path))
        done += 1
    assert done >= min(iterations, 300) and ok > 0
    print(f"shot fuzz: {done} inputs, {ok} valid, no crash")


def test_fuzz_mapping_file(tmp_path):
    rng = random.Random(9)
    alphabet = list(" =:#\n\t") + ["pelvis", "head", "Hips", ":end", "left_hip", "{", "}", '"']
    iterations, deadline = _budget(100000)
    done = 0
    for i in range(iterations):
        if time.monotonic() > deadline:
            break
        if rng.random() < 0.2:
            path = tmp_path / "map.json"
            path.write_text(json.dumps(mutate_structure(rng, {"pelvis": "Hips", "head": "Head"})))
        else:
            path = tmp_path / "map.txt"
            path.write_text(mutate_text(rng, MAPPING_TEXT, alphabet))
        try:
            sm.load_mapping(str(path))
        except ValueError as exc:
            _check_error(exc, str(path))
        done += 1
    assert done >= min(iterations, 300)


@pytest.fixture
def scene_dir(tmp_path):
    (tmp_path / "actions.blend").write_bytes(b"BLENDER")
    (tmp_path / "hero.schedule").write_text(SCHEDULE)
    return tmp_path


def test_fuzz_scene_file_values(scene_dir):
    """Value-level mutations (the character-level fuzzer is in test_scene_file.py)."""
    rng = random.Random(13)
    path = scene_dir / "scene.json"
    iterations, deadline = _budget(100000)
    done = ok = 0
    for i in range(iterations):
        if time.monotonic() > deadline:
            break
        path.write_text(json.dumps(mutate_structure(rng, SCENE)))
        try:
            spec = sf.parse_file(str(path))
            ok += 1
            assert spec.frame_end >= spec.frame_start and spec.characters
            for c in spec.characters:
                assert all(math.isfinite(x) for x in c.position) and math.isfinite(c.heading)
        except sf.SceneFileError as exc:
            _check_error(exc, str(path))
        done += 1
    assert done >= min(iterations, 300) and ok > 0
    print(f"scene fuzz: {done} inputs, {ok} valid, no crash")


def test_fuzz_schedule_lines():
    """Line-level mutations: lines swapped, duplicated, options and numbers replaced."""
    rng = random.Random(17)
    tokens = ["0", "-1", "1e9", "99999999999999999999", "nan", "walk", '"two words"', '""', "blend=",
              "blend=-1", "repeat=0", "repeat=99999", "mirror", "mirror=1", "hold", "inplace", "#", "=", "1.2",
              "0.0", "-0", "1e-320", "\t", "é"]
    iterations, deadline = _budget(100000)
    done = ok = 0
    for i in range(iterations):
        if time.monotonic() > deadline:
            break
        lines = SCHEDULE.split("\n")
        for _ in range(rng.randint(1, 4)):
            k = rng.randrange(len(lines))
            words = lines[k].split()
            if words and rng.random() < 0.7:
                words[rng.randrange(len(words))] = rng.choice(tokens)
            else:
                words.insert(rng.randrange(len(words) + 1), rng.choice(tokens))
            lines[k] = " ".join(words)
            if rng.random() < 0.3:
                lines.insert(rng.randrange(len(lines) + 1), lines[rng.randrange(len(lines))])
        try:
            s = sch.parse_text("\n".join(lines), "fuzz.schedule")
            ok += 1
            assert all(b.start > a.start for a, b in zip(s.lines, s.lines[1:]))
            assert all(0 < ln.speed <= 100 and math.isfinite(ln.speed) for ln in s.lines)
        except sch.ScheduleError as exc:
            _check_error(exc, "fuzz.schedule:")
        done += 1
    assert done >= min(iterations, 300) and ok > 0


# -- writers under a full disk ---------------------------------------------------------------

def _child_with_file_limit(code, limit_bytes):
    """Run `code` in a child whose writes beyond `limit_bytes` fail with EFBIG, as on a full
    disk (SIGXFSZ ignored so the write returns an error instead of killing the process)."""
    prelude = textwrap.dedent(f"""
        import resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, ({limit_bytes}, resource.RLIM_INFINITY))
    """)
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], env=env,
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("writer", ["bvh", "shot"])
def test_disk_full_keeps_previous_file(tmp_path, writer):
    import hashlib

    target = tmp_path / ("take.bvh" if writer == "bvh" else "take.json")
    target.write_bytes(b"previous version\n" * 10)
    before = hashlib.sha256(target.read_bytes()).hexdigest()
    if writer == "bvh":
        code = f"""
            import numpy as np
            from reenact.core import bvh as B
            b = B.loads({BVH_TEXT!r}, "x.bvh")
            big = B.Bvh(b.joints, np.tile(b.motion, (5000, 1)), b.frame_time, "x.bvh")
            try:
                B.dump(big, {str(target)!r})
            except B.BvhError as exc:
                assert str(exc).startswith({str(target)!r}), str(exc)
                print("refused:", str(exc).split("(")[1].split(")")[0])
        """
    else:
        code = f"""
            import json
            from reenact.core import shot as S
            shot = json.loads({json.dumps(SHOT)!r})
            shot["markers"] = [{{"frame": i, "joints": {{"head": [1.0, 2.0]}}}} for i in range(1, 20000)]
            try:
                S.save({str(target)!r}, shot)
            except S.ShotError as exc:  # one line naming the file (core.fileio), not an OSError
                assert str(exc).startswith({str(target)!r}), str(exc)
                print("refused:", str(exc).split("(")[1].split(")")[0])
        """
    proc = _child_with_file_limit(code, 4096)
    assert proc.returncode == 0, proc.stderr
    assert "refused: File too large" in proc.stdout, proc.stdout + proc.stderr
    assert hashlib.sha256(target.read_bytes()).hexdigest() == before
    assert sorted(os.listdir(tmp_path)) == [target.name], "a temporary file was left behind"
