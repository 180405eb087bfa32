"""Render a synthetic film of real motion capture (issue 5), inside `blender -b`.

    blender -b --factory-startup --python bench/synthetic/film.py -- SCENE.npz OUT_DIR

SCENE.npz is written by `./reenact bench synthetic` (addon/reenact/cli/cmd_bench.py): the robot
model's rest joints and segment frames, the per-frame pose (rotations relative to rest, root
translation), the camera and render settings. This script builds the filmed body (the MakeHuman
base mesh fitted to the rest skeleton's lengths and skinned to one bone per segment), a textured
floor and wall, lights, the camera, and renders the frames that are not on disk yet as
OUT_DIR/NNNN.png. It checks that the armature's joints land on the expected ground truth.
"""
import os
import sys
import time
import zipfile

import bpy
import numpy as np
from mathutils import Matrix

ZAE = "/usr/share/assimp/models/Collada/human.zae"
ADDON_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "addon")


def say(msg):
    print(f"reenact: film: {msg}", flush=True)


def args():
    argv = sys.argv[sys.argv.index("--") + 1:]
    if len(argv) != 2:
        raise SystemExit("usage: film.py -- SCENE.npz OUT_DIR")
    return argv


# Run by the system Blender (which has Collada) to turn human.dae into a .blend that a Blender
# without Collada can append: only the two meshes, transforms applied, saved atomically.
_CONVERT = """
import os, sys, bpy
dae, out, addon_dir = sys.argv[sys.argv.index("--") + 1:]
sys.path.insert(0, addon_dir)
from reenact.blender import compat
bpy.ops.wm.read_homefile(use_empty=True)
assert compat.import_dae(dae), "no Collada importer in " + bpy.app.version_string
keep = [o for o in bpy.data.objects if o.name in ("human-base", "human-highpolyeyes")]
for o in keep:
    o.data.transform(o.matrix_world)
for o in list(bpy.data.objects):
    if o not in keep:
        bpy.data.objects.remove(o)
for o in keep:
    o.matrix_world.identity()
bpy.ops.wm.save_as_mainfile(filepath=out + ".tmp.blend", compress=True)
os.replace(out + ".tmp.blend", out)
"""


def _human_dae(cache_dir):
    dae = os.path.join(cache_dir, "human.dae")
    if not os.path.exists(dae):
        if not os.path.exists(ZAE):
            raise SystemExit(f"reenact: film: {ZAE} missing: install Debian's assimp-testmodels")
        os.makedirs(cache_dir, exist_ok=True)
        with zipfile.ZipFile(ZAE) as z:
            z.extract("human.dae", cache_dir + "/.tmp")
        os.replace(os.path.join(cache_dir, ".tmp", "human.dae"), dae)
    return dae


def import_human(cache_dir):
    """Bring the MakeHuman mesh into bpy.data; returns the new objects. Blender 3.4 .. 4.5 import
    the Collada file; 5.0 removed Collada, so there the mesh is appended from cache_dir/human.blend,
    which the system Blender (Debian's, with Collada) converts once and every later run reuses."""
    before = set(bpy.data.objects)
    dae = _human_dae(cache_dir)
    from reenact.blender import compat  # the add-on is enabled in every Blender that runs this

    if not compat.import_dae(dae):
        blend = os.path.join(cache_dir, "human.blend")
        if not os.path.exists(blend):
            import subprocess
            proc = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1",
                                   "--python-expr", _CONVERT, "--", dae, blend, ADDON_DIR],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            if proc.returncode != 0 or not os.path.exists(blend):
                raise SystemExit(f"reenact: film: {dae}: the system Blender could not convert it to "
                                 f"{blend} (Blender {bpy.app.version_string} has no Collada importer)")
        with bpy.data.libraries.load(blend, link=False) as (src, dst):
            dst.objects = [n for n in src.objects if n in ("human-base", "human-highpolyeyes")]
    return [o for o in bpy.data.objects if o not in before]


def load_mesh(cache_dir):
    import_human(cache_dir)
    body = bpy.data.objects["human-base"]
    eyes = bpy.data.objects.get("human-highpolyeyes")
    for o in [body, eyes]:
        if o is None:
            continue
        o.data.transform(o.matrix_world)
        o.matrix_world = Matrix.Identity(4)
        o.parent = None
    for o in list(bpy.data.objects):
        if o not in (body, eyes):
            bpy.data.objects.remove(o)
    return body, eyes


