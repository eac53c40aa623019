"""Real exported assets for tests: objects written by Blender's own glTF and FBX exporters and read back.

Importers split vertices where the file format does (UV seams, hard edges, flat
shading), as real game assets are. `imported_asset` builds one of `ASSET_KINDS`,
exports it to `directory`, starts an empty scene and imports the file, returning
the imported mesh object. The measuring helpers look at meshes by position, so a
split mesh and its welded copy compare equal when they are the same surface.
"""

from __future__ import annotations

import math
from pathlib import Path

import bmesh
import bpy
import numpy as np

from blade_slice.core.mesh.ragged import next_corners

ASSET_KINDS = ("cube", "uv_sphere", "smooth_cylinder", "flat_suzanne", "smooth_suzanne", "text")
FORMATS = ("glb", "fbx")
# Positions closer than this (object units) are one point; importers write exact copies.
WELD_DISTANCE = 1e-6


def _build(kind: str) -> bpy.types.Object:
    if kind == "cube":
        bpy.ops.mesh.primitive_cube_add(size=2.0)
    elif kind == "uv_sphere":
        bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, radius=1.0)
        bpy.ops.object.shade_smooth()
    elif kind == "smooth_cylinder":
        bpy.ops.mesh.primitive_cylinder_add(vertices=20, radius=1.0, depth=2.0)
        bpy.ops.object.shade_smooth_by_angle(angle=math.radians(30.0))  # auto smooth: the rims stay sharp
    elif kind in ("flat_suzanne", "smooth_suzanne"):
        bpy.ops.mesh.primitive_monkey_add(size=2.0)
        (bpy.ops.object.shade_flat if kind == "flat_suzanne" else bpy.ops.object.shade_smooth)()
    elif kind == "text":
        bpy.ops.object.text_add()
        text = bpy.context.object
        text.data.body = "Cut"
        text.data.extrude = 0.1
        bpy.ops.object.convert(target="MESH")
    else:
        raise ValueError(f"unknown asset kind {kind!r}; kinds: {ASSET_KINDS}")
    obj = bpy.context.object
    if obj.data.uv_layers.active is None:
        bpy.ops.object.mode_set(mode="EDIT")
        bpy.ops.mesh.select_all(action="SELECT")
        bpy.ops.uv.smart_project()  # seams for the exporters to split at
        bpy.ops.object.mode_set(mode="OBJECT")
    obj.name = kind
    return obj


def export_asset(kind: str, file_format: str, directory: Path) -> Path:
    """Build `kind` in an empty scene and write it with Blender's exporter for `file_format`."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = _build(kind)
    path = Path(directory) / f"{kind}.{file_format}"
    obj.select_set(True)
    if file_format == "glb":
        bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", use_selection=True)
    elif file_format == "fbx":
        bpy.ops.export_scene.fbx(filepath=str(path), use_selection=True)
    else:
        raise ValueError(f"unknown format {file_format!r}; formats: {FORMATS}")
    return path


def import_asset(path: Path) -> bpy.types.Object:
    """An empty scene holding what `path` imports; returns its mesh object, active and selected."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    importer = {".glb": bpy.ops.import_scene.gltf, ".fbx": bpy.ops.import_scene.fbx, ".obj": bpy.ops.wm.obj_import}[
        Path(path).suffix
    ]
    importer(filepath=str(path))
    meshes = [obj for obj in bpy.context.scene.objects if obj.type == "MESH"]
    assert len(meshes) == 1, f"{path} imported {len(meshes)} mesh objects"
    obj = meshes[0]
    for other in bpy.context.scene.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj
    return obj


def imported_asset(kind: str, file_format: str, directory: Path) -> bpy.types.Object:
    return import_asset(export_asset(kind, file_format, directory))


def welded_copy(obj: bpy.types.Object, name: str = "welded") -> bpy.types.Object:
    """A copy of `obj` (same collections, same transform) with coincident vertices merged."""
    copy = obj.copy()
    copy.data = obj.data.copy()
    copy.name = name
    for collection in obj.users_collection:
        collection.objects.link(copy)
    welded = bmesh.new()
    try:
        welded.from_mesh(copy.data)
        bmesh.ops.remove_doubles(welded, verts=welded.verts, dist=WELD_DISTANCE)
        welded.to_mesh(copy.data)
    finally:
        welded.free()
    return copy


