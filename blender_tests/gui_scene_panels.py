"""GUI test under Xvfb: the composed two_walkers shot in a camera view with the Reenact sidebar
(Action Library listing the sample library, Schedule & Placement). The window is saved to
out/tests/gui_scene_panels.png and out/screenshots/scene_panels.png (for the README), then
checked: the library list holds the sample's actions and the sidebar is not blank."""
import os
import shutil
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _gui  # noqa: E402
import _harness  # noqa: E402

import bpy  # noqa: E402

MODULE = "reenact_gui_scene_panels"  # the timer runs after Blender has reset __main__
SHOT = os.path.join(_harness.OUT, "gui_scene_panels.png")
README_COPY = os.path.join(_harness.ROOT, "out", "screenshots", "scene_panels.png")
SAMPLE = os.path.join(_harness.ROOT, "sample_scenes", "two_walkers")
STATE = {}


def _setup():
    from reenact.blender import compose

    bpy.context.preferences.view.show_splash = False
    STATE["summary"] = compose.compose_file(os.path.join(SAMPLE, "scene.toml"))
    scene = bpy.context.scene
    scene.frame_set(52)
    scene.reenact_library.path = os.path.join(SAMPLE, "actions.blend")
    STATE["refresh"] = bpy.ops.reenact.library_refresh()
    # No active object for the first redraw: the Item tab (C panels, not unregistrable) only
    # shows with one, so the sidebar opens on the Reenact tab; _restore() selects the hero.
    bpy.context.view_layer.objects.active = None
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    window = bpy.context.window_manager.windows[0]
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    area.type = 'VIEW_3D'
    space = area.spaces.active
    space.region_3d.view_perspective = 'CAMERA'
    space.shading.type = 'SOLID'
    space.show_region_ui = True
    STATE["area"] = area
    # Reenact must be the sidebar's active tab for the first redraw (as gui_clip_editor does)
    STATE["restore_sidebar"] = _gui.hide_builtin_sidebar('VIEW_3D', "REENACT_PT_gui_scene_placeholder")
    from reenact.ui import panels
    STATE["drawn"] = _gui.record_draws(panels.REENACT_PT_library, panels.REENACT_PT_schedule)


def _restore():
    hero = bpy.data.objects["hero"]
    bpy.context.view_layer.objects.active = hero
    hero.select_set(True)
    bpy.context.scene.frame_set(52)
    STATE.get("restore_sidebar", lambda: None)()
    window = bpy.context.window_manager.windows[0]
    area = STATE["area"]
    region = next(r for r in area.regions if r.type == 'WINDOW')
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.view3d.view_center_camera()
    area.tag_redraw()
    bpy.app.timers.register(_shoot, first_interval=1.5)
    return None


def _shoot():
    try:
        os.makedirs(os.path.dirname(SHOT), exist_ok=True)
        ui = next(r for r in STATE["area"].regions if r.type == 'UI')
        STATE["ui_rect"] = (ui.x, ui.y, ui.width, ui.height)
        bpy.ops.screen.screenshot(filepath=SHOT)
        os.makedirs(os.path.dirname(README_COPY), exist_ok=True)
        shutil.copyfile(SHOT, README_COPY)
    except Exception as exc:  # noqa: BLE001 - reported by the test
        STATE["error"] = repr(exc)
    _run_checks()
    return None


class ScenePanelsScreenshot(unittest.TestCase):
    def test_scene_and_library(self):
        self.assertEqual(STATE["summary"]["characters"], {"hero": 4, "monster": 4})
        self.assertEqual(STATE.get("refresh"), {'FINISHED'})
        self.assertEqual(sorted(i.name for i in bpy.context.scene.reenact_library.items),
                         ["hit", "stand", "turn", "walk"])

    def test_sidebar_not_blank(self):
        self.assertNotIn("error", STATE, STATE.get("error"))
        _gui.assert_sidebar_drawn(self, STATE, SHOT, {"REENACT_PT_library", "REENACT_PT_schedule"})


def _run_checks():
    _gui.run_checks(MODULE, STATE)


if __name__ == "__main__":
    _gui.start(MODULE, {"ScenePanelsScreenshot": ScenePanelsScreenshot}, STATE, _setup, _restore, 1.0)
