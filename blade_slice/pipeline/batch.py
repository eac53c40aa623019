"""Baking many assets: which outputs to make, one worker process per asset, the report. Needs no Blender.

Each asset is baked by the same command a farm task runs (`commands`): a fresh
Blender per asset, so one asset's failure or memory never reaches another.
A worker writes its result as JSON (`--report`); the launch time and the
worker's own start time give Blender's start-up cost per asset.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from ..cut.errors import CommandError
from . import file_safety, interrupts, marks, stages
from .bake_options import INPUT_SUFFIXES, BakeOptions, check_paths
from .progress import ProgressBar

CLI_COMMAND_ID = "blade_slice"  # `blender -c blade_slice ...`
POLL_SECONDS = 0.02
# Status of an asset in the report.
BAKED, UP_TO_DATE, FAILED = "baked", "up to date", "failed"


@dataclass
class Asset:
    input: Path
    output: Path
    seed_name: str = ""  # what its seed comes from, with --seed: its path relative to the batch's folder
    replace: bool = False  # the output exists and is to be replaced
    status: str = ""  # set when decided: BAKED, UP_TO_DATE or FAILED
    error: str | None = None
    result: dict[str, Any] = field(default_factory=dict)  # the worker's BakeResult, as JSON
    seconds: float | None = None  # launch to exit
    startup_seconds: float | None = None  # launch to the start of the bake: Blender's start-up

    def to_json(self) -> dict[str, Any]:
        return {
            "input": str(self.input),
            "output": str(self.output),
            "status": self.status,
            "pieces": self.result.get("pieces", 0),
            "object_pieces": self.result.get("object_pieces", {}),  # the pieces each object became
            "seconds": self.seconds,
            "startup_seconds": self.startup_seconds,
            "bake_seconds": self.result.get("bake_seconds"),
            "seed": self.result.get("seed"),
            "error": self.error,
            "started_at": self.result.get("started_at"),
            "disarmed": self.result.get("disarmed", []),
            "skipped": self.result.get("skipped", []),
        }


def default_jobs() -> int:
    """The CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def is_batch(inputs: Sequence[Path]) -> bool:
    """Several inputs or a folder: OUTPUT is a folder. One file: OUTPUT is the file to write."""
    return len(inputs) != 1 or inputs[0].is_dir()


def plan(
    inputs: Sequence[Path],
    output: Path,
    *,
    suffix: str | None = None,
    recursive: bool = False,
    glob: str | None = None,
    overwrite: bool = False,
    resume: bool = False,
    notes: list[str] | None = None,
) -> list[Asset]:
    """The assets to bake and where each goes; raises CommandError before any work when that cannot work.

    An existing output is replaced with `overwrite`, kept when up to date with
    `resume` (else baked again), and otherwise fails its asset. A batch leaves out
    files a bake wrote (they carry its mark) and says so in `notes`.
    """
    notes = [] if notes is None else notes
    if is_batch(inputs):
        if output.exists() and not output.is_dir():
            raise CommandError(f"output {output} must be a folder when baking several assets")
        pairs = _batch_outputs(inputs, output, suffix or ".blend", recursive, glob, notes)
    else:
        if suffix is not None:
            raise CommandError("--format is for batches; for one file the suffix of -o says the format")
        pairs = [(inputs[0], output, inputs[0].name)]
    all_inputs = [source for source, _, _ in pairs]
    assets = []
    for source, target, seed_name in pairs:
        asset = Asset(source, target, seed_name)
        check_paths(source, target, all_inputs, overwrite=True)
        if os.path.lexists(target):  # a dangling symlink too
            if resume and _up_to_date(source, target):
                asset.status = UP_TO_DATE
                asset.result = {"pieces": (marks.read_mark(target) or {}).get("pieces", 0)}
            elif overwrite or resume:
                asset.replace = True
            else:
                asset.status = FAILED
                asset.error = f"output {target} already exists; pass --overwrite to replace it"
        assets.append(asset)
    return assets


