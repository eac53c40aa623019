"""Property-based runs: random solids (perturbed primitives under random affine maps) cut
by random planes, many of them snapped through vertices, edges and faces, must keep
every invariant of a cut; with random faces taken away, they must still cut cleanly."""

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

from blade_slice.core.mesh_data import MeshData
from blade_slice.core.primitives import (
    add_test_attributes, affine_test_field, c_prism, cube, flip_faces, join_meshes, prism, shell_in_shell, torus,
    uv_sphere,
)
from blade_slice.core.slicer import slice_mesh
from mesh_checks import slice_problems

TOLERANCE = 1e-6  # slice_mesh's default, as a fraction of the mesh size


def triangulated(mesh):
    """Fan-triangulate every face (the primitives' faces are convex)."""
    tris = [[f[0], f[i], f[i + 1]] for f in mesh.faces() for i in range(1, len(f) - 1)]
    return MeshData.from_pydata(mesh.positions, tris)


def star_profile(draw):
    count = draw(st.integers(5, 12))
    offsets = np.array(draw(st.lists(st.floats(-0.4, 0.4), min_size=count, max_size=count)))
    radii = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=count, max_size=count)))
    angles = (np.arange(count) + offsets) * 2 * np.pi / count  # each in its own sector: a simple polygon
    return np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


@st.composite
def solids(draw):
    """A closed, outward-facing mesh of planar faces, and whether its vertices may be jittered."""
    kind = draw(st.sampled_from(["cube", "sphere", "torus", "c_prism", "star_prism", "box_shell", "sphere_shell",
                                 "nested_shells", "triangulated_sphere", "triangulated_torus"]))
    if kind == "cube":
        return cube(), False
    if kind in ("sphere", "triangulated_sphere"):
        mesh = uv_sphere(draw(st.integers(3, 10)), draw(st.integers(3, 7)))
        return (triangulated(mesh), True) if kind == "triangulated_sphere" else (mesh, False)
    if kind in ("torus", "triangulated_torus"):
        mesh = torus(draw(st.integers(3, 10)), draw(st.integers(3, 6)), 1.0, draw(st.floats(0.15, 0.6)))
        return (triangulated(mesh), True) if kind == "triangulated_torus" else (mesh, False)
    if kind == "c_prism":
        width, height = draw(st.floats(0.5, 3.0)), draw(st.floats(0.5, 3.0))
        return c_prism(width, height, draw(st.floats(0.2, 2.0)), width * draw(st.floats(0.1, 0.9)),
                       height * draw(st.floats(0.1, 0.9))), False
    if kind == "star_prism":
        return prism(star_profile(draw), draw(st.floats(0.2, 2.0))), False
    if kind == "box_shell":
        return shell_in_shell(2.0, draw(st.floats(0.3, 1.7)), "BOX"), False
    if kind == "sphere_shell":
        return shell_in_shell(2.0, draw(st.floats(0.3, 1.7)), "SPHERE", draw(st.integers(4, 10)),
                              draw(st.integers(3, 6))), False
    island = draw(st.floats(0.2, 2.0))
    return join_meshes(cube(4.0), flip_faces(cube(island + draw(st.floats(0.1, 1.5)))), cube(island)), False


