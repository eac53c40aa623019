"""Outputs that are never lost or half-written, and interrupts that leave nothing behind.

- `check_output` refuses, before any work, an output that is a folder, lies under
  a file, is one of the inputs, or already exists (unless overwriting).
- `atomic_output` hands out a temporary name beside the output; once it is
  written, one rename puts it in place. A reader sees the old file or the new.
- A kill that no code can catch (SIGKILL) cannot clean up after itself, so a
  small watchdog process holds the temporary names and removes them when this
  process ends, however it ends (its end of a pipe closes).
- Within `interrupts_raise`, SIGINT and SIGTERM raise `Interrupted`, so `finally`
  blocks remove what was half-made; the rename itself is not interrupted.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..cut.errors import CommandError

TEMP_MARK = ".blade-tmp-"
# Blender's own save writes `<name>@` first, then renames it to `<name>`.
BLENDER_SAVE_SUFFIX = "@"
EXIT_INTERRUPTED = 128  # + the signal's number: 130 for Ctrl-C, as shells report it

# The watchdog reads "+path" / "-path" lines (JSON strings) until its stdin closes,
# then removes whatever is still held.
_WATCHDOG = """
import json, os, sys
held = set()
for line in sys.stdin:
    path = json.loads(line[1:])
    (held.add if line[0] == "+" else held.discard)(path)
for path in held:
    try:
        os.unlink(path)
    except OSError:
        pass
"""
_watchdog: subprocess.Popen | None = None


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; `signum` says which."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def exit_code(interrupt: KeyboardInterrupt) -> int:
    return EXIT_INTERRUPTED + getattr(interrupt, "signum", signal.SIGINT)


def check_output(output: Path, inputs: Iterable[Path], overwrite: bool = False) -> None:
    """Raise CommandError when writing `output` would lose a file or cannot work."""
    if output.is_dir():
        raise CommandError(f"output {output} is a folder; name a file to write")
    folder = output.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise CommandError(f"cannot write {output}: {folder} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CommandError(f"cannot write {output}: {folder} is not writable")
    for path in inputs:
        if same_file(output, path):
            raise CommandError(f"output {output} is the input {path}; name another output")
    if output.exists() and not overwrite:
        raise CommandError(f"output {output} already exists; pass --overwrite to replace it")


def same_file(a: Path, b: Path) -> bool:
    """True when `a` and `b` name one file (through links and `..` too), or would."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return a.resolve() == b.resolve()


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside `path` to write to; it replaces `path` when the block ends without error.

    On error or interrupt nothing is left: no temporary file, no new folder.
    """
    made_folders = _make_folders(path.parent)
    temp = path.with_name(f".{path.stem}{TEMP_MARK}{secrets.token_hex(4)}{path.suffix}")
    leftovers = [str(temp), str(temp) + BLENDER_SAVE_SUFFIX]
    _hold(leftovers)
    committed = False
    try:
        yield temp
        if not temp.is_file():
            raise CommandError(f"nothing was written for {path}")
        with _signals_deferred():
            os.replace(temp, path)
            committed = True
    finally:
        for leftover in leftovers:
            Path(leftover).unlink(missing_ok=True)
        _release(leftovers)
        if not committed:
            for folder in reversed(made_folders):
                try:
                    folder.rmdir()
                except OSError:  # something else wrote into it meanwhile: not ours to remove
                    break


def _make_folders(folder: Path) -> list[Path]:
    """Create `folder` and its missing parents; return those made, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    missing.reverse()
    for made in missing:
        made.mkdir()
    return missing


def _hold(paths: list[str]) -> None:
    _tell_watchdog("+", paths)


def _release(paths: list[str]) -> None:
    _tell_watchdog("-", paths)


def _tell_watchdog(sign: str, paths: list[str]) -> None:
    global _watchdog
    if _watchdog is None or _watchdog.poll() is not None:
        # Its own session: Ctrl-C and group kills aimed at us do not reach it.
        _watchdog = subprocess.Popen(
            [sys.executable, "-I", "-c", _WATCHDOG],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            start_new_session=True,
            text=True,
        )
    _watchdog.stdin.write("".join(f"{sign}{json.dumps(path)}\n" for path in paths))
    _watchdog.stdin.flush()


# -- interrupts ------------------------------------------------------------------------

_CAUGHT = (signal.SIGINT, signal.SIGTERM)
_deferring = False
_pending: int | None = None
_received: int | None = None  # the last signal within `interrupts_raise`


def _on_signal(signum: int, frame) -> None:
    global _pending, _received
    _received = signum
    if _deferring:
        _pending = signum
        return
    raise Interrupted(signum)


def raise_if_interrupted() -> None:
    """Raise Interrupted if a signal came. Blender turns an exception inside an operator into a
    RuntimeError; callers check this before taking such an error for a problem with the file."""
    if _received is not None:
        raise Interrupted(_received)


@contextmanager
def interrupts_raise() -> Iterator[None]:
    """Within: SIGINT and SIGTERM raise Interrupted (in the main thread; elsewhere this does nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    global _received
    _received = None
    previous = {signum: signal.signal(signum, _on_signal) for signum in _CAUGHT}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            if handler is not None:  # None: a handler not set from Python (Blender's own); ours stays
                signal.signal(signum, handler)


@contextmanager
def _signals_deferred() -> Iterator[None]:
    """Within: a signal waits until the block is done, then raises."""
    global _deferring, _pending
    _deferring, _pending = True, None
    try:
        yield
    finally:
        _deferring, pending = False, _pending
        if pending is not None:
            raise Interrupted(pending)
