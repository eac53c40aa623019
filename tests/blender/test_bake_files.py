"""A bake interrupted, killed or raced at any stage loses no file and leaves no temporary file behind.

Each case runs `python -m blade_slice bake` as a real process, in its own session.
The stage hook (`BLADE_SLICE_STOP_AT`, pipeline/stages.py) makes the bake signal
itself at a named stage, so no case depends on a moment on a clock. Afterwards the
folder holds the input and the output only, and the output is the old file, byte
for byte, or a complete new one (only once the stage "renamed" is passed).
"""

from __future__ import annotations

import os
import random
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.pipeline import file_safety  # noqa: E402
from blade_slice.pipeline.cli import interrupted_line  # noqa: E402
from blade_slice.pipeline.file_safety import TEMP_MARK  # noqa: E402
from blade_slice.pipeline.stages import STAGES, STOP_ENV  # noqa: E402
from tests.support.bake_command import ROOT, bake_command  # noqa: E402

pytestmark = pytest.mark.slow

OLD_OUTPUT = b"the previous bake, which must survive"
CLEANUP_SECONDS = 10  # the watchdog removes a killed writer's temporary files within this
GLB_MAGIC = b"glTF"
BAKE_STAGES = [stage for stage in STAGES if not stage.startswith("batch-")]
AFTER_THE_RENAME = BAKE_STAGES[BAKE_STAGES.index("renamed") :]
INTERRUPTS = 100 if os.environ.get("BLADE_SLICE_HYPOTHESIS") == "thorough" else 20
PIECES = 3


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("source") / "cube.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def start_bake(source: Path, output: Path, stop_at: str | None = None, *extra) -> subprocess.Popen:
    environment = {key: value for key, value in os.environ.items() if key != STOP_ENV}
    if stop_at:
        environment[STOP_ENV] = stop_at
    return subprocess.Popen(
        bake_command(source, "-o", output, "--pieces", PIECES, "--no-physics", "--quiet", *extra),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env=environment,
    )


def temporary_files(folder: Path) -> list[str]:
    return [name for name in os.listdir(folder) if TEMP_MARK in name]


def is_complete(output: Path) -> bool:
    """A whole file: a GLB whose header's length is the file's, or a .blend Blender opens."""
    data = output.read_bytes()
    if output.suffix == ".glb":
        return data[:4] == GLB_MAGIC and struct.unpack("<I", data[8:12])[0] == len(data)
    try:
        opened = bpy.ops.wm.open_mainfile(filepath=str(output), load_ui=False)
    except RuntimeError:  # a truncated file
        return False
    return opened == {"FINISHED"} and len(bpy.data.objects) == PIECES


def wait_until(condition, what: str) -> None:
    """Wait for an outcome (not for a moment): the watchdog's clean-up, workers ending."""
    deadline = time.monotonic() + CLEANUP_SECONDS
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)  # polls an outcome


def output_state(folder: Path, output: Path, others: tuple[str, ...] = ()) -> str:
    """After the watchdog: only the output (and `others`) is there; returns 'old', 'new' or 'none'."""
    wait_until(lambda: not temporary_files(folder), f"temporary files left: {os.listdir(folder)}")
    names = sorted(set(os.listdir(folder)) - set(others))
    if not names:
        return "none"
    assert names == [output.name], names
    if output.read_bytes() == OLD_OUTPUT:
        return "old"
    assert is_complete(output)
    return "new"


def test_interrupts_at_random_stages_end_with_130_or_143_and_one_line(source, tmp_path):
    """From the first line to the exit: an exit code a farm can retry on, one line, no half-made file."""
    chooser = random.Random(20)
    for run in range(INTERRUPTS):
        stage, signum = chooser.choice(BAKE_STAGES), chooser.choice([signal.SIGINT, signal.SIGTERM])
        folder = tmp_path / str(run)
        folder.mkdir()
        output = folder / f"pieces{chooser.choice(['.glb', '.blend'])}"
        had_old = chooser.random() < 0.5
        if had_old:
            output.write_bytes(OLD_OUTPUT)
        process = start_bake(source, output, f"{stage}:{signum.name[3:]}", "--overwrite")
        _, stderr = process.communicate(timeout=300)
        case = f"run {run}: {signum.name} at {stage}: {stderr}"
        assert process.returncode == 128 + signum, case
        *before, last = stderr.splitlines()
        assert last == interrupted_line(), case
        if stage == "exit":  # the work was done and reported before the signal came
            assert [line.split(" pieces from ")[0] for line in before] == [str(PIECES)], case
        else:
            assert before == [], case
        state = output_state(folder, output)
        allowed = {"old" if had_old else "none"} | ({"new"} if stage in AFTER_THE_RENAME else set())
        assert state in allowed, case


