"""Scene files: where the characters, props, camera, floor and lights of a shot go (seed §5.1).

TOML (Python 3.11's tomllib) or JSON with the same structure; paths are relative to the scene
file. A complete example (every key shown; only `characters` is required):

    [scene]
    frame_start = 1
    frame_end = 120
    fps = 24

    [render]
    resolution = [640, 360]
    samples = 16
    output = "../out/my_scene"        # default render folder for `./reenact render`

    [floor]                           # a plane at z = 0; `floor = false` for none
    size = 20.0
    color = [0.45, 0.45, 0.42]

    [[lights]]
    type = "SUN"                      # SUN, POINT, SPOT, AREA
    rotation = [50, 0, 30]            # degrees, XYZ Euler
    strength = 3.0

    [camera]
    position = [0, -9, 1.6]
    look_at = [0, 0, 0.9]
    lens = 35                         # mm
    # or animated: keys = [{frame = 1, position = [..], look_at = [..]}, {frame = 120, ...}]

    [[characters]]
    name = "heroine"
    rig = "robot"                     # the robot model; or {blend = "rigs.blend", object = "Hero"}
    height = 1.65                     # metres, for rig = "robot"
    library = "actions.blend"         # the action library the schedule's names come from
    schedule = "heroine.schedule"
    position = [1.0, 0.0, 0.0]        # start position on the floor
    heading = 90                      # degrees about +Z; 0 = facing -Y (the robot's rest)

    [[props]]
    name = "crate"
    primitive = "cube"                # cube, sphere, cylinder, cone, plane
    size = 0.8
    position = [0, 1.5, 0.4]
    rotation = [0, 0, 15]
    color = [0.5, 0.3, 0.1]

    [[props]]
    mesh = "rock.obj"                 # a mesh file (OBJ)

    [[props]]
    blend = "set.blend"               # an object linked (link = true) or appended from a .blend
    object = "Table"
    link = true

Errors are ValueErrors (`SceneFileError`) printed as `file:line:column: message`.
"""
from dataclasses import dataclass, field
import json
import tomllib
import os
import re

from .schedule import ScheduleError, decode

PRIMITIVES = ("cube", "sphere", "cylinder", "cone", "plane")
LIGHT_TYPES = ("SUN", "POINT", "SPOT", "AREA")


class SceneFileError(ScheduleError):
    """Same `file:line:column: message` form as schedule errors."""


@dataclass
class Character:
    name: str
    rig: object = "robot"               # "robot" or {"blend": path, "object": name}
    height: float = 1.75
    library: str = ""
    schedule: str = ""
    position: tuple = (0.0, 0.0, 0.0)
    heading: float = 0.0                # degrees


@dataclass
class Prop:
    name: str
    primitive: str = ""
    mesh: str = ""
    blend: str = ""
    object: str = ""
    link: bool = False
    size: float = 1.0
    position: tuple = (0.0, 0.0, 0.0)
    rotation: tuple = (0.0, 0.0, 0.0)
    scale: tuple = (1.0, 1.0, 1.0)
    color: tuple = (0.6, 0.6, 0.6)


@dataclass
class CameraKey:
    frame: int
    position: tuple
    look_at: tuple


@dataclass
class Camera:
    position: tuple = (0.0, -10.0, 1.6)
    look_at: tuple = (0.0, 0.0, 0.9)
    lens: float = 35.0
    keys: list = field(default_factory=list)


@dataclass
class Light:
    type: str = "SUN"
    position: tuple = (0.0, 0.0, 5.0)
    rotation: tuple = (50.0, 0.0, 30.0)
    strength: float = 3.0
    color: tuple = (1.0, 1.0, 1.0)


@dataclass
class SceneSpec:
    path: str
    frame_start: int = 1
    frame_end: int = 100
    fps: int = 24
    resolution: tuple = (640, 360)
    samples: int = 16
    output: str = ""
    floor: object = None                # None (no floor) or dict(size, color)
    camera: Camera = field(default_factory=Camera)
    lights: list = field(default_factory=list)
    characters: list = field(default_factory=list)
    props: list = field(default_factory=list)


