"""Outputs that are never lost, half-written or written by two bakes at once.

- `check_output` refuses, before any work, an output that is a folder, lies under
  a file, is one of the inputs, already exists (also as a dangling symlink; unless
  overwriting), or whose name, with the temporary suffix, is too long.
- `atomic_output` claims the output: a lock file beside it, created with O_EXCL
  and held with `flock` until the end, so a second bake to the same output is
  refused at once. It hands out a temporary name (also created with O_EXCL); once
  that is written, one rename puts it in place (a hard link when not overwriting,
  which fails rather than replace a file that appeared meanwhile).
- A kill that no code can catch (SIGKILL) cannot clean up after itself, so a
  small watchdog process holds the temporary names and the lock and removes them
  when this process ends, however it ends (its end of a pipe closes).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import secrets
import subprocess
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..cut.errors import CommandError
from .interrupts import exit_code, interrupts_raise  # noqa: F401  (the demo takes them from here)

TEMP_MARK = ".blade-tmp-"
LOCK_SUFFIX = f"{TEMP_MARK}lock"
# Blender's own save writes `<name>@` first, then renames it to `<name>`, keeping what was there as `<name>1`.
BLENDER_SAVE_SUFFIXES = ("@", "1")
TEMP_HEX_DIGITS = 8
# What the longest name made beside the output (its temporary file, then Blender's `@` copy) adds to its name.
TEMP_NAME_EXTRA = len(f".{TEMP_MARK}") + TEMP_HEX_DIGITS + max(map(len, BLENDER_SAVE_SUFFIXES))
NAME_MAX, PATH_MAX = 255, 4096  # Linux's, when the file system does not say

# The watchdog reads "+path" / "-path" lines (JSON strings) until its stdin closes,
# then removes whatever is still held; a lock once it holds it itself (the dead bake's
# descriptors close one by one: the pipe may close before the lock is let go).
_WATCHDOG = f"""
import fcntl, json, os, sys
held = set()
for line in sys.stdin:
    path = json.loads(line[1:])
    (held.add if line[0] == "+" else held.discard)(path)
for path in held:
    try:
        if path.endswith({LOCK_SUFFIX!r}):
            fd = os.open(path, os.O_RDONLY)
            fcntl.flock(fd, fcntl.LOCK_EX)
            if os.fstat(fd).st_ino != os.stat(path).st_ino:
                continue
        os.unlink(path)
    except OSError:
        pass
"""
_watchdog: subprocess.Popen[str] | None = None


def check_output(output: Path, inputs: Iterable[Path], overwrite: bool = False) -> None:
    """Raise CommandError when writing `output` would lose a file or cannot work."""
    check_name_lengths(output, "output", extra=TEMP_NAME_EXTRA)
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
    if not overwrite:
        refuse_existing(output)


def refuse_existing(output: Path) -> None:
    if output.is_symlink():
        target = os.readlink(output)
        state = "a symlink to" if output.exists() else "a dangling symlink to"
        raise CommandError(f"output {output} already exists ({state} {target}); pass --overwrite to replace it")
    if os.path.lexists(output):
        raise CommandError(f"output {output} already exists; pass --overwrite to replace it")


def check_name_lengths(path: Path, role: str, extra: int = 0) -> None:
    """Raise CommandError when a name in `path` (its last one `extra` bytes longer) or the whole path is too long."""
    folder = Path(os.path.abspath(path)).parent
    while not os.path.isdir(folder) and folder != folder.parent:  # isdir: False for a name too long, too
        folder = folder.parent
    name_max, path_max = _limit(folder, "PC_NAME_MAX", NAME_MAX), _limit(folder, "PC_PATH_MAX", PATH_MAX)
    parts = path.parts
    for index, part in enumerate(parts):
        size = len(os.fsencode(part)) + (extra if index == len(parts) - 1 else 0)
        if size > name_max:
            added = f" with the {extra} bytes of the bake's temporary name" if extra and index == len(parts) - 1 else ""
            raise CommandError(
                f"{role} name {part[:40]}... is too long: {size} bytes{added}, the file system allows {name_max}"
            )
    size = len(os.fsencode(os.path.abspath(path))) + extra
    if size >= path_max:
        raise CommandError(f"{role} path is too long: {size} bytes, the file system allows {path_max - 1}")


def _limit(folder: Path, name: str, default: int) -> int:
    try:
        return os.pathconf(folder, name)
    except (OSError, ValueError):
        return default


def same_file(a: Path, b: Path) -> bool:
    """True when `a` and `b` name one file (through links and `..` too), or would."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        pass
    try:
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):  # a symlink loop: it names no file
        return os.path.abspath(a) == os.path.abspath(b)


