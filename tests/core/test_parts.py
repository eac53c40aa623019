"""Splitting a mesh into its connected parts: by position, with every attribute and the cap
faces and edges carried into each part, and slivers merged into their nearest part."""

import numpy as np
import pytest
from mesh_checks import (
    edges_match_faces,
    face_area,
    halves,
    is_closed_manifold,
    open_edges_by_position,
    signed_volume,
    unwelded,
)

from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.parts import part_labels, split_parts
from blade_slice.core.mesh.welding import connected_labels, position_classes
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.meshes import add_test_attributes, moved
from tests.support.primitives import c_prism, cube, join_meshes, uv_sphere


def parts_of_halves(result, **options):
    return [
        split_parts(half, caps, edges, **options)
        for half, caps, edges in (
            (result.upper, result.upper_cap_faces, result.upper_cap_edges),
            (result.lower, result.lower_cap_faces, result.lower_cap_edges),
        )
    ]


def assert_parts_partition(mesh, parts, cap_faces, cap_edges):
    """The parts hold every element of `mesh` once, each with its attributes, and its cap faces and edges."""
    assert sum(p.mesh.num_vertices for p in parts) == mesh.num_vertices
    assert sum(p.mesh.num_faces for p in parts) == mesh.num_faces
    assert sum(p.mesh.num_edges for p in parts) == mesh.num_edges
    np.testing.assert_array_equal(np.sort(np.concatenate([p.source_faces for p in parts])), np.arange(mesh.num_faces))
    for part in parts:
        part.mesh.validate()
        assert edges_match_faces(part.mesh)
        np.testing.assert_array_equal(part.mesh.positions, mesh.positions[part.source_vertices])
        for name, attr in mesh.attributes.items():
            assert part.mesh.attributes[name].data.dtype == attr.data.dtype
            if attr.domain == "FACE":
                np.testing.assert_array_equal(part.mesh.attributes[name].data, attr.data[part.source_faces])
            if attr.domain == "POINT":
                np.testing.assert_array_equal(part.mesh.attributes[name].data, attr.data[part.source_vertices])
        # the same faces, vertex for vertex
        for f, source in enumerate(part.source_faces.tolist()):
            np.testing.assert_array_equal(
                part.mesh.positions[part.mesh.faces()[f]], mesh.positions[mesh.faces()[source]]
            )
        np.testing.assert_array_equal(
            np.sort(part.source_faces[part.cap_faces]), np.intersect1d(part.source_faces, cap_faces)
        )
    assert sum(len(p.cap_faces) for p in parts) == len(cap_faces)
    assert sum(len(p.cap_edges) for p in parts) == len(np.unique(cap_edges))


def test_a_c_cut_across_both_arms_gives_three_parts():
    mesh = add_test_attributes(c_prism())
    result = slice_mesh(mesh, (0.4, 0.0, 0.0), (1.0, 0.0, 0.0))
    upper, lower = parts_of_halves(result)
    assert (len(upper), len(lower)) == (2, 1)
    for parts, (half, caps), edges in zip(
        (upper, lower), halves(result), (result.upper_cap_edges, result.lower_cap_edges)
    ):
        assert_parts_partition(half, parts, caps, edges)
        for part in parts:
            assert is_closed_manifold(part.mesh) and signed_volume(part.mesh) > 0
    # each arm tip has its own cap, half of the C's section of the arms
    for part in upper:
        assert len(part.cap_faces) == 1
        assert face_area(part.mesh)[part.cap_faces].sum() == pytest.approx(0.5, rel=1e-12)


def test_three_cubes_in_one_mesh_give_three_parts_per_half():
    mesh = join_meshes(*(moved(cube(), [3.0 * k, 0.0, 0.0]) for k in range(3)))
    result = slice_mesh(mesh, (0.0, 0.0, 0.2), (0.0, 0.1, 1.0))
    for parts, (half, caps), edges in zip(
        parts_of_halves(result), halves(result), (result.upper_cap_edges, result.lower_cap_edges)
    ):
        assert len(parts) == 3
        assert_parts_partition(half, parts, caps, edges)
        volumes = [signed_volume(p.mesh) for p in parts]
        assert volumes == pytest.approx([signed_volume(half) / 3] * 3, rel=1e-12)
        # in the order of their lowest vertex: the cubes from left to right
        centres = [p.mesh.positions[:, 0].mean() for p in parts]
        assert centres == sorted(centres)


