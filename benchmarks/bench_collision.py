"""Collision shapes of pieces: what the reduced hull and the convex decomposition cost and what they save.

Core (any venv): for half spheres of 10k to 330k triangles, the reduced hull's
time against a slice of the same sphere (the reference, measured here), its
point count and its volume error against the piece's own volume (a convex
piece is its own hull); the quickhull of the reduced points; the quickhull of
64 to 1,000 points on a sphere and of float32 half spheres with their caps
(against a slice); and the convex decomposition of concave meshes.
Blender (needs bpy): a 330k-triangle half sphere dropped on the ground with
Blender's hull of all its vertices (today's shape) against `setup_collision`'s
reduced hull - the first step, where Bullet builds the hull, and later frames -;
and a box with Blender's Mesh shape, default margin against MESH_MARGIN: rest
height, pop after a kinematic hand-off, climb at time scale 0.1.

Run: python benchmarks/bench_collision.py   (any venv; the Blender part needs bpy)
"""

from __future__ import annotations

import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from blade_slice.core.mesh import convex  # noqa: E402
from blade_slice.core.mesh.mass import volume_and_center  # noqa: E402
from blade_slice.core.mesh.mesh_data import MeshData  # noqa: E402
from blade_slice.core.slice.slicer import slice_mesh  # noqa: E402
from tests.support import primitives  # noqa: E402

REPEAT = 3
PLANE = ((0.0, 0.0, 0.0), (0.3, 0.1, 1.0))
SPHERES = ((72, 72), (160, 160), (320, 320), (574, 576))  # segments, rings: half spheres of 10k..330k triangles


def best_seconds(run, repeat: int = REPEAT):
    """The fastest of a few runs and the last result."""
    best, result = float("inf"), None
    for _ in range(repeat):
        began = time.perf_counter()
        result = run()
        best = min(best, time.perf_counter() - began)
    return best, result


def centered(data: MeshData) -> MeshData:
    _volume, center = volume_and_center(data)
    return MeshData(data.positions - center, data.corner_verts, data.face_offsets)


def half_sphere(segments: int, rings: int) -> tuple[MeshData, float]:
    """The lower half of a triangulated UV sphere, and the seconds one slice of the whole sphere took."""
    sphere = primitives.uv_sphere(segments, rings, triangulate=True)
    seconds, result = best_seconds(lambda: slice_mesh(sphere, *PLANE))
    return centered(result.lower), seconds


def print_core() -> None:
    print("core: reduced hull of half spheres (reference: one slice of the whole sphere, this process)")
    print("  triangles  vertices   slice ms  reduce ms  x slice  points  volume error  quickhull ms")
    for segments, rings in SPHERES:
        piece, slice_seconds = half_sphere(segments, rings)
        reduce_seconds, points = best_seconds(lambda piece=piece: convex.reduced_hull_points(piece.positions))
        hull_seconds, volume = best_seconds(lambda points=points: convex.hull_volume(points))
        own = volume_and_center(piece)[0]
        print(
            f"  {piece.num_faces:9,} {piece.num_vertices:9,} {slice_seconds * 1e3:10.1f} {reduce_seconds * 1e3:10.1f}"
            f" {reduce_seconds / slice_seconds:8.2f} {len(points):7} {(own - volume) / own:12.2%}"
            f" {hull_seconds * 1e3:13.1f}"
        )
    print("core: quickhull (reference: one slice of the 72 x 72 sphere, this process)")
    reference = best_seconds(lambda: slice_mesh(primitives.uv_sphere(*SPHERES[0], triangulate=True), *PLANE))[0]
    print("  points                                    count  hull ms  x slice  vertices  volume error")
    rng = np.random.default_rng(0)
    for count in (64, 256, 1000):
        points = rng.normal(size=(count, 3))
        points /= np.linalg.norm(points, axis=1)[:, None]  # every point a vertex
        print_hull("on a unit sphere", points, None, reference)
    half = slice_mesh(primitives.uv_sphere(64, 21, radius=0.5), (0.0, 0.0, 0.0), (0.8, 0.1, 0.3)).upper
    points = half.positions.astype(np.float32)  # the cap coplanar only within float32 rounding
    own = volume_and_center(half)[0]
    print_hull("half of a 64 x 21 sphere, float32", points, own, reference)
    print_hull("  its 64-direction test points", convex.reduced_hull_points(points, 64), own, reference)
    print("core: convex decomposition (default settings)")
    print("  mesh                      vertices  parts  ms      hull volumes / own volume")
    channel = primitives.c_prism()
    for name, mesh in (
        ("channel (C prism)", channel),
        ("torus 96 x 24", primitives.torus(96, 24)),
        ("torus 480 x 240", primitives.torus(480, 240)),
        ("half sphere 330k (convex)", half_sphere(*SPHERES[-1])[0]),
    ):
        seconds, parts = best_seconds(lambda mesh=mesh: convex.convex_parts(mesh), repeat=1)
        ratio = sum(convex.hull_volume(p) for p in parts) / volume_and_center(mesh)[0]
        print(f"  {name:25} {mesh.num_vertices:9,} {len(parts):6} {seconds * 1e3:7.0f}   {ratio:.3f}")