@contextmanager
def atomic_output(path: Path, overwrite: bool = True) -> Iterator[Path]:
    """Claim `path` and yield a temporary path beside it to write to; it becomes `path` when the block ends
    without error. Without `overwrite` an existing `path` is refused, when claimed and when renamed.

    On error or interrupt nothing is left: no temporary file, no lock, no new folder.
    """
    made_folders = _make_folders(path.parent)
    lock = path.with_name(f".{path.name}{LOCK_SUFFIX}")
    temp = path.with_name(f".{path.stem}{TEMP_MARK}{secrets.token_hex(TEMP_HEX_DIGITS // 2)}{path.suffix}")
    leftovers = [str(lock), str(temp), *(str(temp) + suffix for suffix in BLENDER_SAVE_SUFFIXES)]
    _hold(leftovers)
    committed = False
    try:
        with _claim(lock, path):
            if not overwrite:
                refuse_existing(path)
            os.close(os.open(temp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
            yield temp
            if not temp.is_file() or temp.stat().st_size == 0:
                raise CommandError(f"nothing was written for {path}")
            _commit(temp, path, overwrite)
            committed = True
    finally:
        for leftover in leftovers[1:]:
            Path(leftover).unlink(missing_ok=True)
        _release(leftovers)
        if not committed:
            for folder in reversed(made_folders):
                try:
                    folder.rmdir()
                except OSError:  # something else wrote into it meanwhile: not ours to remove
                    break


@contextmanager
def _claim(lock: Path, output: Path) -> Iterator[None]:
    """Hold `lock` (made with O_EXCL, locked with flock) within; a lock left by a killed bake is taken over."""
    while True:
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                fd = os.open(lock, os.O_WRONLY)
            except FileNotFoundError:  # its holder just let it go
                continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise CommandError(
                f"output {output} is being written by another bake; wait for it or name another output"
            ) from None
        try:
            if os.fstat(fd).st_ino == os.stat(lock).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # the file was replaced between open and flock: try again
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)  # before the lock goes: a waiting bake then finds no file, or a new one
        os.close(fd)


def _commit(temp: Path, path: Path, overwrite: bool) -> None:
    if overwrite:
        os.replace(temp, path)
        return
    try:
        os.link(temp, path)  # fails, instead of replacing, when something made `path` meanwhile
    except FileExistsError:
        raise CommandError(f"output {path} appeared while baking; pass --overwrite to replace it") from None
    except OSError as error:
        if error.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP):
            raise
        refuse_existing(path)  # a file system without hard links: the lock still keeps other bakes out
        os.replace(temp, path)
        return
    temp.unlink()


def _make_folders(folder: Path) -> list[Path]:
    """Create `folder` and its missing parents; return those this call made, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    made = []
    for folder in reversed(missing):
        try:
            folder.mkdir()
        except FileExistsError:  # another bake made it meanwhile (a batch's workers share an output folder)
            continue
        made.append(folder)
    return made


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
    assert _watchdog.stdin is not None
    _watchdog.stdin.write("".join(f"{sign}{json.dumps(path)}\n" for path in paths))
    _watchdog.stdin.flush()
