"""`python -m blade_slice bake`: every input format in, .blend and .glb out, one line per failure.

Inputs are made here with Blender's own exporters from one UV sphere. Most
runs call `cli.main([...])` in this process, the code `blender --background
--python-expr` runs too; one success and one failure run as a real
`python -m blade_slice` process from the repository root. Outputs are judged
by loading them again: the pieces are there, valid, closed, and add up to the
sphere.
"""

from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
from mathutils import Vector  # noqa: E402

from blade_slice.cut.fragments import CUTS_KEY, ROOT_KEY  # noqa: E402
from blade_slice.physics import live_run  # noqa: E402
from blade_slice.physics.collision_shapes import HELPER_KEY  # noqa: E402
from blade_slice.pipeline import cli, marks  # noqa: E402
from blade_slice.pipeline.bake import GROUND_NAME, load  # noqa: E402
from blade_slice.pipeline.bake_options import MAX_PIECES  # noqa: E402
from blade_slice.pipeline.marks import glb_json  # noqa: E402
from tests.support.pieces import is_closed, world_positions, world_volume  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PIECES = 5
# Exporters write positions as text (OBJ: 6 decimals) or float32: volumes agree to well under this.
VOLUME_RELATIVE = 1e-4
EXPORTERS = {
    "obj": lambda path: bpy.ops.wm.obj_export(filepath=path),
    "fbx": lambda path: bpy.ops.export_scene.fbx(filepath=path),
    "stl": lambda path: bpy.ops.wm.stl_export(filepath=path),
    "ply": lambda path: bpy.ops.wm.ply_export(filepath=path),
    "glb": lambda path: bpy.ops.export_scene.gltf(filepath=path, export_format="GLB"),
    "gltf": lambda path: bpy.ops.export_scene.gltf(filepath=path, export_format="GLTF_SEPARATE"),
    "blend": lambda path: bpy.ops.wm.save_as_mainfile(filepath=path, copy=True),
}


# Registered, so that `cli.main` finds the add-on registered and leaves registration to the tests.
pytestmark = pytest.mark.usefixtures("registered_addon")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict:
    """Path per format of a file holding one UV sphere "Ball", and "volume": the sphere's volume."""
    folder = tmp_path_factory.mktemp("inputs")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=1.0)
    bpy.context.object.name = "Ball"
    made = {"volume": world_volume(bpy.context.object)}
    for extension, export in EXPORTERS.items():
        path = folder / f"ball.{extension}"
        assert export(str(path)) == {"FINISHED"}
        made[extension] = path
    return made


@pytest.fixture(scope="module")
def bad_blends(tmp_path_factory) -> dict:
    """.blend files whose only mesh cannot be shattered."""
    folder = tmp_path_factory.mktemp("bad")
    cases = {
        "single_vertex": ([(0.0, 0.0, 0.0)], []),
        "loose_edges": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [(0, 1), (1, 2), (2, 3), (3, 0)]),
    }
    paths = {}
    for name, (vertices, edges) in cases.items():
        bpy.ops.wm.read_factory_settings(use_empty=True)
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata(vertices, edges, [])
        bpy.context.scene.collection.objects.link(bpy.data.objects.new(name, mesh))
        paths[name] = folder / f"{name}.blend"
        bpy.ops.wm.save_as_mainfile(filepath=str(paths[name]), copy=True)
    return paths


def bake(*arguments) -> int:
    return cli.main(["bake", *map(str, arguments), "--quiet"])


# -- reading outputs back ---------------------------------------------------------


def open_pieces(path: Path) -> list:
    """The fragments in a saved .blend, opened as a user would."""
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    return sorted((o for o in bpy.data.objects if CUTS_KEY in o), key=lambda o: o.name)


def import_glb(path: Path) -> list:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.import_scene.gltf(filepath=str(path)) == {"FINISHED"}
    return [o for o in bpy.data.objects if o.type == "MESH"]


def check_pieces(pieces: list, volume: float, welded: bool = True) -> None:
    """`welded=False` for glTF: it splits vertices where normals or UVs do, so only the surface is closed."""
    assert len(pieces) == PIECES
    for piece in pieces:
        assert piece.data.validate(verbose=True) is False
        assert is_closed(piece.data) or not welded
    assert sum(world_volume(p) for p in pieces) == pytest.approx(volume, rel=VOLUME_RELATIVE)


# -- round trips --------------------------------------------------------------------


