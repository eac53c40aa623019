"""Baking many assets: which outputs to make, one worker process per asset, the report. Needs no Blender.

Each asset is baked by the same command a farm task runs (`commands`): a fresh
Blender per asset, so one asset's failure or memory never reaches another.
A worker writes its result as JSON (`--report`); the launch time and the
worker's own start time give Blender's start-up cost per asset.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..cut.errors import CommandError
from . import file_safety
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
    replace: bool = False  # the output exists and is to be replaced
    status: str = ""  # set when decided: BAKED, UP_TO_DATE or FAILED
    error: str | None = None
    result: dict = field(default_factory=dict)  # the worker's BakeResult, as JSON
    seconds: float | None = None  # launch to exit
    startup_seconds: float | None = None  # launch to the start of the bake: Blender's start-up

    def to_json(self) -> dict:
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
) -> list[Asset]:
    """The assets to bake and where each goes; raises CommandError before any work when that cannot work.

    An existing output is replaced with `overwrite`, kept when up to date with
    `resume` (else baked again), and otherwise fails its asset.
    """
    if is_batch(inputs):
        if output.exists() and not output.is_dir():
            raise CommandError(f"output {output} must be a folder when baking several assets")
        pairs = _batch_outputs(inputs, output, suffix or ".blend", recursive, glob)
    else:
        if suffix is not None:
            raise CommandError("--format is for batches; for one file the suffix of -o says the format")
        pairs = [(inputs[0], output)]
    all_inputs = [source for source, _ in pairs]
    assets = []
    for source, target in pairs:
        asset = Asset(source, target)
        check_paths(source, target, all_inputs, overwrite=True)
        if target.exists():
            if resume and _up_to_date(source, target):
                asset.status = UP_TO_DATE
            elif overwrite or resume:
                asset.replace = True
            else:
                asset.status = FAILED
                asset.error = f"output {target} already exists; pass --overwrite to replace it"
        assets.append(asset)
    return assets


def _batch_outputs(inputs, output: Path, suffix: str, recursive: bool, glob: str | None) -> list[tuple[Path, Path]]:
    pairs, seen = [], {}
    for given in inputs:
        if given.is_dir():
            found = given.rglob(glob or "*") if recursive else given.glob(glob or "*")
            files = sorted(path for path in found if _is_asset(path, given, output))
            pairs += [(path, (output / path.relative_to(given)).with_suffix(suffix)) for path in files]
        else:
            pairs.append((given, output / given.with_suffix(suffix).name))
    unique = []
    for source, target in pairs:
        key = os.path.normcase(os.path.abspath(target))
        if key in seen:
            if file_safety.same_file(seen[key][0], source):
                continue  # the same file named twice
            raise CommandError(f"{seen[key][0]} and {source} would both be baked to {target}")
        seen[key] = (source, target)
        unique.append((source, target))
    if not unique:
        raise CommandError(
            f"no assets to bake in {', '.join(map(str, inputs))}"
            f" (looked for {glob or ', '.join(INPUT_SUFFIXES)}{', recursively' if recursive else ''})"
        )
    return unique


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
    """The command line that bakes `asset` on its own, as a farm task runs it."""
    return [*prefix, "bake", str(asset.input), "-o", str(asset.output), *options.flags(), *extra]


def list_commands(assets: list[Asset], options: BakeOptions, extra: Sequence[str] = ()) -> list[str]:
    """One shell command line per asset still to bake; `extra`: flags each passes on (--resume, --overwrite)."""
    prefix = command_prefix()
    return [shlex.join(command(asset, options, prefix, extra)) for asset in assets if not asset.status]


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
    finished = 0

    def done(asset: Asset) -> None:
        nonlocal finished
        finished += 1
        if progress:
            bar.print(_line(asset, finished, len(assets)))
        bar.update(finished)

    for asset in assets:
        if asset.status:
            done(asset)
    running: dict[subprocess.Popen, tuple[Asset, float, Path]] = {}
    with tempfile.TemporaryDirectory(prefix="blade_slice_batch_") as scratch:
        try:
            while waiting or running:
                while waiting and len(running) < jobs:
                    asset = waiting.pop(0)
                    report = Path(scratch) / f"{len(waiting)}.json"  # unique: fewer wait each time
                    launched = time.time()
                    with open(report.with_suffix(".log"), "wb") as log:
                        worker = subprocess.Popen(
                            command(
                                asset,
                                options,
                                prefix,
                                ["--quiet", "--report", str(report), *(["--overwrite"] if asset.replace else [])],
                            ),
                            stdin=subprocess.DEVNULL,
                            stdout=log,
                            stderr=subprocess.STDOUT,
                            env=environment,
                        )
                    running[worker] = (asset, launched, report)
                time.sleep(POLL_SECONDS)
                for worker in [w for w in running if w.poll() is not None]:
                    asset, launched, report = running.pop(worker)
                    _collect(asset, worker.returncode, launched, report)
                    done(asset)
        finally:
            for worker in running:
                worker.terminate()
            for worker in running:
                worker.wait()
            bar.close()
    return time.perf_counter() - began


def _collect(asset: Asset, code: int, launched: float, report: Path) -> None:
    asset.seconds = time.time() - launched
    entries = json.loads(report.read_text())["assets"] if report.exists() else []
    if entries:
        asset.result = entries[0]
        asset.error = asset.result.get("error")
        if asset.result.get("started_at"):
            asset.startup_seconds = asset.result["started_at"] - launched
    if code == 0 and asset.error is None:
        asset.status = BAKED
        return
    asset.status = FAILED
    if asset.error is None:  # the worker ended before it could say why: its last line does
        lines = report.with_suffix(".log").read_text(errors="replace").strip().splitlines()
        asset.error = f"worker exited with code {code}" + (f": {lines[-1]}" if lines else "")


def _line(asset: Asset, done: int, total: int) -> str:
    count = f"[{done:>{len(str(total))}}/{total}]"
    if asset.status == FAILED:
        return f"{count} failed      {asset.input}: {asset.error}"
    if asset.status == UP_TO_DATE:
        return f"{count} up to date  {asset.input} -> {asset.output}"
    return (
        f"{count} baked       {asset.input} -> {asset.output}: {asset.result.get('pieces', 0)} pieces"
        f" in {asset.seconds:.1f} s"
    )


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
