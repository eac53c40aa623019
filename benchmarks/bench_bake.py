"""Time a batch bake of 16 assets with --jobs 1 and with --jobs 2; print both and their ratio.

The assets are 16 .blend files, each one UV sphere (a different size per file)
shattered into 24 pieces with rigid bodies. Each run is `python -m blade_slice
bake FOLDER -o OUT --jobs N --report R` as a pipeline would start it; the two
runs alternate (1, 2, 1, 2, ...) so that load from other work on the machine
falls on both alike, and the best of each is compared. Also printed: the CPU
time of all the processes (the same for both when a second job adds no work)
and the report's mean start-up time (launch of a worker to the start of its bake).

Target on a 2-core machine: --jobs 2 takes at most 0.65x the time of --jobs 1.

Run: python benchmarks/bench_bake.py   (with bpy: .venvs/bpy-5.0/bin/python, or python3.11 dev.py bench)
"""

from __future__ import annotations

import json
import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

from tests.support.bake_command import ROOT, bake_command

ASSETS = 16
PIECES = 24
ROUNDS = 2
JOBS = (1, 2)
TARGET = 0.65


def make_assets(folder: pathlib.Path) -> None:
    """In a process of its own, so that this one never imports bpy and each bake starts cold."""
    script = f"""
import bpy
for index in range({ASSETS}):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=1.0 + 0.1 * index)
    bpy.ops.wm.save_as_mainfile(filepath=r"{folder}/asset_%02d.blend" % index, copy=True)
"""
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True)


def children_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # every process waited for, workers included
    return usage.ru_utime + usage.ru_stime


def bake_seconds(assets: pathlib.Path, jobs: int, scratch: pathlib.Path) -> tuple[float, float, dict]:
    """(wall seconds, CPU seconds of every process it ran, the report)."""
    out, report = scratch / f"out_{jobs}", scratch / f"report_{jobs}.json"
    began, cpu = time.perf_counter(), children_cpu_seconds()
    options = ["--jobs", jobs, "--pieces", PIECES, "--overwrite", "--quiet", "--report", report]
    subprocess.run(
        bake_command(assets, "-o", out, *options),
        cwd=ROOT,
        check=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    return time.perf_counter() - began, children_cpu_seconds() - cpu, json.loads(report.read_text())


def main() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        scratch = pathlib.Path(scratch)
        assets = scratch / "assets"
        assets.mkdir()
        make_assets(assets)
        print(
            f"bake of {ASSETS} assets ({PIECES} pieces each), {os.cpu_count()} CPUs, load average "
            f"{os.getloadavg()[0]:.1f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
        )
        best = {}
        for round_ in range(ROUNDS):
            for jobs in JOBS:
                seconds, cpu, report = bake_seconds(assets, jobs, scratch)
                assert report["baked"] == ASSETS, report
                print(
                    f"  round {round_ + 1}, --jobs {jobs}: {seconds:6.1f} s, {cpu:6.1f} CPU s "
                    f"(mean start-up per asset {report['mean_startup_seconds']:.2f} s), "
                    f"load average {os.getloadavg()[0]:.1f}"
                )
                best[jobs] = min(best.get(jobs, seconds), seconds)
        ratio = best[2] / best[1]
        print(
            f"best --jobs 1: {best[1]:.1f} s   best --jobs 2: {best[2]:.1f} s   ratio {ratio:.2f} "
            f"(target <= {TARGET}) {'ok' if ratio <= TARGET else 'MISSED'}"
        )


if __name__ == "__main__":
    main()
