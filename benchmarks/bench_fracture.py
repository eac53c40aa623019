"""Fracture against the tool artists use: 64 pieces of a 50k-triangle mesh, ours against Cell Fracture's method.

Cell Fracture builds each piece from a copy of the whole mesh, cut by
`bmesh.ops.bisect_plane` (the far side cleared) and filled by
`bmesh.ops.holes_fill`, once per plane. The reference below does exactly
that, on planes taken from our run, so both build the same pieces:

- Voronoi: 64 cells of seeds random in the volume; each cell is a copy of the
  mesh cut by the bisectors that bound it (those our cell has caps of),
  nearest its seed first, so the first cuts take away the most.
- Planes: the 63 planes of our shatter, each cutting the largest piece (by
  volume, as ours does) into two filled halves (two copies, one side cleared
  in each).

Ours is the core (`voronoi_steps`, `shatter_mesh`), which builds every piece
with all its attributes, caps and cap UVs. Both sides build meshes only, no
objects. Runs are interleaved, ours then the reference, and the ratio of
the medians of REPEAT runs is printed (reference time over ours). Each run is timed as `timeit` does:
the garbage of the runs before is collected first, and none during it. Then one
more run of ours, profiled: the slicer's calls by the size of the piece they
cut, and the time outside them.

`--against REVISION` also runs the core as it was at REVISION (imported from `git archive` as
`blade_slice_base`) in the same turns (it and ours each first every other turn, then the reference) and
prints ours over it: the speed-up of the work since, on the same machine state.

Run: .venvs/bpy-5.0/bin/python benchmarks/bench_fracture.py [--against REVISION] [--pattern planes]
(needs bpy for bmesh)
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import pathlib
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice.core.fracture.planes as planes_module  # noqa: E402
import blade_slice.core.fracture.voronoi as voronoi_module  # noqa: E402
from blade_slice.core.fracture.planes import shatter_mesh  # noqa: E402
from blade_slice.core.fracture.points import random_in_volume  # noqa: E402
from blade_slice.core.fracture.voronoi import voronoi_steps  # noqa: E402
from blade_slice.core.mesh.mass import volume_and_center  # noqa: E402
from tests.support import primitives  # noqa: E402
from tests.support.steps import run  # noqa: E402

PIECES = 64
SEED = 1
REPEAT = 5
TARGET = 10.0
SIZE_CLASSES = (0, 500, 2_000, 10_000, 40_000)  # faces of the pieces the slicer cuts, for the profile


def test_mesh():
    return primitives.uv_sphere(160, 158, triangulate=True)  # 50,240 triangles


def ours_voronoi(mesh, seeds):
    return run(voronoi_steps(mesh, seeds))


def ours_planes(mesh):
    return shatter_mesh(mesh, PIECES, seed=SEED)


def core_at(revision: str):
    """The fracture functions of the core as it was at `revision`, and a converter of meshes to its MeshData."""
    import bench_core_slice  # benchmarks/

    package, converted = bench_core_slice.core_at(revision)
    voronoi, planes = (
        importlib.import_module(f"{package.__name__}.core.fracture.{name}") for name in ("voronoi", "planes")
    )
    return voronoi.voronoi_steps, planes.shatter_mesh, converted


def to_bmesh(mesh):
    import bmesh

    bm = bmesh.new()
    verts = [bm.verts.new(p) for p in mesh.positions.tolist()]
    for face in mesh.faces():
        bm.faces.new([verts[v] for v in face])
    bm.normal_update()
    return bm


def cut_and_fill(bm, point, normal, clear_outer: bool) -> None:
    """One of Cell Fracture's cuts: bisect, clear one side, fill the hole."""
    import bmesh

    cut = bmesh.ops.bisect_plane(
        bm,
        geom=bm.verts[:] + bm.edges[:] + bm.faces[:],
        plane_co=point,
        plane_no=normal,
        clear_outer=clear_outer,
        clear_inner=not clear_outer,
    )
    edges = [e for e in cut["geom_cut"] if hasattr(e, "link_faces") and hasattr(e, "verts")]
    bmesh.ops.holes_fill(bm, edges=edges)


def reference_voronoi(base, result) -> list:
    """Each cell with a piece: a copy of the mesh, cut by the bisectors that bound the cell, nearest first
    (ours keep the side the normal points to). Shared cuts are ours alone: Cell Fracture cuts a copy per cell."""
    cells = []
    for seed in sorted(set(result.cells)):
        bm = base.copy()
        for point, normal in result.cell_planes[seed]:
            cut_and_fill(bm, point, normal, clear_outer=False)
        cells.append(bm)
    return cells


def reference_planes(base, result) -> list:
    """Each plane cuts the largest piece in two: two copies, one side cleared in each."""
    pieces = [base.copy()]
    for point, normal in result.planes:
        largest = max(range(len(pieces)), key=lambda k: pieces[k].calc_volume())
        piece = pieces.pop(largest)
        other = piece.copy()
        cut_and_fill(piece, point, normal, clear_outer=False)
        cut_and_fill(other, point, normal, clear_outer=True)
        pieces += [piece, other]
    return pieces


def free(bms) -> None:
    for bm in bms:
        bm.free()


def timed(function, *args):
    """As `timeit` times: garbage of the run before collected first, and no collection during the run."""
    gc.collect()
    gc.disable()
    try:
        began = time.perf_counter()
        value = function(*args)
        return time.perf_counter() - began, value
    finally:
        gc.enable()


