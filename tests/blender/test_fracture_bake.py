"""The bake's fracture flags: --pattern, --source, --recursion, --margin, --glue, and the report's piece counts.

Inputs are the reference models saved as a .blend; outputs are judged by
opening them again: pieces valid, closed, adding up to the model (or less,
with a margin), glue constraints present.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.core.mesh.mass import mass_properties  # noqa: E402
from blade_slice.cut.fragments import CUTS_KEY, ROOT_KEY  # noqa: E402
from blade_slice.mesh import mesh_io  # noqa: E402
from blade_slice.physics.glue import GLUE_KEY  # noqa: E402
from blade_slice.pipeline import cli  # noqa: E402
from tests.support import primitives  # noqa: E402
from tests.support.pieces import is_closed  # noqa: E402
from tests.support.reference_models import reference_model  # noqa: E402

VOLUME_RELATIVE = 1e-5

pytestmark = pytest.mark.usefixtures("registered_addon")


def bake(*arguments) -> int:
    return cli.main(["bake", *map(str, arguments), "--quiet"])


def volume(obj) -> float:
    data, _ = mesh_io.read_mesh(obj)
    return mass_properties(data).volume * abs(float(np.linalg.det(np.array(obj.matrix_world)[:3, :3])))


def open_pieces(path: Path) -> list:
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    return sorted((o for o in bpy.data.objects if CUTS_KEY in o), key=lambda o: o.name)


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> tuple[Path, dict]:
    """A .blend holding spot, fandisk and a (convex) ball, and each one's volume."""
    path = tmp_path_factory.mktemp("models") / "models.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    volumes = {}
    for offset, name in enumerate(("spot", "fandisk", "ball")):
        data = reference_model(name) if name != "ball" else primitives.uv_sphere(32, 16)
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata(data.positions.tolist(), [], data.faces())
        obj = bpy.data.objects.new(name, mesh)
        obj.location = (3.0 * offset, 0.0, 0.0)
        bpy.context.scene.collection.objects.link(obj)
        volumes[name] = abs(mass_properties(data).volume)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path, volumes


def test_voronoi_bakes_exactly_the_pieces_asked_and_reports_them(models, tmp_path):
    path, volumes = models
    output, report = tmp_path / "cells.blend", tmp_path / "report.json"
    assert bake(path, "-o", output, "--pattern", "voronoi", "--pieces", 7, "--no-physics", "--report", report) == 0
    asset = json.loads(report.read_text())["assets"][0]
    assert asset["pieces"] == sum(asset["object_pieces"].values())
    assert asset["object_pieces"]["ball"] == 7  # a convex object's cells are one part each: exactly the count
    assert asset["object_pieces"]["spot"] >= 7 and asset["object_pieces"]["fandisk"] >= 7  # a part per piece
    pieces = open_pieces(output)
    for name, expected in volumes.items():
        own = [p for p in pieces if p[ROOT_KEY] == name]
        assert len(own) == asset["object_pieces"][name]
        for piece in own:
            assert piece.data.validate(verbose=True) is False and is_closed(piece.data)
        assert sum(volume(p) for p in own) == pytest.approx(expected, rel=VOLUME_RELATIVE)


def test_recursion_margin_and_vertices(models, tmp_path):
    path, volumes = models
    output = tmp_path / "recursive.blend"
    flags = ("--pattern", "voronoi", "--pieces", 3, "--recursion", 1, "--object", "ball", "--no-physics")
    assert bake(path, "-o", output, *flags) == 0
    assert len(open_pieces(output)) == 12  # 3 cells, each broken into 4
    output = tmp_path / "margin.blend"
    flags = ("--pattern", "voronoi", "--pieces", 5, "--margin", 0.02, "--object", "ball", "--no-physics")
    assert bake(path, "-o", output, *flags) == 0
    pieces = open_pieces(output)
    assert len(pieces) == 5
    assert sum(volume(p) for p in pieces) < volumes["ball"] * (1 - 1e-3)
    output = tmp_path / "verts.blend"
    flags = ("--pattern", "voronoi", "--source", "verts", "--pieces", 6, "--object", "spot", "--no-physics")
    assert bake(path, "-o", output, *flags) == 0
    pieces = open_pieces(output)
    assert len(pieces) >= 6
    assert sum(volume(p) for p in pieces) == pytest.approx(volumes["spot"], rel=VOLUME_RELATIVE)


def test_glue_is_baked_as_breakable_constraints(models, tmp_path):
    path, _ = models
    output = tmp_path / "glued.blend"
    flags = ("--pattern", "voronoi", "--pieces", 6, "--object", "fandisk", "--glue", 12.5, "--passive")
    assert bake(path, "-o", output, *flags) == 0
    pieces = open_pieces(output)
    glue = [o for o in bpy.data.objects if o.get(GLUE_KEY)]
    assert len(glue) >= len(pieces) - 1  # the cells of one solid hang together
    world = bpy.context.scene.rigidbody_world
    for empty in glue:
        constraint = empty.rigid_body_constraint
        assert constraint.type == "FIXED" and constraint.breaking_threshold == pytest.approx(12.5)
        assert {constraint.object1, constraint.object2} <= set(pieces)
        assert empty.name in world.constraints.objects


@pytest.mark.parametrize(
    "arguments, message",
    [
        (("--recursion", 99), "--recursion must be between 0 and"),
        (("--margin", -1), "--margin must be a non-negative number"),
        (("--glue", 5, "--no-physics"), "--glue holds rigid bodies together"),
        (("--pattern", "voronoi", "--source", "particles"), "the point source has no particles"),
    ],
)
def test_bad_fracture_options_fail_in_one_line(models, tmp_path, capsys, arguments, message):
    path, _ = models
    output = tmp_path / "never.blend"
    assert cli.main(["bake", str(path), "-o", str(output), *map(str, arguments)]) == cli.EXIT_ERROR
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert not output.exists()


def test_the_help_says_what_pieces_means_for_each_pattern(capsys):
    assert cli.main(["bake", "--help"]) == cli.EXIT_OK
    text = " ".join(capsys.readouterr().out.split())
    assert "for voronoi exactly this many cells" in text and "for planes a target" in text
