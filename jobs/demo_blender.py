# Runs inside `blender -b` for `./reenact demo` (after the tracking, which runs outside):
#   blender -b --factory-startup --addons reenact --python demo_blender.py -- JOB.json RESULT.json
# JOB.json (written by cmd_demo.py): the actions per character (per-frame poses on the standard
# human of the character's height), the libraries to write, the scene file, the modifications
# (potential field chase ranges, foot contact), the looks, the render settings and the .blend to
# save. Progress lines start with "reenact:"; the outcome (or a one-line error) -> RESULT.json.
import json
import math
import os
import sys
import time

import bpy
import numpy as np

from jobs import blender_scene
from reenact.blender import actions, compat
from reenact.blender import library
from reenact.blender import armature
from reenact.core import trackjob
from demo import body as demo_body
from reenact.ops import modify as ops_modify
from reenact.core.motion import Motion
from reenact.core import quat
from mathutils import Vector
from reenact.blender import compose, interference


def _say(msg):
    print(f"reenact: demo: {msg}", flush=True)


def build_libraries(context, job):
    """One action library per character: the tracked and keyframed actions retargeted to its
    body, saved through reenact.library (fresh file each run: the inputs decide its content)."""

    for name, ch in job["characters"].items():
        path = ch["library"]
        os.makedirs(os.path.dirname(path), exist_ok=True)
        for p in (path, path + "1"):
            if os.path.exists(p):
                os.remove(p)
        rig = armature.create_robot_armature(context, trackjob.standard_model(ch["height"]), f"{name}_library_rig")
        for act_name, a in ch["actions"].items():
            samples = {i + 1: {"pose": pose, "residual": r}
                       for i, (pose, r) in enumerate(zip(a["poses"], a["residuals"]))}
            action = armature.action_from_samples(rig, samples, act_name)
            if a.get("inplace"):
                action["reenact_inplace"] = True
            stored = library.save_action(action, path, metadata=a["metadata"], tags=tuple(a["tags"]),
                                         name=act_name, description=a.get("description", ""))
            _say(f"{name}: action '{stored}' ({len(a['poses'])} frames, {a['metadata'].get('source', '')}) "
                 f"-> {os.path.relpath(path)}")
        for child in list(rig.children):
            bpy.data.objects.remove(child, do_unlink=True)
        bpy.data.objects.remove(rig, do_unlink=True)
        for act in list(bpy.data.actions):
            bpy.data.actions.remove(act)


def _material(name, color, roughness=0.6, metallic=0.0, noise=0.0):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    if noise > 0:  # a mottled skin / cloth so the body reads as a surface
        tex = nodes.new("ShaderNodeTexNoise")
        tex.inputs["Scale"].default_value = 9.0
        ramp = nodes.new("ShaderNodeValToRGB")
        ramp.color_ramp.elements[0].color = (*[c * (1 - noise) for c in color], 1)
        ramp.color_ramp.elements[1].color = (*[min(1.0, c * (1 + noise)) for c in color], 1)
        links.new(tex.outputs["Fac"], ramp.inputs["Fac"])
        links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    mat.diffuse_color = (*color, 1.0)
    return mat


def apply_look(obj, look):
    """The character's solids made bulkier/slimmer (kept as the collision solids, so the
    interference check uses them) in its own material (the rendered body unless `dress` gives it
    a human one)."""

    desc = armature.model_description(obj)
    bulk = float(look.get("bulk", 1.0))
    for s in desc["segments"]:
        so = s["solid"]
        k = bulk * float(look.get("segments", {}).get(s["name"], 1.0))
        so["radii_base"] = [r * k for r in so["radii_base"]]
        so["radii_tip"] = [r * k for r in so["radii_tip"]]
    armature._store_desc(obj, desc)
    armature._set_solid_props(obj, desc)
    bpy.context.view_layer.update()  # the armature's placement, before the mesh copies it
    mesh = armature.build_solids_mesh(obj, desc)
    mesh.matrix_world = obj.matrix_world.copy()  # deformed in the armature's space
    mat = _material(f"{obj.name} body", look["color"], look.get("roughness", 0.6),
                    look.get("metallic", 0.0), look.get("noise", 0.15))
    mesh.data.materials.clear()
    mesh.data.materials.append(mat)
    mesh.show_transparent = False
    for poly in mesh.data.polygons:
        poly.use_smooth = True
    return mesh


