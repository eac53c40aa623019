"""The slicer's and the fracture's shortcuts for the usual cut give what the general path gives, on the reference
models (tests/data/models): faces off the plane judged simple by their sign changes, welding skipped when no two
vertices share a position, the door check skipped for a chain of cuts, and cells measured against several
bisectors at once."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
from mesh_checks import face_area, unwelded

from blade_slice.core.fracture import points
from blade_slice.core.fracture import voronoi as voronoi_module
from blade_slice.core.fracture.voronoi import voronoi_steps
from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.ragged import corners_of_faces, leading_triangles
from blade_slice.core.slice import attribute_carriers as carriers_module
from blade_slice.core.slice import cap as cap_module
from blade_slice.core.slice import cap_options as cap_options_module
from blade_slice.core.slice import face_split as face_split_module
from blade_slice.core.slice import plane_sides
from blade_slice.core.slice.cap import OnPlaneEdges, build_caps
from blade_slice.core.slice.face_split import simple_faces, simple_off_plane
from blade_slice.core.slice.half_mesh import whole_corners
from blade_slice.core.slice.layout import lay_out
from blade_slice.core.slice.plane_sides import PlaneSides
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.meshes import add_test_attributes
from tests.support.reference_models import REFERENCE_MODELS, reference_model
from tests.support.steps import run

MESH_FIELDS = ("positions", "corner_verts", "face_offsets", "edges", "corner_edges")


def _planes(mesh, count: int, seed: int):
    rng = np.random.default_rng(seed)
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    for _ in range(count):
        normal = rng.normal(size=3)
        yield lo + (0.25 + 0.5 * rng.random(3)) * (hi - lo), normal / np.linalg.norm(normal)


def _capped_piece(name: str):
    """A half of the model: its cap is a large n-gon, as a fracture's pieces have."""
    mesh = reference_model(name)
    return slice_mesh(mesh, mesh.positions.mean(axis=0), (0.2, 0.9, -0.3)).upper


def _same_mesh(a, b) -> None:
    for field in MESH_FIELDS:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert a.attributes.keys() == b.attributes.keys()
    for name, attr in a.attributes.items():
        np.testing.assert_array_equal(attr.data, b.attributes[name].data)


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_faces_off_the_plane_are_simple_by_their_sign_changes_as_by_the_general_test(name):
    piece = _capped_piece(name)
    polygons = 0
    for point, normal in _planes(piece, 40, seed=1):
        sides = PlaneSides.of(piece.positions, point, normal, 1e-6)
        high, low = sides.face_range(piece, 0)
        crossed = np.flatnonzero((high > 0) & (low < 0))
        corners, _, offsets = corners_of_faces(piece.face_offsets, crossed)
        off_plane = np.minimum.reduceat(np.abs(sides.side[piece.corner_verts[corners]]), offsets[:-1]) > 0
        corners, face_of, offsets = corners_of_faces(piece.face_offsets, crossed[off_plane])
        if not len(corners):
            continue
        s, sizes = sides.side[piece.corner_verts[corners]], np.diff(offsets)
        polygons += int(np.count_nonzero(sizes > 3))
        simple, before, after = simple_faces(s, face_of, offsets, sizes)
        np.testing.assert_array_equal(simple_off_plane(s, offsets, sizes), simple)
        np.testing.assert_array_equal(before, s)
        np.testing.assert_array_equal(after, s)
    assert polygons >= 5  # the cap's n-gons were crossed, not only triangles


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_the_side_ranges_of_a_large_capped_piece_are_those_of_every_corner(name):
    """A large piece of mixed faces whose triangles lead reads them as rows of three, the faces after them by
    reduceat; the same piece with its cap first takes each face's first three corners as columns, the larger
    faces apart: every face's range is still its corners' (planes through vertices give corners on the plane
    too)."""
    piece = _capped_piece(name)
    assert piece.num_faces >= plane_sides._COLUMNS_FROM and (np.diff(piece.face_offsets) > 3).any()
    faces = piece.faces()
    cap_first = MeshData.from_pydata(piece.positions, faces[-1:] + faces[:-1])
    planes = list(_planes(piece, 6, seed=6))
    step = len(piece.positions) // 4
    planes += [(piece.positions[k], np.eye(3)[k % 3]) for k in range(0, len(piece.positions), step)]
    on_plane = 0
    for model in (piece, cap_first):
        for point, normal in planes:
            sides = PlaneSides.of(model.positions, point, normal, 1e-6)
            high, low = sides.face_range(model, 0)
            corner_side, starts = sides.side[model.corner_verts], model.face_offsets[:-1]
            np.testing.assert_array_equal(high, np.maximum.reduceat(corner_side, starts))
            np.testing.assert_array_equal(low, np.minimum.reduceat(corner_side, starts))
            on_plane += int(np.count_nonzero(sides.side == 0))
    assert on_plane >= 8


