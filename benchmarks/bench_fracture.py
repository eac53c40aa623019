"""Fracture against the tool artists use: 64 pieces of a 50k-triangle mesh, ours against Cell Fracture's method.

Cell Fracture builds each piece from a copy of the whole mesh, cut by
`bmesh.ops.bisect_plane` (the far side cleared) and filled by
`bmesh.ops.holes_fill`, once per plane. The reference below does exactly
that, on the very planes our run used, so both build the same pieces:

- Voronoi: 64 cells of seeds random in the volume; each cell is a copy of the
  mesh cut by the bisectors our run cut it with, in the same order.
- Planes: the 63 planes of our shatter, each cutting the largest piece (by
  volume, as ours does) into two filled halves (two copies, one side cleared
  in each).

Ours is the core (`voronoi_steps`, `shatter_mesh`), which builds every piece
with all its attributes, caps and cap UVs. Both sides build meshes only, no
objects. Runs are interleaved, ours then the reference, and the ratio of
the medians of REPEAT runs is printed (reference time over ours).

Run: .venvs/bpy-5.0/bin/python benchmarks/bench_fracture.py   (needs bpy for bmesh)
"""

from __future__ import annotations

import pathlib
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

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


def test_mesh():
    return primitives.uv_sphere(160, 158, triangulate=True)  # 50,240 triangles


def ours_voronoi(mesh, seeds):
    return run(voronoi_steps(mesh, seeds))


def ours_planes(mesh):
    return shatter_mesh(mesh, PIECES, seed=SEED)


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
    """Each cell: a copy of the mesh, cut by the cell's planes (ours keep the side the normal points to)."""
    cells, start = [], 0
    for count in result.cell_cuts:
        bm = base.copy()
        for point, normal in result.planes[start : start + count]:
            cut_and_fill(bm, point, normal, clear_outer=False)
        start += count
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
    began = time.perf_counter()
    value = function(*args)
    return time.perf_counter() - began, value


def compare(name: str, ours, reference, check) -> float:
    ours_times, reference_times = [], []
    for _ in range(REPEAT):
        seconds, result = timed(*ours)
        ours_times.append(seconds)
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
    return ratio


def main() -> None:
    try:
        import bpy  # noqa: F401  (first: the bpy module is what makes bmesh importable)
    except ImportError:
        print("bench_fracture: needs bpy (bmesh) for the reference; run it with .venvs/bpy-5.0/bin/python")
        return
    mesh = test_mesh()
    base = to_bmesh(mesh)
    seeds = random_in_volume(mesh, PIECES, np.random.default_rng(SEED))
    volume = volume_and_center(mesh)[0]
    print(f"fracture of a {mesh.num_faces:,}-triangle UV sphere into {PIECES} pieces")

    def same_volume(result, built) -> None:
        ours = sum(volume_and_center(p.mesh)[0] for p in result.pieces)
        theirs = sum(bm.calc_volume() for bm in built)
        assert abs(ours - volume) < 1e-6 * volume, "our pieces must add up to the mesh"
        assert len(built) == len(result.pieces)
        print(f"    pieces {len(result.pieces)}, volumes: ours {ours:.6f}, reference {theirs:.6f}, mesh {volume:.6f}")

    compare("voronoi", (ours_voronoi, mesh, seeds), lambda result: reference_voronoi(base, result), same_volume)
    compare("planes", (ours_planes, mesh), lambda result: reference_planes(base, result), same_volume)
    base.free()


if __name__ == "__main__":
    main()
