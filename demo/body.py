"""A character's skinned human body for `./reenact demo` (runs inside Blender, from demo_blender.py).

The MakeHuman base mesh of Debian's assimp-testmodels (human.zae, 1.66 m, A-pose) is fitted to
the character's robot rig at rest and skinned to its bones with the synthetic-film benchmark's
own code (bench/synthetic/film.py: `skin_weights`, `fit_mesh`), so the demo's people and the
benchmark's filmed body are one body. The rig's solids stay the collision solids the
interference check uses; the caller hides them in render.
"""
import importlib.util
import os
import sys

import bpy
import numpy as np

from cli.common import ROOT
from reenact.blender import armature, compat
from reenact.core import skeleton_map as SM

FILM_SCRIPT = os.path.join(ROOT, "bench", "synthetic", "film.py")
ZAE = "/usr/share/assimp/models/Collada/human.zae"

# which part of the outfit each segment wears (the rest: "top")
PARTS = {"head": "skin", "neck": "skin", "hand.L": "skin", "hand.R": "skin",
         "forearm.L": "skin", "forearm.R": "skin",
         "pelvis": "trousers", "thigh.L": "trousers", "thigh.R": "trousers",
         "shin.L": "trousers", "shin.R": "trousers", "foot.L": "shoes", "foot.R": "shoes"}
PART_ORDER = ("top", "trousers", "skin", "shoes", "hair", "eyes")

_source = {}  # the imported mesh, once per Blender session: (body, eyes) objects, not linked


def available():
    return os.path.exists(ZAE)


def _film():
    """bench/synthetic/film.py as a module (its main() only runs as a script)."""
    mod = sys.modules.get("reenact_bench_film")
    if mod is None:
        spec = importlib.util.spec_from_file_location("reenact_bench_film", FILM_SCRIPT)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        sys.modules["reenact_bench_film"] = mod
    return mod


def _source_meshes():
    """(body, eyes) as imported from human.zae, in metres with their transforms applied, kept
    out of every scene; eyes may be None."""
    try:  # still there (a factory reset or a cleared file frees it)
        if _source.get("body") is not None and _source["body"].name in bpy.data.objects:
            return _source["body"], _source["eyes"]
    except ReferenceError:
        pass
    if not available():
        raise RuntimeError(f"{ZAE} missing: install Debian's assimp-testmodels for the human body")
    try:  # Collada where the Blender has it, else a .blend converted once by the system Blender
        new = _film().import_human(os.path.join(ROOT, "build", "cache", "human"))
    except SystemExit as exc:
        raise RuntimeError(str(exc)) from None
    body = next((o for o in new if o.name.startswith("human-base")), None)
    eyes = next((o for o in new if o.name.startswith("human-highpolyeyes")), None)
    if body is None:
        raise RuntimeError(f"{ZAE}: no 'human-base' mesh in it")
    for o in (body, eyes):
        if o is not None:
            mw = o.matrix_world.copy()
            o.parent = None
            o.data.transform(mw)
            o.matrix_world.identity()
            for coll in list(o.users_collection):
                coll.objects.unlink(o)
    for o in new:
        if o not in (body, eyes):
            bpy.data.objects.remove(o, do_unlink=True)
    _source.update(body=body, eyes=eyes)
    return body, eyes


def _material(name, color, roughness):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    compat.principled_input(bsdf, "Specular").default_value = 0.3
    mat.diffuse_color = (*color, 1.0)
    return mat


def _skinned_copy(src, name, arm, weights, names, fitted):
    film = _film()
    obj = bpy.data.objects.new(name, src.data.copy())
    for coll in arm.users_collection:
        coll.objects.link(obj)
    film.set_vertices(obj, fitted)
    obj.data.materials.clear()
    for k, bone in enumerate(names):
        idx = np.nonzero(weights[:, k] > 0)[0]
        if len(idx) == 0:
            continue
        vg = obj.vertex_groups.new(name=bone)
        for i in idx:
            vg.add([int(i)], float(weights[i, k]), 'REPLACE')
    obj.parent = arm  # vertices are in the armature's rest space
    obj.matrix_parent_inverse.identity()
    obj.matrix_basis.identity()
    obj.modifiers.new("Armature", 'ARMATURE').object = arm
    obj.hide_select = True  # pose the armature, not the mesh
    for p in obj.data.polygons:
        p.use_smooth = True
    return obj


