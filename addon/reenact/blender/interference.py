"""Interference check over a frame range: body solids of characters against each other (the
native solid distance, swept spheres with exact closest points), and against props (meshes,
through Blender's BVH tree, with the solids covered by sphere chains). Reports the first frame and the pair of each
interpenetration.

A character is an armature whose pose bones carry their segment's solid as the robot model sets
it (custom properties solid_type, solid_length, solid_radii_base, solid_radii_tip; see
blender/armature.py); a bone without them gets a capsule of radius DEFAULT_RADIUS_FRACTION of its length.
A prop is any other visible mesh object not parented to or deformed by an armature (so not a
character's solids mesh or skin); the floor (named `floor*` or marked `obj["reenact_floor"]`) is left out.
"""
from dataclasses import dataclass

import bpy
import numpy as np
from mathutils.bvhtree import BVHTree

from ..core.interference import solid_spheres, transform_spheres
from . import actions
from .. import native
from mathutils import Vector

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
        self.solids = []
        self.starts = []
        for pb in obj.pose.bones:
            solid = _solid_of(pb)
            s = solid_spheres(solid)
            self.starts.append(len(self.owner))
            self.local.append((pb.name, s))
            self.solids.append({"type": _native_type(solid["type"]), "length": max(float(solid["length"]), 1e-4),
                                "radii_base": np.asarray(solid["radii_base"], float),
                                "radii_tip": np.asarray(solid["radii_tip"], float)})
            self.owner += [pb.name] * len(s)
        self.owner = np.array(self.owner, dtype=object)
        self.starts = np.array(self.starts)
        self._self_pairs = None

    def self_pairs(self, solid_distance, clearance=0.01):
        """Segment pairs that may collide with each other: not parent and child, and apart at
        rest by more than `clearance` (solids that overlap at rest, as at a hip or shoulder, are
        meant to)."""
        if self._self_pairs is None:
            bones = [self.obj.pose.bones[name].bone for name, _ in self.local]
            rest = [np.array(b.matrix_local) for b in bones]
            pairs = []
            for i in range(len(bones)):
                for j in range(i + 1, len(bones)):
                    if bones[i].parent == bones[j] or bones[j].parent == bones[i]:
                        continue
                    if _solid_gap(self, i, j, (rest[i], 1.0), (rest[j], 1.0), solid_distance) > clearance:
                        pairs.append((i, j))
            self._self_pairs = pairs
        return self._self_pairs

    def pose(self):
        """(world spheres (k, 4), (rigid world_from_segment, scale) per segment) at the current
        frame. A scaled character (object or pose-bone scale, e.g. a 0.01 FBX import) keeps its
        solids in proportion: the native distance gets the rigid part and solids scaled by it."""
        mw = np.array(self.obj.matrix_world)
        parts, mats = [], []
        for name, s in self.local:
            m = mw @ np.array(self.obj.pose.bones[name].matrix)
            scale = float(np.cbrt(abs(np.linalg.det(m[:3, :3]))))
            w = transform_spheres(s, m)
            w[:, 3] *= scale
            parts.append(w)
            u, _, vt = np.linalg.svd(m[:3, :3])
            if np.linalg.det(u @ vt) < 0:  # mirrored by a negative scale: keep the bone axis
                u[:, 0] = -u[:, 0]
            rigid = m.copy()
            rigid[:3, :3] = u @ vt
            mats.append((rigid, scale))
        return np.concatenate(parts), mats


def _solid_gap(body, i, j, a, b, solid_distance):
    """Distance between two solids of one body ((rigid matrix, scale) each; < 0: overlap)."""
    (wa, sca), (wb, scb) = a, b
    if solid_distance is not None:
        return float(solid_distance(_scaled(body.solids[i], sca), wa, _scaled(body.solids[j], scb), wb)[0])
    si = transform_spheres(body.local[i][1], wa)
    sj = transform_spheres(body.local[j][1], wb)
    si[:, 3] *= sca
    sj[:, 3] *= scb
    d = np.linalg.norm(si[:, None, :3] - sj[None, :, :3], axis=2)
    return float((d - si[:, None, 3] - sj[None, :, 3]).min())


def _self_depth(body, posed, solid_distance):
    """Deepest interpenetration of a body with itself: (depth, segment, segment)."""
    _, mats = posed
    best = (-1e9, None, None)
    for i, j in body.self_pairs(solid_distance):
        depth = -_solid_gap(body, i, j, mats[i], mats[j], solid_distance)
        if depth > best[0]:
            best = (depth, body.local[i][0], body.local[j][0])
    return best


def _scaled(solid, scale):
    if abs(scale - 1.0) < 1e-9:
        return solid
    return {"type": solid["type"], "length": solid["length"] * scale,
            "radii_base": solid["radii_base"] * scale, "radii_tip": solid["radii_tip"] * scale}