@pytest.mark.parametrize("extension", list(EXPORTERS))
def test_each_input_format_bakes_to_a_blend(inputs, tmp_path, extension):
    output = tmp_path / "pieces.blend"
    assert bake(inputs[extension], "-o", output, "--pieces", PIECES, "--seed", 3) == cli.EXIT_OK
    pieces = open_pieces(output)
    check_pieces(pieces, inputs["volume"])
    assert {p[ROOT_KEY].lower() for p in pieces} == {"ball"}  # STL and PLY name it after the file
    assert all(p.rigid_body is not None and p.rigid_body.type == "ACTIVE" for p in pieces)
    # The source is gone; what is left besides the pieces are their collision helpers and the ground.
    others = [o.name for o in bpy.data.objects if o.type == "MESH" and CUTS_KEY not in o and HELPER_KEY not in o]
    assert others == [GROUND_NAME]


def test_a_baked_blend_stands_its_pieces_on_a_ground_they_rest_on(inputs, tmp_path):
    output = tmp_path / "pieces.blend"
    assert bake(inputs["blend"], "-o", output, "--pieces", PIECES, "--seed", 3) == cli.EXIT_OK
    pieces = open_pieces(output)
    ground = bpy.data.objects[GROUND_NAME]
    assert ground.rigid_body.type == "PASSIVE"
    world = bpy.context.scene.rigidbody_world.collection
    assert {c.name for c in ground.users_collection} == {GROUND_NAME, world.name}  # the pieces' collection: not
    scene = bpy.context.scene
    for frame in range(scene.frame_start, scene.frame_start + 60):  # played as opened: they fall and rest
        scene.frame_set(frame)
    floor = max((ground.matrix_world @ Vector(corner)).z for corner in ground.bound_box)  # its top
    lowest = min(world_positions(piece)[:, 2].min() for piece in pieces)
    assert floor - 0.05 < lowest < floor + 0.1  # resting on it (hulls sit a few cm into the mesh's curve)

    output = tmp_path / "no_ground.blend"
    assert bake(inputs["blend"], "-o", output, "--pieces", PIECES, "--no-ground") == cli.EXIT_OK
    open_pieces(output)
    assert GROUND_NAME not in bpy.data.objects


@pytest.mark.parametrize("extension", list(EXPORTERS))
def test_each_input_format_bakes_to_a_glb(inputs, tmp_path, extension):
    output = tmp_path / "pieces.glb"
    assert bake(inputs[extension], "-o", output, "--pieces", PIECES, "--seed", 3) == cli.EXIT_OK
    check_pieces(import_glb(output), inputs["volume"], welded=False)
    assert list(bpy.data.actions) == []  # the keyed physics hand-off stays out of the glTF
    assert {o.type for o in bpy.data.objects} == {"MESH"}  # and so do the collision helpers


def test_the_same_seed_bakes_the_same_pieces(inputs, tmp_path):
    runs = []
    for seed in (5, 5, 6):
        output = tmp_path / f"seed_{seed}_{len(runs)}.blend"
        assert bake(inputs["blend"], "-o", output, "--pieces", PIECES, "--seed", seed) == cli.EXIT_OK
        runs.append([world_positions(p) for p in open_pieces(output)])
    first, again, other = runs
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert any(a.shape != b.shape or not np.allclose(a, b) for a, b in zip(first, other))


def test_options_reach_the_shatter(tmp_path):
    """--object picks one of two meshes; --passive and --no-physics set up the bodies."""
    source = tmp_path / "two.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(location=(-2.0, 0.0, 0.0))
    bpy.context.object.name = "Left"
    bpy.ops.mesh.primitive_cube_add(location=(2.0, 0.0, 0.0))
    bpy.context.object.name = "Right"
    bpy.ops.wm.save_as_mainfile(filepath=str(source), copy=True)

    output = tmp_path / "passive.blend"
    assert bake(source, "-o", output, "--pieces", 4, "--object", "Right", "--passive") == cli.EXIT_OK
    pieces = open_pieces(output)
    assert len(pieces) == 4 and {p[ROOT_KEY] for p in pieces} == {"Right"}
    assert all(p.rigid_body.use_start_deactivated for p in pieces)
    assert "Left" in bpy.data.objects and "Right" not in bpy.data.objects

    output = tmp_path / "static.blend"
    assert bake(source, "-o", output, "--pieces", 3, "--no-physics") == cli.EXIT_OK
    pieces = open_pieces(output)
    assert sorted(p[ROOT_KEY] for p in pieces) == ["Left"] * 3 + ["Right"] * 3  # every mesh by default
    assert all(p.rigid_body is None for p in pieces)