@pytest.mark.parametrize("how", ["FACE", "UVMap"])
def test_a_mesh_split_at_seams_is_one_part(how):
    split = unwelded(uv_sphere(16, 8), how)
    assert len(np.unique(part_labels(split))) == 1
    assert len(split_parts(split)) == 1
    two = join_meshes(split, moved(split, [3.0, 0.0, 0.0]))
    parts = split_parts(two)
    assert len(parts) == 2
    for part in parts:
        assert open_edges_by_position(part.mesh) == 0


def test_parts_are_joined_by_position():
    # A flat-shaded cube touching a welded one at a corner position is one part, as their welded copy
    # (which shares that corner) is; the split cube alone is one; a cube a little apart is another part.
    split = unwelded(cube(), "FACE")
    assert len(split_parts(split)) == 1
    assert len(split_parts(join_meshes(split, moved(cube(), [2.0, 2.0, 2.0])))) == 1
    assert len(split_parts(join_meshes(split, moved(cube(), [2.01, 2.0, 2.0])))) == 2
    # two split halves of one cube, each open along the cut, are one part by position
    result = slice_mesh(cube(), (0.0, 0.0, 0.3), (0.0, 0.0, 1.0), cap=False)
    halves_joined = join_meshes(unwelded(result.upper, "FACE"), unwelded(result.lower, "FACE"))
    assert len(split_parts(halves_joined)) == 1
    apart = join_meshes(unwelded(result.upper, "FACE"), moved(unwelded(result.lower, "FACE"), [0.0, 0.0, -1e-3]))
    assert len(split_parts(apart)) == 2


@pytest.mark.parametrize("count", [20, 300])  # the boxes' test below and above the count that welds every vertex
def test_touching_parts_join_among_many(count):
    # `count` triangles in a row, 3 apart; the second's first corner at the first's last, the last two
    # overlapping in their boxes without touching
    triangle = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    positions = np.concatenate([triangle + [3.0 * k, 0.0, 0.0] for k in range(count)])
    positions[3] = positions[2]
    positions[-3:] = positions[-6:-3] + [0.5, 0.0, 0.0]
    mesh = MeshData(positions, np.arange(3 * count), np.arange(0, 3 * count + 1, 3))
    parts = split_parts(mesh)
    assert len(parts) == count - 1
    assert sorted(parts[0].source_faces.tolist()) == [0, 1]
    assert sum(part.mesh.num_faces for part in parts) == count


def test_slivers_are_merged_into_the_nearest_part():
    big = cube(2.0)
    near = moved(cube(0.01), [1.5, 0.0, 0.0])  # 0.5 from the left cube's face
    far = moved(cube(2.0), [10.0, 0.0, 0.0])
    mesh = add_test_attributes(join_meshes(big, near, far))
    assert len(split_parts(mesh)) == 3
    parts = split_parts(mesh, min_size=0.1)
    assert len(parts) == 2
    assert_parts_partition(mesh, parts, np.zeros(0, np.int64), np.zeros(0, np.int64))
    assert [p.mesh.num_vertices for p in parts] == [16, 8]
    # every part a sliver: the mesh stays whole
    assert len(split_parts(mesh, min_size=100.0)) == 1


def test_loose_edges_and_vertices_go_with_the_nearest_part():
    base = join_meshes(cube(), moved(cube(), [5.0, 0.0, 0.0]))
    mesh = MeshData.from_pydata(
        base.positions.tolist() + [[1.2, 0.0, 0.0], [1.3, 0.0, 0.0], [6.5, 0, 0]], base.faces(), edges=[(16, 17)]
    )
    parts = split_parts(mesh)
    assert len(parts) == 2
    assert [p.mesh.num_vertices for p in parts] == [10, 9]
    assert [p.mesh.num_edges for p in parts] == [13, 12]
    for part in parts:
        part.mesh.validate()


def test_bad_cap_indices_and_min_size_are_refused():
    with pytest.raises(ValueError, match="cap face index"):
        split_parts(cube(), [6])
    with pytest.raises(ValueError, match="min_size"):
        split_parts(cube(), min_size=float("nan"))
    assert split_parts(MeshData.empty()) == []


def test_overlapping_parts_stay_one_when_asked():
    # A small cube inside a big one (a shell in a shell, as Suzanne's eyes in her head) and a cube that
    # pokes half out of the big one: one part each way with join_overlapping, three without.
    inner = cube(0.5)
    poking = moved(cube(0.8), [1.0, 0.0, 0.0])  # x from 0.6 to 1.4: half of it inside x < 1
    mesh = join_meshes(cube(2.0), inner, poking)
    assert len(split_parts(mesh)) == 3
    parts = split_parts(mesh, join_overlapping=True)
    assert len(parts) == 1
    assert_parts_partition(mesh, parts, [], [])
    assert signed_volume(parts[0].mesh) == pytest.approx(signed_volume(mesh))


