"""`core.shatter`: a mesh cut into N pieces by repeated plane cuts, without Blender.

The pieces must add up to the input (volume, or area for an open sheet), each
be a valid closed mesh when the input was, carry their caps from every cut,
and come out the same for the same seed. The order of the cuts (largest piece
next, through its centre of mass) is checked by comparing the shatter into k
pieces with the shatter into k + 1: the same seed makes the same first cuts.
"""

from __future__ import annotations

import numpy as np
import pytest
from mesh_checks import edges_match_faces, face_normals_area_weighted, is_closed_manifold, total_area

from blade_slice.core.fracture.planes import CAP_EDGE_FLAG, CAP_FACE_FLAG, ShatterCancelled, shatter_mesh, shatter_steps
from blade_slice.core.mesh.mass import volume_and_center
from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.ragged import corner_faces
from tests.support import primitives
from tests.support.meshes import add_test_attributes, affine_test_field

VOLUME_TOLERANCE = 1e-9
PLANE_TOLERANCE = 1e-9
CAP_MATERIAL = 3

SOLIDS = {
    "cube": lambda: primitives.cube(),
    "uv_sphere": lambda: primitives.uv_sphere(32, 16),
    "torus": lambda: primitives.torus(48, 16, 1.0, 0.3),  # concave, with a hole
    "c_prism": lambda: primitives.c_prism(1.2, 1.0, 0.6, 0.3, 0.45),  # concave
}


def volume(mesh: MeshData) -> float:
    return volume_and_center(mesh)[0]


def diagonal(mesh: MeshData) -> float:
    return float(np.linalg.norm(np.ptp(mesh.positions, axis=0)))


def snapshot(mesh: MeshData) -> dict:
    """Copies of every array of `mesh`, to see later that it was not changed."""
    arrays = {
        name: getattr(mesh, name).copy()
        for name in ("positions", "corner_verts", "face_offsets", "edges", "corner_edges")
    }
    arrays.update({f"attribute {name}": attribute.data.copy() for name, attribute in mesh.attributes.items()})
    return arrays


def assert_unchanged(mesh: MeshData, before: dict) -> None:
    assert snapshot(mesh).keys() == before.keys()
    for name, values in snapshot(mesh).items():
        np.testing.assert_array_equal(values, before[name], err_msg=name)


# -- the pieces -------------------------------------------------------------------


@pytest.mark.parametrize("pieces", [2, 8, 64])
@pytest.mark.parametrize("shape", ["uv_sphere", "torus"])
def test_pieces_are_closed_and_add_up_to_the_input(shape, pieces):
    mesh = SOLIDS[shape]()
    result = shatter_mesh(mesh, pieces, seed=11, jitter=0.3)
    assert len(result.pieces) == pieces
    assert len(result.planes) == pieces - 1
    volumes = [volume(piece.mesh) for piece in result.pieces]
    assert sum(volumes) == pytest.approx(volume(mesh), abs=VOLUME_TOLERANCE)
    for piece, piece_volume in zip(result.pieces, volumes):
        piece.mesh.validate()
        assert edges_match_faces(piece.mesh)
        assert is_closed_manifold(piece.mesh)
        assert piece_volume > 0
        assert piece.volume == pytest.approx(piece_volume, abs=VOLUME_TOLERANCE)


@pytest.mark.parametrize("shape", ["cube", "c_prism"])
def test_other_solids_add_up_too(shape):
    mesh = SOLIDS[shape]()
    result = shatter_mesh(mesh, 16, seed=2, jitter=0.5)
    assert len(result.pieces) == 16
    assert sum(volume(p.mesh) for p in result.pieces) == pytest.approx(volume(mesh), abs=VOLUME_TOLERANCE)
    assert all(is_closed_manifold(p.mesh) for p in result.pieces)


@pytest.mark.parametrize("seed", range(12))
def test_a_plate_thinner_than_float32_steps_of_its_width_stays_closed(seed):
    """A 1 m x 1 m x 0.5 um plate in triangles, as glTF gives it: its top and bottom faces are 8 float32 steps
    of its width apart, but far apart for float32 on its thin axis, so crossings on them never weld (they did,
    and left cap edges that skipped a side's vertex: 2 of 4 baked pieces open)."""
    square = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    quads = primitives.prism(square, depth=5e-7)
    triangles = [
        [face[0], face[k], face[k + 1]]
        for face in np.split(quads.corner_verts, quads.face_offsets[1:-1])
        for k in range(1, len(face) - 1)
    ]
    plate = MeshData.from_pydata(quads.positions, triangles)
    result = shatter_mesh(plate, 4, seed=seed)
    assert all(is_closed_manifold(p.mesh) for p in result.pieces)
    assert sum(volume(p.mesh) for p in result.pieces) == pytest.approx(5e-7, rel=1e-6)


