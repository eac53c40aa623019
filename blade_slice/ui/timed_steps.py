"""Long work as a generator of steps, run a time budget at a time: in one go, or on a modal operator's timer.

A step generator yields after each step (the work done so far, for progress)
and returns its result. `run_for` advances one for a budget; `TimedModal`
gives a modal operator the timer, the progress and Esc around it. Needs no
Blender: the operator's context and events are what it is given.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator
from typing import Any, Generic, Literal, TypeVar

Yielded = TypeVar("Yielded")
Result = TypeVar("Result")

STEP_SECONDS = 0.05  # work per timer tick, so the UI stays responsive
TIMER_SECONDS = 0.01  # how often the timer ticks while there is work

Tick = Literal["RUNNING", "FINISHED", "ESCAPED"]


def run_for(
    steps: Generator[Yielded, None, Result],
    seconds: float | None = None,
    on_step: Callable[[Yielded], object] | None = None,
) -> tuple[bool, Result | None]:
    """Advance `steps` for about `seconds` (at least one step; to its end with None).

    `on_step` gets what each step yields. Returns (True, the generator's result)
    once it has ended, else (False, None).
    """
    began = time.perf_counter()
    while True:
        try:
            done = next(steps)
        except StopIteration as finished:
            return True, finished.value
        if on_step is not None:
            on_step(done)
        if seconds is not None and time.perf_counter() - began >= seconds:
            return False, None


class TimedModal(Generic[Result]):
    """The timer, progress and Esc of a modal operator whose work is a step generator yielding the steps done.

        def invoke(self, context, event):
            self._run = TimedModal(steps, total, "Shattering… Esc to cancel")
            self._run.start(self, context)
            return {"RUNNING_MODAL"}

        def modal(self, context, event):
            tick = self._run.tick(context, event)  # "RUNNING", "FINISHED" or "ESCAPED"

    Each timer tick runs `STEP_SECONDS` of steps and shows the progress. Once
    the steps end, or Esc is pressed, or a step raises, the timer, progress
    and header text are put away; `stop` does the same when Blender ends the
    modal itself, and closes the steps.
    """

    def __init__(self, steps: Generator[int, None, Result], total: int, header: str) -> None:
        self.steps = steps
        self.total = total
        self.header = header
        self.done = 0
        self.result: Result | None = None
        self._timer: Any = None

    def start(self, operator: object, context: Any) -> None:
        """Show the progress and start the timer; the operator's `modal` gets its ticks."""
        window_manager = context.window_manager
        window_manager.progress_begin(0, max(self.total, 1))
        self._timer = window_manager.event_timer_add(TIMER_SECONDS, window=context.window)
        window_manager.modal_handler_add(operator)
        if context.area is not None:
            context.area.header_text_set(self.header)

    def tick(self, context: Any, event: Any) -> Tick:
        if event.type == "ESC":
            self.stop(context)
            return "ESCAPED"
        if event.type != "TIMER":
            return "RUNNING"
        try:
            finished, self.result = run_for(self.steps, STEP_SECONDS, self._count)
        except BaseException:
            self.stop(context)
            raise
        context.window_manager.progress_update(self.done)
        if not finished:
            return "RUNNING"
        self.stop(context)
        return "FINISHED"

    def stop(self, context: Any) -> None:
        """Put the timer, progress and header away and drop the steps left; once, however often it is called."""
        self.steps.close()
        if self._timer is None:
            return
        window_manager = context.window_manager
        window_manager.event_timer_remove(self._timer)
        window_manager.progress_end()
        if context.area is not None:
            context.area.header_text_set(None)
        self._timer = None

    def _count(self, done: int) -> None:
        self.done = done
