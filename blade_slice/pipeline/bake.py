"""Baking one pre-fractured asset in this Blender session: load a file, shatter its meshes, write the pieces.

Everything that can be checked is checked before the file is read (options,
input, output path, the input's declared sizes: `input_checks`), and what the
file holds before it is cut (transforms, linked files). The output is claimed
and written atomically (`file_safety`) and carries the bake's mark (`marks`). A
baked .blend carries nothing that runs: text blocks registered to run on load
are unregistered and Python drivers removed, and the bake says so.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal, TypeVar, cast

import bmesh
import bpy
import numpy as np
from mathutils import Vector

from ..cut import fragments, pipeline
from ..cut.errors import CommandError, SliceError
from ..cut.shatter import OutputOptions, shatter_object
from ..mesh.mesh_io import mesh_of
from ..physics import live_run
from ..physics.collision_shapes import is_collision_helper
from ..physics.glue import GLUE_KEY
from . import file_safety, interrupts, marks, stages
from .bake_options import INPUT_SUFFIXES, BakeOptions, asset_seed, check_paths
from .progress import ProgressBar

# Suffix -> how to load it into an empty scene (.blend is opened instead).
IMPORTERS = {
    ".glb": lambda path: bpy.ops.import_scene.gltf(filepath=path),
    ".gltf": lambda path: bpy.ops.import_scene.gltf(filepath=path),
    ".obj": lambda path: bpy.ops.wm.obj_import(filepath=path),
    ".fbx": lambda path: bpy.ops.import_scene.fbx(filepath=path),
    ".stl": lambda path: bpy.ops.wm.stl_import(filepath=path),
    ".ply": lambda path: bpy.ops.wm.ply_import(filepath=path),
}
assert set(IMPORTERS) | {".blend"} == set(INPUT_SUFFIXES)
Block = TypeVar("Block", bound=bpy.types.ID)
# Blender's `Driver.type` and `DriverVariable.type`.
DriverKind = Literal["AVERAGE", "SUM", "SCRIPTED", "MIN", "MAX"]
VariableKind = Literal["SINGLE_PROP", "TRANSFORMS", "ROTATION_DIFF", "LOC_DIFF", "CONTEXT_PROP"]
# A larger scale overflows 32-bit floats (Blender's) once squared, as the pieces' transforms are built.
MAX_SCALE = float(np.sqrt(np.finfo(np.float32).max))
# The ID collections whose data-blocks may name a file the input reads.
FILE_USERS = ("libraries", "images", "sounds", "movieclips", "fonts", "volumes", "cache_files")


@dataclass
class BakeResult:
    """What one bake did; the batch report holds one per asset."""

    input: str
    output: str
    seed: int  # the shatter seed, derived from --seed-name (the file name, or its path in a batch's folder) and --seed
    pieces: int = 0
    objects: int = 0
    object_pieces: dict[str, int] = field(default_factory=dict)  # the pieces each object became
    bake_seconds: float = 0.0
    started_at: str = ""  # when the bake began, ISO 8601 in UTC: with the launch time, Blender's start-up cost
    disarmed: list[str] = field(default_factory=list)  # what could run in the input and no longer does
    skipped: list[str] = field(default_factory=list)  # objects left as they were, and why
    notes: list[str] = field(default_factory=list)  # anything else the user should know (a missing library)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def bake(
    input_path: Path,
    output_path: Path,
    options: BakeOptions = BakeOptions(),
    *,
    overwrite: bool = False,
    progress: bool = True,
    seed_name: str = "",
) -> BakeResult:
    """Shatter the mesh objects of `input_path` and save them to `output_path`.

    Raises CommandError naming the problem; the output is then left as it was.
    """
    input_path, output_path = Path(input_path), Path(output_path)
    result = BakeResult(
        str(input_path),
        str(output_path),
        asset_seed(seed_name or input_path.name, options.seed),
        started_at=datetime.now(UTC).isoformat(),
    )
    began = time.perf_counter()
    check_paths(input_path, output_path, overwrite=overwrite)
    with file_safety.atomic_output(output_path, overwrite) as temp:
        _step("loading")
        load(input_path)
        _step("loaded")
        result.notes = check_linked_files(output_path)
        targets, result.skipped = _targets(options.objects)
        for obj in targets:
            check_transform(obj)
        for obj in targets:
            result.pieces += _shatter(obj, options, result, progress)
        result.objects = len(targets)
        if output_path.suffix.lower() == ".blend":  # glTF carries no scripts
            result.disarmed += disarm()
            if options.ground and options.physics:
                add_ground(_scene())
            live_run.release(_scene())  # nothing played live in a bake: the asset's cache is Blender's
        else:  # nor rigid bodies: the collision helpers and glue would be stray empties there
            for helper in [obj for obj in bpy.data.objects if is_collision_helper(obj) or obj.get(GLUE_KEY)]:
                fragments.remove_object(helper)
        _step("saving")
        save(temp, output_path, marks.mark(result.pieces, result.seed, input_path.name))
        _step("saved")
    stages.reached("renamed")
    result.bake_seconds = time.perf_counter() - began
    return result


GROUND_NAME = "Bake Ground"
GROUND_KEY = "blade_slice_bake_ground"  # custom property marking the ground: a bake of a baked file leaves it
GROUND_MARGIN = 2.0  # the ground reaches this many times the pieces' extent round them
GROUND_DEPTH = 0.25  # its thickness, as a fraction of their extent


def add_ground(scene: bpy.types.Scene) -> bpy.types.Object | None:
    """A passive ground plane just under the scene's rigid bodies, in a collection of its own (so that linking
    the pieces brings no ground along): opened and played, the baked file shows them fall and rest."""
    world = scene.rigidbody_world
    bodies_collection = world.collection if world is not None else None
    bodies = [obj for obj in bodies_collection.objects if obj.rigid_body] if bodies_collection is not None else []
    if not bodies_collection or not bodies:
        return None
    corners = np.array([obj.matrix_world @ Vector(corner) for obj in bodies for corner in obj.bound_box])
    low, high = corners.min(axis=0), corners.max(axis=0)
    half = (1.0 + GROUND_MARGIN) * np.maximum((high - low)[:2] / 2, 1e-3)
    # A slab, its top just under the pieces: a plane's box has no thickness, and pieces resting on it from
    # the first frame sank through it.
    depth = max(float(np.max(high - low)), 1e-3) * GROUND_DEPTH
    x, y = half
    # Centred on its origin: Blender's box shape is (from the object's dimensions, about its origin).
    vertices = [(sx * x, sy * y, sz * depth / 2) for sz in (-1, 1) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    mesh = bpy.data.meshes.new(GROUND_NAME)
    mesh.from_pydata(vertices, [], faces)
    ground = bpy.data.objects.new(GROUND_NAME, mesh)
    ground[GROUND_KEY] = True
    ground[fragments.UNCUTTABLE_PROPERTY] = True  # nor does the blade cut it
    ground.location = ((low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2] - depth / 2)
    collection = bpy.data.collections.new(GROUND_NAME)
    scene.collection.children.link(collection)
    collection.objects.link(ground)
    bodies_collection.objects.link(ground)
    body = ground.rigid_body
    assert body is not None  # linked into the world's collection, it is a body
    body.type = "PASSIVE"
    body.collision_shape = "BOX"
    return ground


def _step(stage: str) -> None:
    """Stop here if a signal came (or the stage hook sends one)."""
    interrupts.checkpoint()
    stages.reached(stage)
    interrupts.checkpoint()


def _shatter(obj: bpy.types.Object, options: BakeOptions, result: BakeResult, progress: bool) -> int:
    """Shatter one object; its simple drivers go to each piece. Returns the number of pieces."""
    name = obj.name
    drivers = [_DriverCopy.of(curve) for curve in obj.animation_data.drivers] if obj.animation_data else []
    bar = ProgressBar(name, options.pieces - (options.pattern == "planes"), enabled=progress)

    def on_cut(done: int, total: int) -> None:
        bar.update(done, total)
        _step("cutting")

    try:
        pieces = shatter_object(
            obj,
            options.pieces,
            seed=result.seed,
            jitter=options.jitter,
            min_size=options.min_size,
            start_deactivated=options.passive,
            physics=options.physics,
            fracture=options.fracture(),
            output=OutputOptions(glue=options.glue),
            on_cut=on_cut,
        )
    except (SliceError, ValueError) as error:
        raise CommandError(f"object {name!r} cannot be cut: {error}") from None
    finally:
        bar.close()
    for driver in drivers:
        if driver.python:
            result.disarmed.append(f"Python driver on {name!r} {driver.where} not carried to its pieces")
            continue
        for piece in pieces:
            driver.add_to(piece)
    source = bpy.data.objects.get(name)
    if source is not None:  # kept as a ghost by the physics hand-off: the asset is the pieces alone
        fragments.remove_object(source)
    result.object_pieces[name] = len(pieces)
    return len(pieces)


@dataclass
class _DriverCopy:
    """A driver of an object about to be cut, as plain values: the shatter removes the object and its drivers."""

    data_path: str
    index: int
    kind: DriverKind
    expression: str
    use_self: bool
    python: bool
    variables: list[tuple[str, VariableKind, list[dict[str, Any]]]]  # name, type, each target's settings

    TARGET_SETTINGS = (
        "id_type",
        "id",
        "data_path",
        "bone_target",
        "transform_type",
        "transform_space",
        "rotation_mode",
    )

    @classmethod
    def of(cls, curve: bpy.types.FCurve) -> _DriverCopy:
        driver = _driver(curve)
        variables = [
            (v.name, v.type, [{key: getattr(t, key) for key in cls.TARGET_SETTINGS} for t in v.targets])
            for v in driver.variables
        ]
        return cls(
            curve.data_path,
            curve.array_index,
            driver.type,
            driver.expression,
            driver.use_self,
            _runs_python(driver),
            variables,
        )

    @property
    def where(self) -> str:
        return f"{self.data_path}[{self.index}]"

    def add_to(self, obj: bpy.types.Object) -> None:
        # One F-curve: with an index, or for a property that is not an array (5.0's API types add a list).
        curve = (
            obj.driver_add(self.data_path, self.index)
            if self.index or self._indexed(obj)
            else obj.driver_add(self.data_path)
        )
        assert isinstance(curve, bpy.types.FCurve), "one driver, one F-curve"
        driver = _driver(curve)
        driver.type, driver.expression, driver.use_self = self.kind, self.expression, self.use_self
        for name, kind, targets in self.variables:
            variable = driver.variables.new()
            variable.name, variable.type = name, kind
            for target, settings in zip(variable.targets, targets):
                for key, value in settings.items():
                    if key == "id" and settings["id_type"] != "OBJECT" and kind == "SINGLE_PROP":
                        target.id_type = settings["id_type"]
                    if value is not None and (key != "id_type" or kind == "SINGLE_PROP"):
                        setattr(target, key, value)

    def _indexed(self, obj: bpy.types.Object) -> bool:
        return obj.path_resolve(self.data_path).__class__.__name__ not in ("bool", "int", "float", "str")


def check_transform(obj: bpy.types.Object) -> None:
    """Raise CommandError for an object whose world transform is not finite or whose scale would overflow."""
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    scale = np.linalg.norm(matrix[:3, :3], axis=0)
    shown = ", ".join(f"{value:g}" for value in scale)
    if not np.isfinite(matrix).all():
        raise CommandError(
            f"object {obj.name!r} has a transform that is not a number (scale {shown}); fix it in Blender"
        )
    if scale.max() > MAX_SCALE:
        raise CommandError(
            f"object {obj.name!r} has a scale of {scale.max():g}, more than 32-bit floats allow "
            f"({MAX_SCALE:.3g}); apply or reduce it"
        )


def check_linked_files(output_path: Path) -> list[str]:
    """Raise CommandError when the output names a file the open input links; returns a note per missing library."""
    notes = []
    for kind in FILE_USERS:
        for block in getattr(bpy.data, kind):
            filepath = getattr(block, "filepath", "")
            if not filepath or getattr(block, "packed_file", None) is not None:
                continue
            path = Path(bpy.path.abspath(filepath, library=block.library))
            if file_safety.same_file(output_path, path):
                raise CommandError(f"output {output_path} is {path}, which the input links; name another output")
            if kind == "libraries" and not path.exists():
                notes.append(f"library {path} is missing; what the input links from it stays a placeholder")
    return notes


def load(path: Path) -> None:
    """Load `path` into a fresh session. A .blend's scripts never run."""
    suffix = path.suffix.lower()
    try:
        with quiet():
            if suffix == ".blend":
                preferences = bpy.context.preferences
                if preferences is not None:
                    preferences.filepaths.use_scripts_auto_execute = False
                outcome = bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=False)
            else:
                # Not read_factory_settings: it would also reset the preferences, disabling this extension.
                bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
                outcome = IMPORTERS[suffix](str(path))
    except (RuntimeError, OSError, ValueError) as error:
        interrupts.checkpoint()
        reason = str(error).strip().splitlines()[-1].removeprefix("Error: ")  # Blender's last line names it
        raise CommandError(f"could not read {path}: {reason}") from None
    if not _finished(outcome):
        raise CommandError(f"could not read {path}")
    if suffix != ".blend":
        for mesh in {mesh_of(obj) for obj in _scene().objects if obj.type == "MESH"}:
            weld(mesh)


