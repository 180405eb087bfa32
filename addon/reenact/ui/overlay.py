"""The active actor's scene constraints drawn in the 3D viewport (over the clip, when the view
looks through the clip's camera): where each one acts and whether it acts at the current frame.

- Floor Contact, Foot Plant, Custom Plane: a ring on the constrained point of the segment (the
  lowest point of its solid at rest, the point the tracker holds), bright while the frame is in
  the constraint's range, grey outside it; a plant also gets a pin.
- Straight Walk: the line the segment walks along (through its current position, along the
  direction object), and Constant Speed: a short arrow along the walking direction.

`constraint_overlay(obj, frame)` computes the geometry (testable without a window); the draw
handler only turns it into GPU lines. Toggled by Show Constraints in the Scene Constraints panel.
"""
import math

import bpy
import numpy as np
from bpy.props import BoolProperty

from ..core import constraint_kinds
from ..blender import armature
from ..blender import props
from ..blender import compat

INACTIVE = (0.55, 0.55, 0.55, 0.6)
_handle = None
draws = 0  # how many times the handler drew something (the GUI test reads it)


def _ring(centre, radius, n=20):
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    pts = np.column_stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), np.full(n + 1, centre[2])])
    return [tuple(p) for q in zip(pts[:-1], pts[1:]) for p in q]


def constraint_overlay(obj, frame):
    """[{"name", "kind", "active", "color", "lines": [(x, y, z), ...] (pairs), "point"}] for the
    enabled scene constraints of a robot-model armature at `frame` (its pose as it is now)."""

    try:
        world = armature.segment_world(obj)
    except (armature.RigError, KeyError, ValueError):
        return []
    out = []
    for c in obj.reenact.constraints:
        if not c.enabled or c.segment not in world:
            continue
        active = c.frame_start <= frame <= c.frame_end
        M = world[c.segment]
        scale = float(np.cbrt(abs(np.linalg.det(M[:3, :3])))) or 1.0
        kind = constraint_kinds.by_enum(c.kind)
        item = {"name": c.name, "kind": c.kind, "active": active,
                "color": kind.colour if active else INACTIVE, "lines": []}
        if kind.mark in ("ring", "pin"):
            p = M[:3, :3] @ np.asarray(armature.contact_point(obj, c.segment)) + M[:3, 3]
            item["point"] = tuple(float(x) for x in p)
            item["lines"] += _ring(p, 0.06 * scale)
            if kind.mark == "pin":
                item["lines"] += [tuple(p), tuple(p + np.array([0.0, 0.0, 0.12 * scale]))]
        else:
            head = M[:3, 3]
            if kind.target == "direction" and c.target is not None:
                d = np.array(c.target.matrix_world)[:3, :3] @ np.array([0.0, 0.0, 1.0])
            else:
                d = np.asarray(armature.walking_direction(obj), float)
            d[2] = 0.0
            d = d / (np.linalg.norm(d) or 1.0)
            floor_pt = np.array([head[0], head[1], np.array(obj.matrix_world)[2, 3]])
            item["point"] = tuple(float(x) for x in floor_pt)
            if kind.mark == "line":
                item["lines"] += [tuple(floor_pt - 1.5 * scale * d), tuple(floor_pt + 1.5 * scale * d)]
            else:
                tip = floor_pt + 0.5 * scale * d
                side = np.cross([0.0, 0.0, 1.0], d) * 0.08 * scale
                item["lines"] += [tuple(floor_pt), tuple(tip), tuple(tip), tuple(tip - 0.12 * scale * d + side),
                                  tuple(tip), tuple(tip - 0.12 * scale * d - side)]
        out.append(item)
    return out


def _draw():
    global draws
    context = bpy.context
    scene = context.scene
    if scene is None or not getattr(scene, "reenact_show_constraints", False):
        return

    obj = props.actor(context)
    if obj is None or not len(obj.reenact.constraints):
        return
    try:
        items = constraint_overlay(obj, scene.frame_current)
    except Exception:  # noqa: BLE001 - a broken rig must not print a traceback on every redraw
        return
    if not items:
        return
    # drawing only: gpu needs a display, and the add-on also loads in `blender -b`
    import gpu
    from gpu_extras.batch import batch_for_shader

    shader = compat.builtin_shader('UNIFORM_COLOR')
    gpu.state.line_width_set(2.0)
    gpu.state.depth_test_set('NONE')  # over the body and the clip: a constraint must not hide
    for it in items:
        if not it["lines"]:
            continue
        batch = batch_for_shader(shader, 'LINES', {"pos": it["lines"]})
        shader.bind()
        shader.uniform_float("color", it["color"])
        batch.draw(shader)
    gpu.state.line_width_set(1.0)
    draws += 1


def register_extra():
    global _handle
    bpy.types.Scene.reenact_show_constraints = BoolProperty(
        name="Show Constraints", default=True,
        description="Draw the active actor's scene constraints in the 3D viewport (bright while the "
                    "current frame is in their range)")
    if _handle is None and not bpy.app.background:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), 'WINDOW', 'POST_VIEW')


def unregister_extra():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, 'WINDOW')
        _handle = None
    if hasattr(bpy.types.Scene, "reenact_show_constraints"):
        del bpy.types.Scene.reenact_show_constraints


classes = ()