def test_a_bake_keeps_no_live_run(tmp_path):
    """Pieces cut mid-run in a bake were never seen playing: the baked file's cache is Blender's, edits re-simulate."""
    source = tmp_path / "late.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    bpy.context.scene.frame_set(40)
    bpy.ops.wm.save_as_mainfile(filepath=str(source), copy=True)
    output = tmp_path / "late_baked.blend"
    assert bake(source, "-o", output, "--pieces", 3) == cli.EXIT_OK
    assert len(open_pieces(output)) == 3
    scene = bpy.context.scene
    assert scene.frame_current == 40 and scene.rigidbody_world is not None
    assert not live_run.is_kept(scene) and not scene.rigidbody_world.point_cache.is_baked


def test_scripts_inside_an_input_blend_never_run(tmp_path):
    text_marker, driver_marker = tmp_path / "text_ran", tmp_path / "driver_ran"
    source = tmp_path / "scripted.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    text = bpy.data.texts.new("marker.py")
    text.write(f"import pathlib\npathlib.Path({str(text_marker)!r}).write_text('ran')\n")
    text.use_module = True  # registered: runs on load when scripts may run
    driver = bpy.context.object.driver_add("location", 0).driver
    driver.type = "SCRIPTED"
    driver.expression = f"__import__('pathlib').Path({str(driver_marker)!r}).write_text('ran') * 0"
    bpy.ops.wm.save_as_mainfile(filepath=str(source), copy=True)
    for marker in (text_marker, driver_marker):
        marker.unlink(missing_ok=True)  # saving evaluates the driver once

    # The check can fail: opened as trusted, the file does run both.
    preferences = bpy.context.preferences.filepaths
    preferences.use_scripts_auto_execute = True
    try:
        bpy.ops.wm.open_mainfile(filepath=str(source), use_scripts=True, load_ui=False)
        bpy.context.scene.frame_set(2)
    finally:
        preferences.use_scripts_auto_execute = False
    assert text_marker.exists() and driver_marker.exists()
    for marker in (text_marker, driver_marker):
        marker.unlink()

    output = tmp_path / "baked.blend"
    assert bake(source, "-o", output, "--pieces", 3) == cli.EXIT_OK
    assert not text_marker.exists() and not driver_marker.exists()
    assert len(open_pieces(output)) == 3


def test_the_progress_bar_fills_up_on_a_terminal(inputs, tmp_path, monkeypatch):
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    output = tmp_path / "pieces.blend"
    assert cli.main(["bake", str(inputs["glb"]), "-o", str(output), "--pieces", "4"]) == cli.EXIT_OK
    states = [state for state in terminal.getvalue().split("\r") if state]
    assert states[0].startswith("Ball: [" + "." * 30 + "] 0/3 cuts")
    assert states[-1].startswith("Ball: [" + "#" * 30 + "] 3/3 cuts\n")
    assert "4 pieces from 1 object(s)" in states[-1] and str(output) in states[-1]


# -- failures -------------------------------------------------------------------------


@pytest.fixture
def failure(capsys, tmp_path):
    """Run a bake that must fail: returns its one stderr line; checks nothing was written."""

    def run(*arguments, output=None, expect_output=False) -> str:
        """`expect_output`: the output is there before; it must be left as it was (the caller checks)."""
        output = output or tmp_path / "never.blend"
        code = cli.main(["bake", *map(str, arguments[:1]), "-o", str(output), *map(str, arguments[1:])])
        stderr = capsys.readouterr().err
        assert code == cli.EXIT_ERROR, stderr
        assert "Traceback" not in stderr
        lines = stderr.strip().splitlines()
        assert len(lines) == 1, stderr
        assert lines[0].startswith("python -m blade_slice bake: error: ")
        if expect_output is not None:  # None: the caller checks (a symlink that leads nowhere)
            assert Path(output).exists() == expect_output
        return lines[0]

    return run


def test_a_missing_input_fails_cleanly(failure, tmp_path):
    assert "input file not found" in failure(tmp_path / "nothing.glb")


def test_an_unknown_input_format_fails_cleanly(failure, tmp_path):
    odd = tmp_path / "ball.xyz"
    odd.write_text("not a mesh")
    assert "unknown input format '.xyz'" in failure(odd)


