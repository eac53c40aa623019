"""Hypothesis strategies shared by the core tests: valid meshes and cuts, and each kind of bad input.

Valid: `solids` (closed, outward-facing meshes of planar faces), `cuts` (a
solid under a random affine map with test attributes, and a plane often
snapped through its vertices, edges or faces), `meshes` (also open meshes,
loose edges, meshes without faces) and `scales` (powers of two and decimal
factors far from unit size).

Bad: each strategy draws a valid mesh's arrays with one thing wrong and
returns a `BadInput`: how to build it and the message the refusal must match.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from blade_slice.core.mesh.mesh_data import MAX_MATERIALS, MeshData
from tests.support.meshes import add_test_attributes, shell_in_shell
from tests.support.primitives import c_prism, cube, flip_faces, join_meshes, open_grid, prism, torus, uv_sphere

INTEGER_DTYPES = (np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64)


def triangulated(mesh: MeshData) -> MeshData:
    """Fan-triangulate every face (the primitives' faces are convex)."""
    tris = [[f[0], f[i], f[i + 1]] for f in mesh.faces() for i in range(1, len(f) - 1)]
    return MeshData.from_pydata(mesh.positions, tris)


def _star_profile(draw) -> np.ndarray:
    count = draw(st.integers(5, 12))
    offsets = np.array(draw(st.lists(st.floats(-0.4, 0.4), min_size=count, max_size=count)))
    radii = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=count, max_size=count)))
    angles = (np.arange(count) + offsets) * 2 * np.pi / count  # each in its own sector: a simple polygon
    return np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


@st.composite
def solids(draw) -> tuple[MeshData, bool]:
    """A closed, outward-facing mesh of planar faces, and whether its vertices may be jittered."""
    kind = draw(
        st.sampled_from(
            [
                "cube",
                "sphere",
                "torus",
                "c_prism",
                "star_prism",
                "box_shell",
                "sphere_shell",
                "nested_shells",
                "triangulated_sphere",
                "triangulated_torus",
            ]
        )
    )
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
        return c_prism(
            width,
            height,
            draw(st.floats(0.2, 2.0)),
            width * draw(st.floats(0.1, 0.9)),
            height * draw(st.floats(0.1, 0.9)),
        ), False
    if kind == "star_prism":
        return prism(_star_profile(draw), draw(st.floats(0.2, 2.0))), False
    if kind == "box_shell":
        return shell_in_shell(2.0, draw(st.floats(0.3, 1.7)), "BOX"), False
    if kind == "sphere_shell":
        return shell_in_shell(
            2.0, draw(st.floats(0.3, 1.7)), "SPHERE", draw(st.integers(4, 10)), draw(st.integers(3, 6))
        ), False
    island = draw(st.floats(0.2, 2.0))
    return join_meshes(cube(4.0), flip_faces(cube(island + draw(st.floats(0.1, 1.5)))), cube(island)), False


def _direction(draw, size: int, fallback) -> np.ndarray:
    """`size` numbers in -1..1, or `fallback` when they are too close to zero to give a direction."""
    vector = np.array(draw(st.lists(st.floats(-1, 1), min_size=size, max_size=size)))
    return vector if np.linalg.norm(vector) >= 0.1 else np.asarray(fallback, dtype=np.float64)


@st.composite
def cuts(draw) -> tuple[MeshData, np.ndarray, np.ndarray]:
    """A solid under a random affine map, with the test attributes and a FACE attribute
    "source_face" (each face's index), and a plane (point, normal) through it."""
    mesh, may_jitter = draw(solids())
    positions = mesh.positions.copy()
    if may_jitter and draw(st.booleans()):
        # Moving each vertex by a tenth of the shortest edge keeps triangles valid and the solid simple.
        shortest = np.linalg.norm(positions[mesh.edges[:, 0]] - positions[mesh.edges[:, 1]], axis=1).min()
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        positions += rng.uniform(-0.1, 0.1, positions.shape) * shortest
    quaternion = _direction(draw, 4, [1.0, 0.0, 0.0, 0.0])
    w, x, y, z = quaternion / np.linalg.norm(quaternion)
    rotation = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    linear = rotation @ np.diag(draw(st.lists(st.floats(0.5, 2.0), min_size=3, max_size=3)))
    offset = np.array(draw(st.lists(st.floats(-3, 3), min_size=3, max_size=3)))
    mesh.positions = positions @ linear.T + offset
    add_test_attributes(mesh, np.random.default_rng(0))
    mesh.add_attribute("source_face", "FACE", np.arange(mesh.num_faces, dtype=np.int32), "INT")
    placed = mesh.positions

    mode = draw(st.sampled_from(["random", "vertex", "two_vertices", "three_vertices", "axis_at_vertex"]))
    vertex = lambda: placed[draw(st.integers(0, mesh.num_vertices - 1))]  # noqa: E731
    normal = _direction(draw, 3, [0.3, -0.5, 0.8])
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


