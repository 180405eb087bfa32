"""Action library (issue 7, 10): assets with metadata, versions on a name clash, atomic writes,
read-only / locked / missing / corrupt libraries and a failed write leave the library intact."""
import errno
import hashlib
import os
import shutil
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _characters as C  # noqa: E402
import _harness  # noqa: E402

import bpy  # noqa: E402
from reenact.blender import actions as action_api  # noqa: E402

from reenact.blender import library  # noqa: E402
from reenact.core.library import LibraryError, LibraryLock  # noqa: E402

DIR = os.path.join(_harness.OUT, "library")


def _digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


class Library(unittest.TestCase):
    def setUp(self):
        shutil.rmtree(DIR, ignore_errors=True)
        os.makedirs(DIR)
        C.reset_file()
        self.actions = C.make_actions()
        self.path = os.path.join(DIR, "actions.blend")

    def _save_all(self):
        meta = {"source_clip": "vtest.avi", "frame_range": [1, 25], "fps": 10, "model": "standard_human",
                "tracker": {"mode": "FULL", "iterations": 4}, "quality": 0.93,
                "residual": [0.1, 0.2, 0.15]}
        names = [library.save_action(self.actions["walk"], self.path, meta, tags=("walk", "tracked"))]
        names.append(library.save_action(self.actions["hit"], self.path, {"source_clip": "hit.mp4"},
                                         tags=("hit",), description="a right hook"))
        return names

    def test_save_list_and_metadata(self):
        self.assertEqual(self._save_all(), ["walk", "hit"])
        infos = {i.name: i for i in library.list_actions(self.path)}
        self.assertEqual(sorted(infos), ["hit", "walk"])
        walk = infos["walk"]
        self.assertEqual(sorted(walk.tags), ["tracked", "walk"])
        self.assertEqual(walk.metadata["source_clip"], "vtest.avi")
        self.assertEqual(walk.metadata["tracker"]["iterations"], 4)
        self.assertAlmostEqual(walk.metadata["residual"][1], 0.2)
        self.assertEqual(tuple(walk.frame_range), (1.0, 25.0))
        self.assertEqual(infos["hit"].description, "a right hook")
        # Listing leaves the session as it was (nothing appended, local names intact).
        self.assertEqual(sorted(a.name for a in bpy.data.actions), sorted(self.actions))
        # In the file the actions are assets with a fake user.
        with bpy.data.libraries.load(self.path, link=True, assets_only=True) as (src, _dst):
            self.assertEqual(sorted(src.actions), ["hit", "walk"])

    def test_name_clash_gets_a_new_version(self):
        self._save_all()
        digest = _digest(self.path)
        self.assertEqual(library.save_action(self.actions["walk"], self.path, {"take": 2}), "walk.v2")
        self.assertEqual(library.save_action(self.actions["walk"], self.path, {"take": 3}), "walk.v3")
        self.assertNotEqual(_digest(self.path), digest)
        infos = {i.name: i for i in library.list_actions(self.path)}
        self.assertEqual(sorted(infos), ["hit", "walk", "walk.v2", "walk.v3"])
        self.assertEqual(infos["walk"].metadata["source_clip"], "vtest.avi")  # not overwritten
        self.assertEqual(infos["walk.v3"].metadata["take"], 3)
        self.assertFalse([f for f in os.listdir(DIR) if f.endswith(".tmp.blend")])

    def test_load_append_and_link(self):
        self._save_all()
        C.reset_file()
        got = library.load_actions(self.path, ["walk"])
        self.assertEqual(got["walk"].name, "walk")
        self.assertGreater(len(action_api.curves(got["walk"])), 0)
        again = library.load_actions(self.path, ["walk"])
        self.assertIs(again["walk"], got["walk"])  # reused, not appended twice
        linked = library.load_actions(self.path, ["hit"], link=True)
        self.assertIsNotNone(linked["hit"].library)
        with self.assertRaises(LibraryError) as err:
            library.load_actions(self.path, ["nope"])
        self.assertIn("'nope'", str(err.exception))
        self.assertIn(self.path, str(err.exception))

    def test_rename(self):
        self._save_all()
        library.rename_action(self.path, "hit", "hook")
        self.assertEqual(sorted(library.library_names(self.path)), ["hook", "walk"])
        digest = _digest(self.path)
        with self.assertRaises(LibraryError):
            library.rename_action(self.path, "hook", "walk")  # never overwrite
        self.assertEqual(_digest(self.path), digest)

    def test_read_only_locked_missing_corrupt_and_full_disk(self):
        self._save_all()
        digest = _digest(self.path)
        os.chmod(self.path, 0o444)
        try:
            with self.assertRaises(LibraryError) as err:
                library.save_action(self.actions["stand"], self.path)
            self.assertIn("read-only", str(err.exception))
        finally:
            os.chmod(self.path, 0o644)
        self.assertEqual(_digest(self.path), digest)
        with LibraryLock(self.path):
            with self.assertRaises(LibraryError) as err:
                library.save_action(self.actions["stand"], self.path)
            self.assertIn("locked", str(err.exception))
        self.assertEqual(_digest(self.path), digest)
        # A write that fails half-way (disk full, simulated at the one write call).
        real = library._write_blend

        def disk_full(tmp, blocks):
            with open(tmp, "wb") as f:
                f.write(b"BLENDER-v304 partial")
            raise OSError(errno.ENOSPC, "No space left on device")

        library._write_blend = disk_full
        try:
            with self.assertRaises(LibraryError) as err:
                library.save_action(self.actions["stand"], self.path)
            self.assertIn("No space left", str(err.exception))
            self.assertIn("intact", str(err.exception))
        finally:
            library._write_blend = real
        self.assertEqual(_digest(self.path), digest)
        self.assertFalse([f for f in os.listdir(DIR) if f.endswith(".tmp.blend")])
        self.assertEqual(sorted(a.name for a in bpy.data.actions), sorted(self.actions))
        missing = os.path.join(DIR, "nope.blend")
        with self.assertRaises(LibraryError) as err:
            library.list_actions(missing)
        self.assertIn("not found", str(err.exception))
        with self.assertRaises(LibraryError) as err:
            library.save_action(self.actions["walk"], os.path.join(DIR, "no_dir", "x.blend"))
        self.assertIn("folder does not exist", str(err.exception))
        corrupt = os.path.join(DIR, "corrupt.blend")
        with open(corrupt, "wb") as f:
            f.write(os.urandom(2048))
        with self.assertRaises(LibraryError) as err:
            library.save_action(self.actions["walk"], corrupt)
        self.assertIn("corrupt.blend", str(err.exception))
        self.assertEqual(os.path.getsize(corrupt), 2048)

    def test_local_name_clash_is_kept_apart(self):
        """Saving while the session holds other actions named like library ones changes neither."""
        self._save_all()
        local_walk = self.actions["walk"]
        npoints = sum(len(fc.keyframe_points) for fc in action_api.curves(local_walk))
        library.save_action(self.actions["stand"], self.path)
        self.assertEqual(local_walk.name, "walk")
        self.assertEqual(sum(len(fc.keyframe_points) for fc in action_api.curves(local_walk)), npoints)
        self.assertEqual(sorted(library.library_names(self.path)), ["hit", "stand", "walk"])

    def test_operators(self):
        self._save_all()
        scene = bpy.context.scene
        self.assertEqual(bpy.ops.reenact.library_refresh(library=self.path), {'FINISHED'})
        self.assertEqual(sorted(i.name for i in scene.reenact_library.items), ["hit", "walk"])
        self.assertEqual(bpy.ops.reenact.library_load(library=self.path, name="hit", link=False),
                         {'FINISHED'})
        with self.assertRaises(RuntimeError) as err:
            bpy.ops.reenact.library_load(library=self.path, name="missing")
        self.assertIn("missing", str(err.exception))
        obj = C.make_character("hero")
        obj.animation_data_create()
        action_api.assign_action(obj, self.actions["stand"])
        bpy.context.view_layer.objects.active = obj
        self.assertEqual(bpy.ops.reenact.library_save(library=self.path, tags="idle, hand-keyed"),
                         {'FINISHED'})
        infos = {i.name: i for i in library.list_actions(self.path)}
        self.assertEqual(sorted(infos["stand"].tags), ["hand-keyed", "idle"])


if __name__ == "__main__":
    _harness.run()
