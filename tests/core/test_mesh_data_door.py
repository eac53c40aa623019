"""The door's checks against a plain search: random meshes with faults put in are refused with the message of
their first problem in the documented order (a face that repeats a vertex, then a corner whose edge is not its
pair, then an edge from a vertex to itself, then two edges joining the same vertices), and taken without one."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blade_slice.core.mesh.mesh_data import MeshData, derive_edges

FAULTS = ("duplicate edge", "duplicate edge used", "swapped corner edges", "repeated corner", "self-loop", "repointed")
LARGE_VERTEX_COUNT = 140_000  # more than 2**16 vertices: the distinct-edge keys are wrapped to 32 bits


def first_problem(vertex_count, corner_verts, face_offsets, edges, corner_edges) -> str | None:
    """What the door must say of these arrays (indices in range), found corner by corner and edge by edge."""
    faces = [corner_verts[face_offsets[i] : face_offsets[i + 1]] for i in range(len(face_offsets) - 1)]
    starts = [int(o) for o in face_offsets[:-1]]

    def repeated(face: int, vertex: int) -> str:
        return f"face {face} uses vertex {vertex} twice; a face's corners are distinct"

    most = max((len(f) for f in faces), default=0)
    for steps in range(1, min(most // 2, 4) + 1):
        for face, verts in enumerate(faces):
            size = len(verts)
            if size >= 2 * steps or steps == 1:
                for k in range(size):
                    if verts[k] == verts[(k + steps) % size]:
                        return repeated(face, int(verts[k]))
    for face, verts in enumerate(faces):
        if len(verts) > 8:
            twice = sorted({int(v) for v in verts if list(verts).count(v) > 1})
            if twice:
                return repeated(face, twice[0])
    if edges is None:
        return None
    for face, verts in enumerate(faces):
        for k, start in enumerate(verts):
            corner = starts[face] + k
            end = verts[(k + 1) % len(verts)]
            a, b = (int(v) for v in edges[corner_edges[corner]])
            if {a, b} != {int(start), int(end)}:
                return (
                    f"edges do not match the faces: corner {corner} of face {face} goes from vertex {int(start)} "
                    f"to {int(end)}, but its edge {int(corner_edges[corner])} joins {a} and {b}"
                )
    for index, (a, b) in enumerate(edges.tolist()):
        if a == b:
            return f"edge {index} joins vertex {a} to itself"
    by_pair: dict[tuple[int, int], list[int]] = {}
    for index, (a, b) in enumerate(edges.tolist()):
        by_pair.setdefault((max(a, b), min(a, b)), []).append(index)
    repeats = sorted(pair for pair, found in by_pair.items() if len(found) > 1)
    if repeats:
        first, second = by_pair[repeats[0]][:2]
        a, b = edges[first].tolist()
        return f"edges {first} and {second} both join vertices {a} and {b}; each pair of vertices has at most one edge"
    return None


@st.composite
def faulty_meshes(draw):
    """Arrays of a random mesh (faces of 3 to 10 distinct corners over a small pool of vertices, so they share
    edges; edges in random order and direction, some loose) with 0 to 3 faults put in."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    vertex_count = LARGE_VERTEX_COUNT if draw(st.booleans()) else 40
    pool = rng.choice(vertex_count, size=int(rng.integers(4, 14)), replace=False)
    faces = [
        rng.choice(pool, size=int(rng.integers(3, min(10, len(pool)) + 1)), replace=False)
        for _ in range(draw(st.integers(0, 8)))
    ]
    faults = draw(st.lists(st.sampled_from(FAULTS), max_size=3))
    if "repeated corner" in faults and faces:
        face = faces[int(rng.integers(len(faces)))]
        face[int(rng.integers(len(face)))] = face[int(rng.integers(len(face)))]
    corner_verts = np.concatenate(faces).astype(np.int64) if faces else np.zeros(0, np.int64)
    face_offsets = np.concatenate([[0], np.cumsum([len(f) for f in faces])]).astype(np.int64)
    with_edges = draw(st.booleans()) or not faces
    if not with_edges:
        return vertex_count, corner_verts, face_offsets, None, None
    pairs = {
        (int(min(f[k], f[(k + 1) % len(f)])), int(max(f[k], f[(k + 1) % len(f)]))) for f in faces for k in range(len(f))
    }
    loose = {(int(a), int(b)) for a, b in rng.choice(pool, size=(int(rng.integers(0, 4)), 2)) if a < b}
    edges = np.array(sorted(pairs | loose), np.int64).reshape(-1, 2)
    edges = edges[rng.permutation(len(edges))]
    flip = rng.random(len(edges)) < 0.5
    edges[flip] = edges[flip][:, ::-1]
    index = {(int(min(a, b)), int(max(a, b))): i for i, (a, b) in enumerate(edges)}
    following = [f[(k + 1) % len(f)] for f in faces for k in range(len(f))]
    corner_edges = np.array([index[min(a, b), max(a, b)] for a, b in zip(corner_verts, following)], np.int64)
    for fault in faults:
        if fault.startswith("duplicate edge") and len(edges):
            copied = int(rng.integers(len(edges)))
            edges = np.concatenate([edges, edges[[copied]][:, :: int(rng.choice([-1, 1]))]])
            users = np.flatnonzero(corner_edges == copied)
            if fault == "duplicate edge used" and users.size:
                corner_edges[users[int(rng.integers(users.size))]] = len(edges) - 1
        elif fault == "swapped corner edges" and len(corner_edges) > 1:
            a, b = rng.choice(len(corner_edges), size=2, replace=False)
            corner_edges[[a, b]] = corner_edges[[b, a]]
        elif fault == "self-loop":
            vertex = int(rng.choice(pool))
            edges = np.concatenate([edges, [[vertex, vertex]]])
            if draw(st.booleans()) and len(corner_edges):  # a corner uses it
                corner_edges[int(rng.integers(len(corner_edges)))] = len(edges) - 1
        elif fault == "repointed" and len(corner_edges):
            corner_edges[int(rng.integers(len(corner_edges)))] = int(rng.integers(len(edges)))
    return vertex_count, corner_verts, face_offsets, edges, corner_edges