@st.composite
def meshes(draw) -> MeshData:
    """A valid mesh of any kind the core takes: a solid, an open mesh, one with loose edges,
    loose vertices or no faces at all, or an empty mesh."""
    kind = draw(st.sampled_from(["solid", "open", "loose_edges", "no_faces", "empty"]))
    if kind == "empty":
        return MeshData.empty()
    if kind == "no_faces":
        count = draw(st.integers(1, 12))
        pairs = st.tuples(st.integers(0, count - 1), st.integers(0, count - 1)).filter(lambda e: e[0] != e[1])
        edges = draw(st.lists(pairs, max_size=10))
        return MeshData.from_pydata(np.random.default_rng(count).normal(size=(count, 3)), [], edges)
    mesh = draw(solids())[0] if kind == "solid" else open_grid(draw(st.integers(1, 4)), draw(st.integers(1, 4)))
    if kind == "loose_edges":
        extra = draw(st.integers(1, 4))
        positions = np.concatenate([mesh.positions, np.random.default_rng(extra).normal(size=(extra, 3))])
        loose = [(mesh.num_vertices + i, draw(st.integers(0, mesh.num_vertices + i - 1))) for i in range(extra)]
        mesh = MeshData.from_pydata(positions, mesh.faces(), loose)
    return mesh


def scales() -> st.SearchStrategy[float]:
    """Factors far from 1 in both directions: powers of two, and decimal sizes such as 1e-37 and 1e200."""
    powers = st.integers(-120, 660).filter(lambda k: not -24 <= k <= 68).map(lambda k: 2.0**k)
    decimal = st.sampled_from([1e-37, 3e-30, 1e-20, 1e-12, 1e-9, 1e21, 1e45, 1e100, 1e200, 1e300])
    return st.one_of(powers, decimal)


# -- bad input ---------------------------------------------------------------------


@dataclass
class BadInput:
    """Something the core must refuse: `build()` raises a ValueError whose message matches `message`."""

    build: Callable[[], object]
    message: str
    description: str

    def __repr__(self) -> str:  # what Hypothesis prints for a failing example
        return f"BadInput({self.description})"


def _arrays(mesh: MeshData) -> dict[str, np.ndarray]:
    return {
        name: getattr(mesh, name).copy()
        for name in ("positions", "corner_verts", "face_offsets", "edges", "corner_edges")
    }


def _meshes_with(draw, arrays: str) -> MeshData:
    """A mesh from `meshes` that has elements in each of the named arrays."""
    return draw(meshes().filter(lambda m: all(getattr(m, name).size for name in arrays.split())))


@st.composite
def out_of_range_indices(draw) -> BadInput:
    """One vertex or edge index out of range (negative, just past the end, or past 2**31 and
    2**32, where a cast to int32 would wrap it), in any integer type that holds it."""
    target = draw(st.sampled_from(["corner_verts", "edges", "corner_edges"]))
    mesh = _meshes_with(draw, target)
    arrays = _arrays(mesh)
    count = mesh.num_edges if target == "corner_edges" else mesh.num_vertices
    value = draw(st.sampled_from([-1, -(2**31), count, count + 1, 2**31 - 1, 2**31, 2**32, 2**32 + 1, 2**63 - 1]))
    dtype = draw(
        st.sampled_from(
            [t for t in INTEGER_DTYPES if np.iinfo(t).min <= value <= np.iinfo(t).max and np.iinfo(t).max >= count]
        )
    )
    flat = arrays[target].reshape(-1).astype(dtype)
    at = draw(st.integers(0, len(flat) - 1))
    flat[at] = value
    arrays[target] = flat.reshape(arrays[target].shape)
    element = {"corner_verts": "corner", "edges": "edge", "corner_edges": "corner"}[target]
    row = at // 2 if target == "edges" else at
    kind = "edge" if target == "corner_edges" else "vertex"
    return BadInput(
        lambda: MeshData(**arrays),
        rf"{element} {row} uses {kind} {value}, outside 0\.\.{count - 1}",
        f"{target}[{at}] = {value} as {np.dtype(dtype).name}",
    )


@st.composite
def fractional_indices(draw) -> BadInput:
    """Float indices where one value is not a whole number (or not a number at all)."""
    target = draw(st.sampled_from(["corner_verts", "edges", "corner_edges", "face_offsets"]))
    mesh = _meshes_with(draw, target)
    arrays = _arrays(mesh)
    flat = arrays[target].reshape(-1).astype(draw(st.sampled_from([np.float32, np.float64])))
    at = draw(st.integers(0, len(flat) - 1))
    fraction = draw(st.sampled_from([0.5, 0.9, 1e-3, np.nan, np.inf]))
    flat[at] = flat[at] + fraction if np.isfinite(fraction) else fraction
    if np.isfinite(flat[at]) and flat[at] == np.floor(flat[at]):
        flat[at] = 0.5  # float32 could not hold the fraction
    arrays[target] = flat.reshape(arrays[target].shape)
    return BadInput(
        lambda: MeshData(**arrays),
        rf"{target} must hold whole numbers, but value {at} is",
        f"{target}[{at}] = {flat[at]!r}",
    )


