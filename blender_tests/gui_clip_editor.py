"""GUI test under Xvfb: the Clip Editor showing the clip with our Reenact panels in its sidebar,
next to a camera view with the robot model's solids over the clip. The window is saved to
out/tests/gui_clip_editor.png (a test artifact) and out/screenshots/clip_editor.png (for the
README), then checked: the operators ran, the Reenact Clip Editor panels were really drawn (not
only some sidebar), and the sidebar region is not blank."""
import os
import shutil
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _gui  # noqa: E402
import _harness  # noqa: E402

import bpy  # noqa: E402

MODULE = "reenact_gui_clip_editor"  # the timer runs after Blender has reset __main__
SHOT = os.path.join(_harness.OUT, "gui_clip_editor.png")            # sidebar scrolled to Track Actor
SHOT_TOP = os.path.join(_harness.OUT, "gui_clip_editor_top.png")    # sidebar top: model, alignment
README_COPY = os.path.join(_harness.ROOT, "out", "screenshots", "clip_editor.png")
STATE = {}
# the Clip Editor sidebar's Reenact tab, top to bottom (addon/reenact/ui/panels.py)
CLIP_PANELS = ("REENACT_PT_clip_status", "REENACT_PT_clip_model", "REENACT_PT_clip_align",
               "REENACT_PT_clip_constraints", "REENACT_PT_clip_track")


def _setup():
    """The artist's session: clip loaded, scene from the clip, robot model aligned at frame 1."""
    import test_workflow as tw
    from reenact.blender import armature

    bpy.context.preferences.view.show_splash = False  # runs before Blender opens the splash
    STATE["drawn"] = _gui.record_draws(*(getattr(bpy.types, name) for name in CLIP_PANELS))
    robot, clip = tw.build_shot()
    scene = bpy.context.scene
    scene.frame_set(1)
    tw.place_joint_markers(robot, clip, 1)
    armature.apply_pose(robot, tw.rough_pose(tw.Shot.truth[1], seed=3))
    STATE["align"] = bpy.ops.reenact.align_from_markers()
    STATE["constraint"] = bpy.ops.reenact.add_scene_constraint(kind='FLOOR_CONTACT', segment="foot.L",
                                                               frame_start=1, frame_end=6)
    bpy.context.view_layer.objects.active = robot
    robot.select_set(True)

    window = bpy.context.window_manager.windows[0]
    screen = window.screen
    big = max(screen.areas, key=lambda a: a.width * a.height)
    # the biggest area is split: a camera view over the clip (left), the Clip Editor (right)
    with bpy.context.temp_override(window=window, screen=screen, area=big):
        bpy.ops.screen.area_split(direction='VERTICAL', factor=0.42)
    bpy.ops.ed.undo_push(message="gui test setup")


def _arrange():
    """After a redraw (areas have their sizes): the right half becomes the Clip Editor."""
    try:
        _arrange_areas()
    except Exception as exc:  # noqa: BLE001
        STATE["error"] = repr(exc)
    bpy.app.timers.register(_restore_panels, first_interval=1.0)
    return None


def _arrange_areas():
    clip = bpy.context.scene.active_clip
    screen = bpy.context.window_manager.windows[0].screen
    halves = sorted((a for a in screen.areas if a.type == 'VIEW_3D'), key=lambda a: -a.width * a.height)[:2]
    other, big = sorted(halves, key=lambda a: a.x)
    big.type = 'CLIP_EDITOR'
    space = big.spaces.active
    space.clip = clip
    space.show_region_ui = True
    space.show_region_toolbar = False
    space.view = 'CLIP'
    if other is not None:
        other.type = 'VIEW_3D'
        v3d = other.spaces.active
        v3d.region_3d.view_perspective = 'CAMERA'
        v3d.shading.type = 'SOLID'
        v3d.show_region_ui = False
    STATE["clip_area"] = big
    STATE["view_area"] = other


