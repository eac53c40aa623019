"""Collision shapes of pieces: what the reduced hull and the convex decomposition cost and what they save.

Core (any venv): for half spheres of 10k to 330k triangles, the reduced hull's
time against a slice of the same sphere (the reference, measured here), its
point count and its volume error against the piece's own volume (a convex
piece is its own hull); the push-out's farthest vertex per face read by grid
cells against every height (in turns); the reference quickhull (tests/support) of the reduced
points, of 64 to 1,000 points on a sphere and of float32 half spheres with
their caps (against a slice); and the convex decomposition of concave meshes.
Blender (needs bpy): bmesh.ops.convex_hull against the reference quickhull;
`setup_collision` per piece of up to 10k faces against the core's cut of its
source (medians of 7, in turns); 24 halves of the 10k-triangle prop stepped with
Blender's hull of every vertex against the helpers; how helpers' half spheres
lie on the ground; with --big, a 330k-triangle half sphere
dropped on the ground with Blender's hull of all its vertices against
`setup_collision`'s reduced hull - the first step, where Bullet builds the
hull, and later frames.

With --against REVISION, `setup_collision` as it was at REVISION is timed on the same pieces in the same turns.

Run: python benchmarks/bench_collision.py [--blender-only] [--big] [--against REVISION]
(any venv; the Blender part needs bpy)
"""

from __future__ import annotations

import functools
import importlib
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from blade_slice.core.mesh import convex  # noqa: E402
from blade_slice.core.mesh.mass import volume_and_center  # noqa: E402
from blade_slice.core.mesh.mesh_data import MeshData  # noqa: E402
from blade_slice.core.mesh.welding import position_classes  # noqa: E402
from blade_slice.core.slice.slicer import slice_mesh  # noqa: E402
from tests.support import primitives, quickhull  # noqa: E402

REPEAT = 3
MEDIAN_OF = 7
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
        hull_seconds, volume = best_seconds(lambda points=points: quickhull.hull_volume(points))
        own = volume_and_center(piece)[0]
        print(
            f"  {piece.num_faces:9,} {piece.num_vertices:9,} {slice_seconds * 1e3:10.1f} {reduce_seconds * 1e3:10.1f}"
            f" {reduce_seconds / slice_seconds:8.2f} {len(points):7} {(own - volume) / own:12.2%}"
            f" {hull_seconds * 1e3:13.1f}"
        )
    print_push_out()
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
        seconds, parts = best_seconds(lambda mesh=mesh: convex.convex_parts(mesh, quickhull.hull_volume), repeat=1)
        ratio = sum(quickhull.hull_volume(p) for p in parts) / volume_and_center(mesh)[0]
        print(f"  {name:25} {mesh.num_vertices:9,} {len(parts):6} {seconds * 1e3:7.0f}   {ratio:.3f}")


def print_push_out() -> None:
    """Each reduced hull face's farthest vertex (`convex._farthest_along`), read by grid cells, against every
    height read (`convex._heights_max`): in turns, median of MEDIAN_OF, and the largest difference."""
    print("core: the push-out's farthest vertex per face of half spheres, by cells against every height")
    print("  vertices  faces  every height ms  cells ms  cells / every  largest difference")
    for segments, rings in SPHERES:
        piece = half_sphere(segments, rings)[0]
        points = piece.positions.astype(np.float64)
        reduced = convex.reduced_hull_points(points)
        normals, offsets = quickhull.hull_planes(reduced)
        centre = reduced.mean(axis=0)
        floor, relative = offsets - normals @ centre, points - centre
        rows = np.ascontiguousarray(relative.T)
        every, cells = (
            convex._heights_max(normals, rows, floor),
            convex._farthest_along(normals, relative, floor),
        )
        every_seconds, cells_seconds = interleaved(
            [
                functools.partial(convex._heights_max, normals, rows, floor),
                functools.partial(convex._farthest_along, normals, relative, floor),
            ]
        )
        print(
            f"  {len(points):8,} {len(normals):6} {every_seconds * 1e3:16.1f} {cells_seconds * 1e3:9.1f}"
            f" {cells_seconds / every_seconds:14.2f} {np.abs(every - cells).max():19.1e}"
        )


