"""Scene file parser (core/scene_file.py): the documented example parses; errors name the line."""
import json
import os
import random

import pytest

from reenact.core import scene_file as sf


def _files(tmp_path):
    (tmp_path / "actions.blend").write_bytes(b"BLENDER")
    (tmp_path / "hero.schedule").write_text("0 walk\n")
    (tmp_path / "rock.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")


def _doc_example():
    doc = sf.__doc__
    body = doc[doc.index("    [scene]"):doc.index("Errors are")]
    return "\n".join(l[4:] for l in body.splitlines())


def test_documented_example_parses(tmp_path):
    _files(tmp_path)
    text = _doc_example().replace("heroine.schedule", "hero.schedule")
    (tmp_path / "set.blend").write_bytes(b"BLENDER")
    p = tmp_path / "scene.toml"
    p.write_text(text)
    spec = sf.parse_file(str(p))
    assert (spec.frame_start, spec.frame_end, spec.fps) == (1, 120, 24)
    assert spec.resolution == (640, 360) and spec.samples == 16
    assert spec.floor["size"] == 20.0
    assert spec.camera.lens == 35 and spec.camera.position == (0, -9, 1.6)
    c = spec.characters[0]
    assert c.name == "heroine" and c.rig == "robot" and c.heading == 90
    assert c.library == str(tmp_path / "actions.blend")
    assert [p.primitive or p.mesh or p.blend for p in spec.props] == [
        "cube", str(tmp_path / "rock.obj"), str(tmp_path / "set.blend")]
    assert spec.props[2].link and spec.props[2].object == "Table"
    assert spec.output.endswith(os.path.join("out", "my_scene"))


def test_json_same_structure(tmp_path):
    _files(tmp_path)
    p = tmp_path / "scene.json"
    p.write_text(json.dumps({"scene": {"frame_end": 40},
                             "camera": {"keys": [{"frame": 1, "position": [0, -5, 1]},
                                                 {"frame": 40, "position": [3, -5, 1]}]},
                             "characters": [{"name": "a", "library": "actions.blend",
                                             "schedule": "hero.schedule", "position": [1, 2, 0]}]},
                            indent=1))
    spec = sf.parse_file(str(p))
    assert spec.frame_end == 40 and len(spec.camera.keys) == 2
    assert spec.characters[0].position == (1.0, 2.0, 0.0)
    assert spec.lights[0].type == "SUN"  # a default sun


@pytest.mark.parametrize("text, where, words", [
    ('[scene]\nframe_end = "x"\n[[characters]]\nname="a"\n', "2:1", "scene.frame_end: expected an integer"),
    ('[[characters]]\nname="a"\n[[characters]]\nname="b"\nspped = 3\n', "5:1", "characters[1].spped: unknown key"),
    ('[[characters]]\nname="a"\nschedule = "nope.schedule"\nlibrary="actions.blend"\n', "3:1", "file not found"),
    ('[[characters]]\nname="a"\nposition = [1, 2]\n', "3:1", "list of 3 numbers"),
    ('[[characters]]\nname="a"\n[[props]]\nprimitive = "torus"\n', "4:1", "expected one of cube"),
    ('[[characters]]\nname="a"\n[[characters]]\nname="a"\n', "4:1", "used twice"),
    ('[scene]\nframe_start = 10\nframe_end = 5\n[[characters]]\n', "3:1", "frame_end >= frame_start"),
    ('[render]\nresolution = [0, 48]\n[[characters]]\n', "2:1", "resolution"),
    ('[scene]\nfps = 24\n', "1:1", "at least one [[characters]]"),
    ('[scene\nfps = 24\n', "1:7", "invalid TOML"),
])
def test_errors_name_line(tmp_path, text, where, words):
    _files(tmp_path)
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(sf.SceneFileError) as err:
        sf.parse_file(str(p))
    msg = str(err.value)
    assert msg.startswith(f"{p}:{where}: "), msg
    assert words in msg, msg


def test_json_syntax_error_and_bytes(tmp_path):
    p = tmp_path / "s.json"
    p.write_text('{\n "characters": [\n  {"name": "a",}\n ]\n}\n')
    with pytest.raises(sf.SceneFileError, match=r"s.json:3:16: invalid JSON"):
        sf.parse_file(str(p))
    b = tmp_path / "b.toml"
    b.write_bytes(b"[scene]\nfps = 2\xfe4\n")
    with pytest.raises(sf.SceneFileError, match=r"b.toml:2:8: expected UTF-8"):
        sf.parse_file(str(b))
    with pytest.raises(sf.SceneFileError, match=r"none.toml: scene file not found"):
        sf.parse_file(str(tmp_path / "none.toml"))


def test_fuzz_seeded_mutations_never_crash(tmp_path):
    _files(tmp_path)
    base = ('[scene]\nframe_end = 30\n[camera]\nposition = [0, -5, 1]\n'
            '[[characters]]\nname = "a"\nlibrary = "actions.blend"\nschedule = "hero.schedule"\n'
            '[[props]]\nprimitive = "cube"\nsize = 0.5\n')
    rng = random.Random(11)
    alphabet = list('[]{}=",.0123456789 \n#-abcdefgnprstuvwxyz')
    iterations = int(os.environ.get("REENACT_FUZZ_ITERATIONS", "1500"))
    outcomes = {"ok": 0, "err": 0}
    path = str(tmp_path / "f.toml")
    for _ in range(iterations):
        chars = list(base)
        for _ in range(rng.randint(1, 6)):
            pos = rng.randrange(len(chars))
            op = rng.random()
            if op < 0.4:
                del chars[pos]
            elif op < 0.8:
                chars.insert(pos, rng.choice(alphabet))
            else:
                chars[pos] = rng.choice(alphabet)
        try:
            sf.parse_text("".join(chars), path)
            outcomes["ok"] += 1
        except sf.SceneFileError as exc:
            assert str(exc).startswith(path + ":") and "\n" not in str(exc)
            outcomes["err"] += 1
    assert outcomes["ok"] and outcomes["err"]