def print_hull(label: str, points: np.ndarray, volume: float | None, reference: float) -> None:
    """One quickhull's time, its vertex count and its volume's error against `volume` (a convex piece's own)."""
    seconds, hull = best_seconds(lambda: convex.convex_hull(points))
    error = "" if volume is None else f"{(volume - hull.volume) / volume:13.3%}"
    print(
        f"  {label:40} {len(points):6} {seconds * 1e3:8.1f} {seconds / reference:8.2f} {len(hull.vertices):9} {error}"
    )


def print_blender() -> None:
    import bpy

    from blade_slice.physics.collision_shapes import MESH_MARGIN, setup_collision

    piece_data = half_sphere(*SPHERES[-1])[0]
    print(f"blender {bpy.app.version_string}: a {piece_data.num_faces:,}-triangle half sphere dropped on the ground")
    print("  shape                           setup ms  first step ms  later frames median ms  rests at mm")
    reference = None
    for label, shape in (("Blender's hull of all vertices", None), ("setup_collision AUTO", "AUTO")):
        scene = ground_scene(bpy)
        piece = mesh_object(bpy, scene, "Half", piece_data, (0.0, 0.0, 1.5))
        began = time.perf_counter()
        if shape is not None:
            setup_collision(scene, piece, piece_data, shape)
        setup = time.perf_counter() - began
        scene.frame_set(1)
        began = time.perf_counter()
        scene.frame_set(2)
        first = time.perf_counter() - began
        later = []
        for frame in range(3, 100):
            began = time.perf_counter()
            scene.frame_set(frame)
            later.append(time.perf_counter() - began)
        median = float(np.median(later))
        print(
            f"  {label:31} {setup * 1e3:9.1f} {first * 1e3:14.1f} {median * 1e3:23.2f}"
            f" {lowest(piece, piece_data) * 1e3:12.1f}"
        )
        if reference is None:
            reference = (first, median)
        else:
            print(
                f"  ratio to Blender's hull: first step {first / reference[0]:.4f}, "
                f"later frames {median / reference[1]:.3f}"
            )
    print("  a 0.4 m box with the Mesh shape, handed off by two kinematic frames (mm above the ground)")
    print("  margin               time scale  at rest  highest after release")
    box = primitives.cube(0.4)
    for label, margin in (("Blender's default", None), (f"MESH_MARGIN {MESH_MARGIN}", MESH_MARGIN)):
        for time_scale in (1.0, 0.1):
            scene = ground_scene(bpy)
            scene.rigidbody_world.time_scale = time_scale
            piece = mesh_object(bpy, scene, "Box", box, (0.0, 0.0, 0.25))
            body = piece.rigid_body
            body.collision_shape = "MESH"
            if margin is not None:
                setup_collision(scene, piece, box, "MESH")
            for frame in (1, 2, 3):
                piece.location = (0.05 * (frame - 1) * time_scale, 0.0, 0.25)
                piece.keyframe_insert("location", frame=frame)
                body.kinematic = frame <= 2
                body.keyframe_insert("kinematic", frame=frame)
            heights = []
            for frame in range(1, 300):
                scene.frame_set(frame)
                heights.append(lowest(piece, box))
            print(f"  {label:20} {time_scale:10} {heights[-1] * 1e3:8.1f} {max(heights[3:]) * 1e3:10.1f}")


def ground_scene(bpy):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.rigidbody.world_add()
    scene.rigidbody_world.collection = bpy.data.collections.new("RigidBodyWorld")
    scene.rigidbody_world.point_cache.frame_end = 400
    ground = mesh_object(bpy, scene, "Ground", primitives.cube(2.0), (0.0, 0.0, -0.5))
    ground.scale = (30.0, 30.0, 0.5)
    ground.rigid_body.type = "PASSIVE"
    ground.rigid_body.collision_shape = "BOX"
    return scene


def mesh_object(bpy, scene, name: str, data: MeshData, location):
    """An active body (passive for the ground, set by the caller) of `data`, placed before it joins the world."""
    from blade_slice.mesh import mesh_io

    obj = bpy.data.objects.new(name, mesh_io.write_mesh(data, name))
    scene.collection.objects.link(obj)
    obj.location = location
    bpy.context.view_layer.update()
    scene.rigidbody_world.collection.objects.link(obj)
    obj.rigid_body.mass = 10.0
    return obj


def lowest(obj, data: MeshData) -> float:
    matrix = np.array(obj.matrix_world)
    return float((data.positions @ matrix[:3, :3].T + matrix[:3, 3])[:, 2].min())


def main() -> None:
    print_core()
    try:
        import bpy  # noqa: F401
    except ImportError:
        print("blender: skipped (no bpy in this Python)")
        return
    print_blender()


if __name__ == "__main__":
    main()