def _native_type(t):
    t = str(t).lower()
    return t if t in ("tapered_cylinder", "ellipsoid", "capsule") else "tapered_cylinder"


def _native_distance():
    """The native solid distance (swept spheres, exact closest points), or None without it."""
    if native.available() and hasattr(native.require(), "solid_distance"):
        return native.require().solid_distance
    return None


def _body_depth(A, B, pa, pb, solid_distance, margin=0.05):
    """Deepest interpenetration between bodies A and B: (depth, segment_a, segment_b).
    The sphere chains find the candidate segment pairs (they cover the solids, so they miss
    none); the native solid distance decides among them when it is built."""
    (sa, ma), (sb, mb) = pa, pb
    d = np.linalg.norm(sa[:, None, :3] - sb[None, :, :3], axis=2)
    depth = sa[:, None, 3] + sb[None, :, 3] - d
    seg = np.maximum.reduceat(np.maximum.reduceat(depth, A.starts, axis=0), B.starts, axis=1)
    if solid_distance is None:
        i, j = np.unravel_index(int(np.argmax(seg)), seg.shape)
        return float(seg[i, j]), A.local[i][0], B.local[j][0]
    best = (-1e9, None, None)
    for i, j in zip(*np.nonzero(seg > -margin)):
        (wa, sca), (wb, scb) = ma[i], mb[j]
        dist = solid_distance(_scaled(A.solids[i], sca), wa, _scaled(B.solids[j], scb), wb)[0]
        if -dist > best[0]:
            best = (-dist, A.local[i][0], B.local[j][0])
    if best[1] is None:
        i, j = np.unravel_index(int(np.argmax(seg)), seg.shape)
        return float(seg[i, j]) - margin, A.local[i][0], B.local[j][0]
    return best


def _solid_of(pb):
    """The segment's solid as the robot model stores it on the pose bone (blender/armature.py: solid_type,
    solid_length, solid_radii_base, solid_radii_tip), else a capsule along the bone."""
    if "solid_length" in pb:
        return {"type": str(pb.get("solid_type", "capsule")), "length": float(pb["solid_length"]),
                "radii_base": [float(x) for x in pb.get("solid_radii_base", (0.05, 0.05))],
                "radii_tip": [float(x) for x in pb.get("solid_radii_tip", pb.get("solid_radii_base", (0.05, 0.05)))]}
    r = max(DEFAULT_RADIUS_FRACTION * pb.bone.length, 0.02)
    return {"type": "capsule", "length": pb.bone.length, "radii_base": (r, r), "radii_tip": (r, r)}


def _is_body_mesh(obj):
    """A character's own mesh (its solids display, a skinned body): parented to or deformed by
    an armature."""
    return bool((obj.parent and obj.parent.type == 'ARMATURE')
                or any(m.type == 'ARMATURE' and m.object is not None for m in obj.modifiers))


def _is_floor(obj):
    return obj.get("reenact_floor") or obj.name.lower().startswith("floor")


class _PropTree:
    """A prop's triangles in world space: nearest-surface distance and inside/outside."""
    def __init__(self, obj, depsgraph, matrix=None, evaluated=None):
        """`obj`'s mesh at `matrix` (default its own; an instance's world matrix for a mesh
        instanced by a collection), `evaluated` its evaluated object when already at hand."""
        self.matrix = (matrix if matrix is not None else obj.matrix_world).copy()  # where it stood when built
        ev = evaluated if evaluated is not None else obj.evaluated_get(depsgraph)
        mesh = ev.to_mesh()
        try:
            mw = self.matrix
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
        # A sphere farther than its radius from the prop's bounding box cannot touch the prop:
        # skip it before the per-sphere nearest-point and ray-parity queries (most of a body).
        gap = np.linalg.norm(np.maximum(np.maximum(self.lo - spheres[:, :3], spheres[:, :3] - self.hi), 0.0), axis=1)
        near = gap < spheres[:, 3]
        for (x, y, z, r), seg in zip(spheres[near], owner[near]):
            hit = self.tree.find_nearest((x, y, z))
            if hit[0] is None:
                continue
            dist = hit[3]
            d = r + dist if self.inside((x, y, z)) else r - dist
            if d > best[0]:
                best = (d, seg)
        return best