def test_any_faces_off_the_plane_are_simple_by_their_sign_changes_as_by_the_general_test():
    """Random sides of crossed faces of 3 to 12 corners, none on the plane (concave n-gons crossed 4 or more times)."""
    rng = np.random.default_rng(5)
    sizes = rng.integers(3, 13, size=400)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    face_of = np.repeat(np.arange(len(sizes)), sizes)
    s = rng.choice(np.array([-1, 1], dtype=np.int8), size=int(offsets[-1]))
    s[offsets[:-1]], s[offsets[:-1] + 1] = 1, -1  # every face is crossed
    simple, _, _ = simple_faces(s, face_of, offsets, sizes)
    assert 50 < np.count_nonzero(~simple) < len(sizes) - 50
    np.testing.assert_array_equal(simple_off_plane(s, offsets, sizes), simple)
    triangles = np.full(50, 3)
    crossed = np.tile(np.array([1, -1, 1], dtype=np.int8), 50)
    offsets = np.arange(0, 151, 3)
    assert simple_off_plane(crossed, offsets, triangles).all()


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_a_welded_model_caps_as_its_copy_split_at_every_face(name):
    """The welded model's cuts skip the welding (no two vertices share a position); its split copy's need it."""
    mesh = reference_model(name)
    split = unwelded(mesh, "FACE")
    for point, normal in _planes(mesh, 6, seed=2):
        welded_cut, split_cut = slice_mesh(mesh, point, normal), slice_mesh(split, point, normal)
        assert (welded_cut.cap_loops, welded_cut.open_chains) == (split_cut.cap_loops, split_cut.open_chains)
        for half in ("upper", "lower"):
            a, b = getattr(welded_cut, half), getattr(split_cut, half)
            faces_a, faces_b = getattr(welded_cut, f"{half}_cap_faces"), getattr(split_cut, f"{half}_cap_faces")
            assert len(faces_a) == len(faces_b)
            assert face_area(a)[faces_a].sum() == pytest.approx(face_area(b)[faces_b].sum(), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_a_chain_of_cuts_without_the_door_check_gives_the_same_halves(name):
    piece = _capped_piece(name)
    for point, normal in _planes(piece, 4, seed=3):
        for keep in ("BOTH", "UPPER"):
            checked = slice_mesh(piece, point, normal, keep=keep, cap_material_index=2)
            trusted = slice_mesh(piece, point, normal, checked=True, keep=keep, cap_material_index=2)
            _same_mesh(trusted.upper, checked.upper)
            _same_mesh(trusted.lower, checked.lower)
            np.testing.assert_array_equal(trusted.upper_cap_faces, checked.upper_cap_faces)
            np.testing.assert_array_equal(trusted.lower_cap_edges, checked.lower_cap_edges)
    broken = slice_mesh(piece, piece.positions.mean(axis=0), (0, 0, 1)).upper
    broken.positions[0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        slice_mesh(broken, piece.positions.mean(axis=0), (1, 0, 0))


@pytest.mark.parametrize("name", ["fandisk", "cow"])
def test_the_upper_half_alone_is_the_same_when_the_plane_passes_through_vertices(name):
    """With vertices on the plane the other half's edges there decide the rims; without, they are not made."""
    mesh = reference_model(name)
    for k, axis in ((0, 0), (len(mesh.positions) // 3, 1), (len(mesh.positions) // 2, 2)):
        normal = np.eye(3)[axis]
        point = mesh.positions[k].astype(np.float64)
        both, upper = slice_mesh(mesh, point, normal), slice_mesh(mesh, point, normal, keep="UPPER")
        assert np.count_nonzero(np.abs((mesh.positions - point) @ normal) == 0.0) >= 1
        _same_mesh(upper.upper, both.upper)
        np.testing.assert_array_equal(upper.upper_cap_faces, both.upper_cap_faces)
        np.testing.assert_array_equal(upper.upper_cap_edges, both.upper_cap_edges)


@pytest.mark.parametrize("name", ["cow", "spot"])
def test_cells_are_the_same_whatever_number_of_bisectors_is_measured_at_once(name, monkeypatch):
    mesh = reference_model(name)
    seeds = points.random_in_volume(mesh, 12, np.random.default_rng(4))
    cells = {}
    for at_once in (1, voronoi_module._CANDIDATES_AT_ONCE, 64):
        monkeypatch.setattr(voronoi_module, "_CANDIDATES_AT_ONCE", at_once)
        cells[at_once] = run(voronoi_steps(mesh, seeds))
    one = cells[1]
    for result in cells.values():
        assert result.cells == one.cells
        for piece, reference in zip(result.pieces, one.pieces):
            _same_mesh(piece.mesh, reference.mesh)


@pytest.mark.parametrize("name", ["cow", "fandisk"])
def test_cells_of_a_triangle_mesh_are_the_same_without_the_non_planar_test(name, monkeypatch):
    """A triangle mesh's cells are cut as planar (their larger faces are pieces of triangles and caps): the
    general path, which tests every crossed face of 4 or more corners, fans none of them and gives the same."""
    mesh = reference_model(name)
    seeds = points.random_in_volume(mesh, 12, np.random.default_rng(7))
    shortcut = run(voronoi_steps(mesh, seeds))
    tested = []

    def general(piece, point, normal, planar, **options):
        tested.append(int(np.count_nonzero(np.diff(piece.face_offsets) > 3)))
        return slice_mesh(piece, point, normal, **options)

    monkeypatch.setattr(voronoi_module, "slice_mesh", general)
    checked = run(voronoi_steps(mesh, seeds))
    assert sum(tested) > 100  # pieces with caps and cut triangles were cut
    assert checked.cells == shortcut.cells
    for piece, reference in zip(checked.pieces, shortcut.pieces):
        _same_mesh(piece.mesh, reference.mesh)
        np.testing.assert_array_equal(piece.cap_faces, reference.cap_faces)


def _general(edges: OnPlaneEdges) -> OnPlaneEdges:
    """The same edges marked as no rim: `build_caps` then takes its general path (traces, `_caps`)."""
    return dataclasses.replace(edges, rim=np.zeros(len(edges.start), dtype=bool))


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_a_cap_of_one_loop_and_the_other_halfs_loop_run_backwards_are_the_general_paths_caps(name):
    """One simple loop of every edge on the plane is one face read off the loop (`cap._one_loop`), and the
    lower half's loop is the upper's run backwards (`cap._reversed_walk`): the same caps as the general path,
    on welded and split copies (their nodes are positions, not vertices) and on capped pieces."""
    mesh = reference_model(name)
    one_loop = reversed_loops = 0
    for model in (mesh, unwelded(mesh, "FACE"), _capped_piece(name)):
        for point, normal in _planes(model, 8, seed=4):
            sides = PlaneSides.of(model.positions, point, np.asarray(normal, dtype=np.float64), 1e-6)
            fmax, fmin = sides.face_range(model, 0)
            layout = lay_out(model, sides, 0, fmax, fmin, model.face_sizes, leading_triangles(model.face_offsets))
            upper = build_caps(layout.on_plane[1], layout.cap_xy)
            lower = build_caps(layout.on_plane[-1], layout.cap_xy, seen_from_behind=True, other=upper)
            one_loop += upper.walk is not None
            reversed_loops += upper.walk is not None and lower.count == 1
            for fast, general in (
                (upper, build_caps(_general(layout.on_plane[1]), layout.cap_xy)),
                (lower, build_caps(_general(layout.on_plane[-1]), layout.cap_xy, seen_from_behind=True)),
            ):
                for field in dataclasses.fields(cap_module.CapFaces):
                    if field.name != "walk":
                        a, b = getattr(fast, field.name), getattr(general, field.name)
                        assert np.asarray(a).dtype == np.asarray(b).dtype, field.name
                        np.testing.assert_array_equal(a, b, err_msg=field.name)
    assert one_loop >= 5 and reversed_loops == one_loop


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_the_corners_of_a_halfs_whole_faces_are_those_of_the_mask_repeated_per_corner(name):
    """A piece's leading triangles give their corners as rows of three (`half_mesh.whole_corners`); the same
    corners as the face mask repeated per corner, on pieces whose larger faces come after the triangles."""
    piece = _capped_piece(name)
    rng = np.random.default_rng(8)
    sizes = piece.face_sizes
    assert (sizes > 3).any()
    for model in (piece, slice_mesh(piece, piece.positions.mean(axis=0), (0.7, -0.2, 0.4)).upper):
        sizes = model.face_sizes
        for share in (0.0, 0.3, 0.9, 1.0):
            whole = rng.random(model.num_faces) < share
            corners = whole_corners(model.face_offsets, sizes, whole, whole.nonzero()[0])
            every = np.arange(model.num_corners)
            np.testing.assert_array_equal(corners.take(every), whole.repeat(sizes).nonzero()[0])
            assert corners.count == int(sizes[whole].sum())


def _same_cut(a, b) -> None:
    for half in ("upper", "lower"):
        _same_mesh(getattr(a, half), getattr(b, half))
        for what in ("cap_faces", "cap_edges", "kept_faces"):
            np.testing.assert_array_equal(getattr(a, f"{half}_{what}"), getattr(b, f"{half}_{what}"))
    assert (a.crossings, a.cap_loops, a.open_chains) == (b.crossings, b.cap_loops, b.open_chains)


# Shortcuts of the usual cut that return None where they do not apply: without them, the general path.
_SHORTCUTS = [(face_split_module, "_paired_chords")]


@pytest.mark.parametrize("module, shortcut", _SHORTCUTS)
@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_the_usual_cuts_shortcuts_give_the_general_paths_halves(name, module, shortcut, monkeypatch):
    """On the model, its copy split at every face and a capped piece (with UVs and every domain's attributes),
    whole and upper half alone, and through vertices: the same halves with the shortcut as without it."""
    mesh = reference_model(name)
    through_vertex = (mesh.positions[len(mesh.positions) // 3].astype(np.float64), (0.0, 0.0, 1.0))
    taken = 0
    original = getattr(module, shortcut)

    def counted(*args, **kwargs):
        nonlocal taken
        found = original(*args, **kwargs)
        taken += found is not None
        return found

    for model in (add_test_attributes(copy.deepcopy(mesh)), unwelded(mesh, "FACE"), _capped_piece(name)):
        for point, normal in [*_planes(model, 6, seed=5), through_vertex]:
            for keep in ("BOTH", "UPPER"):
                monkeypatch.setattr(module, shortcut, counted)
                fast = slice_mesh(model, point, normal, keep=keep, cap_uv="WORLD")
                monkeypatch.setattr(module, shortcut, lambda *args, **kwargs: None)
                general = slice_mesh(model, point, normal, keep=keep, cap_uv="WORLD")
                _same_cut(fast, general)
    assert taken >= 10


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_faces_all_simple_off_the_plane_split_joined_as_the_general_simple_split(name, monkeypatch):
    """`face_split._split_off_plane` builds both sides' pieces at once: the same halves as `_split_simple`."""
    mesh = reference_model(name)
    taken = 0
    original = face_split_module._split_off_plane

    def counted(*args):
        nonlocal taken
        taken += 1
        return original(*args)

    def general(faces, corner, face_of, s, crossed, sizes, sides):
        simple = np.ones(len(faces), dtype=bool)
        return face_split_module._split_simple(faces, corner, face_of, s, crossed, simple, s, s, sides, True)

    for model in (add_test_attributes(copy.deepcopy(mesh)), _capped_piece(name)):
        for point, normal in _planes(model, 6, seed=6):
            for keep in ("BOTH", "UPPER"):
                monkeypatch.setattr(face_split_module, "_split_off_plane", counted)
                fast = slice_mesh(model, point, normal, keep=keep)
                monkeypatch.setattr(face_split_module, "_split_off_plane", general)
                _same_cut(fast, slice_mesh(model, point, normal, keep=keep))
    assert taken >= 10


@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_plain_edges_on_the_plane_cap_as_when_their_cancelling_is_checked(name):
    """Edges on the plane known to be distinct chords between distinct nodes (`OnPlaneEdges.plain`) skip the
    search for edges that cancel or join a node to itself, and the lower half's loop is the upper's by its
    pieces' order: the same caps as with the search and the matching of vertices."""
    plain = 0
    for model in (reference_model(name), _capped_piece(name)):
        for point, normal in _planes(model, 8, seed=7):
            sides = PlaneSides.of(model.positions, point, np.asarray(normal, dtype=np.float64), 1e-6)
            fmax, fmin = sides.face_range(model, 0)
            layout = lay_out(model, sides, 0, fmax, fmin, model.face_sizes, leading_triangles(model.face_offsets))
            upper, lower = layout.on_plane[1], layout.on_plane[-1]
            plain += upper.plain
            fast = build_caps(upper, layout.cap_xy)
            checked = build_caps(dataclasses.replace(upper, plain=False), layout.cap_xy)
            # The lower half's loop read off the upper's by the pieces' order, or by matching their vertices.
            fast_lower = build_caps(lower, layout.cap_xy, seen_from_behind=True, other=fast)
            checked_lower = build_caps(
                dataclasses.replace(lower, plain=False), layout.cap_xy, seen_from_behind=True, other=checked
            )
            for a, b in ((fast, checked), (fast_lower, checked_lower)):
                for field in dataclasses.fields(cap_module.CapFaces):
                    if field.name != "walk":
                        np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name))
    assert plain >= 8


@pytest.mark.parametrize("cap_uv", ["BOUNDS", "WORLD"])
@pytest.mark.parametrize("name", REFERENCE_MODELS)
def test_the_lower_caps_uvs_from_the_upper_caps_projection_are_those_projected_anew(name, cap_uv, monkeypatch):
    """The lower half's cap, the upper's turned over, takes its UVs from the upper's projection on the turned
    frame (`CapProjection.turned`): the same UVs as projecting its own corners."""
    mesh = add_test_attributes(copy.deepcopy(reference_model(name)))
    corners = mesh.positions[mesh.corner_verts].astype(np.float32)
    mesh.add_attribute("UVMap", "CORNER", corners[:, :2] + corners[:, 2:], "FLOAT2")
    capped = slice_mesh(mesh, mesh.positions.mean(axis=0), (0.2, 0.9, -0.3)).upper
    turned = 0
    original_turned, original_uvs = cap_options_module.CapProjection.turned, carriers_module.CutValues.cap_uvs

    def counted(self, corners):
        nonlocal turned
        turned += 1
        return original_turned(self, corners)

    def unshared(self, *args):
        self._projected = None
        return original_uvs(self, *args)

    for model in (mesh, capped):
        for point, normal in _planes(model, 6, seed=8):
            monkeypatch.setattr(cap_options_module.CapProjection, "turned", counted)
            monkeypatch.setattr(carriers_module.CutValues, "cap_uvs", original_uvs)
            shared = slice_mesh(model, point, normal, cap_uv=cap_uv, uv_matrix=np.diag([2.0, 1.0, 0.5, 1.0]))
            plain = slice_mesh(model, point, normal, cap_uv=cap_uv)
            monkeypatch.setattr(carriers_module.CutValues, "cap_uvs", unshared)
            _same_cut(shared, slice_mesh(model, point, normal, cap_uv=cap_uv, uv_matrix=np.diag([2.0, 1.0, 0.5, 1.0])))
            _same_cut(plain, slice_mesh(model, point, normal, cap_uv=cap_uv))
    assert turned >= 10