def print_hull(label: str, points: np.ndarray, volume: float | None, reference: float) -> None:
    """One quickhull's time, its vertex count and its volume's error against `volume` (a convex piece's own)."""
    seconds, hull = best_seconds(lambda: quickhull.convex_hull(points))
    error = "" if volume is None else f"{(volume - hull.volume) / volume:13.3%}"
    print(
        f"  {label:40} {len(points):6} {seconds * 1e3:8.1f} {seconds / reference:8.2f} {len(hull.vertices):9} {error}"
    )


def print_blender(big: bool, against: str | None) -> None:
    import bpy

    print(f"blender {bpy.app.version_string}")
    print_hull_engines()
    print_setup_costs(bpy, against)
    print_recut(bpy, against)
    print_step_costs(bpy)
    print_rest(bpy)
    print_stroke(bpy)
    if big:
        print_big_piece(bpy)


def print_hull_engines() -> None:
    """bmesh.ops.convex_hull's volume against the reference quickhull's, on the same points, in turns."""
    from blade_slice.physics.hulls import hull_volume

    print(
        f"  hull volume of points on a sphere: bmesh against the reference quickhull (median of {MEDIAN_OF}, in turns)"
    )
    print("  points  bmesh ms  quickhull ms  x quickhull")
    rng = np.random.default_rng(0)
    for count in (64, 262, 1000):
        points = rng.normal(size=(count, 3))
        points /= np.linalg.norm(points, axis=1)[:, None]
        ours, theirs = interleaved([lambda p=points: hull_volume(p), lambda p=points: quickhull.hull_volume(p)])
        print(f"  {count:6} {ours * 1e3:9.2f} {theirs * 1e3:13.2f} {ours / theirs:12.3f}")


def print_setup_costs(bpy, against: str | None = None) -> None:
    """`setup_collision` per piece of up to 10k faces, against the core's cut that made the piece (in turns), and
    against `setup_collision` as it was at `against`, if given (in the same turns)."""
    from blade_slice.physics.collision_shapes import CONVEX_KEY, remove_collision_helpers, setup_collision

    base_setup = None
    if against is not None:
        from benchmarks import slice_scenes

        base = slice_scenes.package_at(against)
        base_setup = importlib.import_module(f"{base.__name__}.physics.collision_shapes").setup_collision
    scene = ground_scene(bpy)
    rows = []
    sphere = primitives.uv_sphere(100, 100, triangulate=True)
    half = centered(slice_mesh(sphere, *PLANE).lower)
    recut = ((0.0, 0.0, 0.0), (1.0, 0.2, 0.0))
    for label, source, plane, convex_known in (
        ("half sphere, first test", sphere, PLANE, False),
        ("half sphere, known convex", sphere, PLANE, True),
        ("its re-cut piece (inherited)", half, recut, True),
        ("its re-cut piece, tested", half, recut, False),
        ("half of the 10k prop", primitives.uv_sphere(72, 70, triangulate=True), PLANE, False),
        ("half of a 1,344-face sphere", primitives.uv_sphere(64, 21, radius=0.5), PLANE, False),
        ("half of a dense box", dense_box(), PLANE, False),
        ("box corner (8 vertices)", primitives.cube(1.0), ((0.3, 0.3, 0.3), (1.0, 1.0, 1.0)), False),
        ("Suzanne's half (open)", suzanne(bpy), ((0.0, 0.0, 0.0), (1.0, 0.0, 0.2)), False),
        ("half torus 48 x 48 (concave)", primitives.torus(48, 48), ((0.0, 0.0, 0.0), (0.0, 1.0, 0.05)), False),
        ("half torus 96 x 48 (concave)", primitives.torus(96, 48), ((0.0, 0.0, 0.0), (0.0, 1.0, 0.05)), False),
        ("half C prism (concave)", primitives.c_prism(), ((0.0, 0.0, 0.1), (0.0, 0.0, 1.0)), False),
    ):
        piece_data = centered(slice_mesh(source, *plane).lower)
        piece = mesh_object(bpy, scene, label, piece_data, (0.0, 0.0, 1.0))

        def fresh(piece=piece, convex_known=convex_known):
            """As a new piece: no helpers yet, and its convexity known only if inherited."""
            remove_collision_helpers(piece)
            if CONVEX_KEY in piece and not convex_known:
                del piece[CONVEX_KEY]

        if convex_known:
            piece[CONVEX_KEY] = True
        setups = [
            functools.partial(version, scene, piece, piece_data, "AUTO")
            for version in (setup_collision, base_setup)
            if version is not None
        ]
        cut = functools.partial(slice_mesh, source, *plane)
        rows.append((label, piece_data, setups, fresh, cut, 1))
    rows.append(handed_down(bpy, scene, half, recut, base_setup))
    print(f"  setup_collision per piece (AUTO; median of {MEDIAN_OF}, in turns with the core's cut of its source)")
    print("  fit: the helpers' hull volumes / the piece's own (closed pieces), and how far its farthest vertex lies")
    print("  outside all of them, in % of its size (no helpers: Blender's hull of the mesh, exact)")
    versus = f"  {against} ms  x {against}" if against else ""
    print(f"  piece                         faces  helpers  setup ms  cut ms  x cut  hulls/own  out %{versus}")
    for label, piece_data, setups, fresh, cut, pieces in rows:
        ours, reference, *theirs = interleaved([setups[0], cut, *setups[1:]], before=[fresh, None, fresh])
        ours, theirs = ours / pieces, [seconds / pieces for seconds in theirs]  # a row of two: the time per piece
        helpers = setups[0]()
        then = f" {theirs[0] * 1e3:{len(against) + 3}.2f} {ours / theirs[0]:{len(against) + 4}.2f}" if theirs else ""
        print(
            f"  {label:27} {piece_data.num_faces:7,} {len(helpers):8} {ours * 1e3:9.2f} {reference * 1e3:7.1f}"
            f" {ours / reference:6.2f} {fit(piece_data, helpers)}{then}"
        )
    print("  * both pieces of a re-cut set up as a cut does (one `hull_of` and `hull_halves`, one update), per piece")