def test_an_unknown_output_format_fails_cleanly(failure, inputs, tmp_path):
    assert "unknown output format '.txt'" in failure(inputs["glb"], output=tmp_path / "pieces.txt")


def test_an_object_that_does_not_exist_fails_cleanly(failure, inputs):
    assert "no object named 'Nope'" in failure(inputs["blend"], "--object", "Nope")


@pytest.mark.parametrize("name", ["single_vertex", "loose_edges"])
def test_a_mesh_that_cannot_be_cut_fails_cleanly(failure, bad_blends, name):
    line = failure(bad_blends[name])
    assert f"object {name!r} cannot be cut" in line and "no faces" in line


def test_a_minimum_size_bigger_than_the_object_fails_cleanly(failure, inputs):
    line = failure(inputs["glb"], "--min-size", 10)
    assert "object 'Ball' cannot be cut" in line and "minimum piece size" in line


@pytest.mark.parametrize("extension", ["blend", "glb", "fbx"])
def test_a_damaged_input_fails_cleanly(failure, tmp_path, extension):
    damaged = tmp_path / f"damaged.{extension}"
    damaged.write_bytes(b"this is not a real file" * 10)
    assert f"could not read {damaged}" in failure(damaged)


@pytest.mark.parametrize(
    "arguments, message",
    [
        (("--pieces", 1), f"--pieces must be between 2 and {MAX_PIECES}, got 1"),
        (("--pieces", MAX_PIECES + 1), f"--pieces must be between 2 and {MAX_PIECES}, got {MAX_PIECES + 1}"),
        (("--seed", -1), "--seed must not be negative"),
        (("--jitter", 2), "--jitter must be between 0 and 1"),
        (("--jitter", "nan"), "--jitter must be between 0 and 1, got nan"),
        (("--min-size", -1), "--min-size must not be negative"),
        (("--min-size", "nan"), "--min-size must be a finite number"),
        (("--min-size", "inf"), "--min-size must be a finite number"),
        (("--object", "Ball", "--object", "Ball"), "--object 'Ball' is given more than once"),
        (("--jobs", 0), "--jobs must be at least 1"),
        (("--format", "glb"), "--format is for batches"),
    ],
)
def test_bad_options_fail_cleanly(failure, inputs, arguments, message):
    assert message in failure(inputs["glb"], *arguments)


def test_usage_errors_exit_with_the_usage_code(capsys):
    assert cli.main(["bake"]) == cli.EXIT_USAGE
    assert "the following arguments are required" in capsys.readouterr().err


# -- a real process -------------------------------------------------------------------


def run_module(*arguments) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "blade_slice", *map(str, arguments)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_python_dash_m_bakes_a_file(inputs, tmp_path):
    output = tmp_path / "pieces.blend"
    completed = run_module("bake", inputs["glb"], "-o", output, "--pieces", PIECES, "--seed", 2)
    assert completed.returncode == 0, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{PIECES} pieces from 1 object(s)"), completed.stderr
    check_pieces(open_pieces(output), inputs["volume"])


def test_python_dash_m_fails_with_one_line(tmp_path):
    completed = run_module("bake", tmp_path / "nothing.glb", "-o", tmp_path / "out.blend")
    assert completed.returncode == cli.EXIT_ERROR
    assert completed.stderr.strip().splitlines() == [
        f"python -m blade_slice bake: error: input file not found: {tmp_path / 'nothing.glb'}"
    ]


def test_a_corrupt_fbx_prints_one_line_and_nothing_else(tmp_path):
    damaged = tmp_path / "damaged.fbx"
    damaged.write_bytes(b"this is not a real file" * 10)
    completed = run_module("bake", damaged, "-o", tmp_path / "out.blend")
    assert completed.returncode == cli.EXIT_ERROR
    assert completed.stdout == ""  # the importer's own report is held back
    (line,) = completed.stderr.strip().splitlines()
    assert line.startswith(f"python -m blade_slice bake: error: could not read {damaged}"), line


# -- no file is ever lost ---------------------------------------------------------------


def folder_listing(folder: Path) -> list[str]:
    return sorted(path.name for path in folder.iterdir())


