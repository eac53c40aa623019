"""Time the core's full slice (caps included) against the floor of any Python slicer.

The floor is one numpy pass that classifies every vertex and every triangle
against the plane: no slicer written in Python can do less. Both run in this
process on the same mesh and plane, in turns, and the fastest run of each
counts, so the ratio is what to read; the absolute times move with the machine. Peak memory is measured with
tracemalloc (numpy reports its buffers to it) against the input arrays' size.

A second table cuts the same sphere split at its UV seams (as a glTF export splits it) and split per
face (flat shading), against the welded sphere: the caps are found by position, which should cost
next to nothing (target: seam-split within 1.5x the welded time). Last, splitting both halves into
their connected parts, against the slice itself. And a quad sphere with its vertices jittered, whose crossed
quads are non-planar and fanned before the cut (docs/caps.md), against the same sphere unjittered. Last,
cuts of small spheres (100-2,000 faces, what fracture cuts hundreds of times), whose cost is the slicer's
fixed cost per call.

`--against REVISION` also times the core's slice as it was at REVISION (imported from `git archive` as
`blade_slice_base`) in the same turns, on the big and the small spheres, and prints ours over it.

Run: python benchmarks/bench_core_slice.py [--against REVISION]   (--against needs the bpy module)
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "core"))

from mesh_checks import unwelded  # noqa: E402

from blade_slice.core.mesh.mesh_data import MeshData  # noqa: E402
from blade_slice.core.mesh.parts import split_parts  # noqa: E402
from blade_slice.core.slice.slicer import slice_mesh  # noqa: E402
from tests.support import primitives  # noqa: E402

POINT = np.array([0.013, -0.021, 0.037])
NORMAL = np.array([0.31, -0.22, 0.92])


def core_at(revision: str) -> tuple[Callable, Callable]:
    """The package as it was at `revision` (`blade_slice_base`), and a converter of meshes to its MeshData."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import slice_scenes  # imports bpy

    package = slice_scenes.package_at(revision)
    from blade_slice_base.core.mesh.mesh_data import MeshData as BaseMeshData

    def converted(mesh):
        copy = BaseMeshData(mesh.positions, mesh.corner_verts, mesh.face_offsets, mesh.edges, mesh.corner_edges)
        for name, attr in mesh.attributes.items():
            copy.add_attribute(name, attr.domain, attr.data, attr.data_type, attr.is_normal)
        return copy

    print(f"against {revision} ({package.__name__})")
    return package, converted


def in_turns(fns, repeat: int) -> list[float]:
    """The median of `repeat` runs of each function, in turns (each first every other round: the second of
    two runs in a row is the faster)."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for turn in range(repeat):
        order = range(len(fns)) if turn % 2 else reversed(range(len(fns)))
        for k in order:
            start = time.perf_counter()
            fns[k]()
            times[k].append(time.perf_counter() - start)
    return [statistics.median(t) for t in times]


def against(base: tuple[Callable, Callable], repeat: int) -> None:
    """The core's slice today and at the base revision, on the big spheres and the small ones."""
    package, converted = base
    base_slice = importlib.import_module(f"{package.__name__}.core.slice.slicer").slice_mesh
    print(f"core slice against {package.__name__}, in turns, median of {repeat}")
    for segments, rings in ((10, 6), (25, 11), (50, 21), (72, 70), (512, 256), (1024, 512)):
        mesh = primitives.uv_sphere(segments, rings, triangulate=True)
        old = converted(mesh)
        calls = max(1, 8_000 // mesh.num_faces)

        def ours(mesh=mesh, calls=calls):
            for _ in range(calls):
                slice_mesh(mesh, POINT, NORMAL)

        def then(old=old, calls=calls):
            for _ in range(calls):
                base_slice(old, POINT, NORMAL)

        now_seconds, then_seconds = in_turns([ours, then], repeat)
        print(
            f"  {mesh.num_faces:>9,} tris: slice {now_seconds / calls * 1e3:7.2f} ms, "
            f"then {then_seconds / calls * 1e3:7.2f} ms: {then_seconds / now_seconds:4.2f}x faster"
        )


def fastest_seconds(fns, repeat: int) -> list[float]:
    """The fastest of `repeat` runs of each function, run in turns so that both see the same machine load."""
    for fn in fns:
        fn()  # warm caches and numpy's dispatch
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            start = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - start)
    return best


def classify_floor(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    above = positions @ NORMAL > POINT @ NORMAL
    return above[triangles].sum(axis=1)


def input_bytes(mesh) -> int:
    arrays = [mesh.positions, mesh.corner_verts, mesh.face_offsets, mesh.edges, mesh.corner_edges]
    arrays += [a.data for a in mesh.attributes.values()]
    return sum(a.nbytes for a in arrays)


def bench(segments: int, rings: int, repeat: int) -> dict:
    mesh = primitives.uv_sphere(segments, rings, triangulate=True)
    triangles = mesh.corner_verts.reshape(-1, 3)
    floor, full = fastest_seconds(
        [lambda: classify_floor(mesh.positions, triangles), lambda: slice_mesh(mesh, POINT, NORMAL)], repeat
    )
    tracemalloc.start()
    slice_mesh(mesh, POINT, NORMAL)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "triangles": mesh.num_faces,
        "floor_ms": floor * 1e3,
        "slice_ms": full * 1e3,
        "ratio": full / floor,
        "peak_memory_x_input": peak / input_bytes(mesh),
    }