def build(arm, look):
    """The human body for the robot armature `arm`: fitted to its rest joints, skinned to its
    bones, dressed from `look` (top / trousers / skin / shoes / hair colours, `body_bulk` thickness
    across the bones). Returns the body object (parented to `arm`, Armature modifier)."""

    film = _film()
    src_body, src_eyes = _source_meshes()
    desc = armature.model_description(arm)
    joints = {k: np.asarray(v, float) for k, v in desc["joints"].items()}
    ends = {s[0]: (s[2], s[3]) for s in SM.SEGMENTS}
    names = [s["name"] for s in desc["segments"]]
    bones = [s.get("bone") or s["name"] for s in desc["segments"]]
    missing = [n for n in names if n not in ends]
    if missing:
        raise ValueError(f"'{arm.name}': the human body needs the robot model's standard segments "
                         f"(not {', '.join(missing)})")
    mesh_j = {k: np.asarray(v, float) for k, v in SM.MESH_JOINTS.items()}
    mesh_heads = np.array([mesh_j[ends[n][0]] for n in names])
    mesh_tails = np.array([mesh_j[ends[n][1]] for n in names])
    rest_heads = np.array([joints[ends[n][0]] for n in names])
    rest_tails = np.array([joints[ends[n][1]] for n in names])
    parents = np.array([s["parent"] for s in desc["segments"]])

    def leg(h, t):
        return np.mean([np.linalg.norm(t[names.index(b)] - h[names.index(b)])
                        for b in ("thigh.L", "shin.L", "thigh.R", "shin.R")])

    across = leg(rest_heads, rest_tails) / leg(mesh_heads, mesh_tails) * float(look.get("body_bulk", 1.0))
    v = film.vertices(src_body)
    w = film.skin_weights(v, mesh_heads, mesh_tails, parents)
    fitted = film.fit_mesh(v, w, mesh_heads, mesh_tails, rest_heads, rest_tails, across)
    # the soles on the rig's floor (z = 0 at rest: the feet of the robot model stand on it, and
    # "Move to Floor" puts its ankles at their rest height): what lies below the ankles is
    # squashed down onto it (the mesh's ankles sit higher over its soles than the rig's)
    ankle = min(joints["left_ankle"][2], joints["right_ankle"][2])
    low = float(fitted[:, 2].min())
    if ankle > 0 and low < ankle:
        below = fitted[:, 2] < ankle
        fitted[below, 2] = ankle - (ankle - fitted[below, 2]) * ankle / (ankle - low)
    body = _skinned_copy(src_body, f"{arm.name} Body", arm, w, bones, fitted)

    # the outfit: each face takes the part of the bone its first corner follows most
    colors = {"top": look.get("top", look["color"]), "trousers": look.get("trousers", look["color"]),
              "skin": look.get("skin", look["color"]), "shoes": look.get("shoes", (0.05, 0.045, 0.04)),
              "hair": look.get("hair", look.get("skin", look["color"])), "eyes": look.get("eyes", (0.08, 0.06, 0.05))}
    rough = float(look.get("roughness", 0.6))
    mats = {p: _material(f"{arm.name} {p}", colors[p], 0.45 if p == "skin" else rough) for p in PART_ORDER}
    for p in PART_ORDER[:-1]:
        body.data.materials.append(mats[p])
    part_of_bone = np.array([PART_ORDER.index(PARTS.get(n, "top")) for n in names])
    vpart = part_of_bone[np.argmax(w, axis=1)]
    # hair: the skull's top and back (the mesh's own coordinates: faces -Y, 1.66 m tall)
    on_head = np.argmax(w, axis=1) == names.index("head")
    hair = on_head & ((v[:, 2] > 1.60) | ((v[:, 2] > 1.47) & (v[:, 1] > -0.035)))
    vpart[hair] = PART_ORDER.index("hair")
    loop_start = np.empty(len(body.data.polygons), dtype=np.int32)
    body.data.polygons.foreach_get("loop_start", loop_start)
    loop_vert = np.empty(len(body.data.loops), dtype=np.int32)
    body.data.loops.foreach_get("vertex_index", loop_vert)
    body.data.polygons.foreach_set("material_index", vpart[loop_vert[loop_start]])
    body.data.update()

    if src_eyes is not None:
        ve = film.vertices(src_eyes)
        we = np.zeros((len(ve), len(names)))
        we[:, names.index("head")] = 1.0
        eyes = _skinned_copy(src_eyes, f"{arm.name} Eyes", arm, we, bones,
                             film.fit_mesh(ve, we, mesh_heads, mesh_tails, rest_heads, rest_tails, across))
        eyes.data.materials.append(mats["eyes"])
    body["reenact_body"] = "makehuman"
    return body