@pytest.mark.parametrize("extension", ["glb", "blend"])
def test_an_output_naming_the_input_is_refused(failure, inputs, tmp_path, extension):
    source = tmp_path / "in" / f"ball.{extension}"
    source.parent.mkdir()
    source.write_bytes(inputs[extension].read_bytes())
    (tmp_path / "link").symlink_to(source.parent)
    for output in (source, tmp_path / "in" / ".." / "in" / source.name, tmp_path / "link" / source.name):
        line = failure(source, output=output, expect_output=True)
        assert f"output {output} is the input {source}" in line
    assert source.read_bytes() == inputs[extension].read_bytes()
    assert folder_listing(source.parent) == [source.name]


def test_an_existing_output_is_kept_unless_overwrite_is_given(failure, inputs, tmp_path):
    output = tmp_path / "pieces.blend"
    output.write_bytes(b"an older bake")
    assert "already exists; pass --overwrite" in failure(inputs["glb"], output=output, expect_output=True)
    assert output.read_bytes() == b"an older bake"
    for _ in range(2):  # replacing twice: Blender would keep the first as pieces.blend1
        assert bake(inputs["glb"], "-o", output, "--pieces", PIECES, "--overwrite") == cli.EXIT_OK
    check_pieces(open_pieces(output), inputs["volume"])
    assert folder_listing(tmp_path) == ["pieces.blend"]  # no pieces.blend1, no pieces.blend@, no temporary file


def test_an_output_that_is_a_folder_is_refused(failure, inputs, tmp_path):
    folder = tmp_path / "pieces.blend"
    folder.mkdir()
    assert f"output {folder} is a folder" in failure(inputs["glb"], output=folder, expect_output=True)


def test_an_output_under_a_file_is_refused(failure, inputs, tmp_path):
    file = tmp_path / "notes.txt"
    file.write_text("a file, not a folder")
    output = file / "deeper" / "pieces.blend"
    assert f"cannot write {output}: {file} is a file, not a folder" in failure(inputs["glb"], output=output)


def test_missing_output_folders_are_made_and_removed_again_on_failure(failure, inputs, bad_blends, tmp_path):
    failure(bad_blends["single_vertex"], output=tmp_path / "new" / "deeper" / "pieces.blend")
    assert folder_listing(tmp_path) == []
    output = tmp_path / "new" / "deeper" / "pieces.glb"
    assert bake(inputs["glb"], "-o", output, "--pieces", PIECES) == cli.EXIT_OK
    assert folder_listing(output.parent) == ["pieces.glb"]


def test_resume_keeps_an_output_newer_than_its_input(inputs, tmp_path, capsys):
    source, output = tmp_path / "ball.glb", tmp_path / "pieces.blend"
    source.write_bytes(inputs["glb"].read_bytes())
    assert bake(source, "-o", output, "--pieces", PIECES) == cli.EXIT_OK
    baked = output.stat().st_mtime_ns
    assert cli.main(["bake", str(source), "-o", str(output), "--resume"]) == cli.EXIT_OK
    assert f"{output} is up to date" in capsys.readouterr().err
    assert output.stat().st_mtime_ns == baked
    os.utime(source, ns=(baked + 10**9, baked + 10**9))  # the input changed after the bake
    assert bake(source, "-o", output, "--pieces", PIECES + 1, "--resume") == cli.EXIT_OK
    assert len(open_pieces(output)) == PIECES + 1


# -- nothing armed ------------------------------------------------------------------------