def _batch_outputs(
    inputs: Sequence[Path], output: Path, suffix: str, recursive: bool, glob: str | None, notes: list[str]
) -> list[tuple[Path, Path, str]]:
    """(input, output, seed name) per asset: a folder's assets are named by their path relative to it."""
    pairs: list[tuple[Path, Path, str]] = []
    seen: dict[str, tuple[Path, Path]] = {}
    for given in inputs:
        if given.is_dir():
            files = sorted(
                path for path in _found(given, recursive, glob or "*", notes) if _is_asset(path, given, output)
            )
            for path in files:
                relative = path.relative_to(given)
                pairs.append((path, (output / relative).with_suffix(suffix), relative.as_posix()))
        else:
            pairs.append((given, output / given.with_suffix(suffix).name, given.name))
    unique = []
    for source, target, seed_name in pairs:
        key = os.path.normcase(os.path.abspath(target))
        if key in seen:
            if file_safety.same_file(seen[key][0], source):
                continue  # the same file named twice
            raise CommandError(f"{seen[key][0]} and {source} would both be baked to {target}")
        if source.is_file() and marks.read_mark(source) is not None:
            notes.append(f"{source} is the output of a bake (it carries the bake's mark); left out")
            continue
        seen[key] = (source, target)
        unique.append((source, target, seed_name))
    if not unique:
        raise CommandError(
            f"no assets to bake in {', '.join(map(str, inputs))}"
            f" (looked for {glob or ', '.join(INPUT_SUFFIXES)}{', recursively' if recursive else ''})"
        )
    return unique


def _found(root: Path, recursive: bool, pattern: str, notes: list[str]) -> Iterator[Path]:
    """The files in `root` matching `pattern`; with `recursive`, in its subfolders too, through symlinked
    folders, each real folder once (a link to one already searched, a loop say, is skipped with a note)."""
    if not recursive:
        yield from root.glob(pattern)
        return
    searched: set[Path] = set()
    for folder, subfolders, files in os.walk(root, followlinks=True):
        here = Path(folder)
        real = here.resolve()
        if real in searched:
            notes.append(f"{here} leads to {real}, which was searched already; skipped")
            subfolders.clear()
            continue
        searched.add(real)
        subfolders[:] = sorted(name for name in subfolders if not name.startswith("."))
        for name in files:
            path = here / name
            if path.relative_to(root).match(pattern):
                yield path


def _is_asset(path: Path, root: Path, output: Path) -> bool:
    """A known input format, not hidden (temporary files are), and not inside the output folder."""
    relative = path.relative_to(root)
    if any(part.startswith(".") for part in relative.parts) or not path.is_file():
        return False
    if path.suffix.lower() not in INPUT_SUFFIXES:
        return False
    return not (output.exists() and path.resolve().is_relative_to(output.resolve()))


def _up_to_date(source: Path, target: Path) -> bool:
    return target.stat().st_mtime >= source.stat().st_mtime


# -- commands --------------------------------------------------------------------------


def command_prefix() -> list[str]:
    """How to start a bake in a new process: this Blender with the installed extension, or this Python."""
    bpy = sys.modules.get("bpy")
    binary = getattr(getattr(bpy, "app", None), "binary_path", "")
    if binary:  # a real Blender: its extension has registered `-c blade_slice`
        return [binary, "--background", "--command", CLI_COMMAND_ID]
    return [sys.executable, "-m", __package__.rpartition(".")[0]]  # the blade_slice package


def command(asset: Asset, options: BakeOptions, prefix: Sequence[str], extra: Sequence[str] = ()) -> list[str]:
    """The command line that bakes `asset` on its own, as a farm task runs it: absolute paths, and the input
    after `--` (a file may be called `-dash.obj`)."""
    output = f"--output={os.path.abspath(asset.output)}"
    seed_name = f"--seed-name={asset.seed_name or asset.input.name}"
    return [*prefix, "bake", output, *options.flags(), seed_name, *extra, "--", os.path.abspath(asset.input)]


