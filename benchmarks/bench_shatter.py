"""Time a shatter of a 100k-triangle mesh into 64 pieces, cut by cut.

A cut reads only the piece it cuts, so cuts should get cheaper as the pieces
multiply. The cuts are grouped by generation (cuts 1-4 split the mesh into
quarters or so, 5-16 into sixteenths, 17-63 finish), and each group's mean
time is printed next to the mean number of faces it read and against the
reference: one slice of the whole mesh, measured in this process. With bpy
installed, the Blender side (`Shatter`: read the object, make the cuts, make
64 objects) is timed too.

Run: python benchmarks/bench_shatter.py   (any venv; the Blender part needs bpy)
"""

from __future__ import annotations

import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from blade_slice.core.fracture.planes import shatter_mesh  # noqa: E402
from blade_slice.core.slice.slicer import slice_mesh  # noqa: E402
from tests.support import primitives  # noqa: E402

PIECES = 64
SEED = 1
JITTER = 0.3
GROUPS = ((1, 4), (5, 16), (17, PIECES - 1))  # cut numbers, from 1
REPEAT = 3


def test_mesh():
    return primitives.uv_sphere(320, 160, triangulate=True)  # 101,760 triangles


def whole_mesh_slice_seconds(mesh) -> float:
    """The fastest of a few slices of the whole mesh through its middle: what the first cut costs."""
    best = float("inf")
    for _ in range(REPEAT + 1):
        began = time.perf_counter()
        slice_mesh(mesh, (0.013, -0.021, 0.037), (0.31, -0.22, 0.92))
        best = min(best, time.perf_counter() - began)
    return best


def core_shatter(mesh) -> tuple:
    """The run with the fastest total of a few: (total seconds, ShatterResult)."""
    best = None
    for _ in range(REPEAT):
        began = time.perf_counter()
        result = shatter_mesh(mesh, PIECES, seed=SEED, jitter=JITTER)
        total = time.perf_counter() - began
        if best is None or total < best[0]:
            best = (total, result)
    return best


def print_core(mesh) -> None:
    reference = whole_mesh_slice_seconds(mesh)
    total, result = core_shatter(mesh)
    seconds, sizes = np.array(result.cut_seconds), np.array(result.cut_sizes)
    print(
        f"core: shatter of a {mesh.num_faces:,}-triangle UV sphere into {len(result.pieces)} pieces "
        f"({len(seconds)} cuts): {total * 1e3:.0f} ms total, "
        f"cuts {seconds.sum() * 1e3:.0f} ms, bookkeeping {(total - seconds.sum()) * 1e3:.0f} ms"
    )
    print(f"  reference: one slice of the whole mesh {reference * 1e3:.1f} ms")
    print("  cuts      mean ms/cut   mean faces read/cut   x reference   us per 1k faces read")
    for first, last in GROUPS:
        group = slice(first - 1, last)
        ms, faces = seconds[group].mean() * 1e3, sizes[group].mean()
        print(
            f"  {first:>2}-{last:<2}     {ms:8.2f}      {faces:12,.0f}          {ms / (reference * 1e3):6.2f}"
            f"        {ms * 1e6 / faces:8.1f}"
        )


def print_blender(mesh) -> None:
    import bpy

    from blade_slice.core.fracture.planes import ShatterOptions
    from blade_slice.cut.shatter import Shatter
    from blade_slice.cut.slicing import SliceOptions
    from blade_slice.mesh import mesh_io

    print("blender: Shatter of the same mesh as an object (read, cut, make the pieces)")
    for physics in (False, True):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        obj = bpy.data.objects.new("Sphere", mesh_io.write_mesh(mesh, "Sphere"))
        bpy.context.scene.collection.objects.link(obj)
        began = time.perf_counter()
        shatter = Shatter(bpy.context, obj, ShatterOptions(PIECES, SEED, JITTER), SliceOptions(physics=physics))
        read = time.perf_counter()
        shatter.advance()
        cut = time.perf_counter()
        made = shatter.make_pieces(bpy.context)
        end = time.perf_counter()
        print(
            f"  physics {'on ' if physics else 'off'}: {len(made)} pieces in {(end - began) * 1e3:.0f} ms: "
            f"read {(read - began) * 1e3:.0f} ms, cuts {(cut - read) * 1e3:.0f} ms, "
            f"objects{' and rigid bodies' if physics else ''} {(end - cut) * 1e3:.0f} ms"
        )


def main() -> None:
    mesh = test_mesh()
    print_core(mesh)
    try:
        import bpy  # noqa: F401
    except ImportError:
        print("blender: skipped (no bpy in this Python)")
        return
    print_blender(mesh)


if __name__ == "__main__":
    main()
