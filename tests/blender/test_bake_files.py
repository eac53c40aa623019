"""A bake killed or interrupted at any moment loses no file and leaves no temporary file behind.

Each case runs `python -m blade_slice bake` as a real process, in its own
session, replacing an older output, and signals it at a chosen moment: while
Blender starts, while the input loads, while the pieces are cut, and while the
output is being written (the moment its temporary file appears). Afterwards
the folder holds exactly the input and the output, and the output is either
the old file, byte for byte, or a complete new one.
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.pipeline.file_safety import TEMP_MARK  # noqa: E402
from tests.support.bake_command import ROOT, bake_command  # noqa: E402

OLD_OUTPUT = b"the previous bake, which must survive"
CLEANUP_SECONDS = 10  # the watchdog removes a killed writer's temporary files within this
GLB_MAGIC = b"glTF"


@pytest.fixture(scope="module")
def heavy_input(tmp_path_factory) -> Path:
    """A .blend whose bake takes long enough to be caught at each stage (a dense sphere, written big)."""
    path = tmp_path_factory.mktemp("heavy") / "dense.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=384, ring_count=192)  # the .glb write must last a while
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def start_bake(source: Path, output: Path) -> subprocess.Popen:
    return subprocess.Popen(
        bake_command(source, "-o", output, "--pieces", 3, "--no-physics", "--overwrite", "--quiet"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def temporary_files(folder: Path) -> list[str]:
    return [name for name in os.listdir(folder) if TEMP_MARK in name]


def wait_for(condition, process: subprocess.Popen, timeout: float = 120.0) -> bool:
    """Poll `condition` until it holds (True) or the process ends first (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        if process.poll() is not None:
            return False
        time.sleep(0.001)
    raise AssertionError("the bake neither reached the moment nor ended")


def is_complete(output: Path) -> bool:
    """A whole file: a GLB whose header's length is the file's, or a .blend Blender opens."""
    data = output.read_bytes()
    if output.suffix == ".glb":
        return data[:4] == GLB_MAGIC and struct.unpack("<I", data[8:12])[0] == len(data)
    try:
        opened = bpy.ops.wm.open_mainfile(filepath=str(output), load_ui=False)
    except RuntimeError:  # a truncated file
        return False
    return opened == {"FINISHED"} and len(bpy.data.objects) == 3


def check_folder_after(folder: Path, output: Path) -> str:
    """Wait for the watchdog, then: only the output is there; returns 'old' or 'new'."""
    deadline = time.monotonic() + CLEANUP_SECONDS
    while temporary_files(folder) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert sorted(os.listdir(folder)) == [output.name], os.listdir(folder)
    if output.read_bytes() == OLD_OUTPUT:
        return "old"
    assert is_complete(output)
    return "new"


# The moments: seconds after the start, or "writing" for when the temporary file appears.
MOMENTS = [0.3, 2.5, 4.5, "writing", "writing+0.02"]


@pytest.mark.parametrize("suffix", [".glb", ".blend"])
@pytest.mark.parametrize("moment", MOMENTS)
def test_a_kill_at_any_moment_leaves_the_old_file_or_the_new(heavy_input, tmp_path, suffix, moment):
    output = tmp_path / f"pieces{suffix}"
    output.write_bytes(OLD_OUTPUT)
    process = start_bake(heavy_input, output)
    if isinstance(moment, str):
        wait_for(lambda: temporary_files(tmp_path), process)
        time.sleep(float(moment.partition("+")[2] or 0))
    else:
        time.sleep(moment)
    process.kill()
    process.communicate()
    assert check_folder_after(tmp_path, output) in ("old", "new")


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("suffix", [".glb", ".blend"])
def test_an_interrupt_while_writing_exits_with_nothing_written(heavy_input, tmp_path, signum, code, suffix):
    output = tmp_path / f"pieces{suffix}"
    output.write_bytes(OLD_OUTPUT)
    process = start_bake(heavy_input, output)
    assert wait_for(lambda: temporary_files(tmp_path), process), "the bake ended before it wrote"
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == code, stderr
    assert stderr.strip().splitlines() == ["python -m blade_slice bake: interrupted; nothing half-written was left"]
    assert check_folder_after(tmp_path, output) == "old"


def test_an_interrupted_batch_stops_its_workers_and_leaves_only_whole_files(heavy_input, tmp_path):
    assets, out = tmp_path / "assets", tmp_path / "out"
    assets.mkdir()
    for index in range(3):
        (assets / f"dense_{index}.blend").write_bytes(heavy_input.read_bytes())
    options = ["--jobs", 2, "--pieces", 3, "--no-physics", "--report", tmp_path / "report.json"]
    batch = subprocess.Popen(
        bake_command(assets, "-o", out, *options),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    assert wait_for(lambda: out.exists() and temporary_files(out), batch), "the batch ended before it wrote"
    batch.send_signal(signal.SIGINT)  # to the batch alone: it must stop its workers itself
    _, stderr = batch.communicate(timeout=120)
    assert batch.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == "python -m blade_slice bake: interrupted; nothing half-written was left"
    deadline = time.monotonic() + CLEANUP_SECONDS
    while out.exists() and temporary_files(out) and time.monotonic() < deadline:
        time.sleep(0.05)
    outputs = list(out.iterdir()) if out.exists() else []  # the folder goes too when nothing was finished
    assert [path.name for path in outputs if TEMP_MARK in path.name] == []
    assert all(is_complete(output) for output in outputs)  # those finished before the interrupt
    assert len(outputs) < 3 and not (tmp_path / "report.json").exists()
    workers = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout.split()
    assert workers == []
