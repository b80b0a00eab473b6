"""Long work off the UI thread. An operator splits its job in three: `prepare` (main thread,
reads Blender data, returns a function), that function `work(progress, cancel)` (a worker
thread, core only, no bpy), and `finish` (main thread, writes Blender data).

From the UI (`invoke`) the work runs in a thread while a modal timer shows the stage and
fraction in the status bar and the panels; Esc cancels (the native solver stops promptly).
`execute` (scripts, --background, the bpy module) runs all three in order, printing progress
lines when headless. A failure or cancel never reaches `finish`, and `discard` then removes
whatever `prepare` loaded, so the scene is left as it was. Errors the library raises on
purpose (core.errors.DisplacementError) are reported; anything else is a bug and raises.
"""
import threading

import bpy

from ..core.errors import DisplacementError, OperationCancelled
from ..core.progress import CancelToken, print_progress

EXPECTED = (DisplacementError,)

# The job running from the UI, for the panels' progress bar: label, stage, fraction, message.
RUNNING = {}


def busy():
    return bool(RUNNING)


def draw_progress(layout):
    """A progress bar for the running job (panels call this); nothing when idle."""
    if not RUNNING:
        return
    text = f"{RUNNING['label']}: {RUNNING['stage']} {RUNNING['message']} (Esc cancels)"
    layout.progress(factor=RUNNING["fraction"] or 0.0, type="BAR", text=text)


def _redraw_panels(context):
    screen = getattr(context, "screen", None)
    for area in (screen.areas if screen is not None else ()):
        if area.type in ("VIEW_3D", "PROPERTIES"):
            area.tag_redraw()


class JobOperator:
    """Mixin for bpy.types.Operator subclasses defining prepare(context) and
    finish(context, result), and optionally discard(context) (undo what prepare loaded).
    An operator with ``file_property`` (a property name) opens a file browser when invoked
    without that path (from a menu or F3)."""

    file_property = None

    @classmethod
    def poll(cls, context):
        if busy():
            cls.poll_message_set(f"Wait for '{RUNNING['label']}' to finish (Esc cancels it)")
            return False
        return True

    def discard(self, context):
        pass

    def _run(self, context, step):
        try:
            return step()
        except EXPECTED as exc:
            self.discard(context)
            self.report({"WARNING" if isinstance(exc, OperationCancelled) else "ERROR"}, str(exc))
            return None
        except BaseException:
            self.discard(context)
            raise

    def execute(self, context):
        if getattr(self, "_browsed", False) and _interactive(context):
            return self._start(context)  # back from the file browser: run as from the UI
        work = self._run(context, lambda: self.prepare(context))
        if work is None:
            return {"CANCELLED"}
        message = self._run(context, lambda: self.finish(context, work(
            print_progress if bpy.app.background else None, None)))
        if message is None:
            return {"CANCELLED"}
        self.report({"INFO"}, message)
        return {"FINISHED"}

    def invoke(self, context, event):
        if self.file_property and not getattr(self, self.file_property):
            self._browsed = True
            context.window_manager.fileselect_add(self)
            return {"RUNNING_MODAL"}
        if not _interactive(context):
            return self.execute(context)
        return self._start(context)

    def _start(self, context):
        work = self._run(context, lambda: self.prepare(context))
        if work is None:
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
        _redraw_panels(context)
        if "error" in st:
            exc = st["error"]
            self.discard(context)
            if not isinstance(exc, EXPECTED):
                raise exc
            self.report({"WARNING" if isinstance(exc, OperationCancelled) else "ERROR"}, str(exc))
            return {"CANCELLED"}
        message = self._run(context, lambda: self.finish(context, st["result"]))
        if message is None:
            return {"CANCELLED"}
        self.report({"INFO"}, message)
        return {"FINISHED"}


def _interactive(context):
    return not bpy.app.background and context.window is not None
