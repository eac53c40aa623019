"""Time `bpy.ops.blade.slice` end to end against what Blender offers today.

The reference is `bmesh.ops.bisect_plane` plus `bmesh.ops.triangle_fill` on the
cut, once for each side, each written to a new mesh: the usual scripted way to
cut a mesh in two and cap it. Both run in this process on the same mesh and
plane; read the ratio, the absolute times move with the machine.

Run: python benchmarks/bench_slice_operator.py   (needs the bpy module)
"""

from __future__ import annotations

import pathlib
import statistics
import sys
import time

import bpy  # isort: skip  (first: the bmesh module exists only once bpy is loaded)
import bmesh

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import blade_slice  # noqa: E402

PLANE_CO = (0.013, -0.021, 0.037)
PLANE_NO = (0.31, -0.22, 0.92)


def triangulated_sphere(segments: int, rings: int) -> bpy.types.Object:
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings)
    obj = bpy.context.active_object
    bm = bmesh.new()
    bm.from_mesh(obj.data)
    bmesh.ops.triangulate(bm, faces=bm.faces[:])
    bm.to_mesh(obj.data)
    bm.free()
    return obj


def bmesh_reference(obj: bpy.types.Object) -> list:
    """Bisect, fill, write: once keeping each side."""
    meshes = []
    for keep_upper in (True, False):
        bm = bmesh.new()
        bm.from_mesh(obj.data)
        geom = bm.verts[:] + bm.edges[:] + bm.faces[:]
        cut = bmesh.ops.bisect_plane(
            bm, geom=geom, plane_co=PLANE_CO, plane_no=PLANE_NO, clear_inner=keep_upper, clear_outer=not keep_upper
        )
        edges = [e for e in cut["geom_cut"] if isinstance(e, bmesh.types.BMEdge)]
        bmesh.ops.triangle_fill(bm, use_beauty=False, use_dissolve=False, edges=edges)
        mesh = bpy.data.meshes.new("reference")
        bm.to_mesh(mesh)
        bm.free()
        meshes.append(mesh)
    return meshes


def time_blade_slice(source: bpy.types.Object, physics: bool) -> float:
    """One `blade.slice` of a fresh copy of the source (the cut removes what it cuts)."""
    copy = source.copy()
    bpy.context.collection.objects.link(copy)
    for obj in bpy.context.selected_objects:
        obj.select_set(False)
    copy.select_set(True)
    bpy.context.view_layer.objects.active = copy
    start = time.perf_counter()
    bpy.ops.blade.slice(plane_co=PLANE_CO, plane_no=PLANE_NO, physics=physics)
    elapsed = time.perf_counter() - start
    for obj in list(bpy.context.selected_objects):
        blade_slice.cut.fragments.remove_object(obj)
    return elapsed


def time_reference(source: bpy.types.Object) -> float:
    start = time.perf_counter()
    meshes = bmesh_reference(source)
    elapsed = time.perf_counter() - start
    for mesh in meshes:
        bpy.data.meshes.remove(mesh)
    return elapsed


def median(fn, repeat: int) -> float:
    fn()
    return statistics.median(fn() for _ in range(repeat))


def main() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blade_slice.register()
    try:
        print("blade.slice end to end (two objects written, caps included) vs bmesh bisect_plane + triangle_fill x2")
        for label, segments, rings, repeat in (("UV sphere", 512, 256, 5), ("10k prop", 72, 70, 15)):
            source = triangulated_sphere(segments, rings)
            triangles = len(source.data.polygons)
            reference = median(lambda source=source: time_reference(source), repeat)
            modelling = median(lambda source=source: time_blade_slice(source, physics=False), repeat)
            with_physics = median(lambda source=source: time_blade_slice(source, physics=True), repeat)
            print(
                f"  {label} {triangles:>8,} tris: bmesh {reference * 1e3:7.1f} ms   "
                f"blade.slice {modelling * 1e3:6.1f} ms "
                f"({reference / modelling:5.1f}x faster), with rigid bodies {with_physics * 1e3:6.1f} ms "
                f"({reference / with_physics:5.1f}x)"
            )
            blade_slice.cut.fragments.remove_object(source)
        print("  targets: >= 10x faster on the 260k sphere; the 10k prop under 16 ms (one frame at 60 fps)")
    finally:
        blade_slice.unregister()


if __name__ == "__main__":
    main()
