"""The registry of scene constraint kinds (seed §3.2): everything the add-on knows about a kind,
in one place. The shot format (core.shot) validates by it, the tracker job (core.trackjob) turns
a constraint into native rows by it, and the Blender side reads its label, icon, overlay colour
and mark, and which fields and scene object it needs (blender.props, ops.track, ui.panels,
ui.overlay). Adding a kind: one entry here (plus native code only for a new kind of row).

A kind has one name, the shot format's ("floor_contact"); Blender's enum identifier is that name
upper-cased ("FLOOR_CONTACT"), never spelled separately.

Native rows are the tracker's `dᵀ q̇ = c` dicts (native/include/reenact/scene_constraints.hpp):
{"name", "frames" (0-based), "weight", "point" (segment, optionally with a point in its frame),
"quantity" (position | velocity | acceleration), "normal", "offset"}.
"""
from dataclasses import dataclass
from typing import Callable

import numpy as np


def horizontal(v):
    """A unit vector along `v` with its vertical part removed (-Y, the rest facing, if none)."""
    v = np.array(v, float)
    v[2] = 0.0
    norm = np.linalg.norm(v)
    return v / norm if norm > 1e-9 else np.array([0.0, -1.0, 0.0])


@dataclass(frozen=True)
class ConstraintKind:
    name: str                 # shot format spelling
    label: str
    description: str
    icon: str                 # Blender icon in the constraint list
    colour: tuple             # overlay colour while the constraint is active (RGBA)
    mark: str                 # overlay: "ring" (a contact point), "pin" (ring and a post),
                              # "line" (a path through the segment), "arrow" (its direction)
    contact: bool             # acts on a contact point of the segment ("point"; feet by default)
    plane: bool               # carries a plane ("plane": point and normal)
    direction: bool           # carries a walking direction ("direction")
    target: str               # the Blender object it reads: "floor", "plane", "direction" or ""
    rows: Callable            # (constraint, base row, walking path or None, where) -> native rows

    @property
    def enum(self):
        return self.name.upper()


def _plane_rows(c, base, _path, _where):
    n = np.asarray(c["plane"]["normal"], float)
    return [dict(base, point=(c["segment"], tuple(c.get("point", (0, 0, 0)))), quantity="position",
                 normal=tuple(n), offset=float(n @ np.asarray(c["plane"]["point"], float)))]


def _plant_rows(c, base, _path, _where):
    # a planted foot does not move: zero velocity of its point along x, y and z (three rows
    # d^T qdot = 0 of seed eq. 14); holds the depth a single view leaves open
    return [dict(base, name=f"{base['name']}:{axis}", point=(c["segment"], tuple(c.get("point", (0, 0, 0)))),
                 quantity="velocity", normal=tuple(normal), offset=0.0)
            for axis, normal in zip("xyz", np.eye(3))]


def _straight_rows(c, base, _path, _where):
    across = np.cross(np.array([0.0, 0.0, 1.0]), horizontal(c["direction"]))
    return [dict(base, point=c["segment"], quantity="velocity", normal=tuple(across), offset=0.0)]


def _speed_rows(c, base, path, where):
    d = horizontal(c["direction"]) if "direction" in c else path
    if d is None:
        raise ValueError(f"{where} constant_speed: needs a 'direction' or two keyframes "
                         "to tell the walking direction")
    return [dict(base, point=c["segment"], quantity="acceleration", normal=tuple(d), offset=0.0)]


KINDS = {k.name: k for k in (
    ConstraintKind("floor_contact", "Floor Contact", "A foot stays on the floor plane over the frame range",
                   'SNAP_FACE', (0.2, 0.95, 0.35, 1.0), "ring", contact=True, plane=True, direction=False,
                   target="floor", rows=_plane_rows),
    ConstraintKind("foot_plant", "Foot Plant", "A planted foot stays put over the frame range (no sliding)",
                   'PINNED', (1.0, 0.75, 0.1, 1.0), "pin", contact=True, plane=False, direction=False,
                   target="", rows=_plant_rows),
    ConstraintKind("straight_walk", "Straight Walk", "The pelvis moves along one direction (no sideways drift)",
                   'FORWARD', (0.35, 0.55, 1.0, 1.0), "line", contact=False, plane=False, direction=True,
                   target="direction", rows=_straight_rows),
    ConstraintKind("constant_speed", "Constant Speed", "The pelvis keeps its velocity (zero acceleration)",
                   'DRIVER_DISTANCE', (0.9, 0.4, 1.0, 1.0), "arrow", contact=False, plane=False, direction=False,
                   target="", rows=_speed_rows),
    ConstraintKind("plane", "Custom Plane", "A segment stays on a plane object (a table, a wall, a slope)",
                   'MESH_PLANE', (0.3, 0.8, 1.0, 1.0), "ring", contact=True, plane=True, direction=False,
                   target="plane", rows=_plane_rows),
)}
NAMES = tuple(KINDS)


def by_enum(identifier):
    """The kind of a Blender enum identifier ('FLOOR_CONTACT')."""
    return KINDS[identifier.lower()]


def enum_items():
    """Blender EnumProperty items: (identifier, label, description)."""
    return [(k.enum, k.label, k.description) for k in KINDS.values()]


def native_rows(constraints, keyframes):
    """Shot scene constraints (1-based frames) -> the native tracker's rows (0-based frames).
    The walking path (for constant_speed without a direction) runs from the first keyframe's
    pelvis to the last's."""
    path = None
    if len(keyframes) >= 2:
        path = horizontal(np.subtract(keyframes[-1]["root_translation"], keyframes[0]["root_translation"]))
    out = []
    for i, c in enumerate(constraints):
        base = {"name": f"{c['type']}:{c['segment']}", "frames": (c["frames"][0] - 1, c["frames"][1] - 1),
                "weight": float(c["weight"])}
        out += KINDS[c["type"]].rows(c, base, path, f"constraints[{i}]")
    return out