def weld(mesh: bpy.types.Mesh) -> None:
    """Merge the vertices of an imported mesh whose positions are bitwise equal, keeping its normals.

    glTF and PLY store a vertex per side of each UV seam and sharp edge, as exact
    copies: a closed mesh is open there, and an open cut gets no cap. UVs and
    normals are corner data, so nothing else changes. (bmesh's `remove_doubles`
    with distance 0 merges nothing on 4.2.)
    """
    positions = np.empty((len(mesh.vertices), 3), np.float32)
    mesh.vertices.foreach_get("co", positions.ravel())
    _, first, inverse = np.unique(
        positions.view(np.dtype((np.void, 12))).ravel(), return_index=True, return_inverse=True
    )
    target = first[inverse.ravel()]
    duplicates = np.flatnonzero(target != np.arange(len(target)))
    if not len(duplicates):
        return
    normals = None
    if mesh.has_custom_normals:
        normals = np.empty((len(mesh.loops), 3), np.float32)
        mesh.corner_normals.foreach_get("vector", normals.ravel())
    welded = bmesh.new()
    try:
        welded.from_mesh(mesh)
        welded.verts.ensure_lookup_table()
        verts = welded.verts
        bmesh.ops.weld_verts(welded, targetmap={verts[i]: verts[target[i]] for i in duplicates.tolist()})
        welded.to_mesh(mesh)
    finally:
        welded.free()
    if normals is not None and len(mesh.loops) == len(normals):  # no face collapsed: corners kept their order
        mesh.normals_split_custom_set(normals)


