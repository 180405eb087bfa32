"""GUI test under Xvfb: Detect Joints as the button runs it (modal: the detector in its venv as a
subprocess, a timer polling it). While it runs the Clip Editor's Reenact sidebar shows its
progress ("Detect Joints: frame N/M"); Esc cancels it: the worker process is gone, nothing is
written to the detector's cache, and the clip's tracks (an imported detection, a hand-placed
marker) are exactly as they were. A cold cache (XDG_CACHE_HOME in a temporary folder) makes the
detector really run. The window is saved to out/tests/gui_detect_joints.png while it runs."""
import os
import re
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _gui  # noqa: E402
import _harness  # noqa: E402

import bpy  # noqa: E402

MODULE = "reenact_gui_detect_joints"  # the timer runs after Blender has reset __main__
SHOT = os.path.join(_harness.OUT, "gui_detect_joints.png")
VIDEO = _harness.shared_path("data", "video", "mmhuman3d_single_person_demo.mp4")
DETECT_PY = os.path.join(_harness.ROOT, ".venv", "detect", "bin", "python")
STATE = {}


def _tracks(clip):
    """Every track's markers (frame, position, muted) and the stored detections: what Esc must
    leave as it was."""
    from reenact.blender import clip_tracks
    return ({t.name: [(m.frame, round(m.co[0], 6), round(m.co[1], 6), m.mute) for m in t.markers]
             for t in clip.tracking.tracks}, clip.get(clip_tracks.DETECTED))


def _setup():
    import test_detect_joints as tdj
    from reenact.blender import prefs

    bpy.context.preferences.view.show_splash = False
    STATE["cache"] = tempfile.mkdtemp(prefix="reenact-gui-detect-")
    os.environ["XDG_CACHE_HOME"] = STATE["cache"]       # cold: the detector really runs
    clip = bpy.data.movieclips.load(VIDEO)
    scene = bpy.context.scene
    scene.active_clip = clip
    scene.frame_start, scene.frame_end = 1, clip.frame_duration
    # the artist's tracks so far: an earlier detection (imported) and a marker placed by hand
    os.makedirs(tdj.DIR, exist_ok=True)
    kp = os.path.join(tdj.DIR, "gui_kp.json")
    tdj.write_kp(kp, tuple(clip.size))
    STATE["import"] = bpy.ops.reenact.import_keypoints(filepath=kp)
    hand = clip.tracking.tracks.new(name="hand_marker", frame=5)
    hand.markers[0].co = (0.3, 0.6)
    STATE["before"] = _tracks(clip)
    prefs.get().detector_python = DETECT_PY
    # what the Alignment panel showed each time it was drawn (the detector's progress line)
    STATE["shown"] = []
    cls = getattr(bpy.types, "REENACT_PT_clip_align")     # the Clip Editor's Alignment panel
    original = cls.draw

    def draw(self, context):  # exactly (self, context): Blender checks the argument count
        original(self, context)
        state = context.window_manager.reenact_detect
        if state.running:
            STATE["shown"].append(state.status)
    bpy.utils.unregister_class(cls)
    cls.draw = draw
    bpy.utils.register_class(cls)


def _arrange():
    try:
        screen = bpy.context.window_manager.windows[0].screen
        big = max(screen.areas, key=lambda a: a.width * a.height)
        big.type = 'CLIP_EDITOR'
        space = big.spaces.active
        space.clip = bpy.context.scene.active_clip
        space.show_region_ui = True
        space.view = 'CLIP'
        STATE["clip_area"] = big
    except Exception as exc:  # noqa: BLE001 - reported by the test
        STATE["error"] = f"arrange: {exc!r}"
    bpy.app.timers.register(_start, first_interval=1.0)
    return None


def _start():
    window = bpy.context.window_manager.windows[0]
    area = STATE.get("clip_area")
    try:
        _gui.pick_reenact_tab(window, area)
        region = next(r for r in area.regions if r.type == 'WINDOW')
        with bpy.context.temp_override(window=window, area=area, region=region):
            STATE["invoke"] = bpy.ops.reenact.detect_joints('INVOKE_DEFAULT')
    except Exception as exc:  # noqa: BLE001
        STATE["error"] = f"invoke: {exc!r}"
        _gui.run_checks(MODULE, STATE)
        return None
    STATE["waited"] = 0.0
    bpy.app.timers.register(_wait_for_progress, first_interval=0.25)
    return None