def dress(obj, look):
    """With `body = "human"` in the look: the MakeHuman mesh fitted and skinned to the rig
    (demo/body.py) renders, the solids are hidden in render (wire in the viewport). Done
    after the motion work: every frame change would deform the mesh too (80x slower)."""
    if look.get("body", "solids") != "human":
        return None

    body = demo_body.build(obj, look)
    solids = bpy.data.objects.get(obj.name + armature.SOLIDS_SUFFIX)
    if solids is not None:
        solids.hide_render = True
        solids.display_type = 'WIRE'
    return body


def set_stage(scene, stage):
    """A light sky and a concrete-like floor: the film's set, so the actors read against it."""
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    if bg is not None:
        bg.inputs["Color"].default_value = (*stage.get("sky", (0.62, 0.7, 0.8)), 1.0)
        bg.inputs["Strength"].default_value = float(stage.get("sky_strength", 0.8))
    floor = next((o for o in scene.objects if o.get("reenact_floor")), None)
    if floor is not None:
        mat = _material("demo floor", stage.get("floor", (0.42, 0.42, 0.4)), 0.9, 0.0, 0.25)
        floor.data.materials.clear()
        floor.data.materials.append(mat)


def bake_timeline(context, obj, frames):
    """The character's NLA (its schedule) evaluated per frame into one action, made active with
    the schedule tracks muted: motion modification works on a whole timeline."""

    scene = context.scene
    skel = ops_modify.skeleton_from_armature(obj)
    rot = np.zeros((len(frames), len(skel), 4))
    loc = np.zeros((len(frames), 3))
    root = obj.pose.bones[skel.names[0]]
    for i, f in enumerate(frames):
        scene.frame_set(int(f))
        for k, name in enumerate(skel.names):
            rot[i, k] = obj.pose.bones[name].rotation_quaternion
        loc[i] = root.location
    ml = np.array(obj.data.bones[skel.names[0]].matrix_local)
    motion = Motion(skel, ml[:3, 3] + loc @ ml[:3, :3].T, rot,
                    fps=scene.render.fps / scene.render.fps_base, frame_start=int(frames[0]))
    source = actions.new_action(f"{obj.name}.timeline")
    for tr in obj.animation_data.nla_tracks:
        tr.mute = True
    action = ops_modify.write_action(obj, source, motion, "baked")
    return action


def keep_ranges(obj, source, fixed, ranges, blend=4):
    """`fixed` with the frames in `ranges` taken back from `source` (a keyframed stretch the
    animator placed by hand, e.g. the fall), faded over `blend` frames at both ends."""

    a = ops_modify.motion_from_action(obj, source)
    b = ops_modify.motion_from_action(obj, fixed)
    frames = b.frame_start + np.arange(b.n_frames)
    w = np.zeros(len(frames))
    for lo, hi in ranges:
        inside = np.clip(np.minimum(frames - (lo - blend), (hi + blend) - frames) / max(1, blend), 0.0, 1.0)
        w = np.maximum(w, inside)
    w = w * w * (3 - 2 * w)
    ia = np.clip(frames - a.frame_start, 0, a.n_frames - 1)
    rot = quat.slerp(b.rotations, a.rotations[ia], np.broadcast_to(w[:, None], b.rotations.shape[:2]))
    root = (1 - w[:, None]) * b.root_translation + w[:, None] * a.root_translation[ia]
    out = b.copy(rotations=rot, root_translation=root)
    keep = fixed.get("reenact_foot_slide_cm")
    new = ops_modify.write_action(obj, fixed, out, "kept")
    if keep is not None:
        new["reenact_foot_slide_cm"] = list(keep)
    return new