def vertices(obj):
    v = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", v)
    return v.reshape(-1, 3)


def set_vertices(obj, v):
    obj.data.vertices.foreach_set("co", v.reshape(-1))
    obj.data.update()


def segment_distances(v, heads, tails):
    """Distance of each vertex to each bone segment, (V, S), and the position along it."""
    d = tails - heads
    L2 = np.sum(d * d, axis=1)
    t = np.clip(((v[:, None, :] - heads[None]) * d[None]).sum(-1) / L2[None], 0.0, 1.0)
    closest = heads[None] + t[..., None] * d[None]
    return np.linalg.norm(v[:, None, :] - closest, axis=-1), t


def skin_weights(v, heads, tails, parents):
    """Distance-based skinning: each vertex follows its nearest bones, smoothly blended with
    bones less than 4 cm farther, so joints bend without tearing."""
    dist, _ = segment_distances(v, heads, tails)
    dmin = dist.min(axis=1, keepdims=True)
    w = np.exp(-((dist - dmin) / 0.02) ** 2)
    w[dist - dmin > 0.06] = 0.0
    # keep at most 3 bones per vertex
    if w.shape[1] > 3:
        cut = np.sort(w, axis=1)[:, -3][:, None]
        w[w < cut] = 0.0
    return w / w.sum(axis=1, keepdims=True)


def fit_mesh(v, w, mesh_heads, mesh_tails, rest_heads, rest_tails, across):
    """Move the mesh from its own joints to the rest skeleton's: per bone, turn and stretch along
    the bone to the new length, scale `across` perpendicular to it; blend by the weights."""
    out = np.zeros_like(v)
    for k in range(len(mesh_heads)):
        sel = w[:, k] > 0
        if not np.any(sel):
            continue
        a, b = mesh_heads[k], mesh_tails[k]
        a2, b2 = rest_heads[k], rest_tails[k]
        u = (b - a) / np.linalg.norm(b - a)
        u2 = (b2 - a2) / np.linalg.norm(b2 - a2)
        s = np.linalg.norm(b2 - a2) / np.linalg.norm(b - a)
        R = np.array(rot_between(u, u2))
        x = v[sel] - a
        along = x @ u
        perp = x - np.outer(along, u)
        moved = a2 + (np.outer(along * s, u) + perp * across) @ R.T
        out[sel] += w[sel, k:k + 1] * moved
    return out


def rot_between(u, v):
    c = float(np.dot(u, v))
    ax = np.cross(u, v)
    s = float(np.linalg.norm(ax))
    if s < 1e-9:
        return np.eye(3)
    k = ax / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    ang = np.arctan2(s, c)
    return np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K


PART_COLOURS = {
    "pelvis": (0.10, 0.12, 0.35), "abdomen": (0.70, 0.15, 0.12), "chest": (0.80, 0.55, 0.10),
    "neck": (0.85, 0.65, 0.50), "head": (0.85, 0.65, 0.50),
    "upper_arm": (0.15, 0.55, 0.20), "forearm": (0.75, 0.75, 0.70), "hand": (0.80, 0.60, 0.45),
    "thigh": (0.12, 0.20, 0.55), "shin": (0.45, 0.25, 0.12), "foot": (0.08, 0.08, 0.08),
}


def part_colour(name):
    base = name.split(".")[0]
    c = np.array(PART_COLOURS.get(base, (0.5, 0.5, 0.5)))
    if name.endswith(".R"):  # left and right differ a little, so they can be told apart
        c = np.clip(c * 0.75 + 0.1, 0, 1)
    return c


def value_noise(rng, size, cells, octaves=3):
    """Smooth random texture in [0, 1] (bilinear value noise, a few octaves), tileable."""
    out = np.zeros((size, size))
    amp, total = 1.0, 0.0
    for o in range(octaves):
        c = cells * 2 ** o
        g = rng.random((c, c))
        x = np.arange(size) * c / size
        i0 = np.floor(x).astype(int) % c
        i1 = (i0 + 1) % c
        t = x - np.floor(x)
        t = t * t * (3 - 2 * t)
        rows = g[i0] * (1 - t)[:, None] + g[i1] * t[:, None]
        out += amp * (rows[:, i0] * (1 - t)[None] + rows[:, i1] * t[None])
        total += amp
        amp *= 0.5
    return out / total