def _wait_for_progress():
    """Until the sidebar has shown a frame of progress; then the screenshot and Esc."""
    state = bpy.context.window_manager.reenact_detect
    STATE["waited"] += 0.25
    STATE["area"] = STATE["clip_area"]
    STATE["clip_area"].tag_redraw()
    shown = [s for s in STATE["shown"] if re.fullmatch(r"frame [1-9][0-9]*/[0-9]+", s)]
    if state.running and not shown and STATE["waited"] < 180:
        return 0.25
    STATE["progress"], STATE["status_running"] = state.progress, state.status
    STATE["running_at_esc"] = state.running
    try:
        os.makedirs(os.path.dirname(SHOT), exist_ok=True)
        bpy.ops.screen.screenshot(filepath=SHOT)
    except Exception as exc:  # noqa: BLE001 - the screenshot is an artifact, not the check
        print(f"reenact: gui test: no screenshot: {exc}")
    window = bpy.context.window_manager.windows[0]
    ui = next(r for r in STATE["clip_area"].regions if r.type == 'WINDOW')
    window.event_simulate(type='ESC', value='PRESS', x=ui.x + 20, y=ui.y + 20)
    window.event_simulate(type='ESC', value='RELEASE', x=ui.x + 20, y=ui.y + 20)
    STATE["waited"] = 0.0
    bpy.app.timers.register(_wait_for_cancel, first_interval=0.25)
    return None


def _wait_for_cancel():
    state = bpy.context.window_manager.reenact_detect
    STATE["waited"] += 0.25
    if state.running and STATE["waited"] < 60:
        return 0.25
    STATE["cancel_seconds"] = STATE["waited"]
    STATE["status_after"] = state.status
    STATE["running_after"] = state.running
    STATE["after"] = _tracks(bpy.context.scene.active_clip)
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    STATE["worker_left"] = [l for l in ps.splitlines() if "worker.py" in l and STATE["cache"] in l]
    kp_dir = os.path.join(STATE["cache"], "reenact", "keypoints")
    STATE["cache_files"] = sorted(os.listdir(kp_dir)) if os.path.isdir(kp_dir) else []
    _gui.run_checks(MODULE, STATE)
    return None


class DetectJointsModal(unittest.TestCase):
    def test_progress_shown_while_running(self):
        self.assertIsNone(STATE.get("error"))
        self.assertEqual(STATE.get("import"), {'FINISHED'})
        self.assertEqual(STATE.get("invoke"), {'RUNNING_MODAL'})
        self.assertTrue(STATE.get("running_at_esc"), "the detector ended before Esc: nothing was cancelled")
        self.assertTrue(0.0 < STATE["progress"] < 100.0, STATE["progress"])
        self.assertRegex(STATE["status_running"], r"^frame [1-9][0-9]*/40$")
        drawn = [s for s in STATE["shown"] if re.fullmatch(r"frame [1-9][0-9]*/40", s)]
        self.assertTrue(drawn, f"the sidebar never drew the progress: {STATE['shown'][-5:]}")

    def test_esc_cancels_and_leaves_the_tracks(self):
        self.assertIsNone(STATE.get("error"))
        self.assertFalse(STATE.get("running_after"), "Esc did not stop Detect Joints within 60 s")
        self.assertEqual(STATE.get("status_after"), "cancelled; nothing changed")
        self.assertEqual(STATE["after"], STATE["before"])
        self.assertIn("hand_marker", STATE["after"][0])
        self.assertEqual(STATE["worker_left"], [], "the detector worker still runs after Esc")
        self.assertFalse([n for n in STATE["cache_files"] if n.endswith(".json")], STATE["cache_files"])


if __name__ == "__main__":
    if VIDEO is None or not os.path.isfile(DETECT_PY):
        # nothing to run: report the skip through the harness like any test file
        @unittest.skip("needs ../shared/data/video/mmhuman3d_single_person_demo.mp4 and the detector "
                       "venv (requirements/ensure_venv.sh detect)")
        class DetectJointsModal(unittest.TestCase):  # noqa: F811
            def test_skipped(self):
                pass
        _harness.run()
        sys.exit(0)
    if not bpy.app.use_event_simulate:
        _gui.relaunch_with_event_simulation(__file__)
    _gui.start(MODULE, {"DetectJointsModal": DetectJointsModal}, STATE, _setup, _arrange, 0.5)