def run_operator(context, obj, op, **kw):
    view_layer = context.view_layer
    for o in compat.view_layer_objects(view_layer):
        o.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)
    result = op(**kw)
    if 'FINISHED' not in result:
        raise RuntimeError(f"{op.idname_py()} on '{obj.name}' did not finish ({result})")
    return obj.animation_data.action


def root_path(context, obj, frames):
    scene = context.scene
    out = []
    for f in frames:
        scene.frame_set(int(f))
        root = obj.pose.bones[0]
        p = obj.matrix_world @ root.head
        out.append((p.x, p.y, p.z))
    return np.array(out)


def sole_heights(context, obj, frames):
    """Per frame, the height of the character's lowest sole point over its floor: points on the
    line under each foot bone at rest (heel under the ankle to the toe, on the floor, where the
    body mesh is fitted to stand), carried by the posed foot. Bones only: cheap."""

    scene = context.scene
    soles = {}
    for b in ("foot.L", "foot.R"):
        bone = obj.data.bones[b]
        heel, toe = bone.head_local.copy(), bone.tail_local.copy()
        heel.z = toe.z = 0.0  # armature space: the floor the character stands on at rest
        to_bone = bone.matrix_local.inverted()
        soles[b] = [to_bone @ heel.lerp(toe, u) for u in np.linspace(0.0, 1.0, 6)]
    out = []
    for f in frames:
        scene.frame_set(int(f))
        base = float(obj.get("reenact_floor_z", obj.matrix_world.translation.z))  # the placement, not a shift
        out.append(min((obj.matrix_world @ (obj.pose.bones[b].matrix @ Vector(p))).z
                       for b, pts in soles.items() for p in pts) - base)
    return np.array(out)


