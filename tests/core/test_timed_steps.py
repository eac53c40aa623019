"""`ui.timed_steps` runs step generators a budget at a time and gives a modal its timer, progress and Esc;
it needs no Blender, so it is tested here with a recording window manager and plain events."""

from __future__ import annotations

import types

import pytest

from blade_slice.ui import timed_steps
from blade_slice.ui.timed_steps import TimedModal, run_for


def counting(steps: int, result: str = "done"):
    """A step generator of `steps` steps, yielding how many are done, returning `result`."""
    yield from range(1, steps + 1)
    return result


def test_without_a_budget_the_steps_run_to_their_result():
    seen = []
    assert run_for(counting(4), None, seen.append) == (True, "done")
    assert seen == [1, 2, 3, 4]


def test_a_spent_budget_still_makes_one_step():
    steps, seen = counting(3), []
    assert [run_for(steps, 0.0, seen.append) for _ in range(4)] == [(False, None)] * 3 + [(True, "done")]
    assert seen == [1, 2, 3]


def test_an_error_in_a_step_comes_out():
    def failing():
        yield 1
        raise ValueError("no step today")

    with pytest.raises(ValueError, match="no step today"):
        run_for(failing())


class RecordingWindowManager:
    def __init__(self):
        self.calls = []

    def __getattr__(self, name):
        return lambda *args, **kwargs: self.calls.append((name, *args)) or name


class Area:
    def __init__(self):
        self.header = None

    def header_text_set(self, text):
        self.header = text


def modal_context():
    return types.SimpleNamespace(window_manager=RecordingWindowManager(), window=None, area=Area())


def event(kind: str):
    return types.SimpleNamespace(type=kind)


@pytest.fixture
def one_step_a_tick(monkeypatch):
    monkeypatch.setattr(timed_steps, "STEP_SECONDS", 0.0)


def test_a_modal_steps_on_timer_ticks_shows_progress_and_cleans_up(one_step_a_tick):
    context, operator = modal_context(), object()
    run = TimedModal(counting(3), 3, "Working… Esc to cancel")
    run.start(operator, context)
    assert context.area.header == "Working… Esc to cancel"
    assert ("modal_handler_add", operator) in context.window_manager.calls
    assert run.tick(context, event("MOUSEMOVE")) == "RUNNING" and run.done == 0  # only the timer works
    ticks = [run.tick(context, event("TIMER")) for _ in range(4)]
    assert ticks == ["RUNNING"] * 3 + ["FINISHED"]
    assert run.result == "done"
    calls = context.window_manager.calls
    assert [c for c in calls if c[0].startswith("progress")] == [
        ("progress_begin", 0, 3),
        *[("progress_update", k) for k in (1, 2, 3, 3)],
        ("progress_end",),
    ]
    assert ("event_timer_remove", "event_timer_add") in calls and context.area.header is None


def test_escape_stops_the_modal_and_drops_the_steps_left(one_step_a_tick):
    context, steps = modal_context(), counting(5)
    run = TimedModal(steps, 5, "Working")
    run.start(object(), context)
    run.tick(context, event("TIMER"))
    assert run.tick(context, event("ESC")) == "ESCAPED" and run.done == 1
    with pytest.raises(StopIteration):
        next(steps)
    run.stop(context)  # as Blender may call cancel() after: nothing is put away twice
    assert [c[0] for c in context.window_manager.calls].count("progress_end") == 1


def test_a_step_that_fails_stops_the_modal_and_comes_out(one_step_a_tick):
    def failing():
        yield 1
        raise ValueError("no step today")

    context = modal_context()
    run = TimedModal(failing(), 2, "Working")
    run.start(object(), context)
    assert run.tick(context, event("TIMER")) == "RUNNING"
    with pytest.raises(ValueError, match="no step today"):
        run.tick(context, event("TIMER"))
    assert context.window_manager.calls[-1] == ("progress_end",) and context.area.header is None
