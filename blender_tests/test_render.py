"""Rendering (issue 7): `./reenact render` on a scene file gives PNG frames and an MP4 whose frame
count matches, with progress per frame; a second run skips finished frames (resumable); the
composed .blend carries the same settings `blender -b SCENE.blend -a` uses. Kept tiny: 64x48,
1 sample, 3 frames."""
import json
import os
import shutil
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _harness  # noqa: E402

import bpy  # noqa: E402

SAMPLE = os.path.join(_harness.ROOT, "sample_scenes", "two_walkers")
OUT = os.path.join(_harness.OUT, "render")


def _mp4_frames(path):
    proc = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                           "-show_entries", "stream=nb_read_frames,width,height", "-of", "json", path],
                          stdout=subprocess.PIPE, text=True, check=True)
    s = json.loads(proc.stdout)["streams"][0]
    return int(s["nb_read_frames"]), s["width"], s["height"]


class Render(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        shutil.rmtree(OUT, ignore_errors=True)
        os.makedirs(OUT)

    def test_render_scene_file_resumable(self):
        out = os.path.join(OUT, "frames")
        rc, _, err = _harness.reenact_cli("render", os.path.join(SAMPLE, "scene.toml"), "--out", out,
                          "--frames", "40:42", "--samples", "1", "--resolution", "64x48")
        self.assertEqual(rc, 0, err)
        for f in (40, 41, 42):
            self.assertIn(f"frame {f} ({f - 39}/3) rendered", err)
        pngs = sorted(p for p in os.listdir(out) if p.endswith(".png"))
        self.assertEqual(pngs, ["frame_0040.png", "frame_0041.png", "frame_0042.png"])
        img = bpy.data.images.load(os.path.join(out, "frame_0041.png"))
        self.assertEqual(tuple(img.size), (64, 48))
        px = list(img.pixels)
        self.assertGreater(max(px[0::4]) - min(px[0::4]), 0.05, "a flat image: nothing rendered")
        n, w, h = _mp4_frames(os.path.join(out, "scene.mp4"))
        self.assertEqual((n, w, h), (3, 64, 48))
        print(f"reenact: rendered 3 PNGs 64x48 and scene.mp4 with {n} frames")
        # Resume: all there -> nothing rendered; a missing and a truncated frame -> those two.
        mtime = os.path.getmtime(os.path.join(out, "frame_0040.png"))
        rc, _, err = _harness.reenact_cli("render", os.path.join(SAMPLE, "scene.toml"), "--out", out,
                          "--frames", "40:42", "--samples", "1", "--resolution", "64x48", "--no-video")
        self.assertEqual(rc, 0, err)
        self.assertIn("0 frames rendered, 3 already there", err)
        os.remove(os.path.join(out, "frame_0041.png"))
        with open(os.path.join(out, "frame_0042.png"), "r+b") as f:
            f.truncate(100)
        rc, _, err = _harness.reenact_cli("render", os.path.join(SAMPLE, "scene.toml"), "--out", out,
                          "--frames", "40:42", "--samples", "1", "--resolution", "64x48")
        self.assertEqual(rc, 0, err)
        self.assertIn("2 frames rendered, 1 already there", err)
        self.assertEqual(os.path.getmtime(os.path.join(out, "frame_0040.png")), mtime)
        self.assertEqual(_mp4_frames(os.path.join(out, "scene.mp4"))[0], 3)

    def test_a_failed_frame_leaves_no_hidden_file(self):
        # in process: Blender "writes" a frame that is not a complete PNG (a full disk)
        from jobs import blender_scene

        out = os.path.join(OUT, "failed")
        real = blender_scene._png_complete
        blender_scene._png_complete = lambda path: False
        try:
            with self.assertRaises(RuntimeError) as ctx:
                blender_scene.render(os.path.join(SAMPLE, "scene.toml"), out, 40, 40, 1, 32, 24)
        finally:
            blender_scene._png_complete = real
        self.assertIn("frame 40", str(ctx.exception))
        self.assertEqual(sorted(os.listdir(out)), [], "a half-written frame was left behind")

    def test_compose_then_render_blend_and_settings(self):
        blend = os.path.join(OUT, "two_walkers.blend")
        rc, _, err = _harness.reenact_cli("compose", os.path.join(SAMPLE, "scene.toml"), "--out", blend)
        self.assertEqual(rc, 0, err)
        self.assertIn("hero (4 strips), monster (4 strips)", err)
        bpy.ops.wm.open_mainfile(filepath=blend)
        scene = bpy.context.scene
        # What `blender -b two_walkers.blend -a` uses: Cycles, CPU, PNG, denoising only where the
        # build has OpenImageDenoise (Debian's 3.4 has not: rendering would fail; bpy 4.5/5 have).
        from reenact.blender import compose
        self.assertEqual(scene.render.engine, 'CYCLES')
        self.assertEqual(scene.cycles.device, 'CPU')
        self.assertEqual(scene.cycles.use_denoising, compose.denoiser_available())
        self.assertEqual(scene.render.image_settings.file_format, 'PNG')
        self.assertEqual((scene.render.resolution_x, scene.render.resolution_y, scene.cycles.samples),
                         (640, 360, 16))
        self.assertEqual((scene.frame_start, scene.frame_end), (1, 90))
        self.assertTrue(scene.render.filepath.endswith(os.path.join("out", "two_walkers", "frame_")))
        out = os.path.join(OUT, "from_blend")
        rc, _, err = _harness.reenact_cli("render", blend, "--out", out, "--frames", "1:1", "--samples", "1",
                          "--resolution", "64x48", "--no-video")
        self.assertEqual(rc, 0, err)
        self.assertTrue(os.path.exists(os.path.join(out, "frame_0001.png")))

    def test_bad_arguments_one_line(self):
        for args, words in ((["--frames", "5:1"], "--frames"), (["--resolution", "big"], "--resolution"),
                            (["--samples", "0"], "--samples")):
            rc, _, err = _harness.reenact_cli("render", os.path.join(SAMPLE, "scene.toml"),
                                              "--out", OUT, *args)
            self.assertEqual(rc, 1)
            self.assertEqual(len(err.strip().splitlines()), 1, err)
            self.assertIn(words, err)
        rc, _, err = _harness.reenact_cli("render", os.path.join(OUT, "nope.blend"), "--out", OUT)
        self.assertEqual(rc, 1)
        self.assertIn("nope.blend: file not found", err)


if __name__ == "__main__":
    _harness.run()
