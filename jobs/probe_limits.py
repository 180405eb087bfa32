"""Probe the Blender limits a schedule can run into (issue 16), on whatever Blender runs this:

    blender -b --factory-startup --python jobs/probe_limits.py -- OUT.json
    .venv/bpy-4.5/bin/python jobs/probe_limits.py OUT.json

Writes a JSON of: the RNA ranges (scene frames, NlaStrips.new start, strip frames, keyframe
frames), name lengths of IDs / NLA tracks / strips (declared and what actually sticks), the
raw error of an out-of-range strip start, and how long many strips on one track take.
"""
import json
import os
import sys
import time

import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "addon"))
from reenact.blender import compat  # noqa: E402


def _range(prop):
    out = {"type": prop.type, "hard_min": prop.hard_min, "hard_max": prop.hard_max}
    return out


def _strlen(prop):
    return getattr(prop, "length_max", None)


def _sticks(setter, getter, n):
    """Longest name (ASCII, and 2-byte UTF-8) that comes back unchanged, checked at n."""
    out = {}
    for label, ch in (("ascii", "a"), ("utf8_2byte", "é")):
        name = ch * n
        setter(name)
        got = getter()
        out[label] = {"asked_chars": n, "kept_chars": len(got), "kept_bytes": len(got.encode())}
    return out


def main(out_path):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    r = {"blender": bpy.app.version_string, "compat": compat.describe()}
    r["scene_frame_start"] = _range(bpy.types.Scene.bl_rna.properties["frame_start"])
    r["scene_frame_end"] = _range(bpy.types.Scene.bl_rna.properties["frame_end"])
    r["scene_frame_current"] = _range(bpy.types.Scene.bl_rna.properties["frame_current"])
    r["nla_strips_new_start"] = _range(bpy.types.NlaStrips.bl_rna.functions["new"].parameters["start"])
    r["nla_strip_frame_start"] = _range(bpy.types.NlaStrip.bl_rna.properties["frame_start"])
    r["nla_strip_frame_end"] = _range(bpy.types.NlaStrip.bl_rna.properties["frame_end"])
    r["nla_strip_scale"] = _range(bpy.types.NlaStrip.bl_rna.properties["scale"])
    r["nla_strip_repeat"] = _range(bpy.types.NlaStrip.bl_rna.properties["repeat"])
    r["id_name_length_max"] = _strlen(bpy.types.ID.bl_rna.properties["name"])
    r["nla_track_name_length_max"] = _strlen(bpy.types.NlaTrack.bl_rna.properties["name"])
    r["nla_strip_name_length_max"] = _strlen(bpy.types.NlaStrip.bl_rna.properties["name"])

    arm = bpy.data.armatures.new("rig")
    obj = bpy.data.objects.new("rig", arm)
    scene.collection.objects.link(obj)
    act = compat.new_action("probe", 'OBJECT')
    fc = compat.ensure_fcurve(act, "location", 0, owner=obj)
    fc.keyframe_points.insert(1, 0.0)
    fc.keyframe_points.insert(10, 1.0)
    r["action_name"] = _sticks(lambda n: setattr(act, "name", n), lambda: act.name, 300)
    act.name = "probe"
    ad = compat.assign_action(obj, None)
    track = ad.nla_tracks.new()
    r["nla_track_name"] = _sticks(lambda n: setattr(track, "name", n), lambda: track.name, 300)

    # The start a schedule line gives goes to NlaStrips.new(name, start, action) as an int.
    starts = {}
    for start in (1048574, 1048575, 2 ** 31 - 1, 2 ** 31, 99999999999, -1048574, -2 ** 31 - 1):
        t = ad.nla_tracks.new()
        try:
            s = compat.new_nla_strip(t, "s", start, act, owner=obj)
            starts[str(start)] = {"ok": True, "frame_start": s.frame_start, "frame_end": s.frame_end}
        except Exception as exc:  # noqa: BLE001 (the raw message is what we record)
            starts[str(start)] = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
        ad.nla_tracks.remove(t)
    r["nla_strips_new_starts"] = starts
    s = compat.new_nla_strip(track, "s", 1, act, owner=obj)
    r["strip_name"] = _sticks(lambda n: setattr(s, "name", n), lambda: s.name, 300)
    track.strips.remove(s)
    scene.frame_end = 1048574
    r["scene_frame_end_set_1048574"] = scene.frame_end
    try:
        scene.frame_end = 1048575
        r["scene_frame_end_set_1048575"] = scene.frame_end
    except Exception as exc:  # noqa: BLE001
        r["scene_frame_end_set_1048575"] = f"{type(exc).__name__}: {exc}"

    # Many strips on one track (a long schedule): back to back, 10 frames each.
    for n in (1000, 2000):
        t = ad.nla_tracks.new()
        t0 = time.perf_counter()
        for i in range(n):
            compat.new_nla_strip(t, f"s{i}", 1 + 10 * i, act, owner=obj)
        t1 = time.perf_counter()
        scene.frame_set(5 * n)
        t2 = time.perf_counter()
        r[f"strips_{n}"] = {"made": len(t.strips), "make_s": round(t1 - t0, 3), "frame_set_s": round(t2 - t1, 4)}
        ad.nla_tracks.remove(t)
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    with open(out_path, "w") as f:
        json.dump(r, f, indent=1)
    print(json.dumps(r, indent=1))


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    main(args[0] if args else "out/probe/limits.json")