def list_commands(assets: list[Asset], options: BakeOptions, extra: Sequence[str] = ()) -> list[str]:
    """One shell command line per asset still to bake; `extra`: flags each passes on (--resume, --overwrite)."""
    prefix = command_prefix()
    return [" ".join(map(shell_quote, command(asset, options, prefix, extra))) for asset in assets if not asset.status]


def shell_quote(argument: str) -> str:
    """`argument` quoted for a POSIX shell, on one line: with a control character (a newline in a file name)
    in $'...' (POSIX.1-2024; bash, zsh, ksh, busybox), else as shlex quotes it."""
    if not any(ord(character) < 32 or ord(character) == 127 for character in argument):
        return shlex.quote(argument)
    escaped = "".join(
        f"\\x{ord(c):02x}" if ord(c) < 32 or ord(c) == 127 else "\\" + c if c in "\\'" else c for c in argument
    )
    return f"$'{escaped}'"


# -- running ---------------------------------------------------------------------------


def run(assets: list[Asset], options: BakeOptions, jobs: int, progress: bool = True) -> float:
    """Bake every asset not yet decided, `jobs` at a time; fills in each asset. Returns the seconds taken.

    On an interrupt the running workers are stopped (each removes what it half-made).
    """
    began = time.perf_counter()
    prefix = command_prefix()
    environment = dict(os.environ)
    if prefix[:2] == [sys.executable, "-m"]:  # this Python: the package's folder must be importable from anywhere
        root = str(Path(__file__).resolve().parents[1])
        environment["PYTHONPATH"] = os.pathsep.join(filter(None, [root, environment.get("PYTHONPATH")]))
    waiting = [asset for asset in assets if not asset.status]
    bar = ProgressBar("assets", len(assets), unit="assets", enabled=progress)
    finished, baked = 0, 0
    names = ShortNames(assets)

    def done(asset: Asset) -> None:
        nonlocal finished, baked
        finished += 1
        baked += any(asset is a for a in to_bake)
        left = _seconds_left(time.perf_counter() - began, baked, sum(not a.status for a in to_bake))
        if progress or asset.status == FAILED:  # --quiet keeps the errors
            bar.print(_line(asset, finished, len(assets), names, left))
        bar.update(finished)

    to_bake = list(waiting)

    for asset in assets:
        if asset.status:
            done(asset)
    running: dict[subprocess.Popen[bytes], tuple[Asset, float, Path]] = {}
    with tempfile.TemporaryDirectory(prefix="blade_slice_batch_") as scratch:
        try:
            while waiting or running:
                while waiting and len(running) < jobs:
                    asset = waiting.pop(0)
                    report = Path(scratch) / f"{len(waiting)}.json"  # unique: fewer wait each time
                    launched = time.time()
                    extra = ["--quiet", "--report", str(report), *(["--overwrite"] if asset.replace else [])]
                    with open(report.with_suffix(".log"), "wb") as log:
                        worker = subprocess.Popen(
                            command(asset, options, prefix, extra),
                            stdin=subprocess.DEVNULL,
                            stdout=log,
                            stderr=subprocess.STDOUT,
                            env=environment,
                            process_group=0,  # its own group: stopped as a whole, never by a stray terminal signal
                            preexec_fn=_dies_with(os.getpid()),
                        )
                    running[worker] = (asset, launched, report)
                    stages.reached("batch-launched")
                time.sleep(POLL_SECONDS)
                interrupts.checkpoint()
                for worker in [w for w in running if w.poll() is not None]:
                    asset, launched, report = running.pop(worker)
                    _collect(asset, worker.returncode, launched, report)
                    done(asset)
                    stages.reached("batch-collected")
        finally:
            for worker in running:  # each removes what it half-made
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(worker.pid, signal.SIGTERM)
            for worker in running:
                worker.wait()
            bar.close()
    return time.perf_counter() - began


