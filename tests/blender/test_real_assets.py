"""Real assets: meshes written by Blender's own glTF and FBX exporters and imported again.

Importers split vertices at UV seams, hard edges and flat shading (glTF always,
FBX for text), so the meshes are open where a welded mesh is not. Each cut is
compared with the same cut of the asset's welded copy: the cap area must match
within 1e-6 relative, and the pieces must have as many open edges by position
as the welded copy's pieces (none, for the closed assets). The assets: a cube,
a UV sphere, an auto-smoothed cylinder, flat and smooth Suzanne (open at the
eyes, like the welded copy) and a text object converted to a mesh.
"""

from __future__ import annotations

import gzip

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import blade_slice  # noqa: E402
from blade_slice.core.view.view_plane import world_to_region  # noqa: E402
from blade_slice.cut import fragments  # noqa: E402
from blade_slice.cut.cap_material import existing_cap_material  # noqa: E402
from blade_slice.pipeline.cli import main as cli_main  # noqa: E402
from blade_slice.ui import blade_mode  # noqa: E402
from tests.support import real_assets  # noqa: E402
from tests.support.real_assets import ASSET_KINDS, FORMATS  # noqa: E402
from tests.support.reference_models import REFERENCE_MODELS, reference_model_path  # noqa: E402

CAP_AREA_TOLERANCE = 1e-6  # relative
# Off the centre and tilted, so the planes pass through no vertex.
PLANES = {
    "tilted": np.array([0.31, -0.22, 0.92]),
    "steep": np.array([0.83, 0.41, -0.38]),
}
PLANE_OFFSET = np.array([0.013, -0.021, 0.037])
SHATTER_PIECES = 4
CASES = [(kind, file_format) for kind in ASSET_KINDS for file_format in FORMATS]
CASE_IDS = [f"{kind}.{file_format}" for kind, file_format in CASES]
CLOSED_CASES = [case for case in CASES if "suzanne" not in case[0]]  # Suzanne is open at the eyes
CLOSED_CASE_IDS = [f"{kind}.{file_format}" for kind, file_format in CLOSED_CASES]


pytestmark = pytest.mark.usefixtures("registered_addon")


@pytest.fixture(scope="module")
def asset_files(tmp_path_factory):
    """Each asset exported once, by (kind, format)."""
    directory = tmp_path_factory.mktemp("assets")
    return {case: real_assets.export_asset(*case, directory) for case in CASES}


def _imported_and_welded(asset_files, case):
    imported = real_assets.import_asset(asset_files[case])
    welded = real_assets.welded_copy(imported)
    return imported, welded