def disarm() -> list[str]:
    """Make the open file inert: unregister text blocks set to run on load, remove Python drivers.

    Returns one line per change. Linked data that would run is made local first: the
    library file is not ours to change, and linked as it is, it would run there.
    """
    changes: list[str] = []
    for text in list(bpy.data.texts):
        if text.use_module:
            text = _made_local(text, changes)
            text.use_module = False
            changes.append(f"text {text.name!r} no longer runs on load")
    for owner in list(_ids()):
        animation = _animation(owner)
        if animation is None or not any(_runs_python(_driver(curve)) for curve in animation.drivers):
            continue
        owner = _made_local(owner, changes)
        animation = _animation(owner)
        assert animation is not None  # the local copy has the drivers too
        for curve in [curve for curve in animation.drivers if _runs_python(_driver(curve))]:
            changes.append(f"Python driver on {owner.name!r} {curve.data_path}[{curve.array_index}] removed")
            animation.drivers.remove(curve)
    return changes


def _runs_python(driver: bpy.types.Driver) -> bool:
    return driver.type == "SCRIPTED" and not driver.is_simple_expression


def _driver(curve: bpy.types.FCurve) -> bpy.types.Driver:
    """The driver of a driver's F-curve (an F-curve of an action has none)."""
    driver = curve.driver
    assert driver is not None, curve.data_path
    return driver