def handed_down(bpy, scene, source: MeshData, plane, base_setup):
    """A row of `print_setup_costs`: both pieces of a cut of `source`, a piece with a helper, given their shares of
    that helper's hull as a cut does (`pipeline.inherited_hulls`: the source's hull read and cut once), against
    their set-ups at the base, which have no shares; each with one update for both, timed for both."""
    from blade_slice.physics.collision_shapes import (
        CONVEX_KEY,
        hull_of,
        place_helpers,
        remove_collision_helpers,
        setup_collision,
    )

    parent = mesh_object(bpy, scene, "handed-down source", source, (3.0, 0.0, 1.0))
    setup_collision(scene, parent, source, "AUTO")
    cut = slice_mesh(source, *plane)
    pieces = []
    for k, half in enumerate((cut.upper, cut.lower)):
        center = volume_and_center(half)[1]
        data = half.moved(half.positions - center)
        piece = mesh_object(bpy, scene, f"re-cut pieces, handed down* {k}", data, (2.0 * k, 0.0, 1.0))
        piece[CONVEX_KEY] = True
        pieces.append((piece, data, center))

    def ours():
        shares = convex.hull_halves(hull_of(parent), *plane)
        for (piece, data, center), share in zip(pieces, shares):
            helpers = setup_collision(
                scene, piece, data, "AUTO", place=False, inherited=share.moved(share.positions - center)
            )
        place_helpers(scene)
        return helpers

    def theirs():
        for piece, data, _ in pieces:
            base_setup(scene, piece, data, "AUTO", place=False)
        place_helpers(scene)

    def fresh():
        for piece, _, _ in pieces:
            remove_collision_helpers(piece)

    label = "re-cut pieces, handed down*"
    setups = [ours] + ([theirs] if base_setup else [])
    return label, pieces[-1][1], setups, fresh, functools.partial(slice_mesh, source, *plane), 2