class _Locator:
    """Best-effort line/column of a key in the source text, for errors found after parsing."""

    def __init__(self, text, is_json):
        self.lines = text.split("\n")
        self.is_json = is_json

    def find(self, table, index, key):
        if self.is_json:
            pattern = re.compile(r'"%s"\s*:' % re.escape(key))
            count = -1
            if table:
                # Skip to the index-th occurrence of the key after the table's name.
                start = next((i for i, l in enumerate(self.lines) if f'"{table}"' in l), 0)
            else:
                start = 0
            for i in range(start, len(self.lines)):
                m = pattern.search(self.lines[i])
                if m:
                    count += 1
                    if count >= (index or 0):
                        return i + 1, m.start() + 1
            return 1, 1
        header = None
        count = -1
        for i, line in enumerate(self.lines):
            s = line.strip()
            if s.startswith("["):
                name = s.strip("[] \t").split("#")[0].strip()
                header = name
                if table and name == table:
                    count += 1
                continue
            in_table = (header == table and (index is None or count == index)) if table else header is None
            if in_table and re.match(r"%s\s*=" % re.escape(key), s):
                return i + 1, line.index(key) + 1
        # The table header itself, when the key is missing.
        count = -1
        for i, line in enumerate(self.lines):
            if line.strip().strip("[] \t").split("#")[0].strip() == table and line.strip().startswith("["):
                count += 1
                if index is None or count == index:
                    return i + 1, 1
        return 1, 1


class _Reader:
    def __init__(self, path, text, is_json):
        self.path = path
        self.base = os.path.dirname(os.path.abspath(path))
        self.loc = _Locator(text, is_json)

    def fail(self, table, index, key, message):
        line, col = self.loc.find(table, index, key)
        where = f"{table}[{index}]" if index is not None else (table or "top level")
        raise SceneFileError(self.path, line, col, f"{where}.{key}: {message}" if key else f"{where}: {message}")

    def table(self, data, table, index, allowed):
        if not isinstance(data, dict):
            self.fail(table, index, "", "expected a table of keys")
        for key in data:
            if key not in allowed:
                self.fail(table, index, key, f"unknown key '{key}' (expected one of: {', '.join(allowed)})")
        return data

    def number(self, d, table, index, key, default, lo=None, hi=None, integer=False):
        if key not in d:
            return default
        v = d[key]
        ok = isinstance(v, int) if integer else isinstance(v, (int, float))
        if isinstance(v, bool) or not ok or v != v or v in (float("inf"), float("-inf")):
            self.fail(table, index, key, f"expected {'an integer' if integer else 'a number'}, found {v!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.fail(table, index, key, f"expected a value in [{lo}, {hi}], found {v!r}")
        return v

    def vector(self, d, table, index, key, default, n=3):
        if key not in d:
            return tuple(default)
        v = d[key]
        if (not isinstance(v, list) or len(v) != n
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and x == x
                           and abs(x) < 1e9 for x in v)):
            self.fail(table, index, key, f"expected a list of {n} numbers, found {v!r}")
        return tuple(float(x) for x in v)

    def string(self, d, table, index, key, default=""):
        if key not in d:
            return default
        v = d[key]
        if not isinstance(v, str) or not v:
            self.fail(table, index, key, f"expected a non-empty string, found {v!r}")
        return v

    def file(self, d, table, index, key, required=False):
        if key not in d:
            if required:
                self.fail(table, index, "", f"expected a key '{key}'")
            return ""
        p = os.path.normpath(os.path.join(self.base, self.string(d, table, index, key)))
        if not os.path.exists(p):
            self.fail(table, index, key, f"file not found: {p}")
        return p


