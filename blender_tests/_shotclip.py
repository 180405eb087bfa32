"""A test shot with a known motion: the robot model walks (legs and arms swinging, root moving,
turned 60 deg toward the camera), its solids textured with noise and rendered by Cycles into an
MP4 the workflow tests then track. Cached in out/tests/ by a version key, so a re-run only
re-renders when the motion or the look changes."""
import json
import math
import os

import bpy

import _harness
from reenact.blender import compat

VERSION = 5
FRAMES = 24
SIZE = (640, 480)
LENS_MM, SENSOR_MM = 35.0, 36.0
CAMERA_LOCATION = (0.3, -4.5, 1.0)
CAMERA_ROTATION = (math.radians(88.0), 0.0, math.radians(3.0))
OUT = os.path.join(_harness.OUT, "workflow")


def _axis_x(angle):
    return [math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]


def _about_up(angle):
    # the pelvis segment's +Y is the world's up at rest, so a heading turn is about its Y
    return [math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0]


def truth_pose(frame, root_height):
    """The known motion at a scene frame (1-based), as a model pose dict."""
    t = (frame - 1) / FRAMES
    s = math.sin(2 * math.pi * t)
    heading = math.radians(60.0)
    step = 0.03 * (frame - 1)
    rots = {
        "pelvis": _about_up(heading),
        "thigh.L": _axis_x(0.35 * s), "thigh.R": _axis_x(-0.35 * s),
        "shin.L": _axis_x(0.25 * (1 - math.cos(2 * math.pi * t))),
        "shin.R": _axis_x(0.25 * (1 + math.cos(2 * math.pi * t))),
        "upper_arm.L": _axis_x(-0.3 * s), "upper_arm.R": _axis_x(0.3 * s),
        "forearm.L": _axis_x(0.4), "forearm.R": _axis_x(0.4),
    }
    root = [-0.3 + step * math.sin(heading), -0.5 * step, root_height + 0.01 * math.cos(4 * math.pi * t)]
    return {"root_translation": root, "rotations": rots}


def _emission_noise_material():
    mat = bpy.data.materials.new("Test Noise Emission")
    mat.use_nodes = True
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    em = nt.nodes.new("ShaderNodeEmission")
    noise = nt.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 24.0
    noise.inputs["Detail"].default_value = 2.0
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].position = 0.35
    ramp.color_ramp.elements[1].position = 0.65
    ramp.color_ramp.elements[0].color = (0.02, 0.02, 0.02, 1)
    ramp.color_ramp.elements[1].color = (1.0, 1.0, 1.0, 1)
    nt.links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], em.inputs["Color"])
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])
    return mat


def place_camera(scene):
    cam = scene.camera
    if cam is None:
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(cam)
        scene.camera = cam
    cam.constraints.clear()
    cam.location = CAMERA_LOCATION
    cam.rotation_mode = 'XYZ'
    cam.rotation_euler = CAMERA_ROTATION
    cam.data.lens = LENS_MM
    cam.data.sensor_fit = 'HORIZONTAL'
    cam.data.sensor_width = SENSOR_MM
    return cam


def make_clip(robot):
    """Render (or reuse) the clip of `robot` doing the known motion. Returns (path, truth poses
    {frame: pose})."""
    from reenact.blender import armature

    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, "walk.mp4")
    meta_path = os.path.join(OUT, "walk.json")
    root_height = armature.read_pose(robot)["root_translation"][2]
    truth = {f: truth_pose(f, root_height) for f in range(1, FRAMES + 1)}
    if os.path.exists(path) and os.path.exists(meta_path):
        with open(meta_path) as f:
            meta = json.load(f)
        if meta.get("version") == VERSION and abs(meta.get("root_height", 0) - root_height) < 1e-9:
            return path, truth
    scene = bpy.context.scene
    place_camera(scene)
    solids = bpy.data.objects[robot.name + armature.SOLIDS_SUFFIX]
    saved_materials = list(solids.data.materials)
    solids.data.materials.clear()
    solids.data.materials.append(_emission_noise_material())
    hidden = []
    for o in scene.objects:
        if o.type in ('MESH', 'LIGHT') and o != solids and not o.hide_render:
            o.hide_render = True
            hidden.append(o)
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.18, 0.18, 0.18, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    for f, pose in truth.items():
        armature.apply_pose(robot, pose)
        armature.key_pose(robot, f)
    r = scene.render
    scene.view_settings.view_transform = 'Standard'
    scene.render.engine = 'CYCLES'
    scene.cycles.samples = 8
    scene.cycles.use_denoising = False
    scene.cycles.device = 'CPU'
    scene.view_layers[0].cycles.use_denoising = False
    scene.render.threads_mode = 'FIXED'
    scene.render.threads = 2
    r.resolution_x, r.resolution_y, r.resolution_percentage = SIZE[0], SIZE[1], 100
    r.fps, r.fps_base = 24, 1.0
    scene.frame_start, scene.frame_end = 1, FRAMES
    compat.set_video_output(r, 'MPEG4', 'H264')
    r.ffmpeg.constant_rate_factor = 'LOSSLESS'
    r.ffmpeg.ffmpeg_preset = 'GOOD'
    r.filepath = os.path.join(OUT, "walk_")
    bpy.ops.render.render(animation=True)
    rendered = [os.path.join(OUT, n) for n in os.listdir(OUT) if n.startswith("walk_") and n.endswith(".mp4")]
    if not rendered:
        raise RuntimeError("the test clip did not render")
    os.replace(max(rendered, key=os.path.getmtime), path)
    with open(meta_path, "w") as f:
        json.dump({"version": VERSION, "root_height": root_height}, f)
    # leave the scene as an artist would find it: no test animation, the original look
    robot.animation_data_clear()
    solids.data.materials.clear()
    for m in saved_materials:
        solids.data.materials.append(m)
    for o in hidden:
        o.hide_render = False
    return path, truth