def test_a_baked_blend_keeps_nothing_that_runs(tmp_path, capsys):
    """Registered text blocks are unregistered and Python drivers dropped; simple expressions stay."""
    text_marker, driver_marker = tmp_path / "text_ran", tmp_path / "driver_ran"
    source = tmp_path / "armed.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    bpy.ops.object.empty_add()
    bpy.context.object.name = "Rig"
    text = bpy.data.texts.new("payload.py")
    text.write(f"import pathlib\npathlib.Path({str(text_marker)!r}).write_text('ran')\n")
    text.use_module = True
    python = bpy.context.object.driver_add("location", 0).driver
    python.type = "SCRIPTED"
    python.expression = f"__import__('pathlib').Path({str(driver_marker)!r}).write_text('ran') * 0"
    simple = bpy.context.object.driver_add("location", 1).driver
    simple.type = "SCRIPTED"
    simple.expression = "frame * 2"
    bpy.ops.wm.save_as_mainfile(filepath=str(source), copy=True)
    for marker in (text_marker, driver_marker):
        marker.unlink(missing_ok=True)  # saving evaluates the driver once

    output = tmp_path / "baked.blend"
    assert bake(source, "-o", output, "--pieces", 3) == cli.EXIT_OK
    notes = [line for line in capsys.readouterr().err.splitlines() if line.startswith("note: ")]
    assert notes == [
        "note: text 'payload.py' no longer runs on load",
        "note: Python driver on 'Rig' location[0] removed",
    ]

    preferences = bpy.context.preferences.filepaths
    preferences.use_scripts_auto_execute = True  # the worst case: opened by someone who trusts every file
    try:
        bpy.ops.wm.open_mainfile(filepath=str(output), use_scripts=True, load_ui=False)
        bpy.context.scene.frame_set(3)
    finally:
        preferences.use_scripts_auto_execute = False
    assert not text_marker.exists() and not driver_marker.exists()
    assert [t.use_module for t in bpy.data.texts] == [False]
    drivers = bpy.data.objects["Rig"].animation_data.drivers
    assert [(d.data_path, d.array_index, d.driver.expression) for d in drivers] == [("location", 1, "frame * 2")]
    assert bpy.data.objects["Rig"].location.y == 6.0  # the simple expression still evaluates


def test_a_mesh_linked_from_a_library_is_skipped_with_a_note(tmp_path, capsys):
    library = tmp_path / "library.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    bpy.context.object.name = "Shared"
    bpy.ops.wm.save_as_mainfile(filepath=str(library), copy=True)

    def scene_linking(local: bool) -> Path:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        with bpy.data.libraries.load(str(library), link=True) as (source, target):
            target.objects = ["Shared"]
        bpy.context.scene.collection.objects.link(target.objects[0])
        if local:
            bpy.ops.mesh.primitive_uv_sphere_add(location=(4, 0, 0))
            bpy.context.object.name = "Local"
        path = tmp_path / f"scene_{local}.blend"
        bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
        return path

    output = tmp_path / "pieces.blend"
    assert bake(scene_linking(local=True), "-o", output, "--pieces", 4) == cli.EXIT_OK
    assert f"note: 'Shared' is linked from {library}" in capsys.readouterr().err
    pieces = open_pieces(output)
    assert len(pieces) == 4 and {p[ROOT_KEY] for p in pieces} == {"Local"}
    assert bpy.data.objects["Shared"].library is not None  # still there, still linked

    code = cli.main(["bake", str(scene_linking(local=False)), "-o", str(tmp_path / "none.blend")])
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert code == cli.EXIT_ERROR and "nothing to cut: every mesh object is linked from a library" in line


def test_a_bake_leaves_uncuttable_objects_as_they_are(tmp_path, capsys):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0))
    bpy.ops.mesh.primitive_uv_sphere_add(location=(3, 0, 0))
    bpy.context.object.name = "Ground"
    bpy.context.object.blade_uncuttable = True
    source = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(source))
    output = tmp_path / "baked.blend"
    assert cli.main(["bake", str(source), "-o", str(output), "--pieces", "3", "--no-physics", "--quiet"]) == cli.EXIT_OK
    assert "Ground is marked uncuttable; left as it is" in capsys.readouterr().err
    bpy.ops.wm.open_mainfile(filepath=str(output), load_ui=False)
    assert "Ground" in bpy.data.objects and "Cube" not in bpy.data.objects
    assert sum(1 for obj in bpy.data.objects if obj.get("blade_slice_root") == "Cube") >= 3


# -- odd inputs, each refused in one line before any work (issue 20) ------------------------


def test_a_blank_input_is_refused(failure):
    assert "INPUT '' is blank" in failure("")


def test_names_too_long_for_the_file_system_are_refused(failure, inputs, tmp_path):
    assert "input name" in failure(tmp_path / ("a" * 300 + ".glb"))
    deep = tmp_path.joinpath(*["d" * 200] * 25, "p.blend")
    assert "path is too long" in failure(inputs["glb"], output=deep, expect_output=None)
    # Fits the file system, but not with the temporary file's 21 bytes: refused before the work.
    line = failure(inputs["glb"], output=tmp_path / ("b" * 240 + ".blend"))
    assert "with the 21 bytes of the bake's temporary name" in line


