"""The meshes, the plane and the timed cuts the slice benchmarks share (needs the bpy module).

The reference is `bmesh.ops.bisect_plane` plus `bmesh.ops.triangle_fill` on the
cut, once for each side, each written to a new mesh: the usual scripted way to
cut a mesh in two and cap it.
"""

from __future__ import annotations

import pathlib
import sys
import time

import bpy  # isort: skip  (first: the bmesh module exists only once bpy is loaded)
import bmesh

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from blade_slice.cut import fragments  # noqa: E402

PLANE_CO = (0.013, -0.021, 0.037)
PLANE_NO = (0.31, -0.22, 0.92)


def triangulated(obj: bpy.types.Object) -> bpy.types.Object:
    bm = bmesh.new()
    bm.from_mesh(obj.data)
    bmesh.ops.triangulate(bm, faces=bm.faces[:])
    bm.to_mesh(obj.data)
    bm.free()
    return obj


def triangulated_sphere(segments: int, rings: int) -> bpy.types.Object:
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings)
    return triangulated(bpy.context.active_object)


def subdivided_suzanne(levels: int = 4) -> bpy.types.Object:
    """Blender's monkey, subdivided and triangulated: open, with eyes apart, so a cut's halves fall into parts."""
    bpy.ops.mesh.primitive_monkey_add()
    obj = bpy.context.active_object
    obj.modifiers.new("Subdivision", "SUBSURF").levels = levels
    with bpy.context.temp_override(object=obj, active_object=obj):
        bpy.ops.object.modifier_apply(modifier="Subdivision")
    return triangulated(obj)


MESHES = {
    "UV sphere": lambda: triangulated_sphere(512, 256),
    "Suzanne": subdivided_suzanne,
    "10k prop": lambda: triangulated_sphere(72, 70),
}


def select_only(obj: bpy.types.Object) -> None:
    for other in bpy.context.selected_objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def time_blade_slice(source: bpy.types.Object, physics: bool) -> float:
    """Seconds for one `blade.slice` of a fresh copy of the source (the cut removes or hides what it cuts)."""
    copy = source.copy()
    bpy.context.collection.objects.link(copy)
    select_only(copy)
    name = copy.name
    start = time.perf_counter()
    bpy.ops.blade.slice(plane_co=PLANE_CO, plane_no=PLANE_NO, physics=physics)
    elapsed = time.perf_counter() - start
    for obj in list(bpy.context.selected_objects):
        fragments.remove_object(obj)
    if name in bpy.data.objects:  # with physics the source stays, keyed hidden
        fragments.remove_object(bpy.data.objects[name])
    return elapsed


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


def time_reference(source: bpy.types.Object) -> float:
    start = time.perf_counter()
    meshes = bmesh_reference(source)
    elapsed = time.perf_counter() - start
    for mesh in meshes:
        bpy.data.meshes.remove(mesh)
    return elapsed