def _deforms(obj):
    """Whether a prop's shape may change over frames (animated shape keys, mesh data or
    modifiers): its tree is then rebuilt every frame. A prop that only moves is caught by its
    matrix changing."""
    anim = [obj.animation_data, getattr(obj.data, "animation_data", None)]
    keys = getattr(obj.data, "shape_keys", None)
    if keys is not None:
        anim.append(keys.animation_data)
    for a in anim:
        if a is None:
            continue
        if a.drivers or len(a.nla_tracks) or (a.action and any(
                not fc.data_path.startswith(("location", "rotation", "scale", "delta_")) for fc in actions.curves(a.action))):
            return True
    # modifiers that change with time on their own (no curves): a wave, physics, geometry nodes
    return any(m.type not in ('SUBSURF', 'MIRROR', 'BEVEL', 'SOLIDIFY', 'ARRAY', 'TRIANGULATE',
                              'WEIGHTED_NORMAL', 'EDGE_SPLIT') for m in getattr(obj, "modifiers", ()))


def _instanced_props(depsgraph, skip=()):
    """Meshes that collection instances put in the scene (an empty instancing a linked asset):
    [(name "instancer/mesh", instancer object, tree)]."""
    out = []
    for inst in depsgraph.object_instances:
        if not inst.is_instance or inst.object.type != 'MESH' or inst.parent is None:
            continue
        parent = inst.parent.original
        if parent.name in skip or not parent.visible_get() or _is_floor(inst.object.original):
            continue
        tree = _PropTree(inst.object.original, depsgraph, matrix=inst.matrix_world, evaluated=inst.object)
        if tree.tree is not None:
            out.append((f"{parent.name}/{inst.object.name}", parent, tree))
    return out


def check(scene=None, frames=None, characters=None, props=None, tolerance=0.0, step=1,
          progress=None, use_native=True, self_collision=False, self_tolerance=0.01):
    """Interferences over `frames` (default: the scene range). A prop's triangles are built once
    and again whenever it has moved (an animated prop, a parent, a constraint) or its shape is
    animated (shape keys, modifiers, mesh data). With `props` None, the props are the visible
    meshes that are not bodies or the floor, and the meshes collection instances place.
    `self_collision`: also a body's own segments against each other (an arm through the chest
    after an edit), beyond `self_tolerance` m, for the pairs that are apart at rest. Off by
    default: bulky collision solids brush (a hanging arm against the hips) where the body does
    not."""
    scene = scene or bpy.context.scene
    props_given = props
    if characters is None:
        characters = [o for o in scene.objects if o.type == 'ARMATURE' and o.visible_get()]
    if props is None:
        props = [o for o in scene.objects if o.type == 'MESH' and o.visible_get() and not _is_floor(o)
                 and not _is_body_mesh(o)]
    frames = frames or range(scene.frame_start, scene.frame_end + 1, max(step, 1))
    if len(frames) == 0:
        return []
    bodies = [_Body(c) for c in characters]
    solid_distance = _native_distance() if use_native else None
    depsgraph = bpy.context.evaluated_depsgraph_get()
    saved = scene.frame_current
    found = {}
    try:
        scene.frame_set(frames[0])
        trees = [(p, _PropTree(p, bpy.context.evaluated_depsgraph_get())) for p in props]
        trees = [(p, t) for p, t in trees if t.tree is not None]
        deforming = {p.name for p, _ in trees if _deforms(p)}
        with_instances = props_given is None
        instances = _instanced_props(bpy.context.evaluated_depsgraph_get()) if with_instances else []
        stamps = {parent: parent.matrix_world.copy() for _, parent, _ in instances}
        for n, f in enumerate(frames):
            scene.frame_set(f)
            posed = [b.pose() for b in bodies]
            for k, (p, tree) in enumerate(trees):
                if p.name in deforming or p.matrix_world != tree.matrix:
                    trees[k] = (p, _PropTree(p, bpy.context.evaluated_depsgraph_get()))
            trees = [(p, t) for p, t in trees if t.tree is not None]  # a mesh that became empty
            if any(parent.matrix_world != stamp for parent, stamp in stamps.items()):
                instances = _instanced_props(bpy.context.evaluated_depsgraph_get())  # an instancer moved
                stamps = {parent: parent.matrix_world.copy() for _, parent, _ in instances}
            for name, _, tree in instances:
                for i in range(len(bodies)):
                    depth, seg = tree.depth(posed[i][0], bodies[i].owner)
                    if depth > tolerance:
                        _note(found, bodies[i].obj.name, name, seg, name, f, depth)
            for i in range(len(bodies)):
                if self_collision:
                    depth, sa, sb = _self_depth(bodies[i], posed[i], solid_distance)
                    if depth > max(tolerance, self_tolerance):
                        _note(found, bodies[i].obj.name, bodies[i].obj.name, sa, sb, f, depth)
                for j in range(i + 1, len(bodies)):
                    depth, sa, sb = _body_depth(bodies[i], bodies[j], posed[i], posed[j], solid_distance)
                    if depth > tolerance:
                        _note(found, bodies[i].obj.name, bodies[j].obj.name, sa, sb, f, depth)
                for p, tree in trees:
                    depth, seg = tree.depth(posed[i][0], bodies[i].owner)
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