def bench_split(segments: int, rings: int, repeat: int) -> dict:
    welded = primitives.uv_sphere(segments, rings, triangulate=True)
    meshes = {"welded": welded, "UV seams": unwelded(welded, "UVMap"), "per face": unwelded(welded, "FACE")}
    times = fastest_seconds([lambda m=m: slice_mesh(m, POINT, NORMAL) for m in meshes.values()], repeat)
    return {name: (mesh.num_vertices, seconds) for (name, mesh), seconds in zip(meshes.items(), times)}


def bench_parts(segments: int, rings: int, repeat: int) -> tuple[float, float]:
    """The slice and `split_parts` of both its halves (one part each), fastest of `repeat` in turns."""
    mesh = primitives.uv_sphere(segments, rings, triangulate=True)
    result = slice_mesh(mesh, POINT, NORMAL)

    def parts():
        split_parts(result.upper, result.upper_cap_faces, result.upper_cap_edges)
        split_parts(result.lower, result.lower_cap_faces, result.lower_cap_edges)

    return tuple(fastest_seconds([lambda: slice_mesh(mesh, POINT, NORMAL), parts], repeat))


def bench_nonplanar(segments: int, rings: int, repeat: int) -> tuple[float, float]:
    """The planar quad sphere and the same sphere jittered by a tenth of its smallest edge, fastest of `repeat`."""
    planar = primitives.uv_sphere(segments, rings)
    edges = planar.positions[planar.edges]
    shortest = float(np.linalg.norm(edges[:, 0] - edges[:, 1], axis=1).min())
    jitter = np.random.default_rng(0).uniform(-0.1, 0.1, planar.positions.shape) * shortest
    jittered = MeshData(planar.positions + jitter, planar.corner_verts, planar.face_offsets)
    return tuple(fastest_seconds([lambda m=m: slice_mesh(m, POINT, NORMAL) for m in (planar, jittered)], repeat))


def bench_small(repeat: int) -> list[tuple[int, float, float]]:
    """Cuts of small closed spheres (what fracture cuts hundreds of times): faces, ms per cut, ratio to the floor."""
    rows = []
    for segments, rings in ((10, 6), (25, 11), (50, 21)):
        mesh = primitives.uv_sphere(segments, rings, triangulate=True)
        triangles = mesh.corner_verts.reshape(-1, 3)
        calls = 8_000 // mesh.num_faces  # several calls per timing: one small cut is near the clock's step

        def floor(calls=calls, positions=mesh.positions, triangles=triangles):
            for _ in range(calls):
                classify_floor(positions, triangles)

        def cut(calls=calls, mesh=mesh):
            for _ in range(calls):
                slice_mesh(mesh, POINT, NORMAL)

        floor_seconds, cut_seconds = fastest_seconds([floor, cut], repeat)
        rows.append((mesh.num_faces, cut_seconds / calls * 1e3, cut_seconds / floor_seconds))
    return rows


def main() -> None:
    arguments = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    arguments.add_argument("--against", metavar="REVISION", help="also time the core's slice as it was at REVISION")
    args = arguments.parse_args()
    if args.against:
        against(core_at(args.against), 9)
    print("core slice (caps included) vs one classification pass, same process")
    for segments, rings, repeat, target in ((512, 256, 15, "ratio <= 5"), (1024, 512, 7, "slice < 150 ms")):
        r = bench(segments, rings, repeat)
        print(
            f"  UV sphere {r['triangles']:>9,} tris: floor {r['floor_ms']:7.1f} ms  slice {r['slice_ms']:7.1f} ms  "
            f"ratio {r['ratio']:5.2f}x  peak memory {r['peak_memory_x_input']:4.2f}x input  "
            f"(target: {target}, memory < 3x)"
        )
    print("split at seams vs welded, same sphere and plane (caps chained by position)")
    r = bench_split(512, 256, 9)
    _, welded_seconds = r["welded"]
    for name, (vertices, seconds) in r.items():
        target = "  (target: <= 1.5x)" if name == "UV seams" else ""
        print(
            f"  {name:>8}: {vertices:>9,} vertices  slice {seconds * 1e3:7.1f} ms  "
            f"ratio {seconds / welded_seconds:5.2f}x welded{target}"
        )
    slice_seconds, parts_seconds = bench_parts(512, 256, 9)
    print(
        f"one mesh per part (split_parts of both halves): {parts_seconds * 1e3:.1f} ms, "
        f"{parts_seconds / slice_seconds:.2f}x the slice's {slice_seconds * 1e3:.1f} ms"
    )
    planar_seconds, jittered_seconds = bench_nonplanar(512, 256, 9)
    print(
        f"quad sphere jittered (crossed quads fanned): {jittered_seconds * 1e3:.1f} ms, "
        f"{jittered_seconds / planar_seconds:.2f}x the planar one's {planar_seconds * 1e3:.1f} ms"
    )
    print("small closed spheres (fracture's pieces): the slice's fixed cost")
    for faces, ms, ratio in bench_small(7):
        print(f"  {faces:>5} tris: slice {ms:6.2f} ms  ratio {ratio:6.1f}x the floor")


if __name__ == "__main__":
    main()