def texture_image(name, rgb):
    """A packed float image from an (H, W, 3) array in [0, 1] (row 0 = top)."""
    h, w = rgb.shape[:2]
    img = bpy.data.images.new(name, w, h, alpha=False, float_buffer=False)
    rgba = np.concatenate([rgb[::-1], np.ones((h, w, 1))], axis=2).astype(np.float32)
    img.pixels.foreach_set(rgba.reshape(-1))
    img.pack()
    return img


def clothes_texture(size=1024, seed=1):
    """Checker x stripes x noise, baked into an image: image lookups cost Cycles far less than
    procedural noise (the texture gives the tracker its gradients)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:size, 0:size] / size
    checker = np.where((np.floor(u * 60) + np.floor(v * 60)) % 2 == 0, 1.0, 0.4)
    n = value_noise(rng, size, 8)
    stripes = 0.65 + 0.35 * np.sin(2 * np.pi * (25 * (u + 0.6 * v) + 2.0 * n))
    fine = value_noise(rng, size, 64, 2)
    g = checker * stripes * (0.7 + 0.6 * fine)
    return np.repeat(np.clip(g, 0, 1)[..., None], 3, axis=2)


def tile_texture(colours, seed, size=512):
    """2 x 2 checker tile with noise for the floor and wall (repeated by the mapping)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:size, 0:size] / size
    sel = ((np.floor(u * 2) + np.floor(v * 2)) % 2 == 0)[..., None]
    rgb = np.where(sel, np.array(colours[0]), np.array(colours[1]))
    n = value_noise(rng, size, 16, 4)[..., None]
    return np.clip(rgb * (0.55 + 0.9 * n), 0, 1)


