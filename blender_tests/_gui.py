"""Shared by the GUI tests (gui_*.py, under Xvfb): make the Reenact tab the sidebar's active one,
record which Reenact panels were really drawn, measure the screenshot's sidebar, end the run,
relaunch Blender with event simulation."""
import os
import sys

import bpy

import _harness


def parents_first(panels):
    """Panels ordered so that a sub-panel comes after its parent (for re-registering)."""
    by_id = {getattr(c, "bl_idname", c.__name__): c for c in panels}
    out = []

    def add(c):
        parent = by_id.get(getattr(c, "bl_parent_id", ""))
        if parent is not None and parent not in out:
            add(parent)
        if c not in out:
            out.append(c)
    for c in panels:
        add(c)
    return out


def hide_builtin_sidebar(space_type, placeholder_name):
    """Python cannot pick a sidebar tab: take the built-in sidebar panels of `space_type` away
    (a later placeholder tab stays) so Reenact becomes the active tab at the next redraw.
    Returns a function that puts them back."""
    builtin = [c for c in bpy.types.Panel.__subclasses__()
               if getattr(c, "bl_space_type", "") == space_type
               and getattr(c, "bl_region_type", "") == 'UI'
               and not c.__name__.startswith("REENACT_")
               and getattr(c, "is_registered", False)]
    order = parents_first(builtin)
    for c in reversed(order):
        bpy.utils.unregister_class(c)
    placeholder = type(placeholder_name, (bpy.types.Panel,), {
        "bl_space_type": space_type, "bl_region_type": 'UI', "bl_category": "~",
        "bl_label": "placeholder", "draw": lambda self, context: None})
    bpy.utils.register_class(placeholder)

    def restore():
        bpy.utils.unregister_class(placeholder)
        for c in order:
            try:
                bpy.utils.register_class(c)
            except (RuntimeError, ValueError):
                pass
    return restore


def record_draws(*panel_classes):
    """A set that collects the names of these panels each time Blender draws them (so a test
    can tell the Reenact panels from an empty or foreign sidebar)."""
    drawn = set()

    def recording(original, name):
        # exactly (self, context): Blender checks the draw function's argument count
        def draw(self, context):
            original(self, context)
            drawn.add(name)
        return draw
    for cls in panel_classes:
        # re-registered around the change: Blender keeps its own reference to the draw function
        bpy.utils.unregister_class(cls)
        cls.draw = recording(cls.draw, cls.__name__)
        bpy.utils.register_class(cls)
    return drawn


def sidebar_variance(shot, ui_rect):
    """(number of sampled pixels, variance of their RGB sum) inside the sidebar of `shot`."""
    img = bpy.data.images.load(shot)
    w, h = img.size
    px = img.pixels[:]
    x0, y0, rw, rh = ui_rect
    values = []
    for y in range(max(0, y0 + 10), min(h, y0 + rh - 10), 3):
        for x in range(max(0, x0 + 5), min(w, x0 + rw - 5), 3):
            i = 4 * (y * w + x)
            values.append(px[i] + px[i + 1] + px[i + 2])
    mean = sum(values) / max(len(values), 1)
    var = sum((v - mean) ** 2 for v in values) / max(len(values), 1)
    print(f"reenact: screenshot {w}x{h}, sidebar {rw}x{rh} px, pixel variance {var:.4f}")
    return len(values), var


def run_checks(module, state):
    """Run the test module's cases from a timer and leave Blender with their outcome."""
    try:
        _harness.run(module)
    except SystemExit as exc:
        state["exit"] = exc.code
    sys.stdout.flush()
    if state.get("exit"):
        os._exit(int(state["exit"]))
    bpy.ops.wm.quit_blender()


def assert_sidebar_drawn(test, state, shot, panels):
    """The Reenact panels themselves were drawn (not only some sidebar: another tab, or blank)
    and the sidebar in the screenshot is not flat."""
    test.assertEqual(state["drawn"], set(panels))
    n, var = sidebar_variance(shot, state["ui_rect"])
    test.assertGreater(n, 100)
    test.assertGreater(var, 1e-3, "the Reenact sidebar looks blank")


def start(module, cases, state, setup, then, first_interval):
    """The GUI test's entry: its cases registered under `module` (the timer runs after Blender
    has reset __main__), `setup()` run with any error kept for the checks, then `then` on a
    timer once the window exists."""
    import types

    sys.modules[module] = types.ModuleType(module)
    for name, case in cases.items():
        setattr(sys.modules[module], name, case)
    try:
        setup()
    except Exception as exc:  # noqa: BLE001 - reported by the test cases
        import traceback

        traceback.print_exc()
        state["error"] = repr(exc)
    bpy.app.timers.register(then, first_interval=first_interval)



def pick_reenact_tab(window, area):
    """Blender opens a sidebar on its first tab and Python cannot choose one: as an artist
    would, Ctrl+Shift+Tab over the area's sidebar steps back from the first tab to the last, ours."""
    import os

    ui = next(r for r in area.regions if r.type == 'UI')
    x, y = ui.x + ui.width // 2, ui.y + ui.height // 2
    window.event_simulate(type='MOUSEMOVE', value='NOTHING', x=x, y=y)
    key = os.environ.get("REENACT_GUI_KEY", 'TAB')
    window.event_simulate(type=key, value='PRESS', x=x, y=y, ctrl=True, shift=True)
    window.event_simulate(type=key, value='RELEASE', x=x, y=y, ctrl=True, shift=True)


def relaunch_with_event_simulation(path):
    """Window.event_simulate needs Blender started with --enable-event-simulate; the test
    runner starts plain Blender, so run the test file `path` again in one that has it and pass
    its exit code (and result file, through the environment) on."""
    import subprocess

    cmd = [bpy.app.binary_path, "--enable-event-simulate", "--factory-startup", "--addons", "reenact",
           "--python-exit-code", "1", "--python", os.path.abspath(path)]
    rc = subprocess.call(cmd)
    sys.stdout.flush()
    os._exit(rc)