@st.composite
def cuts(draw):
    mesh, may_jitter = draw(solids())
    positions = mesh.positions.copy()
    if may_jitter and draw(st.booleans()):
        # Moving each vertex by a tenth of the shortest edge keeps triangles valid and the solid simple.
        shortest = np.linalg.norm(positions[mesh.edges[:, 0]] - positions[mesh.edges[:, 1]], axis=1).min()
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        positions += rng.uniform(-0.1, 0.1, positions.shape) * shortest
    quaternion = np.array(draw(st.lists(st.floats(-1, 1), min_size=4, max_size=4)))
    if np.linalg.norm(quaternion) < 0.1:
        quaternion = np.array([1.0, 0.0, 0.0, 0.0])
    w, x, y, z = quaternion / np.linalg.norm(quaternion)
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    scale = np.array(draw(st.lists(st.floats(0.5, 2.0), min_size=3, max_size=3)))
    linear = rotation @ np.diag(scale)
    offset = np.array(draw(st.lists(st.floats(-3, 3), min_size=3, max_size=3)))
    mesh.positions = positions @ linear.T + offset
    add_test_attributes(mesh, np.random.default_rng(0))
    mesh.add_attribute("source_face", "FACE", np.arange(mesh.num_faces, dtype=np.int32), "INT")
    placed = mesh.positions

    mode = draw(st.sampled_from(["random", "vertex", "two_vertices", "three_vertices", "axis_at_vertex"]))
    vertex = lambda: placed[draw(st.integers(0, mesh.num_vertices - 1))]  # noqa: E731
    normal = np.array(draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3)))
    if np.linalg.norm(normal) < 0.1:
        normal = np.array([0.3, -0.5, 0.8])
    if mode == "random":
        lo, hi = placed.min(axis=0), placed.max(axis=0)
        point = lo + np.array(draw(st.lists(st.floats(0, 1), min_size=3, max_size=3))) * (hi - lo)
    elif mode == "vertex":
        point = vertex()
    elif mode == "two_vertices":
        point, other = vertex(), vertex()
        if np.linalg.norm(other - point) > 1e-9:
            normal = np.cross(other - point, normal)
    elif mode == "three_vertices":
        point, second, third = vertex(), vertex(), vertex()
        through = np.cross(second - point, third - point)
        if np.linalg.norm(through) > 1e-6:
            normal = through
    else:
        # a face plane of the untransformed primitive: may hold whole faces
        point = vertex()
        normal = np.linalg.inv(linear).T @ np.eye(3)[draw(st.integers(0, 2))]
    if np.linalg.norm(normal) < 1e-9:
        normal = np.array([0.3, -0.5, 0.8])
    return mesh, point, normal


@settings(max_examples=1000, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(cuts())
def test_random_cuts_keep_every_invariant(cut):
    mesh, point, normal = cut
    result = slice_mesh(mesh, point, normal)
    assert slice_problems(mesh, result, point, normal, tolerance=TOLERANCE) == []
    for half in (result.upper, result.lower):
        np.testing.assert_allclose(half.attributes["test_point_float"].data,
                                   affine_test_field("test_point_float", half.positions), rtol=1e-5, atol=1e-4)
    # faces wholly on one side are kept, each once, with their corner count
    unit = normal / np.linalg.norm(normal)
    size = np.ptp(mesh.positions, axis=0).max()
    distance = mesh.positions @ unit - point @ unit
    side = np.where(np.abs(distance) <= TOLERANCE * size, 0, np.sign(distance))
    corner_side = side[mesh.corner_verts]
    starts = mesh.face_offsets[:-1]
    highest, lowest = np.maximum.reduceat(corner_side, starts), np.minimum.reduceat(corner_side, starts)
    for sign, half, caps in ((1, result.upper, result.upper_cap_faces), (-1, result.lower, result.lower_cap_faces)):
        strictly = np.flatnonzero((highest == sign) & (lowest == sign))
        side_faces = np.setdiff1d(np.arange(half.num_faces), caps)
        source = half.attributes["source_face"].data[side_faces]
        order = np.argsort(source, kind="stable")
        found = np.searchsorted(source[order], strictly)
        assert np.all(source[order][np.minimum(found, len(source) - 1)] == strictly)
        assert np.all(np.bincount(source, minlength=mesh.num_faces)[strictly] == 1)
        np.testing.assert_array_equal(half.face_sizes[side_faces[order[found]]], mesh.face_sizes[strictly])


@settings(max_examples=300, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(cuts(), st.floats(0.0, 0.6), st.integers(0, 2**32 - 1))
def test_random_cuts_of_open_meshes_never_fail(cut, share_removed, seed):
    mesh, point, normal = cut
    keep = np.random.default_rng(seed).random(mesh.num_faces) >= share_removed
    opened = MeshData.from_pydata(mesh.positions, [f for f, k in zip(mesh.faces(), keep) if k])
    result = slice_mesh(opened, point, normal)
    assert slice_problems(opened, result, point, normal, closed=False, tolerance=TOLERANCE) == []
    if result.crossings:
        assert result.cap_loops + result.open_chains > 0
