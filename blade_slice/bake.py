"""Baking pre-fractured assets: load a file, shatter its meshes, write the pieces."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import bmesh
import bpy
import numpy as np

from . import fragments
from .errors import CommandError
from .core.shatter import check_cut_settings
from .shatter import shatter_object
from .slicing import SliceError

# Suffix -> how to load it into an empty scene.
IMPORTERS = {
    ".glb": lambda path: bpy.ops.import_scene.gltf(filepath=path),
    ".gltf": lambda path: bpy.ops.import_scene.gltf(filepath=path),
    ".obj": lambda path: bpy.ops.wm.obj_import(filepath=path),
    ".fbx": lambda path: bpy.ops.import_scene.fbx(filepath=path),
    ".stl": lambda path: bpy.ops.wm.stl_import(filepath=path),
    ".ply": lambda path: bpy.ops.wm.ply_import(filepath=path),
}
# Imported vertices closer than this (object units) are one; the formats that split
# vertices write exact copies.
WELD_DISTANCE = 1e-6
INPUT_FORMATS = (".blend", *IMPORTERS)
OUTPUT_FORMATS = (".blend", ".glb")


def bake(input_path: Path, output_path: Path, *, pieces: int = 8, seed: int = 0, objects=None,
         jitter: float = 0.3, min_size: float = 0.0, passive: bool = False, physics: bool = True,
         progress: bool = True) -> list[str]:
    """Shatter the mesh objects of `input_path` and save to `output_path`; returns the pieces' names."""
    input_path, output_path = Path(input_path), Path(output_path)
    _check_paths(input_path, output_path)
    if pieces < 2:
        raise CommandError(f"--pieces must be at least 2, got {pieces}")
    try:
        check_cut_settings(jitter, min_size, names=("--jitter", "--min-size"))  # before loading: fail fast
    except ValueError as error:
        raise CommandError(str(error)) from None
    load(input_path)
    targets = _targets(objects)
    made = []
    began = time.perf_counter()
    for obj in targets:
        name = obj.name
        bar = ProgressBar(f"{name}", pieces - 1, enabled=progress)
        try:
            pieces_made = shatter_object(obj, pieces, seed=seed, jitter=jitter, min_size=min_size,
                                         start_deactivated=passive, physics=physics, on_cut=bar.update)
        except (SliceError, ValueError) as error:
            raise CommandError(f"object {name!r} cannot be cut: {error}") from None
        finally:
            bar.close()
        source = bpy.data.objects.get(name)
        if source is not None:  # kept as a ghost by the physics hand-off: the asset is the pieces alone
            fragments.remove_object(source)
        made.extend(p.name for p in pieces_made)
    save(output_path)
    if progress:
        print(f"{len(made)} pieces from {len(targets)} object(s) in {time.perf_counter() - began:.2f} s -> {output_path}",
              file=sys.stderr)
    return made


def load(path: Path) -> None:
    """Load `path` into a fresh session. A .blend's scripts never run."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".blend":
            bpy.context.preferences.filepaths.use_scripts_auto_execute = False
            result = bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=False)
        else:
            bpy.ops.wm.read_factory_settings(use_empty=True)
            result = IMPORTERS[suffix](str(path))
    except RuntimeError as error:
        reason = str(error).strip().splitlines()[-1].removeprefix("Error: ")  # Blender's last line names it
        raise CommandError(f"could not read {path}: {reason}") from None
    if "FINISHED" not in result:
        raise CommandError(f"could not read {path}")
    if suffix != ".blend":
        for mesh in {obj.data for obj in bpy.context.scene.objects if obj.type == "MESH"}:
            weld(mesh)


def weld(mesh: bpy.types.Mesh) -> None:
    """Merge the coincident vertices of an imported mesh, keeping its normals.

    glTF and PLY store a vertex per side of each UV seam and sharp edge: a closed
    mesh is open there, and an open cut gets no cap. UVs and normals are corner
    data, so nothing else changes.
    """
    normals = None
    if mesh.has_custom_normals:
        normals = np.empty((len(mesh.loops), 3), np.float32)
        mesh.corner_normals.foreach_get("vector", normals.ravel())
    welded = bmesh.new()
    try:
        welded.from_mesh(mesh)
        bmesh.ops.remove_doubles(welded, verts=welded.verts, dist=WELD_DISTANCE)
        welded.to_mesh(mesh)
    finally:
        welded.free()
    if normals is not None and len(mesh.loops) == len(normals):  # no face collapsed: corners kept their order
        mesh.normals_split_custom_set(normals)


def save(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".blend":
        bpy.ops.wm.save_as_mainfile(filepath=str(path), check_existing=False, copy=True)
    else:
        # Without the keyed physics hand-off: glTF has no rigid bodies to hand over to.
        bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", use_selection=False,
                                  export_animations=False)


def _check_paths(input_path: Path, output_path: Path) -> None:
    if not input_path.is_file():
        raise CommandError(f"input file not found: {input_path}")
    if input_path.suffix.lower() not in INPUT_FORMATS:
        raise CommandError(f"unknown input format {input_path.suffix or '(none)'!r}; use one of {', '.join(INPUT_FORMATS)}")
    if output_path.suffix.lower() not in OUTPUT_FORMATS:
        raise CommandError(f"unknown output format {output_path.suffix or '(none)'!r}; use .blend or .glb")


def _targets(names) -> list:
    if names:
        missing = [n for n in names if n not in bpy.data.objects]
        if missing:
            raise CommandError(f"no object named {missing[0]!r} in the input")
        return [bpy.data.objects[n] for n in names]
    meshes = [obj for obj in bpy.context.scene.objects if obj.type == "MESH"]
    if not meshes:
        raise CommandError("the input has no mesh objects to cut")
    return meshes


class ProgressBar:
    """A one-line progress bar on stderr, when stderr is a terminal (not in logs and pipes)."""

    WIDTH = 30

    def __init__(self, label: str, total: int, enabled: bool = True):
        self.label, self.total = label, max(total, 1)
        self.enabled = enabled and sys.stderr is not None and sys.stderr.isatty()
        self.update(0, total)

    def update(self, done: int, total: int | None = None) -> None:
        if not self.enabled:
            return
        filled = round(self.WIDTH * done / self.total)
        sys.stderr.write(f"\r{self.label}: [{'#' * filled}{'.' * (self.WIDTH - filled)}] {done}/{self.total} cuts")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