def _pick_reenact_tab():
    """Blender opens a sidebar on its first tab and Python cannot choose one: as an artist
    would, Ctrl+Shift+Tab over the sidebar steps back from the first tab to the last, ours."""
    window = bpy.context.window_manager.windows[0]
    area = STATE["clip_area"]
    ui = next(r for r in area.regions if r.type == 'UI')
    x, y = ui.x + ui.width // 2, ui.y + ui.height // 2
    window.event_simulate(type='MOUSEMOVE', value='NOTHING', x=x, y=y)
    key = os.environ.get("REENACT_GUI_KEY", 'TAB')
    window.event_simulate(type=key, value='PRESS', x=x, y=y, ctrl=True, shift=True)
    window.event_simulate(type=key, value='RELEASE', x=x, y=y, ctrl=True, shift=True)


def _restore_panels():
    if os.environ.get("REENACT_GUI_DEBUG"):
        bpy.ops.screen.screenshot(filepath=os.path.join(_harness.OUT, "gui_debug_before.png"))
    try:
        _pick_reenact_tab()
    except Exception as exc:  # noqa: BLE001
        STATE["error"] = f"tab: {exc!r}"
    window = bpy.context.window_manager.windows[0]
    for area in window.screen.areas:
        region = next((r for r in area.regions if r.type == 'WINDOW'), None)
        try:  # framing is cosmetic: never let it stop the test
            with bpy.context.temp_override(window=window, area=area, region=region):
                if area.type == 'CLIP_EDITOR':
                    bpy.ops.clip.view_all(fit_view=True)
                elif area.type == 'VIEW_3D':
                    area.spaces.active.region_3d.view_camera_zoom = 10.0
        except RuntimeError as exc:
            print(f"reenact: gui test: could not frame the {area.type}: {exc}")
        area.tag_redraw()
    # Track Actor as the button runs it (modal, the tracker on a thread, a timer polling it),
    # first cancelled with Esc at once ("keep nothing"), then run to the end
    robot = bpy.data.objects["Robot"]
    STATE["action_before"] = robot.animation_data.action.name if robot.animation_data and \
        robot.animation_data.action else None
    STATE["actions_before"] = len(bpy.data.actions)
    STATE["cancel_invoke"] = _invoke_track(on_cancel='DISCARD')
    ui = next(r for r in STATE["clip_area"].regions if r.type == 'WINDOW')
    window.event_simulate(type='ESC', value='PRESS', x=ui.x + 20, y=ui.y + 20)
    window.event_simulate(type='ESC', value='RELEASE', x=ui.x + 20, y=ui.y + 20)
    STATE["waited"] = 0.0
    bpy.app.timers.register(_wait_for_cancel, first_interval=0.5)
    return None


def _invoke_track(**kw):
    try:
        window = bpy.context.window_manager.windows[0]
        area = STATE["clip_area"]
        region = next(r for r in area.regions if r.type == 'WINDOW')
        with bpy.context.temp_override(window=window, area=area, region=region):
            return bpy.ops.reenact.track_actor('INVOKE_DEFAULT', save_library=False, **kw)
    except Exception as exc:  # noqa: BLE001
        STATE["error"] = f"track: {exc!r}"
        return None


def _wait_for_cancel():
    state = bpy.context.window_manager.reenact_track
    STATE["waited"] += 0.5
    if state.running and STATE["waited"] < 120:
        return 0.5
    robot = bpy.data.objects["Robot"]
    STATE["cancel_status"] = state.status
    STATE["action_after_cancel"] = robot.animation_data.action.name if robot.animation_data and \
        robot.animation_data.action else None
    STATE["actions_after_cancel"] = len(bpy.data.actions)
    STATE["track_invoke"] = _invoke_track()
    STATE["waited"] = 0.0
    bpy.app.timers.register(_wait_for_track, first_interval=0.5)
    return None


def _wait_for_track():
    state = bpy.context.window_manager.reenact_track
    STATE["waited"] += 0.5
    if state.running and STATE["waited"] < 120:
        STATE["progress_seen"] = max(STATE.get("progress_seen", 0.0), state.progress)
        return 0.5
    STATE["track_status"] = state.status
    bpy.context.scene.frame_set(12)
    for area in bpy.context.window_manager.windows[0].screen.areas:
        area.tag_redraw()
    bpy.app.timers.register(_shoot_top, first_interval=1.5)
    return None