def print_recut(bpy, against: str | None = None, rounds: int = 9) -> None:
    """A cut with rigid bodies of a piece that has a helper (the larger half of the 10k prop, cut with rigid bodies
    first, untimed), end to end (`slice_object`), against bmesh's bisect + fill of it, and against `slice_object`
    as it was at `against` (its own first cut making the piece), in turns; median of `rounds`."""
    from benchmarks import slice_scenes
    from blade_slice.cut import fragments
    from blade_slice.cut.slicing import slice_object

    packages = [("this tree", slice_object)]
    if against is not None:
        base = slice_scenes.package_at(against)
        packages.append((against, importlib.import_module(f"{base.__name__}.cut.slicing").slice_object))
    slice_scenes.fresh_session(None)
    prop = slice_scenes.triangulated_sphere(72, 70)
    prop.hide_set(True)

    def recut(cut):
        """Seconds of the second cut, the first's and its pieces removed afterwards."""
        before = set(bpy.data.objects.keys())
        copy = prop.copy()
        bpy.context.collection.objects.link(copy)
        copy.hide_set(False)
        piece = max(cut(copy, (0.1, 0.0, 0.0), (1.0, 0.0, 0.0), physics=True), key=lambda o: len(o.data.vertices))
        center = tuple(piece.matrix_world.translation)
        began = time.perf_counter()
        cut(piece, center, (0.2, 0.3, 1.0), physics=True)
        seconds = time.perf_counter() - began
        for name in set(bpy.data.objects.keys()) - before:
            if name in bpy.data.objects:
                fragments.remove_object(bpy.data.objects[name])
        return seconds

    def reference():
        copy = prop.copy()
        bpy.context.collection.objects.link(copy)
        piece = max(slice_object(copy, (0.1, 0.0, 0.0), (1.0, 0.0, 0.0)), key=lambda o: len(o.data.vertices))
        seconds = slice_scenes.time_reference(piece)
        fragments.remove_object(piece)
        return seconds

    runs = [reference] + [functools.partial(recut, cut) for _, cut in packages]
    bmesh, *times = slice_scenes.in_turns(runs, rounds)
    print(f"  a piece of the 10k prop cut again with rigid bodies (median of {rounds}, in turns)")
    print(f"  bmesh bisect + fill of it: {bmesh * 1e3:.1f} ms")
    for (label, _), seconds in zip(packages, times):
        print(f"  slice_object, {label}: {seconds * 1e3:.1f} ms, {bmesh / seconds:.2f}x bmesh")