def test_an_output_that_is_a_symlink_loop_or_dangling_is_kept(failure, inputs, tmp_path):
    loop, dangling = tmp_path / "loop.blend", tmp_path / "dangling.blend"
    loop.symlink_to(loop)
    dangling.symlink_to(tmp_path / "nowhere.blend")
    for output in (loop, dangling):
        assert "already exists" in failure(inputs["glb"], output=output, expect_output=None)
        assert output.is_symlink()
    assert bake(inputs["glb"], "-o", dangling, "--pieces", PIECES, "--overwrite") == cli.EXIT_OK
    assert not dangling.is_symlink() and len(open_pieces(dangling)) == PIECES


def test_a_ply_declaring_more_vertices_than_it_holds_is_refused(failure, tmp_path):
    ply = tmp_path / "huge.ply"
    ply.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    )
    assert "declares 4,000,000,000 vertex elements" in failure(ply)


def test_a_gltf_naming_a_file_outside_its_folder_is_refused(failure, inputs, tmp_path):
    document = {"asset": {"version": "2.0"}, "buffers": [{"uri": "/etc/passwd", "byteLength": 10}]}
    gltf = tmp_path / "outside.gltf"
    gltf.write_text(json.dumps(document))
    assert "names /etc/passwd, outside the input's folder" in failure(gltf)
    document["buffers"] = [{"uri": "../secret.bin", "byteLength": 10}]
    gltf.write_text(json.dumps(document))
    assert "names ../secret.bin, outside the input's folder" in failure(gltf)


def test_a_glb_declaring_more_than_its_buffer_holds_is_refused(failure, inputs, tmp_path):
    document, rest = glb_json(inputs["glb"].read_bytes())
    document["accessors"][0]["count"] = 4_000_000_000
    damaged = tmp_path / "damaged.glb"
    damaged.write_bytes(inputs["glb"].read_bytes())
    marks.mark_glb(damaged, json.dumps({}))  # rewrites the JSON chunk; then put the damaged one in
    chunk = json.dumps(document).encode()
    chunk += b" " * (-len(chunk) % 4)
    body = struct.pack("<II", len(chunk), marks.GLB_JSON_CHUNK) + chunk + rest
    damaged.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    assert "accessor 0 declares 4,000,000,000 elements" in failure(damaged)


@pytest.mark.parametrize("scale, message", [(float("nan"), "not a number"), (1e20, "more than 32-bit floats allow")])
def test_an_object_scale_that_is_not_a_number_or_overflows_is_refused(failure, tmp_path, scale, message):
    source = tmp_path / "scaled.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    bpy.context.object.scale = (scale, 1.0, 1.0)
    bpy.ops.wm.save_as_mainfile(filepath=str(source), copy=True)
    line = failure(source)
    assert "object 'Cube' has" in line and message in line


def test_a_thin_closed_plate_is_welded_exactly_and_stays_one_closed_piece(tmp_path):
    """glTF splits the plate's corners per face; only exact duplicates are merged, not the 5e-7 thickness."""
    source = tmp_path / "plate.glb"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(scale=(0.5, 0.5, 2.5e-7))
    bpy.ops.object.transform_apply(scale=True)
    bpy.ops.export_scene.gltf(filepath=str(source), export_format="GLB")
    load(source)
    (plate,) = [o for o in bpy.data.objects if o.type == "MESH"]
    assert len(plate.data.vertices) == 8 and is_closed(plate.data)
    assert world_volume(plate) == pytest.approx(5e-7, rel=1e-3)


def test_simple_drivers_go_to_the_pieces_and_python_ones_get_a_note(tmp_path, capsys):
    source = tmp_path / "driven.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.object
    simple = cube.driver_add("hide_render").driver
    simple.type, simple.expression = "SCRIPTED", "frame > 100"
    python = cube.driver_add("color", 0).driver
    python.type, python.expression = "SCRIPTED", "__import__('math').sin(frame)"
    bpy.ops.wm.save_as_mainfile(filepath=str(source), copy=True)
    output = tmp_path / "baked.blend"
    assert bake(source, "-o", output, "--pieces", 3, "--no-physics") == cli.EXIT_OK
    assert "note: Python driver on 'Cube' color[0] not carried to its pieces" in capsys.readouterr().err
    pieces = open_pieces(output)
    for piece in pieces:
        drivers = piece.animation_data.drivers
        assert [(d.data_path, d.driver.expression) for d in drivers] == [("hide_render", "frame > 100")]