# -- measuring by position --------------------------------------------------------


def world_mesh(obj: bpy.types.Object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The base mesh in world space: positions, corner vertices, face offsets, face material indices."""
    mesh = obj.data
    local = np.empty((len(mesh.vertices), 3), np.float64)
    mesh.vertices.foreach_get("co", local.reshape(-1))
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    positions = local @ matrix[:3, :3].T + matrix[:3, 3]
    corner_verts = np.empty(len(mesh.loops), np.int64)
    mesh.loops.foreach_get("vertex_index", corner_verts)
    offsets = np.empty(len(mesh.polygons) + 1, np.int64)
    mesh.polygons.foreach_get("loop_start", offsets[:-1])
    offsets[-1] = len(mesh.loops)
    materials = np.empty(len(mesh.polygons), np.int64)
    mesh.polygons.foreach_get("material_index", materials)
    return positions, corner_verts, offsets, materials


def point_ids(positions: np.ndarray, tolerance: float) -> np.ndarray:
    """One id per point, shared by points within `tolerance` of each other (chains of them too).

    Grid cells of size `tolerance`: points closer than that are in the same or a neighbouring cell."""
    cells = np.floor(positions / tolerance).astype(np.int64)
    parent = np.arange(len(positions))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    by_cell: dict[tuple, list[int]] = {}
    for index, cell in enumerate(map(tuple, cells)):
        by_cell.setdefault(cell, []).append(index)
    offsets = [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)]
    for cell, members in by_cell.items():
        for dx, dy, dz in offsets:
            for other in by_cell.get((cell[0] + dx, cell[1] + dy, cell[2] + dz), ()):
                for index in members:
                    if np.linalg.norm(positions[index] - positions[other]) <= tolerance:
                        parent[root(index)] = root(other)
    return np.array([root(i) for i in range(len(positions))])


def open_edges_by_position(obj: bpy.types.Object, tolerance: float = 1e-5) -> int:
    """Edges of faces that no other face shares, with vertices matched by position (a seam is no edge)."""
    positions, corner_verts, offsets, _ = world_mesh(obj)
    ids = point_ids(positions, tolerance)[corner_verts]
    nxt = next_corners(offsets)
    a, b = ids, ids[nxt]
    keys = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
    keys = keys[a != b]  # edges collapsed to a point are not edges
    _, counts = np.unique(keys, axis=0, return_counts=True)
    return int((counts == 1).sum())


def face_areas(positions: np.ndarray, corner_verts: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Area of each (planar) face: half the length of the sum of its fan's cross products."""
    points = positions[corner_verts]
    first = np.repeat(points[offsets[:-1]], np.diff(offsets), axis=0)
    nxt = next_corners(offsets)
    cross = np.cross(points - first, points[nxt] - first)
    return 0.5 * np.linalg.norm(np.add.reduceat(cross, offsets[:-1]), axis=1) if len(offsets) > 1 else np.zeros(0)


def cap_area(obj: bpy.types.Object, cap_material: bpy.types.Material) -> float:
    """World area of the faces of `obj` that use `cap_material`."""
    slots = [index for index, slot in enumerate(obj.material_slots) if slot.material == cap_material]
    if not slots:
        return 0.0
    positions, corner_verts, offsets, materials = world_mesh(obj)
    return float(face_areas(positions, corner_verts, offsets)[np.isin(materials, slots)].sum())


def volume(obj: bpy.types.Object) -> float:
    """Signed world volume enclosed by the faces (divergence theorem over a fan of each face)."""
    positions, corner_verts, offsets, _ = world_mesh(obj)
    points = positions[corner_verts]
    first = np.repeat(points[offsets[:-1]], np.diff(offsets), axis=0)
    nxt = next_corners(offsets)
    return float(np.einsum("ij,ij->i", first, np.cross(points, points[nxt])).sum() / 6.0)