def test_an_open_sheet_is_cut_into_pieces_that_add_up_to_its_area():
    sheet = primitives.open_grid(16, 16)
    result = shatter_mesh(sheet, 8, seed=2)
    assert len(result.pieces) == 8
    assert sum(total_area(p.mesh) for p in result.pieces) == pytest.approx(total_area(sheet), abs=1e-9)
    for piece in result.pieces:
        piece.mesh.validate()
        assert len(piece.cap_faces) == 0  # an open cut has nothing to cap


def test_a_flat_sheet_cuts_its_largest_piece_next():
    """Without a volume the size of a piece is its area."""
    sheet = primitives.open_grid(16, 16)
    for k in range(1, 8):
        before = sorted(total_area(p.mesh) for p in shatter_mesh(sheet, k, seed=4).pieces)
        after = sorted(total_area(p.mesh) for p in shatter_mesh(sheet, k + 1, seed=4).pieces)
        for area in before[:-1]:
            after.remove(area)  # every piece but the largest is still there
        assert sum(after) == pytest.approx(before[-1], abs=1e-12)


# -- caps -------------------------------------------------------------------------


def test_every_cut_is_capped_and_the_caps_are_known():
    """Cap faces are the faces with the cap material; each lies on one of the cut planes; cap edges
    are exactly the edges where a cap meets the old surface or a cap of another cut."""
    mesh = primitives.uv_sphere(32, 16)
    result = shatter_mesh(mesh, 16, seed=5, cap_material_index=CAP_MATERIAL)
    points = np.array([point for point, _ in result.planes])
    normals = np.array([normal for _, normal in result.planes])
    for piece in result.pieces:
        data = piece.mesh
        assert CAP_FACE_FLAG not in data.attributes and CAP_EDGE_FLAG not in data.attributes
        is_cap = np.zeros(data.num_faces, dtype=bool)
        is_cap[piece.cap_faces] = True
        assert is_cap.any()
        np.testing.assert_array_equal(
            np.flatnonzero(data.attributes["material_index"].data == CAP_MATERIAL), piece.cap_faces
        )
        # Which plane each cap face lies on: all its corners at distance 0.
        corners = data.positions[data.corner_verts]
        distance = np.abs(np.einsum("ck,pk->cp", corners, normals) - np.einsum("pk,pk->p", points, normals))
        faces = corner_faces(data.face_offsets)
        on_plane = np.logical_and.reduceat(distance <= PLANE_TOLERANCE, data.face_offsets[:-1], axis=0)
        assert on_plane[is_cap].any(axis=1).all()
        assert not on_plane[~is_cap].any()  # the sphere's own faces lie on no cut plane
        plane_of = np.where(is_cap, np.argmax(on_plane, axis=1), -1)
        # The two faces of each edge (closed manifold: exactly two).
        order = np.argsort(data.corner_edges, kind="stable")
        pairs = faces[order].reshape(-1, 2)
        assert np.array_equal(data.corner_edges[order][::2], np.arange(data.num_edges))
        boundary = plane_of[pairs[:, 0]] != plane_of[pairs[:, 1]]
        np.testing.assert_array_equal(np.flatnonzero(boundary), np.sort(piece.cap_edges))


def test_caps_face_outward():
    """Each cap's normal points along its plane's normal or against it, away from the piece."""
    mesh = primitives.cube()
    result = shatter_mesh(mesh, 8, seed=9)
    for piece in result.pieces:
        center = piece.center
        vector_areas = face_normals_area_weighted(piece.mesh)[piece.cap_faces]
        face_centers = np.array(
            [
                piece.mesh.positions[piece.mesh.corner_verts[a:b]].mean(axis=0)
                for a, b in zip(piece.mesh.face_offsets[piece.cap_faces], piece.mesh.face_offsets[piece.cap_faces + 1])
            ]
        )
        assert (np.einsum("fk,fk->f", vector_areas, face_centers - center) > 0).all()