@settings(max_examples=300, deadline=None)
@given(faulty_meshes())
def test_the_door_refuses_exactly_the_meshes_a_plain_search_finds_a_problem_in_and_names_the_first(arrays):
    vertex_count, corner_verts, face_offsets, edges, corner_edges = arrays
    expected = first_problem(*arrays)
    positions = np.zeros((vertex_count, 3))
    if expected is None:
        mesh = MeshData(positions, corner_verts, face_offsets, edges, corner_edges)
        assert mesh.num_corners == len(corner_verts)
        if edges is not None:
            assert mesh.num_edges == len(edges)
            mesh.check_edges_match_faces()
        return
    with pytest.raises(ValueError) as refused:
        MeshData(positions, corner_verts, face_offsets, edges, corner_edges)
    assert str(refused.value) == expected


@pytest.mark.parametrize("size", [4, 5, 6, 7, 8, 9])
def test_a_vertex_repeated_apart_in_a_face_whose_edges_match_is_refused(size):
    """Corners next to each other cannot repeat a vertex once each corner's edge is its pair and no edge is a
    self-loop; any two further apart are compared (faces of 4 to 8 corners column by column, larger ones
    sorted), with edges made from the faces so that only this check refuses them."""
    positions = np.zeros((size + 2, 3))
    for first in range(size):
        for second in range(first + 2, size - (first == 0)):
            face = list(range(1, size + 1))
            face[second] = face[first]
            corner_verts = np.array([0, 1, 2, *face], np.int32)
            face_offsets = np.array([0, 3, 3 + size], np.int32)
            edges, corner_edges = derive_edges(corner_verts, face_offsets)
            with pytest.raises(ValueError, match=rf"^face 1 uses vertex {face[first]} twice"):
                MeshData(positions, corner_verts, face_offsets, edges, corner_edges)