def parse_text(text, path="<scene>"):
    is_json = path.lower().endswith(".json") or text.lstrip().startswith("{")
    if is_json:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SceneFileError(path, exc.lineno, exc.colno, f"invalid JSON: {exc.msg}") from None
    else:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
            msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc))
            line, col = (int(m.group(1)), int(m.group(2))) if m else (1, 1)
            raise SceneFileError(path, line, col, f"invalid TOML: {msg}") from None
    r = _Reader(path, text, is_json)
    r.table(data, None, None, ("scene", "render", "floor", "camera", "lights", "characters", "props"))
    spec = SceneSpec(path=os.path.abspath(path) if not path.startswith("<") else path)

    sc = r.table(data.get("scene", {}), "scene", None, ("frame_start", "frame_end", "fps"))
    spec.frame_start = r.number(sc, "scene", None, "frame_start", 1, -100000, 1000000, True)
    spec.frame_end = r.number(sc, "scene", None, "frame_end", spec.frame_start + 99, -100000, 1000000, True)
    if spec.frame_end < spec.frame_start:
        r.fail("scene", None, "frame_end", f"expected frame_end >= frame_start ({spec.frame_start})")
    spec.fps = r.number(sc, "scene", None, "fps", 24, 1, 1000, True)

    rd = r.table(data.get("render", {}), "render", None, ("resolution", "samples", "output"))
    if "resolution" in rd:
        res = rd["resolution"]
        if (not isinstance(res, list) or len(res) != 2
                or not all(isinstance(x, int) and not isinstance(x, bool) and 4 <= x <= 16384 for x in res)):
            r.fail("render", None, "resolution", f"expected [width, height] in pixels (4..16384), found {res!r}")
        spec.resolution = tuple(res)
    spec.samples = r.number(rd, "render", None, "samples", 16, 1, 100000, True)
    if "output" in rd:
        spec.output = os.path.normpath(os.path.join(r.base, r.string(rd, "render", None, "output")))

    fl = data.get("floor", {})
    if fl is not False:
        fl = r.table(fl, "floor", None, ("size", "color"))
        spec.floor = {"size": r.number(fl, "floor", None, "size", 20.0, 0.01, 1e6),
                      "color": r.vector(fl, "floor", None, "color", (0.45, 0.45, 0.42))}

    cam = r.table(data.get("camera", {}), "camera", None, ("position", "look_at", "lens", "keys"))
    spec.camera = Camera(position=r.vector(cam, "camera", None, "position", Camera.position),
                         look_at=r.vector(cam, "camera", None, "look_at", Camera.look_at),
                         lens=r.number(cam, "camera", None, "lens", 35.0, 1.0, 5000.0))
    keys = cam.get("keys", [])
    if not isinstance(keys, list):
        r.fail("camera", None, "keys", "expected a list of {frame, position, look_at}")
    for k in keys:
        k = r.table(k, "camera", None, ("frame", "position", "look_at"))
        if "frame" not in k:
            r.fail("camera", None, "keys", "each key needs a frame")
        spec.camera.keys.append(CameraKey(
            frame=r.number(k, "camera", None, "frame", 1, -100000, 1000000, True),
            position=r.vector(k, "camera", None, "position", spec.camera.position),
            look_at=r.vector(k, "camera", None, "look_at", spec.camera.look_at)))

    lights = data.get("lights", [{"type": "SUN"}])
    if not isinstance(lights, list):
        r.fail(None, None, "lights", "expected an array of tables [[lights]]")
    for i, li in enumerate(lights):
        li = r.table(li, "lights", i, ("type", "position", "rotation", "strength", "color"))
        t = r.string(li, "lights", i, "type", "SUN").upper()
        if t not in LIGHT_TYPES:
            r.fail("lights", i, "type", f"expected one of {', '.join(LIGHT_TYPES)}, found {li['type']!r}")
        spec.lights.append(Light(type=t, position=r.vector(li, "lights", i, "position", Light.position),
                                 rotation=r.vector(li, "lights", i, "rotation", Light.rotation),
                                 strength=r.number(li, "lights", i, "strength", 3.0 if t == "SUN" else 500.0, 0, 1e7),
                                 color=r.vector(li, "lights", i, "color", Light.color)))

    chars = data.get("characters")
    if not isinstance(chars, list) or not chars:
        r.fail(None, None, "characters", "expected at least one [[characters]] table")
    names = set()
    for i, c in enumerate(chars):
        c = r.table(c, "characters", i, ("name", "rig", "height", "library", "schedule", "position", "heading"))
        name = r.string(c, "characters", i, "name", f"character{i + 1}")
        if name in names:
            r.fail("characters", i, "name", f"character name '{name}' used twice")
        names.add(name)
        rig = c.get("rig", "robot")
        if isinstance(rig, dict):
            rig = r.table(rig, "characters", i, ("blend", "object"))
            rig = {"blend": r.file(rig, "characters", i, "blend", required=True),
                   "object": r.string(rig, "characters", i, "object") or r.fail("characters", i, "rig", "expected rig.object")}
        elif rig != "robot":
            r.fail("characters", i, "rig", f"expected \"robot\" or {{blend = ..., object = ...}}, found {rig!r}")
        ch = Character(name=name, rig=rig,
                       height=r.number(c, "characters", i, "height", 1.75, 0.2, 10.0),
                       library=r.file(c, "characters", i, "library"),
                       schedule=r.file(c, "characters", i, "schedule"),
                       position=r.vector(c, "characters", i, "position", (0.0, 0.0, 0.0)),
                       heading=float(r.number(c, "characters", i, "heading", 0.0, -36000, 36000)))
        if ch.schedule and not ch.library:
            r.fail("characters", i, "schedule", "a schedule needs a 'library' to take its actions from")
        spec.characters.append(ch)

    props = data.get("props", [])
    if not isinstance(props, list):
        r.fail(None, None, "props", "expected an array of tables [[props]]")
    for i, p in enumerate(props):
        p = r.table(p, "props", i, ("name", "primitive", "mesh", "blend", "object", "link", "size",
                                    "position", "rotation", "scale", "color"))
        kinds = [k for k in ("primitive", "mesh", "blend") if k in p]
        if len(kinds) != 1:
            r.fail("props", i, "", "expected exactly one of 'primitive', 'mesh' or 'blend'")
        prop = Prop(name=r.string(p, "props", i, "name", f"prop{i + 1}"),
                    size=r.number(p, "props", i, "size", 1.0, 1e-4, 1e5),
                    position=r.vector(p, "props", i, "position", (0.0, 0.0, 0.0)),
                    rotation=r.vector(p, "props", i, "rotation", (0.0, 0.0, 0.0)),
                    scale=r.vector(p, "props", i, "scale", (1.0, 1.0, 1.0)),
                    color=r.vector(p, "props", i, "color", Prop.color))
        if "primitive" in p:
            prop.primitive = r.string(p, "props", i, "primitive")
            if prop.primitive not in PRIMITIVES:
                r.fail("props", i, "primitive", f"expected one of {', '.join(PRIMITIVES)}, found {prop.primitive!r}")
        elif "mesh" in p:
            prop.mesh = r.file(p, "props", i, "mesh")
            if not prop.mesh.lower().endswith(".obj"):
                r.fail("props", i, "mesh", "expected an .obj mesh file (other formats: put them in a .blend)")
        else:
            prop.blend = r.file(p, "props", i, "blend")
            prop.object = r.string(p, "props", i, "object") or r.fail("props", i, "", "expected 'object' with 'blend'")
            link = p.get("link", False)
            if not isinstance(link, bool):
                r.fail("props", i, "link", f"expected true or false, found {link!r}")
            prop.link = link
        spec.props.append(prop)
    return spec


def parse_file(path):
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise SceneFileError(path, None, None, "scene file not found") from None
    except OSError as exc:
        raise SceneFileError(path, None, None, f"cannot read the scene file: {exc.strerror}") from None
    try:
        text = decode(data, path)
    except ScheduleError as exc:
        raise SceneFileError(exc.path, exc.line, exc.column, exc.message) from None
    return parse_text(text, path)