def test_no_caps_leaves_open_pieces():
    result = shatter_mesh(primitives.cube(), 4, seed=1, cap=False)
    for piece in result.pieces:
        assert len(piece.cap_faces) == 0
        assert not is_closed_manifold(piece.mesh)


# -- the order and place of the cuts ------------------------------------------------


@pytest.mark.parametrize("jitter", [0.0, 0.5])
def test_the_largest_piece_is_cut_next_through_its_centre_of_mass(jitter):
    mesh = primitives.uv_sphere(24, 12)
    for k in range(1, 12):
        before = shatter_mesh(mesh, k, seed=3, jitter=jitter)
        after = shatter_mesh(mesh, k + 1, seed=3, jitter=jitter)
        assert [tuple(map(tuple, plane)) for plane in after.planes[:-1]] == [
            tuple(map(tuple, plane)) for plane in before.planes
        ]
        largest = max(before.pieces, key=lambda p: p.volume)
        volumes_after = [p.volume for p in after.pieces]
        for piece in before.pieces:
            if piece is not largest:
                volumes_after.remove(piece.volume)  # exactly the same piece, not cut again
        assert sum(volumes_after) == pytest.approx(largest.volume, abs=1e-12)
        point, normal = after.planes[-1]
        _, center = volume_and_center(largest.mesh)
        offset = point - center
        np.testing.assert_allclose(offset - (offset @ normal) * normal, 0.0, atol=1e-12)  # along the normal
        spread = largest.mesh.positions @ normal
        assert abs(offset @ normal) <= jitter * 0.5 * float(np.ptp(spread)) + 1e-12


def test_jitter_moves_the_planes_off_the_centres():
    mesh = primitives.uv_sphere(24, 12)
    centred = shatter_mesh(mesh, 8, seed=3, jitter=0.0)
    jittered = shatter_mesh(mesh, 8, seed=3, jitter=0.8)
    first_centre = volume_and_center(mesh)[1]
    np.testing.assert_allclose(centred.planes[0][0], first_centre, atol=1e-12)
    assert np.linalg.norm(jittered.planes[0][0] - first_centre) > 1e-3


def test_planes_aligned_to_the_view_contain_the_view_direction():
    view = np.array([0.3, -1.0, 0.4])
    result = shatter_mesh(primitives.uv_sphere(24, 12), 16, seed=8, view_direction=view)
    normals = np.array([normal for _, normal in result.planes])
    np.testing.assert_allclose(normals @ (view / np.linalg.norm(view)), 0.0, atol=1e-12)
    assert np.ptp(normals, axis=0).max() > 0.5  # not one orientation for all


def test_random_orientations_cover_all_directions():
    result = shatter_mesh(primitives.uv_sphere(16, 8), 64, seed=0)
    normals = np.array([normal for _, normal in result.planes])
    # Each axis is the closest to some cut's normal.
    assert set(np.argmax(np.abs(normals), axis=1)) == {0, 1, 2}


# -- seeds --------------------------------------------------------------------------


def test_the_same_seed_gives_the_same_pieces():
    mesh = add_test_attributes(primitives.torus(32, 12, 1.0, 0.3))
    first = shatter_mesh(mesh, 24, seed=42, jitter=0.4)
    second = shatter_mesh(mesh, 24, seed=42, jitter=0.4)
    assert len(first.pieces) == len(second.pieces) == 24
    for a, b in zip(first.pieces, second.pieces):
        np.testing.assert_array_equal(a.mesh.positions, b.mesh.positions)
        np.testing.assert_array_equal(a.mesh.corner_verts, b.mesh.corner_verts)
        np.testing.assert_array_equal(a.mesh.face_offsets, b.mesh.face_offsets)
        np.testing.assert_array_equal(a.cap_faces, b.cap_faces)
        assert a.mesh.attributes.keys() == b.mesh.attributes.keys()
        for name in a.mesh.attributes:
            np.testing.assert_array_equal(a.mesh.attributes[name].data, b.mesh.attributes[name].data)


def test_different_seeds_give_different_pieces():
    mesh = primitives.uv_sphere(24, 12)
    first = shatter_mesh(mesh, 8, seed=1)
    second = shatter_mesh(mesh, 8, seed=2)
    assert not np.allclose(first.planes[0][1], second.planes[0][1])
    assert sorted(p.volume for p in first.pieces) != pytest.approx(sorted(p.volume for p in second.pieces))