@st.composite
def assigned_indices(draw) -> BadInput:
    """A valid mesh whose index array is replaced after construction by one of another
    type (even with the same values), or with an index out of range: `validate` refuses it."""
    target = draw(st.sampled_from(["corner_verts", "edges", "corner_edges", "face_offsets"]))
    mesh = _meshes_with(draw, target)
    array = getattr(mesh, target)
    if draw(st.booleans()):
        dtype = draw(st.sampled_from([t for t in INTEGER_DTYPES + (np.float64,) if t is not np.int32]))
        setattr(mesh, target, array.astype(dtype))
        return BadInput(mesh.validate, rf"{target} must be an int32 array", f"{target} as {np.dtype(dtype).name}")
    if target == "face_offsets":
        array[-1] += 1
        return BadInput(mesh.validate, "face_offsets must start at 0 and end at the corner count", "face_offsets")
    count = mesh.num_edges if target == "corner_edges" else mesh.num_vertices
    at = draw(st.integers(0, array.size - 1))
    array.reshape(-1)[at] = draw(st.sampled_from([-1, count, np.iinfo(np.int32).max]))
    return BadInput(mesh.validate, r"uses (vertex|edge) -?\d+, outside", f"{target}[{at}] set in place")


@st.composite
def mismatched_edges(draw) -> BadInput:
    """Edges and corner_edges that are each in range but do not match the faces' corners."""
    mesh = _meshes_with(draw, "corner_edges")
    arrays = _arrays(mesh)
    edges, corner_edges = arrays["edges"], arrays["corner_edges"]
    how = draw(st.sampled_from(["swap_corner_edges", "other_corner_edge", "move_edge_end", "reverse_corner_edges"]))
    at = draw(st.integers(0, len(corner_edges) - 1))
    mine = set(edges[corner_edges[at]].tolist())
    # Every edge other than this corner's own one (and than any that joins the same vertices).
    others = [e for e in range(len(edges)) if set(edges[e].tolist()) != mine]
    if how == "swap_corner_edges":
        other = draw(st.sampled_from(np.flatnonzero(np.isin(corner_edges, others)).tolist()))
        corner_edges[[at, other]] = corner_edges[[other, at]]
    elif how == "other_corner_edge":
        corner_edges[at] = draw(st.sampled_from(others))
    elif how == "move_edge_end":
        edge, end = corner_edges[at], draw(st.integers(0, 1))
        spare = [v for v in range(mesh.num_vertices) if v not in mine]
        edges[edge, end] = draw(st.sampled_from(spare))
    else:
        face = int(np.searchsorted(mesh.face_offsets, at, side="right")) - 1
        lo, hi = mesh.face_offsets[face], mesh.face_offsets[face + 1]
        corner_edges[lo:hi] = corner_edges[lo:hi][::-1].copy()  # in a triangle or larger, some corner gets another's
    return BadInput(lambda: MeshData(**arrays), "edges do not match the faces", f"{how} at corner {at}")


def bad_tolerances() -> st.SearchStrategy:
    """Tolerances slice_mesh must refuse: not a number, infinite, negative, 1 or more, not a real number."""
    return st.one_of(
        st.sampled_from([np.nan, np.inf, -np.inf, -1.0, -1e-12, 1.0, 2.0, 1e300, "0.1", None, True, 1j]),
        st.floats(max_value=-1e-300),
        st.floats(min_value=1.0),
    )


def bad_material_indices() -> st.SearchStrategy:
    """Material indices Blender cannot hold: negative, too large for its slots or for 32 bits, or not whole."""
    return st.one_of(
        st.sampled_from([-1, MAX_MATERIALS, 2**31, 2**40, 0.5, np.nan, np.inf, "1", None, True]),
        st.integers(max_value=-1),
        st.integers(min_value=MAX_MATERIALS),
        st.floats(0, MAX_MATERIALS).filter(lambda x: x != int(x)),
    )


@st.composite
def bad_positions(draw) -> MeshData:
    """A valid mesh with one coordinate NaN or infinite."""
    mesh = _meshes_with(draw, "positions")
    mesh.positions.reshape(-1)[draw(st.integers(0, mesh.positions.size - 1))] = draw(
        st.sampled_from([np.nan, np.inf, -np.inf])
    )
    return mesh
