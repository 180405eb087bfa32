"""Build a shot from a scene file (core/scene_file.py): floor, lights, camera, props, characters
with their schedules as NLA strips, and render settings that `blender -b SCENE.blend -a` uses as
they are (Cycles on the CPU, PNG frames, denoising off where the build lacks it).

`compose(spec)` works in the open file (it empties the scene first); `./reenact compose` runs it
in `blender -b` and saves the result atomically.
"""
import math
import os

import bpy
from mathutils import Euler, Vector

from ..core import scene_file as sf
from . import nla as schedule_nla
from ..core import schedule as sch
from . import library
from ..blender import armature
from ..core import trackjob
from . import interference


def _log(msg):
    print(f"reenact: {msg}", flush=True)


def clear_scene(scene):
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj, do_unlink=True)
    for coll in (bpy.data.meshes, bpy.data.cameras, bpy.data.lights, bpy.data.armatures):
        for block in list(coll):
            if block.users == 0:
                coll.remove(block)


def denoiser_available():
    """Debian's Blender is built without OpenImageDenoise (render fails with denoising on)."""
    try:
        import _cycles  # Blender's own C module, inside Blender only

        return bool(getattr(_cycles, "with_openimagedenoise", False))
    except ImportError:
        return False


def apply_render_settings(scene, resolution=None, samples=None, output=None, frames=None, fps=None):
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    if samples:
        scene.cycles.samples = int(samples)
        scene.cycles.preview_samples = min(int(samples), 16)
    denoise = denoiser_available()
    scene.cycles.use_denoising = denoise
    scene.cycles.use_preview_denoising = False
    for vl in scene.view_layers:
        vl.cycles.denoising_store_passes = False
        if hasattr(vl, "cycles") and hasattr(vl.cycles, "use_denoising"):
            vl.cycles.use_denoising = denoise
    if resolution:
        scene.render.resolution_x, scene.render.resolution_y = int(resolution[0]), int(resolution[1])
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = 'PNG'
    scene.render.image_settings.color_mode = 'RGB'
    scene.render.use_file_extension = True
    if output:
        scene.render.filepath = os.path.join(output, "frame_")
    if frames:
        scene.frame_start, scene.frame_end = int(frames[0]), int(frames[1])
    if fps:
        scene.render.fps = int(fps)
        scene.render.fps_base = 1.0