def _select_only(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj


def _plane_through(obj, normal):
    corners = np.array([tuple(corner) for corner in obj.bound_box])
    matrix = np.array(obj.matrix_world)
    centre = matrix[:3, :3] @ corners.mean(axis=0) + matrix[:3, 3]
    return tuple(centre + PLANE_OFFSET), tuple(normal / np.linalg.norm(normal))


def _slice_with_operator(obj, plane_co, plane_no):
    _select_only(obj)
    names = set(bpy.data.objects.keys())
    assert bpy.ops.blade.slice(plane_co=plane_co, plane_no=plane_no, physics=False) == {"FINISHED"}
    return [bpy.data.objects[name] for name in sorted(set(bpy.data.objects.keys()) - names)]


def _shatter_with_operator(obj, pieces: int = SHATTER_PIECES):
    _select_only(obj)
    names = set(bpy.data.objects.keys())
    assert bpy.ops.blade.shatter(pieces=pieces, seed=5, physics=False) == {"FINISHED"}
    return [bpy.data.objects[name] for name in sorted(set(bpy.data.objects.keys()) - names)]


def _assert_like_welded(pieces, welded_pieces):
    """Same cap area and as many open edges by position as the welded copy's pieces."""
    cap = existing_cap_material()
    area = sum(real_assets.cap_area(piece, cap) for piece in pieces)
    welded_area = sum(real_assets.cap_area(piece, cap) for piece in welded_pieces)
    assert welded_area > 0.0
    assert area == pytest.approx(welded_area, rel=CAP_AREA_TOLERANCE)
    open_edges = sorted(real_assets.open_edges_by_position(piece) for piece in pieces)
    assert open_edges == sorted(real_assets.open_edges_by_position(piece) for piece in welded_pieces)
    volumes = sum(real_assets.volume(piece) for piece in pieces)
    assert volumes == pytest.approx(sum(real_assets.volume(piece) for piece in welded_pieces), rel=1e-5)


def test_the_imported_assets_are_split_and_their_welded_copies_are_not(asset_files):
    """The fixtures are what the tests claim: glTF splits every asset, welding joins them again."""
    for case in CASES:
        imported, welded = _imported_and_welded(asset_files, case)
        if case[1] == "glb" or case[0] == "text":
            assert len(welded.data.vertices) < len(imported.data.vertices), case
        assert real_assets.open_edges_by_position(imported) == real_assets.open_edges_by_position(welded), case
        if "suzanne" not in case[0]:
            assert real_assets.open_edges_by_position(welded) == 0, case


@pytest.mark.parametrize("plane", PLANES, ids=list(PLANES))
@pytest.mark.parametrize("case", CASES, ids=CASE_IDS)
def test_slice_caps_a_split_asset_like_its_welded_copy(asset_files, case, plane):
    imported, welded = _imported_and_welded(asset_files, case)
    plane_co, plane_no = _plane_through(imported, PLANES[plane])
    welded_halves = _slice_with_operator(welded, plane_co, plane_no)
    halves = _slice_with_operator(imported, plane_co, plane_no)
    assert len(halves) == len(welded_halves) >= 2
    _assert_like_welded(halves, welded_halves)


@pytest.mark.parametrize("case", CASES, ids=CASE_IDS)
def test_shatter_caps_a_split_asset_like_its_welded_copy(asset_files, case):
    imported, welded = _imported_and_welded(asset_files, case)
    welded_pieces = _shatter_with_operator(welded)
    pieces = _shatter_with_operator(imported)
    assert len(pieces) == len(welded_pieces) >= SHATTER_PIECES
    _assert_like_welded(pieces, welded_pieces)


@pytest.mark.parametrize("case", CLOSED_CASES, ids=CLOSED_CASE_IDS)
def test_a_blade_stroke_caps_a_split_asset_like_its_welded_copy(asset_files, case):
    """One stroke across the startup viewport cuts the asset and its welded copy, which stand in one place.

    Not Suzanne: the planes of strokes through her middle in this view cross her open eye sockets, and her
    welded copy gets no cap either."""
    imported, welded = _imported_and_welded(asset_files, case)
    names = imported.name, welded.name
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    region_3d = area.spaces.active.region_3d
    centre = np.array(_plane_through(imported, PLANES["tilted"])[0])
    at = world_to_region(centre, region.width, region.height, np.array(region_3d.perspective_matrix))
    start, end = at - (0.4 * region.width, 0.15 * region.width), at + (0.4 * region.width, 0.15 * region.width)
    with bpy.context.temp_override(window=window, area=area, region=region):
        made = blade_mode.cut_along_stroke(
            bpy.context, region, region_3d, start, end, blade_slice.SliceOptions(physics=False)
        )
    pieces = [piece for piece in made if piece[fragments.SOURCE_KEY] == names[0]]
    welded_pieces = [piece for piece in made if piece[fragments.SOURCE_KEY] == names[1]]
    assert len(pieces) == len(welded_pieces) >= 2
    _assert_like_welded(pieces, welded_pieces)


@pytest.mark.parametrize("case", CLOSED_CASES, ids=CLOSED_CASE_IDS)
def test_bake_gives_closed_pieces_of_the_assets_volume(asset_files, case, tmp_path):
    source = real_assets.import_asset(asset_files[case])
    source_volume = real_assets.volume(source)
    output = tmp_path / "baked.blend"
    assert (
        cli_main(
            [
                "bake",
                str(asset_files[case]),
                "-o",
                str(output),
                "--pieces",
                str(SHATTER_PIECES),
                "--seed",
                "2",
                "--no-physics",
                "--quiet",
            ]
        )
        == 0
    )
    bpy.ops.wm.open_mainfile(filepath=str(output), load_ui=False, use_scripts=False)
    pieces = [obj for obj in bpy.data.objects if obj.type == "MESH"]
    assert len(pieces) >= SHATTER_PIECES
    assert [real_assets.open_edges_by_position(piece) for piece in pieces] == [0] * len(pieces)
    assert sum(real_assets.volume(piece) for piece in pieces) == pytest.approx(source_volume, rel=1e-5)


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_a_reference_model_from_blenders_obj_importer_shatters_into_closed_valid_pieces(name, tmp_path):
    """cow, spot and fandisk (tests/data/models) as Blender's OBJ importer reads them; spot's UV atlas is
    split at its seams. Shattered into 16 pieces (an object per connected part): each closed by position,
    nothing for validate to fix, and the volumes add up to the model's."""
    path = tmp_path / f"{name}.obj"
    path.write_bytes(gzip.decompress(reference_model_path(name).read_bytes()))
    model = real_assets.import_asset(path)
    assert real_assets.open_edges_by_position(model) == 0
    model_volume = real_assets.volume(model)
    pieces = _shatter_with_operator(model, pieces=16)
    assert len(pieces) >= 16  # a piece in several parts (legs, horns) is an object per part
    assert [piece.name for piece in pieces if piece.data.validate(verbose=False)] == []
    assert [piece.name for piece in pieces if real_assets.open_edges_by_position(piece)] == []
    assert sum(real_assets.volume(piece) for piece in pieces) == pytest.approx(model_volume, rel=1e-6)