# -- minimum size -------------------------------------------------------------------


def test_pieces_below_the_minimum_size_are_not_cut_again():
    mesh = primitives.cube()
    min_size = 0.75 * diagonal(mesh)
    result = shatter_mesh(mesh, 64, seed=6, min_size=min_size)
    assert 2 <= len(result.pieces) < 64
    # Stopping early means every piece left is below the minimum size.
    assert all(diagonal(p.mesh) < min_size for p in result.pieces)
    assert sum(volume(p.mesh) for p in result.pieces) == pytest.approx(volume(mesh), abs=VOLUME_TOLERANCE)
    assert len(result.planes) == len(result.pieces) - 1  # no cut was tried and dropped


def test_a_mesh_smaller_than_the_minimum_size_stays_whole():
    mesh = primitives.cube()
    result = shatter_mesh(mesh, 8, seed=6, min_size=1.01 * diagonal(mesh))
    assert len(result.pieces) == 1 and result.planes == []
    np.testing.assert_array_equal(result.pieces[0].mesh.positions, mesh.positions)
    assert len(result.pieces[0].cap_faces) == 0


# -- what cannot be cut -------------------------------------------------------------


def test_a_mesh_without_faces_stays_whole():
    wire = MeshData.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1), (1, 2), (2, 3), (3, 0)])
    for mesh in (wire, MeshData.from_pydata([(0.0, 0.0, 0.0)], []), MeshData.empty()):
        result = shatter_mesh(mesh, 4, seed=0)
        assert len(result.pieces) == 1 and result.planes == []


@pytest.mark.parametrize(
    "settings, message",
    [
        (dict(pieces=0), "pieces"),
        (dict(jitter=-0.1), "jitter"),
        (dict(jitter=1.5), "jitter"),
        (dict(min_size=-1.0), "min_size"),
        (dict(view_direction=(0.0, 0.0, 0.0)), "view_direction"),
        (dict(view_direction=(1.0, 2.0)), "view_direction"),
    ],
)
def test_bad_settings_are_refused_before_the_first_step(settings, message):
    arguments = dict(pieces=4) | settings
    with pytest.raises(ValueError, match=message):
        shatter_steps(primitives.cube(), arguments.pop("pieces"), **arguments)  # no next(): the call itself


def test_an_invalid_mesh_is_refused_before_the_first_step():
    mesh = primitives.cube()
    mesh.positions[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        shatter_steps(mesh, 4)


# -- progress, cancelling, the input ------------------------------------------------


def test_progress_is_reported_after_each_cut():
    calls = []
    result = shatter_mesh(primitives.cube(), 6, seed=1, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 5) for k in range(1, 6)]
    assert len(result.pieces) == 6


def test_cancelling_returns_no_pieces_and_leaves_the_input_alone():
    mesh = add_test_attributes(primitives.uv_sphere(16, 8))
    before = snapshot(mesh)
    with pytest.raises(ShatterCancelled, match="3 of 7"):
        shatter_mesh(mesh, 8, progress=lambda done, total: done == 3)
    assert_unchanged(mesh, before)


def test_steps_can_be_dropped_midway_and_the_input_is_untouched():
    mesh = primitives.uv_sphere(16, 8)
    before = snapshot(mesh)
    steps = shatter_steps(mesh, 16, seed=3)
    assert [next(steps) for _ in range(4)] == [(k, 15) for k in range(1, 5)]
    steps.close()
    assert_unchanged(mesh, before)
    with pytest.raises(StopIteration):
        next(steps)


def test_a_finished_shatter_leaves_the_input_alone_and_carries_its_attributes():
    mesh = add_test_attributes(primitives.uv_sphere(24, 12))
    before = snapshot(mesh)
    result = shatter_mesh(mesh, 8, seed=7, cap_material_index=CAP_MATERIAL)
    assert_unchanged(mesh, before)
    for piece in result.pieces:
        assert piece.mesh.attributes.keys() == mesh.attributes.keys() | {"material_index"}
        # Affine fields of the position stay exact through every cut, on new vertices too.
        for name in ("test_point_float", "test_point_vector"):
            expected = affine_test_field(name, piece.mesh.positions)
            np.testing.assert_allclose(piece.mesh.attributes[name].data, expected, atol=1e-5)