def print_step_costs(bpy, pieces: int = 24, frames: int = 120) -> None:
    """What a helper saves Bullet per frame: `pieces` halves of the 10k-triangle prop (72 x 70) dropped in a grid
    and tumbling onto the ground, each with Blender's hull of all its vertices or with `setup_collision`'s helper,
    in turns twice; median seconds per frame after the first step."""
    from blade_slice.physics.collision_shapes import setup_collision

    sphere = primitives.uv_sphere(72, 70, triangulate=True)
    cut = slice_mesh(sphere, *PLANE)
    halves = [centered(cut.lower), centered(cut.upper)]

    def run(helper: bool) -> tuple[float, float, float]:
        scene = ground_scene(bpy)
        setup = 0.0
        for k in range(pieces):
            data = halves[k % 2]
            piece = mesh_object(bpy, scene, f"Piece{k}", data, (2.2 * (k % 6) - 5.5, 2.2 * (k // 6) - 3.3, 1.5))
            piece.rotation_euler = (0.3 * k, 0.7 * k, 0.1 * k)
            began = time.perf_counter()
            if helper:
                setup_collision(scene, piece, data, "AUTO")
            else:
                piece.rigid_body.use_margin, piece.rigid_body.collision_margin = True, 0.0
            setup += time.perf_counter() - began
        scene.frame_set(1)
        began = time.perf_counter()
        scene.frame_set(2)
        first = time.perf_counter() - began
        later = []
        for frame in range(3, frames + 1):
            began = time.perf_counter()
            scene.frame_set(frame)
            later.append(time.perf_counter() - began)
        return setup / pieces, first, float(np.median(later))

    runs: dict[bool, list[tuple[float, float, float]]] = {False: [], True: []}
    for _ in range(2):
        for helper in (False, True):
            runs[helper].append(run(helper))
    print(f"  {pieces} halves of a 72 x 70 sphere ({halves[0].num_vertices:,} vertices) tumbling onto the ground:")
    print("  shape                            setup ms/piece  first step ms  later frames median ms")
    for helper, label in ((False, "Blender's hull of every vertex"), (True, "setup_collision's helper")):
        setup, first, later = (float(np.median(column)) for column in zip(*runs[helper]))
        print(f"  {label:32} {setup * 1e3:14.2f} {first * 1e3:14.1f} {later * 1e3:23.2f}")
    ratio = float(np.median([run[2] for run in runs[True]])) / float(np.median([run[2] for run in runs[False]]))
    print(f"  later frames, helper / every vertex: {ratio:.2f}")


def print_rest(bpy) -> None:
    """How helpers' pieces lie: halves of spheres (and a half cut again: two caps) dropped from 1.2 m at four
    rotations; their lowest vertex over frames 151-199, least and most (mm: rocking lifts them)."""
    from blade_slice.physics.collision_shapes import CONVEX_KEY, setup_collision
    from blade_slice.physics.hulls import hull_triangles

    print("  lying on the ground: lowest vertex over frames 151-199, least/most mm, at four rotations")
    print("  (re-cut and rest: the two pieces of a cut of the half; handed down: given its share of the half's")
    print("  enclosing hull, as a cut gives it, and its fit; taken: the share fit and is its helper)")
    recut = ((0.1, 0.0, 0.0), (1.0, 0.2, 0.1))
    for segments, rings, normal in (
        (72, 70, (0.3, 0.1, 1.0)),
        (100, 100, (0.8, 0.1, 0.3)),
        (200, 200, (0.1, 0.9, 0.3)),
    ):
        half = slice_mesh(primitives.uv_sphere(segments, rings, triangulate=True), (0.0, 0.0, 0.0), normal).lower
        cut = slice_mesh(half, *recut)
        half_hull = convex.hull_mesh(convex.enclosing_hull_points(half.positions, hull_triangles), hull_triangles)
        shares = convex.hull_halves(half_hull, np.array(recut[0]), np.array(recut[1]) / np.linalg.norm(recut[1]))
        (upper, upper_share), (rest, rest_share) = zip((cut.upper, cut.lower), shares)
        for label, piece_data, share in (
            ("half", half, None),
            ("re-cut", upper, None),
            ("re-cut, handed down", upper, upper_share),
            ("rest", rest, None),
            ("rest, handed down", rest, rest_share),
        ):
            center = volume_and_center(piece_data)[1]
            data = piece_data.moved(piece_data.positions - center)
            inherited = None if share is None else share.moved(share.positions - center)
            rests = []
            for rotation in ((0.0, 0.0, 0.0), (1.2, 0.3, 0.0), (2.5, 0.4, 1.0), (3.1, 0.0, 0.0)):
                scene = ground_scene(bpy)
                piece = mesh_object(bpy, scene, "Piece", data, (0.0, 0.0, 1.2))
                piece.rotation_euler = rotation
                piece[CONVEX_KEY] = True
                bpy.context.view_layer.update()
                helpers = setup_collision(scene, piece, data, "AUTO", inherited=inherited)
                lows = []
                for frame in range(1, 200):
                    scene.frame_set(frame)
                    if frame > 150:
                        lows.append(lowest(piece, data))
                rests.append(f"{min(lows) * 1e3:+.1f}/{max(lows) * 1e3:+.1f}")
            corners = len(helpers[0].data.vertices) if helpers else 0
            handed = f", fit {volume_and_center(inherited)[0] / volume_and_center(data)[0]:.4f}" if inherited else ""
            taken = " (taken)" if helpers and len(helpers[0].data.polygons) else ""
            print(
                f"  {segments} x {rings} {label:19} {data.num_vertices:6,} vertices, {len(helpers)} helper(s) of"
                f" {corners} corners{handed}{taken}: {'  '.join(rests)}"
            )


def fit(piece_data: MeshData, helpers) -> str:
    """How close the helpers' hulls come to the piece: their volume against its own, its farthest vertex out."""
    from blade_slice.core.mesh.mass import is_closed

    if not helpers:
        return f"{'-':>10} {'-':>6}"
    hulls = [quickhull.convex_hull(helper_points(helper)) for helper in helpers]
    size = float(np.ptp(piece_data.positions, axis=0).max())
    out = np.min([hull.signed_distances(piece_data.positions) for hull in hulls], axis=0).max()
    own = volume_and_center(piece_data)[0]
    filled = f"{sum(hull.volume for hull in hulls) / own:10.3f}" if is_closed(piece_data) else f"{'open':>10}"
    return f"{filled} {max(out, 0.0) / size:6.2%}"


def helper_points(helper) -> np.ndarray:
    points = np.empty(len(helper.data.vertices) * 3, np.float32)
    helper.data.vertices.foreach_get("co", points)
    return points.reshape(-1, 3).astype(np.float64)


def suzanne(bpy) -> MeshData:
    """Blender's monkey: an open mesh, so its pieces collide as one hull each."""
    from blade_slice.mesh import mesh_io

    bpy.ops.mesh.primitive_monkey_add()
    monkey = bpy.context.object
    data = mesh_io.read_mesh(monkey)[0]
    bpy.data.objects.remove(monkey)
    return MeshData(data.positions, data.corner_verts, data.face_offsets)


def print_stroke(bpy) -> None:
    """A stroke across 12 1,344-face props, and the same stroke followed by what putting its 24 pieces into
    the simulation at the cut costs (`make_fragment_body` with its collision shape, then one `place_helpers`),
    in turns."""
    import blade_slice
    from blade_slice.cut import fragments, slicing
    from blade_slice.physics import collision_shapes, rigid_bodies
    from blade_slice.ui.operators import cut_objects

    blade_slice.register()
    try:
        scene = ground_scene(bpy)
        props = []
        for k in range(12):
            bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=21, radius=0.5, location=(1.2 * k - 6.6, 0, 1))
            props.append(bpy.context.object)
        options = slicing.SliceOptions(physics=False, keep_source=True)
        body_options = rigid_bodies.RigidBodyOptions()

        def stroke(bodies: bool) -> None:
            made = cut_objects(bpy.context, props, (0.0, 0.0, 1.0), (0.0, 0.3, 1.0), options, lambda *_: None)
            if bodies:
                for piece in made:
                    rigid_bodies.make_fragment_body(scene, piece, 1.0, body_options, place=False)
                collision_shapes.place_helpers(scene)
            stroke.made = made

        def undo() -> None:
            for piece in stroke.made:
                fragments.remove_object(piece)

        without, with_bodies = interleaved([lambda: stroke(False), lambda: stroke(True)], after=[undo, undo])
        print(
            f"  a stroke across 12 1,344-face props (median of {MEDIAN_OF}, in turns): {without * 1e3:.1f} ms,"
            f" with its 24 pieces made bodies with their collision shapes {with_bodies * 1e3:.1f} ms,"
            f" ratio {with_bodies / without:.2f}"
        )
    finally:
        blade_slice.unregister()


def dense_box(cells: int = 58) -> MeshData:
    """A closed unit box of 6 x cells^2 quads (a half has 10k faces at 58): convex, with many more vertices than
    its hull."""
    t = np.linspace(-0.5, 0.5, cells + 1)
    u, v = (grid.reshape(-1) for grid in np.meshgrid(t, t, indexing="ij"))
    i, j = (grid.reshape(-1) for grid in np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij"))
    corner = i * (cells + 1) + j
    quad = np.stack([corner, corner + cells + 1, corner + cells + 2, corner + 1], axis=1)
    positions, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            side = np.zeros((len(u), 3))
            side[:, axis], side[:, (axis + 1) % 3], side[:, (axis + 2) % 3] = 0.5 * sign, u, v
            a, b, c = side[quad[0, :3]]
            outward = np.dot(np.cross(b - a, c - a), np.eye(3)[axis] * sign) > 0
            faces.append((quad if outward else quad[:, ::-1]) + len(positions) * len(u))
            positions.append(side)
    quads = np.concatenate(faces)
    points = np.concatenate(positions)
    kept, welded = np.unique(position_classes(points, 1e-9), return_inverse=True)  # the sides share their rims
    return MeshData(points[kept], welded[quads.reshape(-1)], np.arange(len(quads) + 1) * 4)


def print_big_piece(bpy) -> None:
    from blade_slice.physics.collision_shapes import setup_collision

    piece_data = half_sphere(*SPHERES[-1])[0]
    print(f"  a {piece_data.num_faces:,}-triangle half sphere dropped on the ground")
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


def interleaved(runs, rounds: int | None = None, before=None, after=None) -> list[float]:
    """The median seconds of each of `runs`, run in turns `rounds` times (MEDIAN_OF); `before[k]` and `after[k]`,
    if given, run untimed before and after each run of `runs[k]`."""
    times: list[list[float]] = [[] for _ in runs]
    for _ in range(rounds or MEDIAN_OF):
        for run, prepare, finish, spent in zip(runs, before or [None] * len(runs), after or [None] * len(runs), times):
            if prepare is not None:
                prepare()
            began = time.perf_counter()
            run()
            spent.append(time.perf_counter() - began)
            if finish is not None:
                finish()
    return [float(np.median(spent)) for spent in times]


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
    big = "--big" in sys.argv
    if "--blender-only" not in sys.argv:
        print_core()
    try:
        import bpy  # noqa: F401
    except ImportError:
        print("blender: skipped (no bpy in this Python)")
        return
    against = sys.argv[sys.argv.index("--against") + 1] if "--against" in sys.argv else None
    print_blender(big, against)


if __name__ == "__main__":
    main()