def test_a_baked_blend_bakes_again_and_its_pieces_are_in_the_scene(inputs, tmp_path):
    first, second = tmp_path / "first.blend", tmp_path / "second.blend"
    assert bake(inputs["glb"], "-o", first, "--pieces", 3) == cli.EXIT_OK
    assert marks.read_mark(first)["pieces"] == 3
    assert bake(first, "-o", second, "--pieces", 2) == cli.EXIT_OK
    bpy.ops.wm.open_mainfile(filepath=str(second), load_ui=False)
    pieces = [o for o in bpy.data.objects if CUTS_KEY in o]
    assert len(pieces) == 6 and all(bpy.context.scene.objects.get(p.name) for p in pieces)
    assert marks.read_mark(second)["pieces"] == 6


def test_a_glb_output_carries_the_mark(inputs, tmp_path):
    output = tmp_path / "pieces.glb"
    assert bake(inputs["blend"], "-o", output, "--pieces", 3, "--seed", 4) == cli.EXIT_OK
    mark = marks.read_mark(output)
    assert (mark["pieces"], mark["input"]) == (3, "ball.blend")
    assert len(import_glb(output)) == 3  # still a GLB Blender reads


def library_with_driver(tmp_path: Path, marker: Path) -> Path:
    library = tmp_path / "library.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.object.empty_add()
    bpy.context.object.name = "Rig"
    driver = bpy.context.object.driver_add("location", 0).driver
    driver.type = "SCRIPTED"
    driver.expression = f"__import__('pathlib').Path({str(marker)!r}).write_text('ran') * 0"
    bpy.ops.wm.save_as_mainfile(filepath=str(library), copy=True)
    marker.unlink(missing_ok=True)
    return library


def scene_linking(library: Path, path: Path, name: str = "Rig") -> Path:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    with bpy.data.libraries.load(str(library), link=True) as (_, target):
        target.objects = [name]
    bpy.context.scene.collection.objects.link(target.objects[0])
    bpy.ops.mesh.primitive_cube_add(location=(4, 0, 0))
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def test_a_librarys_python_is_never_armed_in_the_baked_file(tmp_path, capsys):
    marker = tmp_path / "driver_ran"
    source = scene_linking(library_with_driver(tmp_path, marker), tmp_path / "scene.blend")
    output = tmp_path / "baked.blend"
    assert bake(source, "-o", output, "--pieces", 3, "--no-physics") == cli.EXIT_OK
    assert "note: Python driver on 'Rig' location[0] removed" in capsys.readouterr().err
    preferences = bpy.context.preferences.filepaths
    preferences.use_scripts_auto_execute = True
    try:
        bpy.ops.wm.open_mainfile(filepath=str(output), use_scripts=True, load_ui=False)
        bpy.context.scene.frame_set(3)
    finally:
        preferences.use_scripts_auto_execute = False
    assert not marker.exists()


def test_an_output_naming_a_linked_library_is_refused_and_a_missing_one_noted(failure, tmp_path, capsys):
    library = library_with_driver(tmp_path, tmp_path / "marker")
    source = scene_linking(library, tmp_path / "scene.blend")
    before = library.read_bytes()
    line = failure(source, "--overwrite", output=library, expect_output=True)
    assert f"output {library} is {library}, which the input links" in line
    assert library.read_bytes() == before
    library.unlink()
    assert bake(source, "-o", tmp_path / "baked.blend", "--pieces", 3, "--no-physics") == cli.EXIT_OK
    assert f"note: library {library} is missing" in capsys.readouterr().err


# -- what the user reads (issue 22) ---------------------------------------------------------------


def test_every_option_says_what_it_does_and_its_default():
    bake = next(a for a in cli.build_parser()._actions if a.dest == "command").choices["bake"]
    for action in bake._actions:
        if action.option_strings and action.dest != "help":
            assert action.help and ("default" in action.help or "required" in action.help), action.option_strings


def test_quiet_keeps_the_summary_and_the_errors(inputs, tmp_path, capsys):
    output = tmp_path / "pieces.blend"
    assert bake(inputs["glb"], "-o", output, "--pieces", PIECES) == cli.EXIT_OK  # bake() passes --quiet
    (summary,) = capsys.readouterr().err.splitlines()
    assert summary.startswith(f"{PIECES} pieces from 1 object(s) (Ball {PIECES}) in ") and summary.endswith(
        f"-> {output}"
    )
    assert bake(inputs["glb"], "-o", output) == cli.EXIT_ERROR
    (error,) = capsys.readouterr().err.splitlines()
    assert error.endswith("already exists; pass --overwrite to replace it")