def mesh_sole_heights(context, obj, body, frames):
    """Per frame, the lowest point of the rendered body mesh over the character's floor."""
    scene = context.scene
    base = float(obj.get("reenact_floor_z", obj.location.z))
    out = []
    for f in frames:
        scene.frame_set(int(f))
        ev = body.evaluated_get(context.evaluated_depsgraph_get())
        me = ev.to_mesh()
        co = np.empty(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
        ev.to_mesh_clear()
        M = np.asarray(body.matrix_world)
        out.append(float((co.reshape(-1, 3) @ M[2, :3] + M[2, 3]).min()) - base)
    return np.array(out)


def ground_to_floor(context, obj, frames, heights, smooth=2, max_shift=0.3):
    """Lift or lower the character per frame so its lowest sole touches the floor: in every beat
    of this story (walk, stand, hit, fall on the behind with the feet down, chase) one foot is
    on the ground. The tracked and retargeted walks put the soles a few cm off the floor (the
    robot rig's ankles are what the foot fix places). `heights(frames)` measures the lowest
    sole per frame (rig: sole_heights; dressed body: mesh_sole_heights). The shift animates the
    armature object's z on top of its placement and any earlier shift, smoothed over +-`smooth`
    samples, at most `max_shift` m; between sampled frames it is linear. Returns (before, after)."""
    frames = [int(f) for f in frames]
    act = obj.animation_data.action
    if "reenact_floor_z" not in obj:
        obj["reenact_floor_z"] = float(obj.location.z)  # the placement: the floor under the character
    old = actions.find_fcurve(act, "location", 2)
    z_old = np.array([old.evaluate(f) for f in frames]) if old else np.full(len(frames), obj["reenact_floor_z"])
    h = heights(frames)
    k = np.ones(2 * smooth + 1) / (2 * smooth + 1)
    shift = np.clip(-np.convolve(np.pad(h, smooth, mode="edge"), k, mode="valid"), -max_shift, max_shift)
    if old:
        actions.remove_fcurve(act, old)
    fc = actions.new_fcurve(act, "location", 2, "Object Transforms")
    fc.keyframe_points.add(len(frames))
    fc.keyframe_points.foreach_set("co", np.column_stack([np.asarray(frames, float), z_old + shift]).ravel().tolist())
    for kp in fc.keyframe_points:
        kp.interpolation = 'LINEAR'
    fc.update()
    return h, heights(frames)


def _ground_line(name, what, before, after):
    return (f"ground {name} ({what}): lowest sole {np.median(before) * 100:+.1f} cm median "
            f"({before.min() * 100:+.1f}..{before.max() * 100:+.1f}) -> {np.median(after) * 100:+.1f} cm "
            f"({after.min() * 100:+.1f}..{after.max() * 100:+.1f})")


def main():
    argv = sys.argv[sys.argv.index("--") + 1:]
    job_path = argv[0]
    with open(job_path) as f:
        job = json.load(f)
    return run_job(job, job_path)


def run_job(job, job_path="<job>"):
    """Libraries, compose, looks, bake, modifications, measures, interference, render settings,
    save: the whole Blender side of the demo for one job dict. Returns the report dict."""
    t = {}
    t0 = time.monotonic()
    context = bpy.context

    compose.clear_scene(context.scene)
    build_libraries(context, job)
    t["library"] = time.monotonic() - t0
    t0 = time.monotonic()
    summary = compose.compose_file(job["scene"], check=False)
    scene = context.scene
    chars = {name: bpy.data.objects[name] for name in job["characters"]}
    looks = {name: job["characters"][name]["look"] for name in chars}  # from looks.toml
    for name, obj in chars.items():
        apply_look(obj, looks[name])
    set_stage(scene, job.get("stage", {}))
    t["compose"] = time.monotonic() - t0
    t0 = time.monotonic()
    frames = list(range(scene.frame_start, scene.frame_end + 1))
    # bake every character first: the field sees the others where their schedules put them
    for name, obj in chars.items():
        bake_timeline(context, obj, frames)
    report = {"modifications": []}
    for m in job.get("modify", []):
        obj = chars[m["character"]]
        before = root_path(context, obj, frames)
        if m["op"] == "chase":
            run_operator(context, obj, bpy.ops.reenact.potential_field, mode='CHASE', target=m["target"],
                         frame_start=m["frames"][0], frame_end=m["frames"][1], strength=m.get("k", 1.0),
                         radius=m.get("radius", 0.35))
        elif m["op"] == "avoid":
            run_operator(context, obj, bpy.ops.reenact.potential_field, mode='AVOID',
                         frame_start=m["frames"][0], frame_end=m["frames"][1], strength=m.get("k", 1.0),
                         radius=m.get("radius", 0.35))
        elif m["op"] == "feet":
            # contacts detected from foot height and speed; with "floor" the soles are moved
            # onto that floor (world height), else the feet stay on the tracked floor
            source = obj.animation_data.action
            run_operator(context, obj, bpy.ops.reenact.fix_foot_contact, use_floor="floor" in m,
                         floor_height=float(m.get("floor", 0.0)), use_scene_constraints=False)
            if m.get("keep"):  # frame ranges kept as they were (a keyframed fall), blended in
                keep_ranges(obj, source, obj.animation_data.action, m["keep"], m.get("blend", 4))
        else:
            raise ValueError(f"{job_path}: modify: unknown op '{m['op']}'")
        after = root_path(context, obj, frames)
        moved = float(np.max(np.linalg.norm((after - before)[:, :2], axis=1)))
        act = obj.animation_data.action
        line = f"{m['op']} {m['character']} frames {m.get('frames', [frames[0], frames[-1]])}: " \
               f"action '{act.name}', root moved up to {moved:.2f} m"
        if act.get("reenact_foot_slide_cm"):
            s = list(act["reenact_foot_slide_cm"])
            line += f", foot slide max {s[0]:.1f} cm -> {s[1]:.2f} cm"
        report["modifications"].append(line)
        _say(line)
    # soles on the floor in every frame, measured on the rig (the bodies are not dressed yet:
    # the interference check below sees the grounded motion); refined on the meshes later
    for name, obj in chars.items():
        line = _ground_line(name, "rig", *ground_to_floor(context, obj, frames,
                                                           lambda fs, o=obj: sole_heights(context, o, fs)))
        report["modifications"].append(line)
        _say(line)
    # where the actors are relative to each other: the story's beats, measured
    names = list(chars)
    if len(names) == 2:
        pa, pb = root_path(context, chars[names[0]], frames), root_path(context, chars[names[1]], frames)
        d = np.linalg.norm((pa - pb)[:, :2], axis=1)
        report["distance"] = {"min": float(d.min()), "min_frame": int(frames[int(np.argmin(d))]),
                              "per_second": [round(float(x), 2) for x in d[::24]]}
        feet = {}
        for name, obj in chars.items():
            zs = []
            for f in frames[::6]:
                scene.frame_set(f)
                zs.append(min((obj.matrix_world @ obj.pose.bones[b].tail).z for b in ("foot.L", "foot.R")))
            feet[name] = [round(float(min(zs)), 3), round(float(np.median(zs)), 3)]
        report["lowest_toe_min_median"] = feet
        _say(f"distance {names[0]}-{names[1]}: min {d.min():.2f} m at frame {report['distance']['min_frame']}; "
             f"per second {report['distance']['per_second']}")
    t["modify"] = time.monotonic() - t0
    t0 = time.monotonic()
    # props: the set's meshes (not the floor, not a character's solids: those are bodies)
    bodies = set(chars.values())
    props = [o for o in scene.objects if o.type == 'MESH' and not o.get("reenact_floor")
             and not any(m.type == 'ARMATURE' and m.object in bodies for m in o.modifiers)]
    found = interference.check(scene, characters=list(bodies), props=props,
                               step=job.get("interference_step", 2))
    report["interference"] = [r.describe() for r in found]
    scene["reenact_interference"] = report["interference"]
    for line in report["interference"] or ["none"]:
        _say(f"interference: {line}")
    t["interference"] = time.monotonic() - t0
    t0 = time.monotonic()

    for name, obj in chars.items():
        body = dress(obj, looks[name])
        if body is not None:
            _say(f"{name}: human body (MakeHuman mesh fitted and skinned to the rig; solids hidden in render)")
        else:
            body = bpy.data.objects.get(obj.name + armature.SOLIDS_SUFFIX)
        if body is not None:
            # the rendered surface itself on the floor: the rig's sole line misses the mesh's
            # toes and heels by a few cm (sampled every 2nd frame: ~20 ms a mesh evaluation)
            line = _ground_line(name, "mesh", *ground_to_floor(context, obj, frames[::2],
                                                                lambda fs, o=obj, b=body: mesh_sole_heights(context, o, b, fs)))
            report["modifications"].append(line)
            _say(line)
    t["bodies"] = time.monotonic() - t0
    r = job["render"]
    compose.apply_render_settings(scene, resolution=r["resolution"], samples=r["samples"], output=r["out"])
    if r.get("frame_step", 1) > 1:  # the quick version: the same story in fewer frames
        scene.render.frame_map_old = int(r["frame_step"])
        scene.render.frame_map_new = 1
        scene.frame_start = 1
        scene.frame_end = int(math.ceil(frames[-1] / r["frame_step"]))
        scene.render.fps = max(1, int(round(scene.render.fps / r["frame_step"])))
    scene.cycles.max_bounces = 4
    scene.render.film_transparent = False
    blender_scene.save_atomic(job["blend"])
    report["timings"] = t
    report["frames"] = [scene.frame_start, scene.frame_end]
    report["fps"] = scene.render.fps
    report["compose"] = summary
    return report


if __name__ == "__main__":
    blender_scene.run_and_report(main, sys.argv[sys.argv.index("--") + 2])