PR_SET_PDEATHSIG = 1  # linux/prctl.h
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform == "linux" else None


def _dies_with(parent: int) -> Callable[[], None] | None:
    """What a worker runs before it starts: ask the kernel for SIGTERM when `parent` dies (even by kill -9),
    and leave at once if it already has. Linux only; elsewhere the batch's own clean-up stops them."""
    if _LIBC is None:
        return None
    libc = _LIBC

    def arm() -> None:
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:
            os._exit(interrupts.EXIT_INTERRUPTED + signal.SIGTERM)

    return arm


def _collect(asset: Asset, code: int, launched: float, report: Path) -> None:
    asset.seconds = time.time() - launched
    entries = json.loads(report.read_text())["assets"] if report.exists() else []
    if entries:
        asset.result = entries[0]
        asset.error = asset.result.get("error")
        if asset.result.get("started_at"):
            asset.startup_seconds = datetime.fromisoformat(asset.result["started_at"]).timestamp() - launched
    if code == 0 and asset.error is None:
        asset.status = BAKED
        return
    asset.status = FAILED
    if asset.error is None:  # the worker ended before it could say why: its last line does
        lines = report.with_suffix(".log").read_text(errors="replace").strip().splitlines()
        asset.error = f"worker exited with code {code}" + (f": {lines[-1]}" if lines else "")


class ShortNames:
    """Inputs and outputs named from the folder all inputs share, and the one all outputs share (lines stay
    short with long absolute paths)."""

    def __init__(self, assets: list[Asset]) -> None:
        self.inputs = _common_folder([a.input for a in assets])
        self.outputs = _common_folder([a.output for a in assets])

    def __call__(self, asset: Asset) -> tuple[str, str]:
        return os.path.relpath(asset.input, self.inputs), os.path.relpath(asset.output, self.outputs)


def _common_folder(paths: list[Path]) -> str:
    return os.path.commonpath([os.path.dirname(os.path.abspath(path)) for path in paths])


def _seconds_left(elapsed: float, baked: int, remaining: int) -> float | None:
    """The time the remaining bakes take at the pace so far (None before the first)."""
    return elapsed / baked * remaining if baked else None


def _line(asset: Asset, done: int, total: int, names: ShortNames, left: float | None) -> str:
    count = f"[{done:>{len(str(total))}}/{total}]"
    source, target = names(asset)
    eta = "" if left is None or done == total else f" (about {left:.0f} s left)"
    if asset.status == FAILED:
        return f"{count} failed      {source}: {asset.error}{eta}"
    if asset.status == UP_TO_DATE:
        return f"{count} up to date  {source} -> {target}{eta}"
    pieces = asset.result.get("pieces", 0)
    return f"{count} baked       {source} -> {target}: {pieces} pieces in {asset.seconds:.1f} s{eta}"


def summary(assets: list[Asset], seconds: float, jobs: int) -> str:
    counts = {status: sum(a.status == status for a in assets) for status in (BAKED, UP_TO_DATE, FAILED)}
    return (
        f"{len(assets)} asset(s) in {seconds:.1f} s with {jobs} job(s): {counts[BAKED]} baked, "
        f"{counts[UP_TO_DATE]} up to date, {counts[FAILED]} failed"
    )


def write_report(path: Path, assets: list[Asset], seconds: float, jobs: int) -> None:
    """The JSON report, written atomically (an old report is replaced)."""
    startups = [a.startup_seconds for a in assets if a.startup_seconds is not None]
    report = {
        "seconds": seconds,
        "jobs": jobs,
        "baked": sum(a.status == BAKED for a in assets),
        "up_to_date": sum(a.status == UP_TO_DATE for a in assets),
        "failed": sum(a.status == FAILED for a in assets),
        "mean_startup_seconds": sum(startups) / len(startups) if startups else None,
        "assets": [a.to_json() for a in assets],
    }
    with file_safety.atomic_output(path) as temp:
        temp.write_text(json.dumps(report, indent=1) + "\n")
