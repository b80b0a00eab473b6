"""Long work off the UI thread. An operator splits its job in three: `prepare` (main thread,
reads Blender data, returns a function), that function `work(progress, cancel)` (a worker
thread, core only, no bpy), and `finish` (main thread, writes Blender data).

From the UI (`invoke`) the work runs in a thread while a modal timer shows the stage and
fraction in the status bar and the window's progress cursor; Esc cancels (the native solver
stops promptly). `execute` (scripts, --background, the bpy module) runs all three in order,
printing progress lines when headless. A failure or cancel never reaches `finish`, so the
scene is left as it was.
"""
import threading

import bpy

from ..core.envmap import EnvmapError
from ..core.progress import CancelToken, OperationCancelled, print_progress
from ..core.stipple import StippleError
from ..core.transport import SolverLimitReached

EXPECTED = (EnvmapError, StippleError, ValueError, OperationCancelled, SolverLimitReached)

# The job running from the UI, for the panels' progress bar: label, stage, fraction, message.
RUNNING = {}


def draw_progress(layout):
    """A progress bar for the running job (panels call this); nothing when idle."""
    if not RUNNING:
        return
    text = f"{RUNNING['label']}: {RUNNING['stage']} {RUNNING['message']} (Esc cancels)"
    if hasattr(layout, "progress"):  # Blender 4.0+
        layout.progress(factor=RUNNING["fraction"] or 0.0, type="BAR", text=text)
    else:
        layout.label(text=text)


def _redraw_panels(context):
    screen = getattr(context, "screen", None)
    for area in (screen.areas if screen is not None else ()):
        if area.type in ("VIEW_3D", "PROPERTIES"):
            area.tag_redraw()


class JobOperator:
    """Mixin for bpy.types.Operator subclasses defining prepare(context) and finish(context, result)."""

    def execute(self, context):
        try:
            work = self.prepare(context)
            result = work(print_progress if bpy.app.background else None, None)
            message = self.finish(context, result)
        except EXPECTED as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, message)
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            work = self.prepare(context)
        except EXPECTED as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._cancel = CancelToken()
        self._state = {"stage": "starting", "fraction": None, "message": "", "done": False}

        def progress(stage, fraction, message):
            self._state.update(stage=stage, fraction=fraction, message=message)
            RUNNING.update(label=self.bl_label, stage=stage, fraction=fraction, message=message)

        def run():
            try:
                self._state["result"] = work(progress, self._cancel)
            except BaseException as exc:  # handed to the main thread in modal()
                self._state["error"] = exc
            self._state["done"] = True

        RUNNING.clear()
        RUNNING.update(label=self.bl_label, stage="starting", fraction=None, message="")
        self._thread = threading.Thread(target=run, name=f"di-{self.bl_idname}", daemon=True)
        self._thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            self._cancel.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        st = self._state
        wm = context.window_manager
        if st["fraction"] is not None:
            wm.progress_update(int(100 * st["fraction"]))
        context.workspace.status_text_set(f"{self.bl_label}: {st['stage']} {st['message']}  (Esc to cancel)")
        _redraw_panels(context)
        if not st["done"]:
            return {"RUNNING_MODAL"}
        RUNNING.clear()
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        if "error" in st:
            exc = st["error"]
            self.report({"WARNING" if isinstance(exc, OperationCancelled) else "ERROR"}, str(exc))
            if not isinstance(exc, EXPECTED):
                raise exc
            return {"CANCELLED"}
        try:
            self.report({"INFO"}, self.finish(context, st["result"]))
        except EXPECTED as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}