def brick_texture(seed, size=1024, rows=16):
    """Bricks with mortar, per-brick colour and noise, baked into an image (a cluttered backdrop
    without the cost of procedural shaders in Cycles)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:size, 0:size] / size
    r = np.floor(v * rows)
    shift = (r % 2) * 0.5
    cols = rows // 2
    c = np.floor(u * cols + shift)
    tint = rng.uniform(0.35, 1.0, (rows + 1, cols + 2, 3)) * np.array([0.75, 0.42, 0.30])
    rgb = tint[r.astype(int), c.astype(int) % (cols + 2)]
    fu, fv = (u * cols + shift) % 1.0, (v * rows) % 1.0
    mortar = (fu < 0.04) | (fv < 0.08)
    rgb = np.where(mortar[..., None], np.array([0.62, 0.6, 0.55]), rgb)
    n = value_noise(rng, size, 32, 3)[..., None]
    return np.clip(rgb * (0.6 + 0.8 * n), 0, 1)


def clutter_boxes(centre, normal, floor_z, seed, count=7):
    """Boxes of random size and texture standing in front of the wall (behind the actor): edges
    and texture the tracker must not lock onto."""
    rng = np.random.default_rng(seed)
    along = np.cross([0.0, 0.0, 1.0], normal)
    imgs = [texture_image(f"box_tex{k}", tile_texture(((rng.random(3) * 0.8), (rng.random(3) * 0.6)), 10 + k, 256))
            for k in range(3)]
    for k in range(count):
        size = rng.uniform([0.3, 0.3, 0.3], [1.0, 0.8, 1.6])
        off = rng.uniform(-4.0, 4.0)
        depth = rng.uniform(0.3, 1.2)
        loc = np.asarray(centre, float) + along * off + np.asarray(normal, float) * depth
        loc[2] = floor_z + size[2] / 2
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=tuple(loc),
                                        rotation=(0, 0, float(rng.uniform(0, np.pi))))
        box = bpy.context.active_object
        box.name = f"box{k}"
        box.scale = tuple(size)
        mat = bpy.data.materials.new(f"box{k}_mat")
        mat.use_nodes = True
        nt = mat.node_tree
        bsdf = diffuse_shader(nt)
        coord = nt.nodes.new("ShaderNodeTexCoord")
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = imgs[k % len(imgs)]
        tex.projection = "BOX"
        nt.links.new(coord.outputs["Object"], tex.inputs["Vector"])
        nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
        box.data.materials.append(mat)


def diffuse_shader(nt):
    """A plain diffuse BSDF wired to the output (cheaper than Principled; matte cloth)."""
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(bsdf.outputs["BSDF"], nt.nodes["Material Output"].inputs["Surface"])
    return bsdf


def body_material(obj, w, names):
    mesh = obj.data
    col = w @ np.array([part_colour(n) for n in names])
    attr = mesh.color_attributes.new("part", "FLOAT_COLOR", "POINT")
    rgba = np.concatenate([col, np.ones((len(col), 1))], axis=1)
    attr.data.foreach_set("color", rgba.reshape(-1))
    mat = bpy.data.materials.new("reenact_clothes")
    mat.use_nodes = True
    nt = mat.node_tree
    bsdf = diffuse_shader(nt)
    at = nt.nodes.new("ShaderNodeAttribute")
    at.attribute_name = "part"
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = texture_image("clothes", clothes_texture())
    tex.interpolation = "Linear"
    uv = nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(uv.outputs["UV"], tex.inputs["Vector"])
    mix = nt.nodes.new("ShaderNodeMixRGB")
    mix.blend_type = "MULTIPLY"
    mix.inputs["Fac"].default_value = 1.0
    nt.links.new(at.outputs["Color"], mix.inputs["Color1"])
    nt.links.new(tex.outputs["Color"], mix.inputs["Color2"])
    nt.links.new(mix.outputs["Color"], bsdf.inputs["Color"])
    mesh.materials.clear()
    mesh.materials.append(mat)
    for p in mesh.polygons:
        p.material_index = 0


def textured_plane(name, size, location, rotation, repeats, colours, seed, image=None):
    bpy.ops.mesh.primitive_plane_add(size=size, location=location, rotation=rotation)
    plane = bpy.context.active_object
    plane.name = name
    mat = bpy.data.materials.new(name + "_mat")
    mat.use_nodes = True
    nt = mat.node_tree
    bsdf = diffuse_shader(nt)
    coord = nt.nodes.new("ShaderNodeTexCoord")
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (repeats, repeats, 1.0)
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = image or texture_image(name + "_tile", tile_texture(colours, seed))
    tex.extension = "REPEAT"
    nt.links.new(coord.outputs["UV"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    nt.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
    plane.data.materials.append(mat)
    return plane


def check_camera(scene, cam, cam_from_world, f_px, W, H, points):
    """Blender's own projection of the truth joints must agree with the OpenCV camera the ground
    truth uses (pixel centres at integers), or every 2D figure would be off."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector
    scene.render.resolution_x, scene.render.resolution_y = W, H
    pc = points @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    ours = np.stack([f_px * pc[:, 0] / pc[:, 2] + W / 2.0 - 0.5,
                     f_px * pc[:, 1] / pc[:, 2] + H / 2.0 - 0.5], axis=1)
    bl = np.array([tuple(world_to_camera_view(scene, cam, Vector(p)))[:2] for p in points])
    theirs = np.stack([bl[:, 0] * W - 0.5, (1.0 - bl[:, 1]) * H - 0.5], axis=1)
    err = float(np.abs(ours - theirs).max())
    if err > 0.05:
        raise SystemExit(f"reenact: film: camera conversion disagrees with Blender by {err:.2f} px")
    say(f"camera agrees with Blender's projection within {err:.4f} px")


def build_armature(names, parents, rest_rot, rest_origin, lengths):
    arm_data = bpy.data.armatures.new("reenact_actor")
    arm = bpy.data.objects.new("reenact_actor", arm_data)
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    bones = []
    for k, n in enumerate(names):
        eb = arm_data.edit_bones.new(n)
        eb.head = (0, 0, 0)
        eb.tail = (0, float(lengths[k]), 0)
        M = np.eye(4)
        M[:3, :3] = rest_rot[k]
        M[:3, 3] = rest_origin[k]
        eb.matrix = Matrix(M.tolist())
        eb.use_deform = True
        if parents[k] >= 0:
            eb.parent = bones[parents[k]]
            eb.use_connect = False
        bones.append(eb)
    bpy.ops.object.mode_set(mode="OBJECT")
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
    return arm


