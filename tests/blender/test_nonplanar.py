"""Non-planar quads in Blender (issue 23): a Subdivision-smoothed cube with its vertices jittered, as it is
and through a glTF and an FBX round trip (glTF writes triangles split at seams, FBX keeps the quads), cut
by `blade.slice`, `slice_object`, the Shatter operator and `shatter_object`. Every piece is closed by position,
has nothing for `validate` to fix, and the pieces' volumes (each face fanned from its first corner, the rule
the core cuts by) add up to the source's.
"""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import blade_slice  # noqa: E402
from tests.support import real_assets  # noqa: E402

pytestmark = pytest.mark.usefixtures("registered_addon")

# Through the middle, tilted, and along an axis (where a jittered quad's corners fall on both sides).
PLANES = {
    "tilted": ((0.013, -0.021, 0.037), (0.31, -0.22, 0.92)),
    "steep": ((0.05, 0.1, -0.2), (0.83, 0.41, -0.38)),
    "axis": ((0.0, 0.0, 0.51), (0.0, 0.0, 1.0)),
}
SOURCES = ("blender", "glb", "fbx")


def jittered_subdivided_cube(name: str = "jittered") -> bpy.types.Object:
    """A 2 m cube, Subdivision level 2 applied (96 quads with UVs), each vertex moved up to 0.06 m at random."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    obj = bpy.context.object
    obj.name = name
    modifier = obj.modifiers.new("Subdivision", "SUBSURF")
    modifier.levels = 2
    bpy.ops.object.modifier_apply(modifier=modifier.name)
    mesh = obj.data
    positions = np.empty(3 * len(mesh.vertices), np.float32)
    mesh.vertices.foreach_get("co", positions)
    positions += np.random.default_rng(23).uniform(-0.06, 0.06, positions.shape).astype(np.float32)
    mesh.vertices.foreach_set("co", positions)
    mesh.update()
    return obj


def source_object(source: str, tmp_path) -> bpy.types.Object:
    obj = jittered_subdivided_cube()
    if source == "blender":
        return obj
    path = tmp_path / f"jittered.{source}"
    obj.select_set(True)
    if source == "glb":
        bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", use_selection=True)
    else:
        bpy.ops.export_scene.fbx(filepath=str(path), use_selection=True)
    return real_assets.import_asset(path)


def select_only(obj) -> None:
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj


def new_objects(names_before) -> list:
    return [bpy.data.objects[name] for name in sorted(set(bpy.data.objects.keys()) - names_before)]


def assert_closed_pieces(pieces, source_volume: float) -> None:
    assert [piece.name for piece in pieces if piece.data.validate(verbose=False)] == []
    assert [real_assets.open_edges_by_position(piece) for piece in pieces] == [0] * len(pieces)
    # Blender stores float32 positions: the crossings are rounded to about 1e-7.
    assert sum(real_assets.volume(piece) for piece in pieces) == pytest.approx(source_volume, rel=1e-6)


def test_the_sources_are_non_planar_closed_quad_meshes(tmp_path):
    for source in SOURCES:
        obj = source_object(source, tmp_path)
        sizes = np.array([len(face.vertices) for face in obj.data.polygons])
        assert real_assets.open_edges_by_position(obj) == 0, source
        assert (sizes == (3 if source == "glb" else 4)).all(), source
        if source != "glb":
            positions, corner_verts, offsets, _ = real_assets.world_mesh(obj)
            quads = positions[corner_verts].reshape(-1, 4, 3)
            normal = np.cross(quads[:, 2] - quads[:, 0], quads[:, 3] - quads[:, 1])
            normal /= np.linalg.norm(normal, axis=1, keepdims=True)
            off_plane = np.abs(np.einsum("ij,ij->i", quads[:, 1] - quads[:, 0], normal))
            assert np.count_nonzero(off_plane > 1e-3) > 0.9 * len(quads), source


@pytest.mark.parametrize("plane", PLANES, ids=list(PLANES))
@pytest.mark.parametrize("source", SOURCES)
def test_blade_slice_cuts_a_jittered_subdivided_cube_into_closed_pieces(tmp_path, source, plane):
    obj = source_object(source, tmp_path)
    source_volume = real_assets.volume(obj)
    select_only(obj)
    names = set(bpy.data.objects.keys())
    co, no = PLANES[plane]
    assert bpy.ops.blade.slice(plane_co=co, plane_no=no, physics=False) == {"FINISHED"}
    pieces = new_objects(names)
    assert len(pieces) >= 2
    assert_closed_pieces(pieces, source_volume)


@pytest.mark.parametrize("source", SOURCES)
def test_slice_object_cuts_a_jittered_subdivided_cube_into_closed_pieces(tmp_path, source):
    obj = source_object(source, tmp_path)
    source_volume = real_assets.volume(obj)
    for co, no in PLANES.values():
        pieces = blade_slice.slice_object(obj, co, no, physics=False, keep_source=True)
        assert pieces is not None and len(pieces) >= 2
        assert_closed_pieces(list(pieces), source_volume)


@pytest.mark.parametrize("source", SOURCES)
def test_shatter_breaks_a_jittered_subdivided_cube_into_closed_pieces(tmp_path, source):
    obj = source_object(source, tmp_path)
    source_volume = real_assets.volume(obj)
    select_only(obj)
    names = set(bpy.data.objects.keys())
    assert bpy.ops.blade.shatter(pieces=12, seed=4, physics=False) == {"FINISHED"}
    pieces = new_objects(names)
    assert len(pieces) >= 12
    assert_closed_pieces(pieces, source_volume)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_shatter_object_breaks_a_jittered_subdivided_cube_into_closed_pieces(seed):
    obj = jittered_subdivided_cube()
    source_volume = real_assets.volume(obj)
    pieces = blade_slice.shatter_object(obj, 16, seed=seed, physics=False)
    assert len(pieces) >= 16
    assert_closed_pieces(pieces, source_volume)
