"""Collision shapes for pieces: a reduced convex hull, or a compound of convex parts for a concave piece.

Bullet builds a hull from every vertex it is given (seconds for 166k vertices)
and then collides with all of the hull's vertices, so a big piece gets its hull
from a few hundred points instead. Blender reads a body's hull only from its
own mesh, so those points live in *helpers*: vertex-only mesh objects parented
to the piece, which Blender's Compound Parent shape turns into convex children.
A concave piece gets one helper per convex part (`core.mesh.convex.convex_parts`),
at most MAX_HELPERS. Helpers live only in the rigid body world's collection,
which no scene links: out of the viewport, the render and the outliner's View
Layer, yet simulated. What Blender needs of them was measured on bpy 4.2 and 5.0; see
docs/collision.md.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import bpy
import numpy as np
from bpy.app.handlers import persistent
from mathutils import Matrix

from ..core import MeshData
from ..core.mesh.convex import (
    CONCAVITY,
    MAX_HULL_POINTS,
    concavity,
    convex_parts,
    enclosing_hull_if_convex,
    enclosing_hull_points,
    hull_mesh,
    inherited_hull_fits,
    reduced_hull_points,
    spans_volume,
)
from ..core.mesh.mass import is_closed
from ..mesh import mesh_io
from .hulls import hull_triangles, hull_volume

SHAPES = ("AUTO", "CONVEX_HULL")
HELPER_KEY = "blade_collision_part"  # custom property marking a helper; its value is the piece's name
# On a piece: whether its collision set-up found it convex. Its pieces inherit it with its other custom
# properties, and a plane cuts a convex solid into convex halves, so they need no test of their own.
CONVEX_KEY = "blade_slice_convex"
MAX_HELPERS = 8
# A piece this small gets Blender's own hull of its mesh, which is exact and needs no hull of ours; a helper's
# enclosing hull has up to 4 corners per reduced point where it is found through its planes (docs/collision.md).
DIRECT_HULL_VERTICES = 4 * MAX_HULL_POINTS
ORPHAN_COLLECTION = 19  # collision collection 20, which blade_slice keeps for bodies that are not in play


@dataclass(frozen=True)
class KnownShape:
    """What a cut knows of a piece it made, so that its collision set-up measures none of it again: its mesh as
    written (in its own space), the volume that mesh's faces enclose, whether it is closed (`is_closed`) and its
    share of its source's hull, if any (`setup_collision`'s `inherited`)."""

    geometry: MeshData
    volume: float
    closed: bool
    hull: MeshData | None = None


def setup_collision(
    scene: bpy.types.Scene,
    piece: bpy.types.Object,
    local_mesh: MeshData,
    shape: str = "AUTO",
    *,
    place: bool = True,
    volume: float | None = None,
    closed: bool | None = None,
    inherited: MeshData | None = None,
) -> list[bpy.types.Object]:
    """Give `piece`, an active rigid body of `scene`'s world, the collision `shape`; returns the helpers it made.

    `local_mesh` is the piece's mesh in its own space (its origin at the centre
    of mass), as written to it; `volume` its own volume in that space, when the
    caller knows it (a cut does), spares the concavity test measuring it, as
    `closed` (`is_closed`) spares finding whether it is closed. `inherited` is
    the piece's share of its source's hull (`core.mesh.convex.hull_halves`, in
    the piece's space): a closed convex piece that needs a helper takes it as
    its hull when it fits (`inherited_hull_fits`) instead of building one. The
    piece gets `use_margin` with margin 0 unless it sets a margin of its own.
    Shapes:
    - "AUTO": one hull for a convex piece (tested, or known from `CONVEX_KEY`)
      and for an open one, a compound of at most MAX_HELPERS convex parts for a
      concave one (hull volume more than `core.mesh.convex.CONCAVITY` above its
      own).
    - "CONVEX_HULL": one hull.
    A hull is Blender's own of the piece's mesh for a piece of at most
    DIRECT_HULL_VERTICES vertices, else a reduced one in a helper: pushed out
    to hold every vertex for a closed piece (`enclosing_hull_points`), inscribed
    for an open one.
    A part whose points are flat gets no helper. Helpers made by an earlier call
    are removed first. Remove the returned helpers together with the piece
    (`remove_collision_helpers`; deleting the piece also removes them).
    With helpers, the call ends by updating the view layer, which the next
    simulation step needs (see `place_helpers`); setting up many pieces, pass
    `place=False` and call `place_helpers(scene)` once after the last.
    """
    if shape not in SHAPES:
        raise ValueError(f"collision shape must be one of {SHAPES}, got {shape!r}")
    body = _checkedbody_of(scene, piece, local_mesh)
    if not body.use_margin:
        # Blender's embedded 4 cm margin rounds a hull's edges: a cut's acute rim edge sank 79 mm into the
        # ground (docs/collision.md). Without a margin the hull is the piece's own shape.
        body.use_margin = True
        body.collision_margin = 0.0
    remove_collision_helpers(piece)
    # An open piece has no volume of its own to test its hull against: it weighs as its hull and collides so.
    # Its hull stays inscribed: pushed out, the hulls of Suzanne's shell and of the eyes inside it overlapped
    # more, and pieces were thrown up to 1 m above what their launch allows (docs/collision.md).
    # Above MAX_HULL_POINTS vertices it keeps a reduced hull rather than its own, which a closed piece gets up to
    # DIRECT_HULL_VERTICES: with their own, Suzanne's replays threw a piece at 11.8 m/s.
    closed = is_closed(local_mesh) if closed is None else closed
    small = not needs_helper(local_mesh.num_vertices, closed)
    hull = None
    convex = shape == "CONVEX_HULL" or bool(piece.get(CONVEX_KEY)) or not closed
    if not convex:
        if small:
            convex = bool(concavity(local_mesh, hull_volume, volume) <= CONCAVITY)
        else:
            hull = enclosing_hull_if_convex(local_mesh, hull_triangles, volume)
            convex = hull is not None
        piece[CONVEX_KEY] = convex
    if convex and small:
        body.collision_shape = "CONVEX_HULL"
        return []
    faces = None
    if convex and closed and inherited is not None and inherited_hull_fits(inherited, local_mesh, volume):
        faces = inherited  # its helper keeps the faces, so that a cut of the piece cuts its hull in turn
        parts = [inherited.positions]
    elif convex:
        positions = local_mesh.positions
        if hull is None:
            hull = enclosing_hull_points(positions, hull_triangles) if closed else reduced_hull_points(positions)
        parts = [hull]
    else:
        # A small piece's parts stay inscribed (pushing them out costs more than the rest of its set-up);
        # one part is Blender's own hull.
        pushed = None if small else hull_triangles
        parts = convex_parts(local_mesh, hull_volume, max_parts=MAX_HELPERS, hull_triangles=pushed, volume=volume)
        piece[CONVEX_KEY] = len(parts) == 1
    parts = [points for points in parts if spans_volume(points)]  # Bullet refuses a hull without volume
    if not parts or (len(parts) == 1 and small):
        body.collision_shape = "CONVEX_HULL"
        return []
    helpers = []
    shape_before = body.collision_shape
    try:
        for number, points in enumerate(parts, 1):
            helpers.append(_make_helper(piece, points if faces is None else faces, number))
            _join_compound(scene, piece, helpers[-1])
        body.collision_shape = "COMPOUND"
        if place:
            place_helpers(scene)
    except Exception:
        _remove(helpers)
        body.collision_shape = shape_before
        raise
    return helpers


def needs_helper(vertices: int, closed: bool) -> bool:
    """Whether a convex piece of this many vertices collides as a helper's hull, not as Blender's own hull of its
    mesh: a closed one above DIRECT_HULL_VERTICES, an open one above MAX_HULL_POINTS (`setup_collision`)."""
    return vertices > (DIRECT_HULL_VERTICES if closed else MAX_HULL_POINTS)


def collision_helpers(piece: bpy.types.Object) -> list[bpy.types.Object]:
    """The helper objects `setup_collision` made for `piece`.

    A body's helpers live in its rigid body world's collection, so only that collection's objects are looked at:
    `Object.children` is a loop over every object of the file (0.55 ms at 2,000; docs/speed.md, "A cut in a big
    file"). An object in no world's collection is looked for everywhere."""
    worlds = [scene.rigidbody_world for scene in bpy.data.scenes]
    collections = {world.collection for world in worlds if world is not None and world.collection is not None}
    # By name: `users_collection` searches every collection's objects (0.07 ms at 2,000 objects).
    held = [collection for collection in collections if collection.objects.get(piece.name) == piece]
    candidates = dict.fromkeys(obj for collection in held for obj in collection.objects) if held else piece.children
    return [obj for obj in candidates if obj.parent == piece and is_collision_helper(obj)]


def is_collision_helper(obj: bpy.types.Object) -> bool:
    """Whether `obj` is a helper holding collision points: never cut it, key it or count it as a body."""
    return obj.get(HELPER_KEY) is not None


def remove_collision_helpers(piece: bpy.types.Object) -> None:
    """Remove `piece`'s helpers and their meshes; a compound piece falls back to Blender's own hull."""
    helpers = collision_helpers(piece)
    _remove(helpers)
    if helpers and piece.rigid_body is not None and piece.rigid_body.collision_shape == "COMPOUND":
        piece.rigid_body.collision_shape = "CONVEX_HULL"


def hull_of(piece: bpy.types.Object) -> MeshData | None:
    """The closed convex hull `piece` collides as, in its own space, when it is one helper's (a convex piece
    above DIRECT_HULL_VERTICES): the helper's faces, or the hull of its points; None for other shapes and for
    faces that no longer close (an edited helper).

    Its halves by a cut of the piece (`core.mesh.convex.hull_halves`) are the hulls its pieces inherit."""
    helpers: list[bpy.types.Object] = collision_helpers(piece) if piece.get(CONVEX_KEY) else []
    if len(helpers) != 1 or not (helpers[0].matrix_basis.is_identity and helpers[0].matrix_parent_inverse.is_identity):
        return None
    mesh = mesh_io.mesh_of(helpers[0])
    try:
        if not len(mesh.polygons):
            return hull_mesh(mesh_io.read_topology(mesh, "position"), hull_triangles)
        hull = mesh_io.read_geometry(mesh)  # checked: the helper may have been edited since a cut wrote it
    except (RuntimeError, ValueError):  # a hull Blender would not close, or faces that are not a mesh
        return None
    return hull if is_closed(hull) else None


# The scenes whose helpers wait for the end of `placing_once` (None: outside it, helpers are placed at once).
_waiting: list[bpy.types.Scene] | None = None


def place_helpers(scene: bpy.types.Scene) -> None:
    """Evaluate new helpers' transforms before the next step builds the compounds from them: Blender does not
    order a compound child's transform before the simulation step (docs/collision.md). Inside `placing_once`
    this waits for its end."""
    if _waiting is not None:
        if scene not in _waiting:
            _waiting.append(scene)
        return
    shown = bpy.context.view_layer
    layers = [shown] if bpy.context.scene == scene and shown is not None else list(scene.view_layers)
    for layer in layers:
        layer.update()


@contextlib.contextmanager
def placing_once() -> Iterator[None]:
    """Place the helpers made inside the block once, at its end, with everything else it linked: each update
    after a link rebuilds the depsgraph's relations, which costs with every object of the file (docs/speed.md,
    "A cut in a big file"). Nothing inside may step the simulation. Nested, the outermost places."""
    global _waiting
    if _waiting is not None:
        yield
        return
    _waiting = []
    try:
        yield
    finally:
        scenes, _waiting = _waiting, None
        for scene in scenes:
            place_helpers(scene)


def _checkedbody_of(scene: bpy.types.Scene, piece: bpy.types.Object, local_mesh: MeshData) -> bpy.types.RigidBodyObject:
    world = scene.rigidbody_world
    if piece.type != "MESH":
        raise ValueError(f"'{piece.name}' is a {piece.type.lower()}, only a mesh can carry a collision shape")
    if world is None or world.collection is None or piece.name not in world.collection.objects:
        raise ValueError(f"'{piece.name}' is not in the rigid body world of scene '{scene.name}'")
    body = body_of(piece)
    if body.type != "ACTIVE":
        raise ValueError(
            f"'{piece.name}' is a {body.type.lower()} body; only active bodies get pieces' collision shapes"
        )
    if local_mesh.num_vertices == 0:
        raise ValueError(f"the mesh given for '{piece.name}' has no vertices to collide with")
    return body


def body_of(obj: bpy.types.Object) -> bpy.types.RigidBodyObject:
    """The rigid body of `obj`, which a link into the world's collection has given it (ValueError if none)."""
    body = obj.rigid_body
    if body is None:
        raise ValueError(f"'{obj.name}' has no rigid body")
    return body


def _make_helper(piece: bpy.types.Object, hull: np.ndarray | MeshData, number: int) -> bpy.types.Object:
    """A mesh object `<piece>.hull.NN` at the piece's origin, in no collection yet: of the hull's points alone,
    or of a hull's faces."""
    name = f"{piece.name}.hull.{number:02d}"
    if isinstance(hull, MeshData):
        mesh = mesh_io.write_mesh(hull, name, checked=True)
    else:
        mesh = bpy.data.meshes.new(name)
        mesh.vertices.add(len(hull))
        mesh.vertices.foreach_set("co", np.ascontiguousarray(hull, np.float32).reshape(-1))
        mesh.update()
    helper = bpy.data.objects.new(name, mesh)
    helper[HELPER_KEY] = piece.name
    helper.parent = piece
    helper.matrix_parent_inverse = Matrix.Identity(4)
    helper.hide_render = True
    helper.hide_select = True
    return helper


def _join_compound(scene: bpy.types.Scene, piece: bpy.types.Object, helper: bpy.types.Object) -> None:
    """Link `helper` into the world's collection, its only one: the compound takes children from there, and the
    depsgraph evaluates the world's objects (placed by `place_helpers`). Its body type and mass are unused. Its
    hull gets margin 0, or the piece's own margin when the piece sets one: Bullet scales a compound's children
    with the piece but not their margins (docs/collision.md)."""
    world = scene.rigidbody_world
    if world is None or world.collection is None:
        raise ValueError(f"scene '{scene.name}' has no rigid body world to hold '{helper.name}'")
    world.collection.objects.link(helper)
    child, parent = body_of(helper), body_of(piece)
    child.collision_shape = "CONVEX_HULL"
    child.use_margin = True
    child.collision_margin = parent.collision_margin if parent.use_margin else 0.0
    # Unused while it is a child. Until an orphan is removed (its piece deleted), it stays in the world as a
    # body of its own: kinematic and alone in collection 20, it neither moves nor touches anything.
    child.kinematic = True
    child.collision_collections = [i == ORPHAN_COLLECTION for i in range(len(child.collision_collections))]


def _remove(helpers: list[bpy.types.Object]) -> None:
    for helper in helpers:
        mesh = helper.data
        bpy.data.objects.remove(helper)
        if isinstance(mesh, bpy.types.Mesh) and mesh.users == 0:
            bpy.data.meshes.remove(mesh)


@persistent
def _remove_orphaned_helpers(scene: bpy.types.Scene, _depsgraph: bpy.types.Depsgraph | None = None) -> None:
    """Helpers whose piece was deleted lose their parent: remove them, so nothing is left behind."""
    world = scene.rigidbody_world
    if world is not None and world.collection is not None:
        orphans = [obj for obj in world.collection.objects if obj.parent is None and is_collision_helper(obj)]
        if orphans:
            _remove(orphans)


def register() -> None:
    bpy.app.handlers.depsgraph_update_post.append(_remove_orphaned_helpers)


def unregister() -> None:
    if _remove_orphaned_helpers in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_remove_orphaned_helpers)
