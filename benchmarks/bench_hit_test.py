"""Blade hit testing of 1,000 fragments: vectorized against a per-object loop.

Fragments are lumpy UV spheres of a few hundred vertices, scattered, turned
and scaled in front of a perspective camera. Each stroke is hit tested both
ways, and the two must agree:
- vectorized: world bounding boxes of all fragments, `candidate_mask` on all
  boxes at once, then `pack_meshes` + `confirm_hits` on the candidates;
- loop: the same functions called once per object (box, candidate test,
  `confirm_hit` with the object's matrix).
Target: under 5 ms for the vectorized path. Needs numpy only:

    PYTHONPATH=. .venvs/bpy-5.0/bin/python benchmarks/bench_hit_test.py
"""

import math
import time

import numpy as np

from blade_slice.core.view.hit_test import candidate_mask, confirm_hit, confirm_hits, world_bound_boxes
from blade_slice.core.view.view_plane import stroke_wedge
from tests.support.mesh_batches import aabb_corners, pack_meshes
from tests.support.views import look_at, perspective_projection

WIDTH, HEIGHT = 1574, 954  # the startup file's 3D viewport
FRAGMENTS = 1000
REPEATS = 30


def lumpy_sphere(rng, segments=20, rings=14):
    """(positions, corner_verts, face_offsets): a UV sphere with noisy radii, quads and pole fans."""
    theta = np.linspace(0.0, math.pi, rings + 1)[1:-1]
    phi = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring_points = np.column_stack(
        [np.sin(t.ravel()) * np.cos(p.ravel()), np.sin(t.ravel()) * np.sin(p.ravel()), np.cos(t.ravel())]
    )
    positions = np.vstack([[0.0, 0.0, 1.0], ring_points, [0.0, 0.0, -1.0]])
    positions *= rng.uniform(0.8, 1.2, (len(positions), 1))
    bottom = len(positions) - 1

    def ring_vertex(ring, k):
        return 1 + ring * segments + k % segments

    faces = [[0, ring_vertex(0, k + 1), ring_vertex(0, k)] for k in range(segments)]
    for ring in range(rings - 2):
        faces += [
            [ring_vertex(ring, k), ring_vertex(ring, k + 1), ring_vertex(ring + 1, k + 1), ring_vertex(ring + 1, k)]
            for k in range(segments)
        ]
    faces += [[bottom, ring_vertex(rings - 2, k), ring_vertex(rings - 2, k + 1)] for k in range(segments)]
    corner_verts = np.concatenate(faces)
    face_offsets = np.concatenate([[0], np.cumsum([len(f) for f in faces])])
    return positions, corner_verts, face_offsets


def scatter(rng, count):
    """Local meshes, matrix_world per fragment, local bound boxes."""
    meshes, matrices = [], np.tile(np.eye(4), (count, 1, 1))
    for index in range(count):
        meshes.append(lumpy_sphere(rng))
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        matrices[index, :3, :3] = q * rng.uniform(0.1, 0.5, 3)
        matrices[index, :3, 3] = rng.uniform(-10.0, 10.0, 3)
    local_boxes = aabb_corners([m[0].min(axis=0) for m in meshes], [m[0].max(axis=0) for m in meshes])
    return meshes, matrices, local_boxes


def vectorized(wedge, local_boxes, matrices, world_meshes):
    candidates = np.flatnonzero(candidate_mask(wedge, world_bound_boxes(local_boxes, matrices)))
    confirmed = confirm_hits(wedge, pack_meshes(world_meshes[k] for k in candidates))
    return candidates[confirmed]


def loop(wedge, local_boxes, matrices, meshes):
    hits = []
    for index, (mesh, matrix) in enumerate(zip(meshes, matrices)):
        box = world_bound_boxes(local_boxes[index : index + 1], matrix[None])
        if candidate_mask(wedge, box)[0] and confirm_hit(wedge, *mesh, matrix_world=matrix):
            hits.append(index)
    return np.array(hits, dtype=np.int64)


def best_time(function, *args):
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        result = function(*args)
        times.append(time.perf_counter() - start)
    return min(times), result


def main():
    rng = np.random.default_rng(0)
    meshes, matrices, local_boxes = scatter(rng, FRAGMENTS)
    world_meshes = [
        (positions @ matrix[:3, :3].T + matrix[:3, 3], corner_verts, face_offsets)
        for (positions, corner_verts, face_offsets), matrix in zip(meshes, matrices)
    ]
    view = look_at((0.0, -35.0, 8.0), (0.0, 0.0, 0.0))
    half = 0.1 * math.tan(math.radians(25.0))
    persmat = perspective_projection(-half, half, -half * HEIGHT / WIDTH, half * HEIGHT / WIDTH, 0.1, 1000.0) @ view
    vertex_count = sum(len(m[0]) for m in meshes)
    print(f"{FRAGMENTS} fragments, {vertex_count / FRAGMENTS:.0f} vertices each, best of {REPEATS}")
    strokes = {
        "short stroke": ((600.0, 500.0), (900.0, 420.0)),
        "stroke across the screen": ((50.0, 300.0), (1500.0, 650.0)),
    }
    for name, (start, end) in strokes.items():
        wedge = stroke_wedge(start, end, WIDTH, HEIGHT, persmat, True, view)
        candidates = int(candidate_mask(wedge, world_bound_boxes(local_boxes, matrices)).sum())
        fast, fast_hits = best_time(vectorized, wedge, local_boxes, matrices, world_meshes)
        slow, slow_hits = best_time(loop, wedge, local_boxes, matrices, meshes)
        assert np.array_equal(fast_hits, slow_hits), "vectorized and loop disagree"
        print(
            f"{name}: {candidates} candidates, {len(fast_hits)} hit; "
            f"vectorized {fast * 1e3:.2f} ms, loop {slow * 1e3:.1f} ms, loop / vectorized = {slow / fast:.0f}x"
        )


if __name__ == "__main__":
    main()