def main():
    scene_path, out_dir = args()
    t0 = time.time()
    S = np.load(scene_path, allow_pickle=False)
    names = [str(n) for n in S["segment_names"]]
    parents = S["parents"].astype(int)
    rest_rot = S["rest_rot"]                # (K, 3, 3) world_from_segment rest
    rest_origin = S["rest_origin"]          # (K, 3)
    rest_tip = S["rest_tip"]
    mesh_origin = S["mesh_origin"]          # the mesh's own joints for the same bones
    mesh_tip = S["mesh_tip"]
    across = float(S["across_scale"])
    quats = S["rotations"]                  # (F, K, 4) wxyz relative to rest
    root = S["root_translation"]            # (F, 3)
    truth = S["truth_joints"]               # (F, K, 3) segment origins expected
    W, H = (int(x) for x in S["resolution"])
    samples = int(S["samples"])
    cam_from_world = S["cam_from_world"]
    f_px = float(S["f_px"])
    floor_z = float(S["floor_z"])
    wall = S["wall"]                         # centre (3,), normal (3,)
    frame_numbers = S["frame_numbers"].astype(int)
    backdrop = str(S["backdrop"]) if "backdrop" in S else "plain"
    shutter = float(S["motion_blur"]) if "motion_blur" in S else 0.0  # in frames; 0 = off
    os.makedirs(out_dir, exist_ok=True)

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    body, eyes = load_mesh(os.path.join(os.path.dirname(os.path.abspath(out_dir)), "mesh"))

    # skin + fit the mesh to the rest skeleton
    v = vertices(body)
    w = skin_weights(v, mesh_origin, mesh_tip, parents)
    set_vertices(body, fit_mesh(v, w, mesh_origin, mesh_tip, rest_origin, rest_tip, across))
    body_material(body, w, names)
    arm = build_armature(names, parents, rest_rot, rest_origin, np.linalg.norm(rest_tip - rest_origin, axis=1))
    for k, n in enumerate(names):
        vg = body.vertex_groups.new(name=n)
        idx = np.nonzero(w[:, k] > 0)[0]
        for i in idx:
            vg.add([int(i)], float(w[i, k]), "REPLACE")
    mod = body.modifiers.new("armature", "ARMATURE")
    mod.object = arm
    body.parent = arm
    if eyes is not None:
        head = names.index("head")
        ve = vertices(eyes)
        we = np.zeros((len(ve), len(names)))
        we[:, head] = 1.0
        set_vertices(eyes, fit_mesh(ve, we, mesh_origin, mesh_tip, rest_origin, rest_tip, across))
        eyes.vertex_groups.new(name="head").add(list(range(len(ve))), 1.0, "REPLACE")
        eyes.modifiers.new("armature", "ARMATURE").object = arm
        eyes.parent = arm
    for p in body.data.polygons:
        p.use_smooth = True

    # floor, wall, lights, world
    textured_plane("floor", 60.0, (0, 0, floor_z), (0, 0, 0), 30.0, ((0.45, 0.4, 0.33), (0.18, 0.16, 0.14)), 2)
    centre, normal = wall[0], wall[1]
    yaw = float(np.arctan2(normal[1], normal[0]))
    if backdrop == "cluttered":
        textured_plane("wall", 40.0, tuple(centre), (np.pi / 2, 0, yaw - np.pi / 2), 20.0,
                       None, 3, image=texture_image("bricks", brick_texture(3)))
        clutter_boxes(centre, normal, floor_z, 4)
    else:
        textured_plane("wall", 40.0, tuple(centre), (np.pi / 2, 0, yaw - np.pi / 2), 24.0,
                       ((0.22, 0.3, 0.38), (0.55, 0.52, 0.45)), 3)
    sun = bpy.data.lights.new("sun", "SUN")
    sun.energy = 2.2
    sun.angle = 0.05
    so = bpy.data.objects.new("sun", sun)
    so.rotation_euler = (0.7, 0.2, 0.6)
    scene.collection.objects.link(so)
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.6, 0.65, 0.7, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.35
    scene.world = world

    # camera: OpenCV cam_from_world -> Blender camera (looks along -Z, Y up)
    cam_data = bpy.data.cameras.new("camera")
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.sensor_width = 36.0
    cam_data.lens = f_px * 36.0 / W
    cam_data.clip_end = 200.0
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    cam_from_world = cam_from_world.reshape(-1, 4, 4)  # one per frame (a tracking shot) or one

    def place_camera(i):
        T = cam_from_world[min(i, len(cam_from_world) - 1)]
        world_from_cam = np.linalg.inv(T) @ np.diag([1.0, -1.0, -1.0, 1.0])
        cam.matrix_world = Matrix(world_from_cam.tolist())

    place_camera(0)
    scene.camera = cam
    bpy.context.view_layer.update()
    check_camera(scene, cam, cam_from_world[0], f_px, W, H, truth[0].reshape(-1, 3))

    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    r.use_persistent_data = True
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    # direct light only (sun + sky): a few samples give a clean enough image, fast
    bounces = int(os.environ.get("REENACT_FILM_BOUNCES", "0"))
    scene.cycles.max_bounces = bounces
    scene.cycles.diffuse_bounces = bounces
    scene.cycles.glossy_bounces = bounces
    scene.cycles.transmission_bounces = 0
    scene.cycles.transparent_max_bounces = 0
    scene.cycles.seed = 0
    scene.cycles.use_adaptive_sampling = False
    scene.view_layers[0].cycles.use_denoising = False
    r.threads_mode = "AUTO"
    if shutter > 0:
        # Cycles blurs what moves between sub-frames: the pose and camera are keyframed
        # (linear), and each frame is rendered at its own scene frame
        r.use_motion_blur = True
        r.motion_blur_shutter = shutter
        scene.cycles.motion_blur_position = "CENTER"
    say(f"scene built in {time.time() - t0:.1f} s ({len(names)} bones, {len(v)} vertices)")

    pelvis = names.index("pelvis")
    R0 = rest_rot[pelvis]
    done = 0
    worst = 0.0
    def pose_frame(i):
        for k, pb in enumerate(arm.pose.bones):
            pb.rotation_quaternion = tuple(quats[i, k])
        arm.pose.bones[pelvis].location = tuple(R0.T @ (root[i] - rest_origin[pelvis]))
        place_camera(i)

    if shutter > 0:
        for i in range(len(frame_numbers)):
            pose_frame(i)
            for pb in arm.pose.bones:
                pb.keyframe_insert("rotation_quaternion", frame=i + 1)
            arm.pose.bones[pelvis].keyframe_insert("location", frame=i + 1)
            cam.keyframe_insert("location", frame=i + 1)
            cam.keyframe_insert("rotation_euler", frame=i + 1)
        from reenact.blender import actions  # the one Action adapter (slotted actions on 4.4+)

        for ob in (arm, cam):
            for fc in actions.curves(ob.animation_data.action, ob):
                for kp in fc.keyframe_points:
                    kp.interpolation = "LINEAR"
        say(f"keyframed {len(frame_numbers)} frames for motion blur (shutter {shutter:g} frame)")
    for i, fno in enumerate(frame_numbers):
        path = os.path.join(out_dir, f"{fno:04d}.png")
        if shutter > 0:
            scene.frame_set(i + 1)
        else:
            pose_frame(i)
        bpy.context.view_layer.update()
        heads = np.array([arm.pose.bones[n].head for n in names])
        worst = max(worst, float(np.abs(heads - truth[i]).max()))
        if worst > 1e-4:
            raise SystemExit(f"reenact: film: frame {fno}: armature joints {worst * 1000:.2f} mm off the "
                             "ground truth (bone frames disagree)")
        if os.path.exists(path):
            continue
        r.filepath = path + ".tmp.png"
        bpy.ops.render.render(write_still=True)
        os.replace(path + ".tmp.png", path)
        done += 1
        if done == 1 or done % 10 == 0:
            say(f"rendered frame {fno} ({done} new, {time.time() - t0:.0f} s)")
    say(f"done: {done} frames rendered, {len(frame_numbers) - done} cached, armature within "
        f"{worst * 1000:.3f} mm of truth, {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
