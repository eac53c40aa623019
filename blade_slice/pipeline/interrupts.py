"""SIGINT and SIGTERM, from the command's first line to its exit: recorded when they come, acted on at checkpoints.

The handler never raises by itself. An exception raised inside Blender's start-up
leaves it half-initialized (a crash at exit), and one raised inside an importer,
an exporter or an operator is printed by Blender and swallowed (the bake would go
on). Instead the bake calls `checkpoint()` between its steps and in every cut:
it raises `Interrupted`, whose unwinding removes what was half-made.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

EXIT_INTERRUPTED = 128  # + the signal's number: 130 for Ctrl-C, 143 for SIGTERM, as shells report them
CAUGHT = (signal.SIGINT, signal.SIGTERM)

_received: int | None = None  # the first signal since `install`
_raise_at_once = False  # within `interrupts_raise` (the demo): the handler raises


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; `signum` says which."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _on_signal(signum: int, frame: FrameType | None) -> None:
    global _received
    if _received is None:
        _received = signum
    if _raise_at_once:
        raise Interrupted(signum)


def installed() -> bool:
    return signal.getsignal(signal.SIGINT) is _on_signal


def install() -> None:
    """Record SIGINT and SIGTERM from now on (in the main thread; elsewhere signals are not ours to take)."""
    global _received
    if threading.current_thread() is threading.main_thread() and not installed():
        _received = None
        for signum in CAUGHT:
            signal.signal(signum, _on_signal)


@contextmanager
def recorded() -> Iterator[None]:
    """Within: signals are recorded (what came before, once installed, is kept); the old handlers come back after.

    `python -m blade_slice` installs the handler at its first line; `blender -c` and
    tests calling `cli.main` get it here, and their own Ctrl-C handling back after.
    """
    if installed() or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.getsignal(signum) for signum in CAUGHT}
    install()
    try:
        yield
    finally:
        for signum, handler in previous.items():
            if handler is not None:  # None: a handler not set from Python (Blender's own); ours stays
                signal.signal(signum, handler)


def received() -> int | None:
    return _received


def checkpoint() -> None:
    """Raise Interrupted if a signal came."""
    if _received is not None:
        raise Interrupted(_received)


def exit_code(interrupt: KeyboardInterrupt) -> int:
    return EXIT_INTERRUPTED + getattr(interrupt, "signum", signal.SIGINT)


def final_exit_code(code: int, message: str) -> int:
    """`code`, unless a signal came after the last checkpoint: then its exit code, and `message` on stderr."""
    if _received is None or code == EXIT_INTERRUPTED + _received:
        return code
    print(message, file=sys.stderr)
    return EXIT_INTERRUPTED + _received


@contextmanager
def interrupts_raise() -> Iterator[None]:
    """Within: SIGINT and SIGTERM raise Interrupted at once (for scripts that do no bake, like the demo)."""
    global _raise_at_once
    with recorded():
        _raise_at_once = True
        try:
            checkpoint()
            yield
        finally:
            _raise_at_once = False