def test_parts_apart_or_barely_overlapping_stay_apart_when_overlaps_join():
    # The two arm tips of a U cut across both arms, and a cube overlapping a third of another's box.
    u_cut = slice_mesh(c_prism(2.0, 2.0, 1.0, 0.5, 0.5), (0.5, 0.0, 0.0), (1.0, 0.0, 0.0))
    tips = max((u_cut.upper, u_cut.lower), key=lambda half: len(split_parts(half)))
    assert len(split_parts(tips, join_overlapping=True)) == len(split_parts(tips)) == 2
    third = join_meshes(cube(2.0), moved(cube(2.0), [1.4, 0.0, 0.0]))  # boxes share 0.6 of 2 along x
    assert len(split_parts(third, join_overlapping=True)) == 2


def test_a_flat_part_inside_a_box_joins_it():
    flat = MeshData.from_pydata(
        [(-0.5, -0.5, 0.0), (0.5, -0.5, 0.0), (0.5, 0.5, 0.0), (-0.5, 0.5, 0.0)], [(0, 1, 2, 3)]
    )
    assert len(split_parts(join_meshes(cube(2.0), flat), join_overlapping=True)) == 1
    assert len(split_parts(join_meshes(cube(2.0), moved(flat, [0.0, 0.0, 3.0])), join_overlapping=True)) == 2


def test_parts_are_what_welding_every_vertex_gives():
    """Parts joined by shared positions as parts (only the vertices near another part's box are welded) give the
    labels of the definition: every vertex welded to every vertex at its position, then connected by edges."""
    sphere = moved(uv_sphere(8, 4, 0.3), (0.8, 0.0, 0.0))  # touches the first cube's face, at no vertex of it
    sphere.attributes.clear()
    shells = [
        cube(1.0),
        moved(cube(1.0), (1.0, 1.0, 1.0)),  # shares a corner with the first: one part with it
        moved(cube(0.5), (3.0, 0.0, 0.0)),
        moved(cube(0.2), (3.0, 0.0, 0.0)),  # inside the one before, touching nothing
        sphere,
    ]
    mesh = join_meshes(*shells)
    size = float(np.ptp(mesh.positions, axis=0).max())
    welded = position_classes(mesh.positions, 1e-6 * size)
    count = mesh.num_vertices
    expected = connected_labels(
        count,
        np.concatenate([mesh.edges[:, 0], np.arange(count)]),
        np.concatenate([mesh.edges[:, 1], welded]),
    )
    labels = part_labels(mesh)
    np.testing.assert_array_equal(labels, expected)
    assert len(np.unique(labels)) == 4


@pytest.mark.parametrize("seed", range(8))
def test_parts_of_shells_that_touch_within_the_tolerance_are_the_definitions(seed):
    """Cubes and spheres side by side, some touching at a corner or a face within the welding tolerance (not
    exactly), some just beyond it, some inside others: the parts are those of welding every vertex to every
    vertex within the tolerance, then connecting by edges; and `split_parts` gives that many."""
    rng = np.random.default_rng(seed)
    tolerance = 1e-6 * 8.0  # of the scene's size, about 8
    shells, corner = [], np.zeros(3)
    for _ in range(int(rng.integers(4, 9))):
        gap = rng.choice([0.0, 0.4, 0.9, 1.6, 3.0]) * tolerance * rng.choice([-1.0, 1.0])
        shell = cube(1.0) if rng.random() < 0.6 else uv_sphere(8, 4, 0.5)
        shell.attributes.clear()
        step = np.zeros(3)
        step[int(rng.integers(0, 3))] = 1.0
        corner = corner + step * (1.0 + gap)
        if rng.random() < 0.2:
            corner = corner + rng.choice([-1.0, 1.0], size=3) * (1.0 + gap)  # corner to corner
        shells.append(moved(shell, corner))
        if rng.random() < 0.3:
            inner = uv_sphere(6, 3, 0.2)
            inner.attributes.clear()
            shells.append(moved(inner, corner))  # inside it, touching nothing
    mesh = join_meshes(*shells)
    size = float(np.ptp(mesh.positions, axis=0).max())
    welded = position_classes(mesh.positions, 1e-6 * size)
    count = mesh.num_vertices
    expected = connected_labels(
        count, np.concatenate([mesh.edges[:, 0], np.arange(count)]), np.concatenate([mesh.edges[:, 1], welded])
    )
    np.testing.assert_array_equal(part_labels(mesh), expected)
    assert len(split_parts(mesh)) == len(np.unique(expected))
