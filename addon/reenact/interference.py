"""Interference check over a frame range: body solids of characters against each other, and
against props (meshes, through Blender's BVH tree). Reports the first frame and the pair of each
interpenetration.

A character is an armature whose pose bones carry their segment's solid as the robot model sets
it (custom properties solid_type, solid_length, solid_radii_base, solid_radii_tip; see
ops_model); a bone without them gets a capsule of radius DEFAULT_RADIUS_FRACTION of its length.
A prop is any other visible mesh object not parented to an armature (so not a character's solids
mesh); the floor (named `floor*` or marked `obj["reenact_floor"]`) is left out.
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
        for pb in obj.pose.bones:
            solid = _solid_of(pb)
            s = solid_spheres(solid)
            self.local.append((pb.name, s))
            self.owner += [pb.name] * len(s)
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


def _solid_of(pb):
    """The segment's solid as the robot model stores it on the pose bone (ops_model: solid_type,
    solid_length, solid_radii_base, solid_radii_tip), else a capsule along the bone."""
    if "solid_length" in pb:
        return {"type": str(pb.get("solid_type", "capsule")), "length": float(pb["solid_length"]),
                "radii_base": [float(x) for x in pb.get("solid_radii_base", (0.05, 0.05))],
                "radii_tip": [float(x) for x in pb.get("solid_radii_tip", pb.get("solid_radii_base", (0.05, 0.05)))]}
    r = max(DEFAULT_RADIUS_FRACTION * pb.bone.length, 0.02)
    return {"type": "capsule", "length": pb.bone.length, "radii_base": (r, r), "radii_tip": (r, r)}


def _is_floor(obj):
    return obj.get("reenact_floor") or obj.name.lower().startswith("floor")


class _PropTree:
    """A prop's triangles in world space: nearest-surface distance and inside/outside."""

    def __init__(self, obj, depsgraph):
        ev = obj.evaluated_get(depsgraph)
        mesh = ev.to_mesh()
        try:
            mw = obj.matrix_world
            verts = [mw @ v.co for v in mesh.vertices]
            polys = [tuple(p.vertices) for p in mesh.polygons]
        finally:
            ev.to_mesh_clear()
        self.tree = BVHTree.FromPolygons(verts, polys) if polys else None
        if verts:
            a = np.array([tuple(v) for v in verts])
            self.lo, self.hi = a.min(axis=0), a.max(axis=0)

    def inside(self, p):
        """Ray parity along +Z (a closed mesh: an odd number of crossings means inside)."""
        if np.any(np.asarray(p) < self.lo) or np.any(np.asarray(p) > self.hi):
            return False
        from mathutils import Vector

        origin, up, crossings = Vector(p), Vector((0.0, 0.0, 1.0)), 0
        for _ in range(256):
            hit = self.tree.ray_cast(origin, up)
            if hit[0] is None:
                break
            crossings += 1
            origin = hit[0] + up * 1e-5
        return crossings % 2 == 1

    def depth(self, spheres, owner):
        """Deepest penetration of body spheres into the prop: (depth, segment)."""
        best = (-1e9, None)
        for (x, y, z, r), seg in zip(spheres, owner):
            hit = self.tree.find_nearest((x, y, z))
            if hit[0] is None:
                continue
            dist = hit[3]
            d = r + dist if self.inside((x, y, z)) else r - dist
            if d > best[0]:
                best = (d, seg)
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
        trees = [(p, _PropTree(p, bpy.context.evaluated_depsgraph_get())) for p in props]
        trees = [(p, t) for p, t in trees if t.tree is not None]
        for n, f in enumerate(frames):
            scene.frame_set(f)
            world = [b.world_spheres() for b in bodies]
            for i in range(len(bodies)):
                for j in range(i + 1, len(bodies)):
                    depth, sa, sb = deepest_overlap(world[i], bodies[i].owner, world[j], bodies[j].owner)
                    if depth > tolerance:
                        _note(found, bodies[i].obj.name, bodies[j].obj.name, sa, sb, f, depth)
                for p, tree in trees:
                    depth, seg = tree.depth(world[i], bodies[i].owner)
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
