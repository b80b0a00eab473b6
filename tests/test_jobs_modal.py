"""The UI path of long operators (addon/jobs.py): work in a thread, a modal timer reporting
progress, Esc cancelling the native solve promptly, and nothing written on cancel or error.

The bpy module has no window or event loop, so the window manager, workspace and events are
stand-ins; the job, its thread, the cancel token and the native solver are the real ones."""
import time
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from displacement_interpolation.addon import jobs  # noqa: E402
from displacement_interpolation.core import stipple  # noqa: E402


class FakeWindowManager:
    def __init__(self):
        self.calls = []

    def event_timer_add(self, step, window=None):
        self.calls.append("timer+")
        return object()

    def event_timer_remove(self, timer):
        self.calls.append("timer-")

    def progress_begin(self, lo, hi):
        self.calls.append("progress+")

    def progress_update(self, value):
        self.calls.append(("progress", value))

    def progress_end(self):
        self.calls.append("progress-")

    def modal_handler_add(self, op):
        self.calls.append("modal")


class FakeWorkspace:
    def __init__(self):
        self.texts = []

    def status_text_set(self, text):
        self.texts.append(text)


def fake_context():
    return SimpleNamespace(window=object(), window_manager=FakeWindowManager(), workspace=FakeWorkspace())


def event(kind, value="NOTHING"):
    return SimpleNamespace(type=kind, value=value)


class WarpJob(jobs.JobOperator):
    """A real long job: pairing two 40k stipple sets with the native solver; `finish` would
    create a mesh, so a cancel must leave bpy.data untouched."""
    bl_idname, bl_label = "di.test_job", "Test Job"

    def __init__(self, count=40000):
        self.count, self.reports, self.finished = count, [], False

    def report(self, kind, message):
        self.reports.append((set(kind), message))

    def prepare(self, context):
        rng = np.random.default_rng(0)
        a, b = rng.random((self.count, 2)), rng.random((self.count, 2)) * [2.0, 0.5]
        return lambda progress, cancel: stipple.pair(a, b, progress=progress, cancel=cancel)

    def finish(self, context, perm):
        self.finished = True
        bpy.data.meshes.new("DI Test Job Result")
        return f"paired {len(perm)}"


def run_modal(op, context, events, timeout=120.0):
    t0 = time.monotonic()
    for ev in events:
        result = op.modal(context, ev)
        if result != {"RUNNING_MODAL"} and ev.type == "TIMER":
            return result
    while time.monotonic() - t0 < timeout:
        time.sleep(0.05)
        result = op.modal(context, event("TIMER"))
        if result != {"RUNNING_MODAL"}:
            return result
    raise AssertionError("the job did not end")


@pytest.fixture
def windowed(monkeypatch):
    # invoke() takes the synchronous path in background mode; pretend to have a UI.
    monkeypatch.setattr(jobs, "bpy", SimpleNamespace(app=SimpleNamespace(background=False)))


def test_modal_job_runs_in_a_thread_and_finishes(windowed):
    op, context = WarpJob(count=3000), fake_context()
    assert op.invoke(context, None) == {"RUNNING_MODAL"}
    assert op._thread.is_alive() or op._state["done"]
    assert run_modal(op, context, []) == {"FINISHED"}
    assert op.finished and op.reports[-1] == ({"INFO"}, "paired 3000")
    calls = context.window_manager.calls
    assert calls[:3] == ["timer+", "progress+", "modal"] and calls[-2:] == ["timer-", "progress-"]
    assert any(t and "Test Job" in t for t in context.workspace.texts) and context.workspace.texts[-1] is None
    bpy.data.meshes.remove(bpy.data.meshes["DI Test Job Result"])


def test_escape_cancels_the_native_solve_promptly_and_writes_nothing(windowed):
    names = lambda: {a: sorted(x.name for x in getattr(bpy.data, a)) for a in ("objects", "meshes", "collections")}
    before = names()
    op, context = WarpJob(), fake_context()
    assert op.invoke(context, None) == {"RUNNING_MODAL"}
    time.sleep(1.0)  # let the solve get going
    assert not op._state["done"], "the 40k solve should still be running"
    t0 = time.monotonic()
    result = run_modal(op, context, [event("ESC", "PRESS")], timeout=30.0)
    assert time.monotonic() - t0 < 5.0, "cancel must stop the solver promptly"
    assert result == {"CANCELLED"} and not op.finished
    kinds, message = op.reports[-1]
    assert kinds == {"WARNING"} and "cancel" in message
    assert names() == before
    assert context.workspace.texts[-1] is None and context.window_manager.calls[-1] == "progress-"


def test_errors_in_the_worker_are_reported_not_raised(windowed):
    """The library's own errors (bad input) are reported; any other exception is a bug and
    reaches Blender as a traceback. Either way finish() never runs."""
    class Broken(WarpJob):
        error = stipple.StippleError("pair needs equal counts: 3 and 4 stipples")

        def prepare(self, context):
            def work(progress, cancel):
                raise self.error
            return work

    op, context = Broken(), fake_context()
    assert op.invoke(context, None) == {"RUNNING_MODAL"}
    assert run_modal(op, context, []) == {"CANCELLED"}
    assert op.reports[-1] == ({"ERROR"}, "pair needs equal counts: 3 and 4 stipples") and not op.finished

    class Bug(Broken):
        error = KeyError("a bug in the add-on")

    op, context = Bug(), fake_context()
    assert op.invoke(context, None) == {"RUNNING_MODAL"}
    with pytest.raises(KeyError, match="a bug in the add-on"):
        run_modal(op, context, [])
    assert not op.finished and jobs.RUNNING == {}


def test_panels_show_a_progress_bar_while_a_job_runs(windowed):
    class Layout:
        def __init__(self):
            self.bars = []

        def progress(self, factor, type, text):
            self.bars.append((factor, type, text))

    op, context = WarpJob(count=20000), fake_context()
    assert op.invoke(context, None) == {"RUNNING_MODAL"}
    seen = []
    while not op._state["done"]:
        op.modal(context, event("TIMER"))
        layout = Layout()
        jobs.draw_progress(layout)
        seen += layout.bars
        time.sleep(0.05)
    assert run_modal(op, context, []) == {"FINISHED"}
    assert seen and all(kind == "BAR" and "Test Job" in text and 0.0 <= f <= 1.0 for f, kind, text in seen)
    idle = Layout()
    jobs.draw_progress(idle)
    assert idle.bars == [] and jobs.RUNNING == {}
    bpy.data.meshes.remove(bpy.data.meshes["DI Test Job Result"])


def test_run_from_a_menu_without_a_file_opens_the_file_browser(windowed):
    """An operator with a file property, invoked (menu, F3) without a path, asks for one;
    back from the browser, execute() runs the job as from the UI (modal, in a thread)."""
    class Browse(WarpJob):
        file_property = "filepath"
        filepath = ""

    class Manager(FakeWindowManager):
        def fileselect_add(self, op):
            self.calls.append("browser")

    op, context = Browse(count=500), fake_context()
    context.window_manager = Manager()
    assert op.invoke(context, None) == {"RUNNING_MODAL"}
    assert context.window_manager.calls == ["browser"] and not op.finished
    op.filepath = "/picked/in/the/browser.png"
    assert op.execute(context) == {"RUNNING_MODAL"}  # the modal job starts
    assert run_modal(op, context, []) == {"FINISHED"} and op.finished
    bpy.data.meshes.remove(bpy.data.meshes["DI Test Job Result"])
