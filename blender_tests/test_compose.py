"""Scene composition (issue 7): the sample scene file gives two robot-model characters whose NLA
strips follow their schedule files, placed at their start positions and headings, root motion
continuous; a scene whose schedule names an unknown action or has a bad line fails with
file:line and leaves an existing output untouched."""
import hashlib
import math
import os
import shutil
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

import bpy  # noqa: E402
from mathutils import Vector  # noqa: E402

from reenact.blender import compose  # noqa: E402
from reenact.core import schedule as sch  # noqa: E402
from reenact.core import scene_file as sf  # noqa: E402

SAMPLE = os.path.join(_harness.ROOT, "sample_scenes", "two_walkers")
OUT = os.path.join(_harness.OUT, "compose")


def _copy_sample(name):
    d = os.path.join(OUT, name)
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(SAMPLE, d, ignore=shutil.ignore_patterns("make_library.py", ".*"))
    return d


class Compose(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        os.makedirs(OUT, exist_ok=True)
        bpy.ops.wm.read_homefile(use_empty=True)
        cls.spec = sf.parse_file(os.path.join(SAMPLE, "scene.toml"))
        cls.summary = compose.compose(cls.spec)

    def test_characters_and_strips_follow_the_files(self):
        self.assertEqual(self.summary["characters"], {"hero": 4, "monster": 4})
        for ch in self.spec.characters:
            obj = bpy.data.objects[ch.name]
            self.assertEqual(obj.type, 'ARMATURE')
            schedule = sch.parse_file(ch.schedule)
            tracks = [t for t in obj.animation_data.nla_tracks if t.name.startswith("reenact ")]
            self.assertEqual(len(tracks), len(schedule.lines))
            for line, track in zip(schedule.lines, tracks):
                strip = track.strips[0]
                self.assertEqual(strip.action["reenact_source_action"], line.action)
                self.assertEqual(strip.frame_start, line.start)
                self.assertAlmostEqual(strip.scale, 1 / line.speed, places=5)
                self.assertAlmostEqual(strip.blend_in, line.blend)
            self.assertAlmostEqual(obj.rotation_euler.z, math.radians(ch.heading), places=5)

    def test_start_positions_and_continuity(self):
        scene = bpy.context.scene
        worst = 0.0
        for ch in self.spec.characters:
            obj = bpy.data.objects[ch.name]
            root = next(b for b in obj.data.bones if b.parent is None).name
            pos = []
            for f in range(scene.frame_start, scene.frame_end + 1):
                scene.frame_set(f)
                pos.append((obj.matrix_world @ obj.pose.bones[root].head).copy())
            self.assertAlmostEqual(pos[0].x, ch.position[0], delta=0.02)
            self.assertAlmostEqual(pos[0].y, ch.position[1], delta=0.02)
            steps = [(b - a).length for a, b in zip(pos, pos[1:])]
            worst = max(worst, max(steps))
            self.assertLess(max(steps), 0.12, f"{ch.name}: root jumps {max(steps):.3f} m")
        print(f"reenact: robot-model characters, largest root step over the shot: {worst * 100:.1f} cm")

    def test_solids_mesh_follows_the_character(self):
        scene = bpy.context.scene
        for f in (1, 52, 90):
            scene.frame_set(f)
            dg = bpy.context.evaluated_depsgraph_get()
            for ch in self.spec.characters:
                arm = bpy.data.objects[ch.name]
                solids = next(o for o in scene.objects if o.type == 'MESH'
                              and any(m.type == 'ARMATURE' and m.object == arm for m in o.modifiers))
                ev = solids.evaluated_get(dg)
                me = ev.to_mesh()
                centre = sum((ev.matrix_world @ v.co for v in me.vertices), Vector()) / len(me.vertices)
                ev.to_mesh_clear()
                heads = [arm.matrix_world @ pb.head for pb in arm.pose.bones]
                bones = sum(heads, Vector()) / len(heads)
                self.assertLess((centre - bones).xy.length, 0.15, f"{ch.name} solids at frame {f}")

    def test_scene_settings(self):
        scene = bpy.context.scene
        self.assertEqual(scene.camera.data.lens, 35)
        self.assertIn("floor", bpy.data.objects)
        self.assertIn("crate", bpy.data.objects)
        self.assertEqual(scene.render.fps, 24)
        self.assertEqual(list(scene["reenact_interference"]), [])


class PropsAndCamera(unittest.TestCase):
    def test_obj_blend_link_append_and_animated_camera(self):
        d = os.path.join(OUT, "props")
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        with open(os.path.join(d, "rock.obj"), "w") as f:
            f.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n")
        bpy.ops.wm.read_homefile(use_empty=True)
        mesh = bpy.data.meshes.new("table")
        mesh.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
        table = bpy.data.objects.new("Table", mesh)
        bpy.data.libraries.write(os.path.join(d, "set.blend"), {table}, fake_user=True)
        bpy.data.objects.remove(table)
        with open(os.path.join(d, "scene.toml"), "w") as f:
            f.write(f"""
[scene]
frame_end = 20
[camera]
lens = 50
keys = [{{frame = 1, position = [0, -8, 2], look_at = [0, 0, 1]}},
        {{frame = 20, position = [4, -8, 2], look_at = [0, 0, 1]}}]
[[characters]]
name = "solo"
[[props]]
name = "rock"
mesh = "rock.obj"
position = [2, 0, 0]
[[props]]
name = "table_linked"
blend = "set.blend"
object = "Table"
link = true
position = [-2, 0, 0]
[[props]]
name = "table_copy"
blend = "set.blend"
object = "Table"
position = [0, 3, 0]
""")
        summary = compose.compose_file(os.path.join(d, "scene.toml"))
        self.assertEqual(summary["characters"], {"solo": 0})
        rock = bpy.data.objects["rock"]
        self.assertEqual(rock.type, 'MESH')
        self.assertAlmostEqual(rock.location.x, 2.0)
        holder = bpy.data.objects["table_linked"]
        self.assertEqual(holder.instance_type, 'COLLECTION')
        self.assertIsNotNone(holder.instance_collection.objects[0].library)
        copy = next(o for o in bpy.context.scene.objects if o.type == 'MESH' and o.name.startswith("table_copy"))
        self.assertIsNone(copy.library)
        self.assertAlmostEqual(copy.location.y, 3.0)
        cam = bpy.context.scene.camera
        self.assertEqual(cam.data.lens, 50)
        bpy.context.scene.frame_set(20)
        self.assertAlmostEqual(cam.matrix_world.translation.x, 4.0, places=4)
        bpy.context.scene.frame_set(1)
        self.assertAlmostEqual(cam.matrix_world.translation.x, 0.0, places=4)
        forward = cam.matrix_world.to_3x3() @ Vector((0, 0, -1))
        self.assertGreater(forward.dot((Vector((0, 0, 1)) - Vector((0, -8, 2))).normalized()), 0.999)


class RigFromBlend(unittest.TestCase):
    def test_rig_appended_from_a_blend_plays_its_schedule(self):
        import _characters as C

        d = os.path.join(OUT, "rig_blend")
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        C.reset_file()
        rig = C.make_character("Puppet")
        body = bpy.data.objects.new("Puppet body", bpy.data.meshes.new("body"))
        bpy.context.scene.collection.objects.link(body)
        body.parent = rig
        # skinned by an Armature modifier only (not a child): comes along; a stray prop does not
        skin = bpy.data.objects.new("Puppet skin", bpy.data.meshes.new("skin"))
        bpy.context.scene.collection.objects.link(skin)
        skin.modifiers.new("Armature", 'ARMATURE').object = rig
        stray = bpy.data.objects.new("Lamp post", bpy.data.meshes.new("post"))
        bpy.context.scene.collection.objects.link(stray)
        bpy.data.libraries.write(os.path.join(d, "rigs.blend"), {rig, body, skin, stray}, fake_user=True)
        acts = C.make_actions()
        from reenact.blender import library
        for a in acts.values():
            library.save_action(a, os.path.join(d, "acts.blend"))
        with open(os.path.join(d, "p.schedule"), "w") as f:
            f.write("1 walk\n25 turn blend=2\n")
        with open(os.path.join(d, "scene.toml"), "w") as f:
            f.write('[[characters]]\nname = "puppet"\nrig = {blend = "rigs.blend", object = "Puppet"}\n'
                    'library = "acts.blend"\nschedule = "p.schedule"\nposition = [1, 2, 0]\n')
        C.reset_file()
        summary = compose.compose_file(os.path.join(d, "scene.toml"))
        self.assertEqual(summary["characters"], {"puppet": 2})
        obj = bpy.data.objects["puppet"]
        self.assertEqual(obj.type, 'ARMATURE')
        self.assertEqual([c.name for c in obj.children], ["Puppet body"])
        scene_objects = {o.name for o in bpy.context.scene.objects}
        self.assertIn("Puppet skin", scene_objects)
        self.assertNotIn("Lamp post", scene_objects)
        self.assertNotIn("Lamp post", {o.name for o in bpy.data.objects})
        self.assertEqual(tuple(obj.location), (1.0, 2.0, 0.0))
        end = C.root_world(obj, 45)
        self.assertAlmostEqual(end.y, 2.0 - 1.0, delta=0.02)  # 1 m of walk along -Y


class BadScenes(unittest.TestCase):
    def test_unknown_action_changes_nothing(self):
        d = _copy_sample("unknown_action")
        with open(os.path.join(d, "hero.schedule"), "a") as f:
            f.write("80     backflip\n")
        out = os.path.join(d, "scene.blend")
        with open(out, "wb") as f:
            f.write(b"previous result")
        digest = hashlib.sha256(open(out, "rb").read()).hexdigest()
        lib = os.path.join(d, "actions.blend")
        lib_digest = hashlib.sha256(open(lib, "rb").read()).hexdigest()
        rc, _, err = _harness.reenact_cli("compose", os.path.join(d, "scene.toml"), "--out", out)
        self.assertEqual(rc, 1)
        lines = err.strip().splitlines()
        self.assertEqual(len(lines), 1, err)
        self.assertIn(f"{os.path.join(d, 'hero.schedule')}:6:8: unknown action 'backflip'", lines[-1])
        self.assertEqual(hashlib.sha256(open(out, "rb").read()).hexdigest(), digest)
        self.assertEqual(hashlib.sha256(open(lib, "rb").read()).hexdigest(), lib_digest)
        self.assertNotIn("Traceback", err)

    def test_bad_line_fails_before_blender(self):
        d = _copy_sample("bad_line")
        with open(os.path.join(d, "monster.schedule"), "a") as f:
            f.write("60     walk   -2\n")
        rc, _, err = _harness.reenact_cli("compose", os.path.join(d, "scene.toml"),
                                          "--out", os.path.join(d, "x.blend"))
        self.assertEqual(rc, 1)
        self.assertEqual(len(err.strip().splitlines()), 1, err)
        self.assertIn("monster.schedule:6:15: expected a speed > 0", err)
        self.assertFalse(os.path.exists(os.path.join(d, "x.blend")))

    def test_bad_scene_file(self):
        d = _copy_sample("bad_scene")
        with open(os.path.join(d, "scene.toml"), "a") as f:
            f.write("\n[[props]]\nprimitive = \"torus\"\n")
        rc, _, err = _harness.reenact_cli("compose", os.path.join(d, "scene.toml"),
                                          "--out", os.path.join(d, "x.blend"))
        self.assertEqual(rc, 1)
        self.assertRegex(err, r"scene\.toml:\d+:1: props\[1\]\.primitive: expected one of")


if __name__ == "__main__":
    _harness.run()
