"""The meshes, the plane and the timed cuts the slice benchmarks share (needs the bpy module).

The reference is `bmesh.ops.bisect_plane` plus `bmesh.ops.triangle_fill` on the
cut, once for each side, each written to a new mesh: the usual scripted way to
cut a mesh in two and cap it.
"""

from __future__ import annotations

import importlib
import io
import pathlib
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable
from types import ModuleType

import bpy  # isort: skip  (first: the bmesh module exists only once bpy is loaded)
import bmesh

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import blade_slice  # noqa: E402
from blade_slice.cut import fragments  # noqa: E402

PLANE_CO = (0.013, -0.021, 0.037)
PLANE_NO = (0.31, -0.22, 0.92)
STROKE_CO, STROKE_NO = (0.0, 0.0, 1.0), (0.0, 0.3, 1.0)  # across `props_in_a_row`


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
    return time_slice_object(
        lambda _obj, *_, physics: bpy.ops.blade.slice(plane_co=PLANE_CO, plane_no=PLANE_NO, physics=physics),
        source,
        physics,
    )


def time_slice_object(slice_object: Callable, source: bpy.types.Object, physics: bool) -> float:
    """Seconds for one `slice_object(copy, PLANE_CO, PLANE_NO, physics=physics)` of a fresh, selected copy of
    the source, linked and evaluated before; its pieces and the copy are removed afterwards."""
    copy = source.copy()
    bpy.context.collection.objects.link(copy)
    select_only(copy)
    before = set(bpy.data.objects.keys()) - {copy.name}  # with physics the copy stays, keyed hidden
    bpy.context.view_layer.update()  # as the artist's file is when a cut starts: in a big file a rebuild
    start = time.perf_counter()
    slice_object(copy, PLANE_CO, PLANE_NO, physics=physics)
    elapsed = time.perf_counter() - start
    for name in set(bpy.data.objects.keys()) - before:
        if name in bpy.data.objects:  # not a collision helper removed with its piece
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


def props_in_a_row(count: int = 12) -> list[bpy.types.Object]:
    """UV spheres of 1,344 faces (64 x 21: 2,560 triangles) a little apart along x, all crossed by the stroke."""
    props = []
    for k in range(count):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=21, radius=0.5, location=(1.2 * k - 6.6, 0, 1))
        props.append(bpy.context.object)
    return props


class TimedStroke:
    """Calling it cuts every prop along one stroke as blade mode does (no physics), puts the scene back, and
    gives the cuts' seconds."""

    def __init__(self, props: list[bpy.types.Object], package: ModuleType = blade_slice):
        """`package`: blade_slice, or the package as it was at a revision (`package_at`)."""
        self.props = props
        self.cut_objects = importlib.import_module(f"{package.__name__}.ui.operators").cut_objects
        slice_options = importlib.import_module(f"{package.__name__}.cut.slicing").SliceOptions
        self.options = slice_options(physics=False, keep_source=True)

    def __call__(self) -> float:
        start = time.perf_counter()
        made = self.cut_objects(bpy.context, self.props, STROKE_CO, STROKE_NO, self.options, lambda *_: None)
        elapsed = time.perf_counter() - start
        for piece in made:
            fragments.remove_object(piece)
        for prop in self.props:
            prop.hide_set(False)
            prop.hide_render = False
        return elapsed


def in_turns(runs: list[Callable[[], float]], rounds: int) -> list[float]:
    """The median of what each of `runs` returns (its own seconds, setup and clean-up left out), the runs taken
    in turns `rounds` times after one warm-up each, so that the machine's load falls on all alike."""
    for run in runs:
        run()
    spent: list[list[float]] = [[] for _ in runs]
    for _ in range(rounds):
        for run, times in zip(runs, spent):
            times.append(run())
    return [statistics.median(times) for times in spent]


def timed(fn: Callable[[], object]) -> Callable[[], float]:
    """`fn` as a run for `in_turns`: it gives the seconds `fn` took."""

    def run() -> float:
        start = time.perf_counter()
        fn()
        return time.perf_counter() - start

    return run


def package_at(revision: str) -> ModuleType:
    """blade_slice as it was at `revision`, imported as `blade_slice_base` (it imports itself relatively only)."""
    folder = pathlib.Path(tempfile.mkdtemp(prefix="blade_slice_base_"))
    archive = subprocess.run(["git", "archive", revision, "blade_slice"], cwd=ROOT, capture_output=True, check=True)
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(folder, filter="data")
    (folder / "blade_slice").rename(folder / "blade_slice_base")
    sys.path.insert(0, str(folder))
    return importlib.import_module("blade_slice_base")


def fresh_session(against: str | None) -> ModuleType | None:
    """An empty factory scene with the add-on registered, and the package as it was at `against`, if given."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blade_slice.register()
    return package_at(against) if against else None
