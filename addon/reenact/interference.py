"""Interference check over a frame range: body solids of characters against each other, and
against props (meshes, through Blender's BVH tree). Reports the first frame and the pair of each
interpenetration.

A character is an armature whose bones carry their solid as `bone["reenact_solid"]`
({type, length, radii_base, radii_tip}, the robot model's Solid); a bone without one gets a
capsule of radius DEFAULT_RADIUS_FRACTION of its length. A prop is any other visible mesh object
in the scene (the floor, named `floor` or marked `obj["reenact_floor"]`, is left out).
"""
from dataclasses import dataclass

import bpy
import numpy as np
from mathutils.bvhtree import BVHTree

from .core.interference import deepest_overlap, solid_spheres, transform_spheres

DEFAULT_RADIUS_FRACTION = 0.15


@dataclass
class Interference:
    a: str              # object names
    b: str
    segment_a: str
    segment_b: str      # a prop's name again for body-prop pairs
    first_frame: int
    last_frame: int
    depth: float        # deepest penetration seen, metres

    def describe(self):
        where = (f"{self.a}.{self.segment_a} and {self.b}.{self.segment_b}"
                 if self.segment_b != self.b else f"{self.a}.{self.segment_a} and prop {self.b}")
        return (f"frame {self.first_frame}: {where} interpenetrate (up to {self.depth * 100:.1f} cm, "
                f"until frame {self.last_frame})")


class _Body:
    def __init__(self, obj):
        self.obj = obj
        self.local = []
        self.owner = []
        for b in obj.data.bones:
            solid = b.get("reenact_solid")
            solid = solid.to_dict() if hasattr(solid, "to_dict") else None
            if solid is None:
                r = max(DEFAULT_RADIUS_FRACTION * b.length, 0.02)
                solid = {"type": "capsule", "length": b.length, "radii_base": (r, r), "radii_tip": (r, r)}
            s = solid_spheres(solid)
            self.local.append((b.name, s))
            self.owner += [b.name] * len(s)
        self.owner = np.array(self.owner, dtype=object)

    def world_spheres(self):
        mw = np.array(self.obj.matrix_world)
        scale = float(np.cbrt(abs(np.linalg.det(mw[:3, :3]))))
        parts = []
        for name, s in self.local:
            m = mw @ np.array(self.obj.pose.bones[name].matrix)
            w = transform_spheres(s, m)
            w[:, 3] *= scale
            parts.append(w)
        return np.concatenate(parts)


def _is_floor(obj):
    return obj.get("reenact_floor") or obj.name.lower().startswith("floor")


def _prop_tree(obj, depsgraph):
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    try:
        mw = obj.matrix_world
        verts = [mw @ v.co for v in mesh.vertices]
        polys = [tuple(p.vertices) for p in mesh.polygons]
    finally:
        ev.to_mesh_clear()
    if not polys:
        return None
    return BVHTree.FromPolygons(verts, polys)


def _prop_depth(tree, spheres, owner):
    """Deepest penetration of body spheres into a prop: (depth, segment)."""
    best = (-1e9, None)
    for (x, y, z, r), seg in zip(spheres, owner):
        hit = tree.find_nearest((x, y, z))
        if hit[0] is None:
            continue
        loc, normal, _i, dist = hit
        inside = normal.dot((x - loc.x, y - loc.y, z - loc.z)) < 0.0
        depth = r + dist if inside else r - dist
        if depth > best[0]:
            best = (depth, seg)
    return best


def check(scene=None, frames=None, characters=None, props=None, tolerance=0.0, step=1,
          progress=None):
    """Interferences over `frames` (default: the scene range). Props are meshes whose geometry
    does not change over the range (they may not be animated: their tree is built once)."""
    scene = scene or bpy.context.scene
    if characters is None:
        characters = [o for o in scene.objects if o.type == 'ARMATURE' and o.visible_get()]
    if props is None:
        props = [o for o in scene.objects if o.type == 'MESH' and o.visible_get() and not _is_floor(o)
                 and not (o.parent and o.parent.type == 'ARMATURE')]
    frames = frames or range(scene.frame_start, scene.frame_end + 1, max(step, 1))
    bodies = [_Body(c) for c in characters]
    depsgraph = bpy.context.evaluated_depsgraph_get()
    saved = scene.frame_current
    found = {}
    try:
        scene.frame_set(frames[0])
        trees = [(p, _prop_tree(p, bpy.context.evaluated_depsgraph_get())) for p in props]
        trees = [(p, t) for p, t in trees if t is not None]
        for n, f in enumerate(frames):
            scene.frame_set(f)
            world = [b.world_spheres() for b in bodies]
            for i in range(len(bodies)):
                for j in range(i + 1, len(bodies)):
                    depth, sa, sb = deepest_overlap(world[i], bodies[i].owner, world[j], bodies[j].owner)
                    if depth > tolerance:
                        _note(found, bodies[i].obj.name, bodies[j].obj.name, sa, sb, f, depth)
                for p, tree in trees:
                    depth, seg = _prop_depth(tree, world[i], bodies[i].owner)
                    if depth > tolerance:
                        _note(found, bodies[i].obj.name, p.name, seg, p.name, f, depth)
            if progress:
                progress(n + 1, len(frames))
    finally:
        scene.frame_set(saved)
    del depsgraph
    return sorted(found.values(), key=lambda r: (r.first_frame, r.a, r.b))


def _note(found, a, b, sa, sb, frame, depth):
    r = found.get((a, b))
    if r is None:
        found[(a, b)] = Interference(a, b, sa, sb, frame, frame, depth)
    else:
        r.last_frame = frame
        r.depth = max(r.depth, depth)