def _animation(block: bpy.types.ID) -> bpy.types.AnimData | None:
    """The animation data of a data-block, if its kind has any."""
    return getattr(block, "animation_data", None)


def _made_local(block: Block, changes: list[str]) -> Block:
    """`block`, made local when it is linked from a library (saying so in `changes`)."""
    if block.library is None:
        return block
    library = bpy.path.abspath(block.library.filepath)
    local = block.make_local() or block  # a local copy of the same kind
    changes.append(f"{local.name!r}, linked from {library}, is now local: it held a script")
    return local


def _ids() -> Iterator[bpy.types.ID]:
    """Every data-block of the open file, linked ones too, and the node trees embedded in them."""
    for name in dir(bpy.data):
        collection = getattr(bpy.data, name, None)
        if not isinstance(collection, bpy.types.bpy_prop_collection):
            continue
        for block in collection:
            if not isinstance(block, bpy.types.ID):
                continue
            yield block
            embedded = getattr(block, "node_tree", None)
            if isinstance(embedded, bpy.types.ID):
                yield embedded


def save(temp: Path, path: Path, mark: str) -> None:
    """Write the open file to `temp` in `path`'s format, carrying `mark`."""
    blend = path.suffix.lower() == ".blend"
    if blend:
        _scene()[marks.MARK_KEY] = mark
    try:
        with quiet():
            if blend:
                # A fresh temporary name: Blender keeps no `.blend1` backup of a file that was not there.
                # Uncompressed whatever the input was, so that a batch can find the mark without Blender.
                outcome = bpy.ops.wm.save_as_mainfile(
                    filepath=str(temp), check_existing=False, copy=True, compress=False
                )
            else:
                # Without the keyed physics hand-off: glTF has no rigid bodies to hand over to.
                outcome = bpy.ops.export_scene.gltf(
                    filepath=str(temp), export_format="GLB", use_selection=False, export_animations=False
                )
    except (RuntimeError, OSError) as error:
        interrupts.checkpoint()
        reason = str(error).strip().splitlines()[-1].removeprefix("Error: ")
        raise CommandError(f"could not write {path}: {reason}") from None
    interrupts.checkpoint()
    if not _finished(outcome):  # whatever it left in `temp` is not renamed into place
        raise CommandError(f"could not write {path}")
    if not blend:
        marks.mark_glb(temp, mark)


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Hold back what Blender and its importers print, from Python and from C alike.

    Their lines would come before the bake's own (an error is reported in one line).
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


