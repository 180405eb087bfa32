"""The modal loop of the long operators (Track Actor, Detect Joints): the work on a worker
thread, a timer polling it, its progress in a window-manager state (wm.reenact_track,
wm.reenact_detect: running, progress, status, drawn by the panels) and in Blender's progress
cursor, Esc setting the job's cancel event, and the end handed back to the operator.

The thread starts at the modal's first timer tick, after the events already queued: an Esc
pressed at once cancels before any work, however short the job."""
import threading


class Job:
    """work(job) on a thread. The work reads job.cancel (a threading.Event) and sets
    job.progress (0..1) and job.status (a short line); its return value is job.result, an
    exception it raises is job.error (reported by the operator on the main thread)."""

    def __init__(self, work, status=""):
        self.cancel = threading.Event()
        self.progress = 0.0
        self.status = status
        self.result = self.error = None
        self.thread = threading.Thread(target=self._run, args=(work,), daemon=True)

    def _run(self, work):
        try:
            self.result = work(self)
        except Exception as exc:  # noqa: BLE001 - reported on the main thread
            self.error = exc


def begin(op, context, job, state_name, status, redraw):
    """Starts the modal loop for operator `op` (from its invoke): the state `state_name` of the
    window manager shows `status` until the first tick; the areas of the types in `redraw` are
    redrawn at each tick. Returns {'RUNNING_MODAL'}."""
    wm = context.window_manager
    op._job, op._job_state, op._job_redraw, op._job_started = job, state_name, tuple(redraw), False
    state = getattr(wm, state_name)
    state.running, state.progress, state.status = True, 0.0, status
    op._job_timer = wm.event_timer_add(0.2, window=context.window)
    wm.modal_handler_add(op)
    wm.progress_begin(0, 100)
    return {'RUNNING_MODAL'}


def modal(op, context, event):
    """The operator's modal(): Esc cancels, other events pass through (the UI stays live), a
    timer tick shows the job's progress; when the thread has ended, the loop is closed (timer,
    progress cursor, state.running) and op.job_ended(context, job, state) gives the result."""
    job = op._job
    wm = context.window_manager
    state = getattr(wm, op._job_state)
    if event.type == 'ESC' and event.value == 'PRESS':
        job.cancel.set()
        state.status = "cancelling ..."
        return {'RUNNING_MODAL'}
    if event.type != 'TIMER':
        return {'PASS_THROUGH'}
    if not op._job_started:
        op._job_started = True
        job.thread.start()
    state.progress = 100.0 * job.progress
    state.status = job.status
    wm.progress_update(int(state.progress))
    for area in context.screen.areas if context.screen else ():
        if area.type in op._job_redraw:
            area.tag_redraw()
    if job.thread.is_alive():
        return {'RUNNING_MODAL'}
    job.thread.join()
    wm.event_timer_remove(op._job_timer)
    wm.progress_end()
    state.running = False
    return op.job_ended(context, job, state)