@pytest.mark.parametrize("stage", ["loading", "cutting", "saving", "saved", "renamed"])
def test_a_kill_at_any_stage_leaves_the_old_file_or_the_new(source, tmp_path, stage):
    output = tmp_path / "pieces.blend"
    output.write_bytes(OLD_OUTPUT)
    process = start_bake(source, output, f"{stage}:KILL", "--overwrite")
    process.communicate(timeout=300)
    assert process.returncode == -signal.SIGKILL
    assert output_state(tmp_path, output, others=(source.name,)) == ("new" if stage == "renamed" else "old")


def test_of_two_bakes_to_one_output_one_writes_and_the_other_says_why(source, tmp_path):
    output = tmp_path / "pieces.glb"
    first = start_bake(source, output, "cutting:STOP")  # holds the claim, stopped mid-bake
    try:
        os.waitpid(first.pid, os.WUNTRACED)
        second = start_bake(source, output)
        _, stderr = second.communicate(timeout=60)
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 1
    assert stderr.splitlines() == [
        f"python -m blade_slice bake: error: output {output} is being written by another bake; "
        "wait for it or name another output"
    ]
    _, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    assert is_complete(output) and temporary_files(tmp_path) == []
    third = start_bake(source, output)  # afterwards: the output exists
    _, stderr = third.communicate(timeout=300)
    assert third.returncode == 1 and "already exists; pass --overwrite" in stderr


def batch_of_three(source: Path, tmp_path: Path, stop_at: str) -> tuple[subprocess.Popen, Path]:
    assets, out = tmp_path / "assets", tmp_path / "out"
    assets.mkdir()
    for index in range(3):
        (assets / f"cube_{index}.blend").write_bytes(source.read_bytes())
    environment = {**os.environ, STOP_ENV: stop_at}
    batch = subprocess.Popen(
        bake_command(
            assets, "-o", out, "--jobs", 2, "--pieces", PIECES, "--no-physics", "--report", tmp_path / "r.json"
        ),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env=environment,
    )
    return batch, out


def workers_of(out: Path) -> list[str]:
    return subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout.split()


def assert_only_whole_files(out: Path) -> None:
    if out.exists():
        wait_until(lambda: not temporary_files(out), f"temporary files left: {os.listdir(out)}")
        assert all(is_complete(output) for output in out.iterdir())  # those finished before the end


def test_an_interrupted_batch_stops_its_workers_and_leaves_only_whole_files(source, tmp_path):
    batch, out = batch_of_three(source, tmp_path, "batch-collected:INT")  # after the first asset
    _, stderr = batch.communicate(timeout=300)
    assert batch.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == interrupted_line()
    assert workers_of(out) == []
    assert_only_whole_files(out)
    assert len(list(out.iterdir())) < 3 and not (tmp_path / "r.json").exists()


def test_workers_die_with_a_killed_batch(source, tmp_path):
    batch, out = batch_of_three(source, tmp_path, "batch-launched:KILL")  # right after the first launch
    batch.communicate(timeout=300)
    assert batch.returncode == -signal.SIGKILL
    wait_until(lambda: workers_of(out) == [], "a worker outlived its batch")
    assert_only_whole_files(out)


def test_a_folder_another_bake_makes_meanwhile_is_shared_and_left_to_it(tmp_path, monkeypatch):
    # Two workers of a batch write into one new output folder: the one that finds it made between its look and
    # its mkdir writes into it, and when its bake fails it removes only what it made itself.
    outer, inner = tmp_path / "out", tmp_path / "out" / "props"
    real_mkdir = Path.mkdir

    def made_meanwhile(folder, *args, **kwargs):
        if folder == inner:
            real_mkdir(folder)  # the other worker's
        return real_mkdir(folder, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", made_meanwhile)
    with file_safety.atomic_output(inner / "crate.blend") as temp:
        temp.write_bytes(b"baked")
    assert (inner / "crate.blend").read_bytes() == b"baked"
    (inner / "crate.blend").unlink()
    inner.rmdir()
    outer.rmdir()
    with pytest.raises(RuntimeError), file_safety.atomic_output(inner / "barrel.blend"):
        raise RuntimeError("the bake failed")
    assert inner.is_dir() and not any(inner.iterdir())  # the other worker's folder stays
    assert outer.is_dir()  # made by this one, but not empty: the other's folder is in it