def _finished(outcome: object) -> bool:
    """Whether an operator call finished (fake-bpy-module types `bpy.ops` calls as returning None)."""
    return "FINISHED" in cast(set[str], outcome)


def _scene() -> bpy.types.Scene:
    return pipeline.scene_of(bpy.context)


def _targets(names: tuple[str, ...]) -> tuple[list[bpy.types.Object], list[str]]:
    """The objects to shatter, and the lines saying which were skipped (linked from a library)."""
    if names:
        missing = [n for n in names if n not in bpy.data.objects]
        if missing:
            raise CommandError(f"no object named {missing[0]!r} in the input")
        candidates = [bpy.data.objects[n] for n in names]
    else:
        candidates = [obj for obj in _scene().objects if obj.type == "MESH" and not obj.get(GROUND_KEY)]
    protected = fragments.protected_collections()
    targets: list[bpy.types.Object] = []
    skipped: list[str] = []
    for obj in candidates:
        if obj.library is not None:
            skipped.append(f"{obj.name!r} is linked from {bpy.path.abspath(obj.library.filepath)}; left as it is")
        elif (reason := fragments.uncuttable_reason(obj, protected)) is not None:
            skipped.append(f"{reason}; left as it is")
        else:
            targets.append(obj)
    if not targets:
        if not skipped:
            raise CommandError("the input has no mesh objects to cut")
        linked = all(obj.library is not None for obj in candidates)
        raise CommandError(
            f"nothing to cut: every mesh object is linked from a library ({skipped[0]})"
            if linked
            else f"nothing to cut: {skipped[0]}"
        )
    return targets, skipped