def compare(name: str, ours, reference, check, before=None) -> float:
    """Ours and `before` (the same at an earlier revision, if given; each goes first every other round: the
    second of two runs in a row is the faster), then the reference, REPEAT times."""
    ours_times, before_times, reference_times = [], [], []
    for turn in range(REPEAT):
        if before is not None and turn % 2:
            before_times.append(timed(*before)[0])
        seconds, result = timed(*ours)
        ours_times.append(seconds)
        if before is not None and not turn % 2:
            before_times.append(timed(*before)[0])
        seconds, built = timed(reference, result)
        reference_times.append(seconds)
        check(result, built)
        free(built)
    mine, theirs = statistics.median(ours_times), statistics.median(reference_times)
    ratio = theirs / mine
    print(
        f"  {name:8s} ours {mine * 1e3:8.0f} ms   bisect_plane + holes_fill {theirs * 1e3:8.0f} ms   "
        f"speed-up {ratio:5.1f}x (target {TARGET:g}x)   median of {REPEAT}"
    )
    if before_times:
        then = statistics.median(before_times)
        print(
            f"  {name:8s} before {then * 1e3:8.0f} ms: speed-up then {theirs / then:5.1f}x, "
            f"ours {then / mine:4.2f}x faster than before"
        )
    return ratio


def profile(name: str, run_ours) -> None:
    """One run of ours with every slicer call timed: calls and mean time by piece size, time outside."""
    calls: list[tuple[int, float]] = []
    modules = (voronoi_module, planes_module)
    original = voronoi_module.slice_mesh

    def timed_slice(mesh, *args, **options):
        began = time.perf_counter()
        cut = original(mesh, *args, **options)
        calls.append((mesh.num_faces, time.perf_counter() - began))
        return cut

    for module in modules:
        module.slice_mesh = timed_slice
    try:
        total, _ = timed(run_ours)
    finally:
        for module in modules:
            module.slice_mesh = original
    faces, seconds = np.array(calls, dtype=float).reshape(-1, 2).T
    print(
        f"    profile ({name}): {len(calls)} slicer calls reading {faces.sum() / 1e6:.2f}M faces, "
        f"{seconds.sum():.2f} s in the slicer, {total - seconds.sum():.2f} s outside, {total:.2f} s in all"
    )
    for low, high in zip(SIZE_CLASSES, SIZE_CLASSES[1:] + (None,)):
        inside = (faces >= low) & (faces < high if high else True)
        if inside.any():
            label = f"{low:,}-{high:,}" if high else f"{low:,}+"
            print(
                f"      faces {label:>13}: {inside.sum():4d} calls, {seconds[inside].sum():5.2f} s, "
                f"{seconds[inside].mean() * 1e3:6.2f} ms per call (mean {faces[inside].mean():,.0f} faces)"
            )


def main() -> None:
    try:
        import bpy  # noqa: F401  (first: the bpy module is what makes bmesh importable)
    except ImportError:
        print("bench_fracture: needs bpy (bmesh) for the reference; run it with .venvs/bpy-5.0/bin/python")
        return
    arguments = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    arguments.add_argument("--against", metavar="REVISION", help="also time the core as it was at REVISION")
    arguments.add_argument(
        "--pattern", choices=("both", "voronoi", "planes"), default="both", help="the patterns to time (default both)"
    )
    args = arguments.parse_args()
    mesh = test_mesh()
    base = to_bmesh(mesh)
    seeds = random_in_volume(mesh, PIECES, np.random.default_rng(SEED))
    volume = volume_and_center(mesh)[0]
    print(f"fracture of a {mesh.num_faces:,}-triangle UV sphere into {PIECES} pieces")

    def same_volume(result, built) -> None:
        ours = sum(volume_and_center(p.mesh)[0] for p in result.pieces)
        theirs = sum(bm.calc_volume() for bm in built)
        assert abs(ours - volume) < 1e-6 * volume, "our pieces must add up to the mesh"
        assert abs(theirs - volume) < 1e-4 * volume, "the reference must build the same pieces"
        assert len(built) == len(result.pieces)
        print(f"    pieces {len(result.pieces)}, volumes: ours {ours:.6f}, reference {theirs:.6f}, mesh {volume:.6f}")

    before_voronoi = before_planes = None
    if args.against:
        base_voronoi, base_shatter, converted = core_at(args.against)
        old = converted(mesh)
        before_voronoi = (lambda: run(base_voronoi(old, seeds)),)
        before_planes = (lambda: base_shatter(old, PIECES, seed=SEED),)
    if args.pattern in ("both", "voronoi"):
        compare(
            "voronoi",
            (ours_voronoi, mesh, seeds),
            lambda result: reference_voronoi(base, result),
            same_volume,
            before_voronoi,
        )
        profile("voronoi", lambda: ours_voronoi(mesh, seeds))
    if args.pattern in ("both", "planes"):

        def reference(result):
            return reference_planes(base, result)

        compare("planes", (ours_planes, mesh), reference, same_volume, before_planes)
        profile("planes", lambda: ours_planes(mesh))
    base.free()
    print(f"    load average {os.getloadavg()[0]:.1f} (the machine is shared: ratios move with it)")


if __name__ == "__main__":
    main()
