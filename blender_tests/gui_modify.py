"""GUI test under Xvfb: a sliding real walk (BVH) in the 3D View with the Reenact sidebar's Modify
Motion panel; Fix Foot Contact runs, its result is what the viewport shows (the preview), the
window is saved to out/tests/gui_modify.png (and out/screenshots/modify.png for the README), then
Ctrl+Z (ed.undo) puts the original action back and redo brings the new one again."""
import os
import shutil
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _gui  # noqa: E402
import _harness  # noqa: E402

import bpy  # noqa: E402

MODULE = "reenact_gui_modify"  # the timer runs after Blender has reset __main__
SHOT = os.path.join(_harness.OUT, "gui_modify.png")
README_COPY = os.path.join(_harness.ROOT, "out", "screenshots", "modify.png")
WALK = _harness.shared_path("data", "mocap", "bandai_dataset-1_walk_normal_001.bvh")
STATE = {}


def _view3d():
    window = bpy.context.window_manager.windows[0]
    area = max((a for a in window.screen.areas if a.type == 'VIEW_3D'), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == 'WINDOW')
    return window, area, region


def _setup():
    import test_modify as tm
    from reenact.core.foot_contact import inject_sliding

    bpy.context.preferences.view.show_splash = False
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    bpy.context.scene.render.fps = 30
    slid = inject_sliding(tm._load_walk(), speed_gain=1.10, wobble=0.02)
    obj, act = tm._armature("walker", slid, "walk_slid")
    obj.data.display_type = 'OCTAHEDRAL'
    obj.show_in_front = True
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, slid.n_frames
    bpy.context.scene.frame_set(40)
    STATE["original"] = act.name
    window, area, region = _view3d()
    space = area.spaces.active
    space.show_region_ui = True
    space.region_3d.view_perspective = 'PERSP'
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.view3d.view_all()
    # Reenact must be the sidebar's active tab for the first redraw (as gui_clip_editor does)
    STATE["restore_sidebar"] = _gui.hide_builtin_sidebar('VIEW_3D', "REENACT_PT_gui_modify_placeholder")
    from reenact.ui import panels
    STATE["drawn"] = _gui.record_draws(panels.REENACT_PT_modify)
    # the C-defined Item tab (Transform) shows only with an active object: none for the first
    # redraw, so Reenact becomes the sidebar's active tab
    bpy.context.view_layer.objects.active = None


def _run_operator():
    try:
        window, area, region = _view3d()
        bpy.context.view_layer.objects.active = bpy.data.objects["walker"]
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.ops.ed.undo_push(message="walker with its tracked action")
            # undo=True: pushed on the undo stack as a click on the panel's button is
            STATE["fix"] = bpy.ops.reenact.fix_foot_contact('EXEC_DEFAULT', True)
        obj = bpy.data.objects["walker"]
        STATE["after"] = obj.animation_data.action.name
        area.tag_redraw()
    except Exception as exc:  # noqa: BLE001 - reported by the test
        STATE["error"] = repr(exc)
    bpy.app.timers.register(_shoot, first_interval=1.5)
    return None


def _shoot():
    try:
        os.makedirs(os.path.dirname(SHOT), exist_ok=True)
        window, area, region = _view3d()
        ui = next(r for r in area.regions if r.type == 'UI')
        STATE["ui_rect"] = (ui.x, ui.y, ui.width, ui.height)
        with bpy.context.temp_override(window=window):
            bpy.ops.screen.screenshot(filepath=SHOT)
        os.makedirs(os.path.dirname(README_COPY), exist_ok=True)
        shutil.copyfile(SHOT, README_COPY)
        STATE["restore_sidebar"]()
        # undo, then redo, as the artist would with Ctrl+Z / Ctrl+Shift+Z
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.ops.ed.undo()
            STATE["undone"] = bpy.data.objects["walker"].animation_data.action.name
            STATE["undone_new_exists"] = STATE["after"] in bpy.data.actions
            bpy.ops.ed.redo()
            STATE["redone"] = bpy.data.objects["walker"].animation_data.action.name
    except Exception as exc:  # noqa: BLE001
        STATE["error"] = repr(exc)
    _run_checks()
    return None


class ModifyGui(unittest.TestCase):
    def test_fix_ran_and_shows_a_new_action(self):
        self.assertIsNone(STATE.get("error"))
        self.assertEqual(STATE.get("fix"), {'FINISHED'})
        self.assertEqual(STATE.get("after"), STATE["original"] + ".feet")

    def test_undo_restores_the_original_and_redo_the_fix(self):
        self.assertIsNone(STATE.get("error"))
        self.assertEqual(STATE.get("undone"), STATE["original"])
        self.assertFalse(STATE.get("undone_new_exists"))
        self.assertEqual(STATE.get("redone"), STATE["original"] + ".feet")

    def test_screenshot_with_the_panel(self):
        self.assertIsNone(STATE.get("error"))
        self.assertTrue(os.path.getsize(SHOT) > 10000)
        _gui.assert_sidebar_drawn(self, STATE, SHOT, {"REENACT_PT_modify"})


def _run_checks():
    _gui.run_checks(MODULE, STATE)


if __name__ == "__main__":
    if WALK is None:
        print("reenact: ../shared/data/mocap/bandai_dataset-1_walk_normal_001.bvh absent, skipping")
        STATE["error"] = "skip"

        class Skipped(unittest.TestCase):
            def test_skipped(self):
                self.skipTest("../shared/data/mocap/bandai_dataset-1_walk_normal_001.bvh absent")
        _gui.start(MODULE, {"ModifyGui": Skipped}, STATE, lambda: None, _run_checks, 0.5)
    else:
        _gui.start(MODULE, {"ModifyGui": ModifyGui}, STATE, _setup, _run_operator, 1.0)