def _material(name, color):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = (*color, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.8
    mat.diffuse_color = (*color, 1.0)
    return mat


def _link(scene, obj):
    scene.collection.objects.link(obj)
    return obj


def _look(obj, position, look_at):
    obj.location = position
    direction = Vector(look_at) - Vector(position)
    if direction.length < 1e-9:
        direction = Vector((0, 1, 0))
    obj.rotation_mode = 'QUATERNION'
    obj.rotation_quaternion = direction.to_track_quat('-Z', 'Y')


def _camera(scene, cam):
    data = bpy.data.cameras.new("Camera")
    data.lens = cam.lens
    data.clip_end = 1000.0
    obj = _link(scene, bpy.data.objects.new("Camera", data))
    _look(obj, cam.position, cam.look_at)
    prev = None
    for key in sorted(cam.keys, key=lambda k: k.frame):
        _look(obj, key.position, key.look_at)
        if prev is not None and obj.rotation_quaternion.dot(prev) < 0:
            obj.rotation_quaternion.negate()
        prev = obj.rotation_quaternion.copy()
        obj.keyframe_insert("location", frame=key.frame)
        obj.keyframe_insert("rotation_quaternion", frame=key.frame)
    scene.camera = obj
    return obj


def _floor(scene, floor):
    mesh = bpy.data.meshes.new("floor")
    h = floor["size"] / 2.0
    mesh.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    mesh.materials.append(_material("floor", floor["color"]))
    obj = _link(scene, bpy.data.objects.new("floor", mesh))
    obj["reenact_floor"] = True
    return obj


def _light(scene, i, light):
    data = bpy.data.lights.new(f"light{i + 1}", light.type)
    data.energy = light.strength
    data.color = light.color
    obj = _link(scene, bpy.data.objects.new(f"light{i + 1}", data))
    obj.location = light.position
    obj.rotation_euler = Euler([math.radians(a) for a in light.rotation])
    return obj


def _selected_new(before):
    return [o for o in bpy.data.objects if o.name not in before]


def _prop(scene, prop):
    before = {o.name for o in bpy.data.objects}
    if prop.primitive:
        add = {"cube": bpy.ops.mesh.primitive_cube_add, "sphere": bpy.ops.mesh.primitive_uv_sphere_add,
               "cylinder": bpy.ops.mesh.primitive_cylinder_add, "cone": bpy.ops.mesh.primitive_cone_add,
               "plane": bpy.ops.mesh.primitive_plane_add}[prop.primitive]
        kwargs = {"size": prop.size} if prop.primitive in ("cube", "plane") else {"radius": prop.size / 2.0}
        if prop.primitive in ("cylinder", "cone"):
            kwargs["depth"] = prop.size
        add(**kwargs)
        objs = _selected_new(before)
    elif prop.mesh:
        bpy.ops.wm.obj_import(filepath=prop.mesh)
        objs = _selected_new(before)
        if not objs:
            raise ValueError(f"{prop.mesh}: the OBJ file holds no object")
    else:
        with bpy.data.libraries.load(prop.blend, link=prop.link) as (src, dst):
            if prop.object not in src.objects:
                raise ValueError(f"{prop.blend}: no object '{prop.object}' (has: "
                                 f"{', '.join(list(src.objects)[:10])})")
            dst.objects = [prop.object]
        objs = [o for o in dst.objects if o is not None]
        if prop.link:
            # Linked data cannot be moved: an empty instancing a (scene-less) collection that
            # holds the linked object carries the placement.
            coll = bpy.data.collections.new(prop.name)
            for o in objs:
                coll.objects.link(o)
            holder = _link(scene, bpy.data.objects.new(prop.name, None))
            holder.instance_type = 'COLLECTION'
            holder.instance_collection = coll
            holder.location = prop.position
            holder.rotation_euler = Euler([math.radians(a) for a in prop.rotation])
            holder.scale = prop.scale
            return [holder]
        for o in objs:
            scene.collection.objects.link(o)
    for o in objs:
        if o.library is None:
            if o.parent is None:
                o.location = Vector(prop.position) + (o.location if prop.blend else Vector())
                o.rotation_euler = Euler([math.radians(a) for a in prop.rotation])
                o.scale = Vector(prop.scale) * (o.scale.x if prop.blend else 1.0)
            if o.type == 'MESH' and prop.primitive:
                o.data.materials.clear()
                o.data.materials.append(_material(prop.name, prop.color))
    if len(objs) == 1 and objs[0].library is None:
        objs[0].name = prop.name
    return objs


def _character(context, scene, ch):
    if ch.rig == "robot":
        obj = armature.create_robot_armature(context, trackjob.standard_model(ch.height), ch.name)
        obj.reenact.height = ch.height
    else:
        path, name = ch.rig["blend"], ch.rig["object"]
        with bpy.data.libraries.load(path, link=False) as (src, dst):
            if name not in src.objects:
                raise ValueError(f"{path}: no object '{name}' for character '{ch.name}'")
            names = list(src.objects)
            dst.objects = list(names)
        # by position, not by name: a clash renames the loaded rig ("hero.001"), and a name
        # prefix could pick one of its children ("hero.body")
        obj = dst.objects[names.index(name)]
        loaded = [o for o in dst.objects if o is not None]
        if obj is None:
            raise ValueError(f"{path}: object '{name}' could not be loaded for character '{ch.name}'")
        if obj.type != 'ARMATURE':
            raise ValueError(f"{path}: object '{name}' is a {obj.type.lower()}, not an armature")
        # the rig, its children, and meshes it deforms through an Armature modifier without
        # being their parent (a common skinning setup); the rest of the file is not wanted
        keep = {obj} | set(obj.children_recursive)
        keep |= {o for o in loaded if any(m.type == 'ARMATURE' and m.object is obj for m in getattr(o, "modifiers", ()))}
        for o in loaded:
            if o in keep:
                scene.collection.objects.link(o)
            else:
                bpy.data.objects.remove(o)
        obj.name = ch.name
    obj.location = ch.position
    obj.rotation_mode = 'XYZ'
    obj.rotation_euler = (0.0, 0.0, math.radians(ch.heading))
    if ch.rig == "robot":
        # The solids mesh follows the armature through its modifier only (not parented): it is
        # rebuilt where the armature now stands (blender/armature.py, as Update Solids does).
        bpy.context.view_layer.update()
        armature.build_solids_mesh(obj)
    return obj


def compose(spec, context=None, check=True):
    """Build the scene described by `spec` (a SceneSpec) in the current file; returns a summary
    {characters: {name: strips}, interference: [str]}. Raises ValueError (ScheduleError,
    LibraryError ...) naming the file on bad input."""

    context = context or bpy.context
    scene = context.scene
    if context.object is not None and context.object.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    clear_scene(scene)
    # Schedules are read and their actions checked against the libraries before anything is
    # built, so a bad line fails before the scene changes.

    schedules = {}
    for ch in spec.characters:
        if ch.schedule:
            s = sch.parse_file(ch.schedule)
            sch.check_actions(s, library.library_names(ch.library))
            schedules[ch.name] = s
    apply_render_settings(scene, spec.resolution, spec.samples, spec.output,
                          (spec.frame_start, spec.frame_end), spec.fps)
    if spec.floor:
        _floor(scene, spec.floor)
    for i, light in enumerate(spec.lights):
        _light(scene, i, light)
    _camera(scene, spec.camera)
    for prop in spec.props:
        _prop(scene, prop)
    summary = {"characters": {}, "interference": []}
    for ch in spec.characters:
        obj = _character(context, scene, ch)
        if ch.name in schedules:
            actions = schedule_nla.resolve_actions(schedules[ch.name], ch.library)
            tracks = schedule_nla.build(obj, schedules[ch.name], actions)
            summary["characters"][ch.name] = len(tracks)
            _log(f"{ch.name}: {len(tracks)} schedule lines from {ch.schedule}")
        else:
            summary["characters"][ch.name] = 0
    scene.frame_set(spec.frame_start)
    if check and len(spec.characters) + len(spec.props) > 1:
        found = interference.check(scene)
        summary["interference"] = [r.describe() for r in found]
        scene["reenact_interference"] = summary["interference"]
        for line in summary["interference"]:
            _log(f"interference: {line}")
    scene["reenact_scene_file"] = spec.path
    return summary


def compose_file(path, context=None, check=True):
    return compose(sf.parse_file(path), context, check=check)