def _shoot_top():
    """First screenshot: the top of the sidebar; then scroll it to Scene Constraints and Track
    Actor (with the residual curve) for the second."""
    try:
        os.makedirs(os.path.dirname(SHOT), exist_ok=True)
        bpy.ops.screen.screenshot(filepath=SHOT_TOP)
        window = bpy.context.window_manager.windows[0]
        ui = next(r for r in STATE["clip_area"].regions if r.type == 'UI')
        x, y = ui.x + ui.width // 2, ui.y + ui.height // 2
        window.event_simulate(type='MOUSEMOVE', value='NOTHING', x=x, y=y)
        for _ in range(30):
            window.event_simulate(type='WHEELDOWNMOUSE', value='PRESS', x=x, y=y)
    except Exception as exc:  # noqa: BLE001
        STATE["error"] = f"top: {exc!r}"
    bpy.app.timers.register(_shoot, first_interval=1.0)
    return None


def _shoot():
    from reenact.ui import overlay

    STATE["overlay_draws"] = overlay.draws  # the camera view drew the actor's floor contact
    try:
        os.makedirs(os.path.dirname(SHOT), exist_ok=True)
        area = STATE["clip_area"]
        ui = next(r for r in area.regions if r.type == 'UI')
        STATE["ui_rect"] = (ui.x, ui.y, ui.width, ui.height)  # window pixels
        bpy.ops.screen.screenshot(filepath=SHOT)
        os.makedirs(os.path.dirname(README_COPY), exist_ok=True)
        shutil.copyfile(SHOT, README_COPY)
        shutil.copyfile(SHOT_TOP, README_COPY.replace(".png", "_top.png"))
        STATE["shot"] = True
    except Exception as exc:  # noqa: BLE001 - reported by the test
        STATE["error"] = repr(exc)
    _gui.run_checks(MODULE, STATE)
    return None


class ClipEditorScreenshot(unittest.TestCase):
    def test_operators_ran(self):
        self.assertEqual(STATE.get("align"), {'FINISHED'})
        self.assertEqual(STATE.get("constraint"), {'FINISHED'})

    def test_track_actor_modal_ran(self):
        self.assertEqual(STATE.get("track_invoke"), {'RUNNING_MODAL'})
        self.assertIn("tracked 24 frames", STATE.get("track_status", ""))
        robot = bpy.data.objects["Robot"]
        action = robot.animation_data.action
        self.assertTrue(action.get("reenact_tracked"))
        self.assertEqual(len(action["reenact"]["residuals"]), 24)

    def test_esc_cancel_keeps_nothing(self):
        self.assertEqual(STATE.get("cancel_invoke"), {'RUNNING_MODAL'})
        self.assertIn("cancelled", STATE.get("cancel_status", ""))
        self.assertEqual(STATE.get("action_after_cancel"), STATE.get("action_before"))
        self.assertEqual(STATE.get("actions_after_cancel"), STATE.get("actions_before"))

    def test_constraint_overlay_drawn(self):
        self.assertGreater(STATE.get("overlay_draws", 0), 0, "the scene constraints were never drawn")

    def test_screenshot_saved(self):
        self.assertNotIn("error", STATE, STATE.get("error"))
        self.assertTrue(os.path.getsize(SHOT) > 10000)

    def test_reenact_panels_drawn(self):
        self.assertNotIn("error", STATE, STATE.get("error"))
        _gui.assert_sidebar_drawn(self, STATE, SHOT, CLIP_PANELS)


def _relaunch_with_event_simulation():
    """Window.event_simulate needs Blender started with --enable-event-simulate; the test
    runner starts plain Blender, so run this file again in one that has it and pass its exit
    code (and result file, through the environment) on."""
    import subprocess

    cmd = [bpy.app.binary_path, "--enable-event-simulate", "--factory-startup", "--addons", "reenact",
           "--python-exit-code", "1", "--python", os.path.abspath(__file__)]
    rc = subprocess.call(cmd)
    sys.stdout.flush()
    os._exit(rc)


if __name__ == "__main__":
    if not bpy.app.use_event_simulate:
        _relaunch_with_event_simulation()

    _gui.start(MODULE, {"ClipEditorScreenshot": ClipEditorScreenshot}, STATE, _setup, _arrange, 0.5)
