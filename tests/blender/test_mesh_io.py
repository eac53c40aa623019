"""Round trips Blender mesh -> MeshData -> new Blender mesh -> MeshData must lose nothing."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import bmesh  # noqa: E402  (only there with bpy)

from blade_slice.compat import seam_attribute_name  # noqa: E402
from blade_slice.core.mesh.mesh_data import Attribute, MeshData  # noqa: E402
from blade_slice.mesh.mesh_io import (  # noqa: E402
    ATTRIBUTE_LAYOUTS,
    CORNER_NORMAL_ATTRIBUTE,
    VERTEX_GROUP_PREFIX,
    apply_shape_keys,
    apply_vertex_groups,
    read_mesh,
    write_mesh,
)

# Blender 4.2 stores custom normals as two 16-bit angles per corner in a corner's
# normal space; re-encoding decoded normals can move them by about 1e-4.
NORMAL_TOLERANCE = 1e-3


def assert_same_mesh(expected: MeshData, actual: MeshData) -> None:
    for name in ("positions", "corner_verts", "face_offsets", "edges", "corner_edges"):
        want, got = getattr(expected, name), getattr(actual, name)
        assert got.dtype == want.dtype and got.shape == want.shape, name
        assert np.array_equal(got, want), name
    assert sorted(actual.attributes) == sorted(expected.attributes)
    assert vertex_group_names(actual) == vertex_group_names(expected)
    for name, want in expected.attributes.items():
        got = actual.attributes[name]
        assert (got.domain, got.data_type, got.is_normal) == (want.domain, want.data_type, want.is_normal), name
        assert got.data.dtype == want.data.dtype and got.data.shape == want.data.shape, name
        if want.is_normal:
            np.testing.assert_allclose(got.data, want.data, atol=NORMAL_TOLERANCE, err_msg=name)
        else:
            assert np.array_equal(got.data, want.data), name


def vertex_group_names(data: MeshData) -> list[str]:
    return [name[len(VERTEX_GROUP_PREFIX) :] for name in data.attributes if name.startswith(VERTEX_GROUP_PREFIX)]


def write_clean(data: MeshData, link_object, info=None, **caps):
    """Write `data` as a new linked object with vertex groups; Blender must find nothing to fix."""
    mesh = write_mesh(data, "Written", info, **caps)
    obj = link_object(mesh, "Written")
    apply_vertex_groups(obj, data, info)
    if info is not None:
        apply_shape_keys(obj, data, info)
    assert mesh.validate(verbose=True) is False
    return obj


def round_trip(obj, link_object):
    data, info = read_mesh(obj)
    copy = write_clean(data, link_object, info)
    again, info_again = read_mesh(copy)
    assert_same_mesh(data, again)
    assert info_again == info
    return data, info, copy


def set_attribute(mesh, name, data_type, domain, values):
    attribute = mesh.attributes.new(name, data_type, domain)
    prop = ATTRIBUTE_LAYOUTS[data_type][0]
    attribute.data.foreach_set(prop, np.ascontiguousarray(values).reshape(-1))
    mesh.update()
    return attribute


def test_uv_sphere_with_two_uv_maps_and_colour_attributes(add_primitive, link_object):
    rng = np.random.default_rng(1)
    obj = add_primitive("uv_sphere", segments=16, ring_count=8)
    mesh = obj.data
    corners, points = len(mesh.loops), len(mesh.vertices)
    second = mesh.uv_layers.new(name="Second")
    second.uv.foreach_set("vector", rng.random(corners * 2, dtype=np.float32))
    second.active_render = True
    mesh.uv_layers.active = mesh.uv_layers["UVMap"]
    set_attribute(mesh, "corner bytes", "BYTE_COLOR", "CORNER", rng.random((corners, 4), dtype=np.float32))
    set_attribute(mesh, "point floats", "FLOAT_COLOR", "POINT", rng.random((points, 4), dtype=np.float32) * 3)
    mesh.color_attributes.active_color_name = "point floats"
    mesh.color_attributes.default_color_name = "corner bytes"

    data, info, copy = round_trip(obj, link_object)

    assert (info.active_uv_map, info.render_uv_map) == ("UVMap", "Second")
    assert (info.active_color, info.default_color) == ("point floats", "corner bytes")
    kinds = {name: (a.domain, a.data_type) for name, a in data.attributes.items()}
    assert kinds["UVMap"] == kinds["Second"] == ("CORNER", "FLOAT2")
    assert kinds["corner bytes"] == ("CORNER", "BYTE_COLOR")
    assert kinds["point floats"] == ("POINT", "FLOAT_COLOR")
    assert [layer.name for layer in copy.data.uv_layers] == ["UVMap", "Second"]
    assert copy.data.uv_layers["Second"].active_render and copy.data.uv_layers.active.name == "UVMap"


def test_suzanne(add_primitive, link_object):
    obj = add_primitive("monkey")
    data, _info, _copy = round_trip(obj, link_object)
    mesh = obj.data
    assert (data.num_vertices, data.num_edges, data.num_faces, data.num_corners) == (
        len(mesh.vertices),
        len(mesh.edges),
        len(mesh.polygons),
        len(mesh.loops),
    )
    assert data.positions.dtype == np.float32
    assert data.corner_verts.dtype == data.edges.dtype == data.corner_edges.dtype == np.int32
    assert data.attributes["sharp_face"].data.dtype == np.bool_


def test_custom_normals_are_carried(add_primitive, link_object):
    obj = add_primitive("uv_sphere", segments=12, ring_count=6)
    mesh = obj.data
    rng = np.random.default_rng(2)
    normals = np.empty((len(mesh.loops), 3), np.float32)
    mesh.corner_normals.foreach_get("vector", normals.reshape(-1))
    normals += rng.normal(scale=0.2, size=normals.shape).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mesh.normals_split_custom_set(normals)
    shown = np.empty_like(normals)
    mesh.corner_normals.foreach_get("vector", shown.reshape(-1))

    data, _info, copy = round_trip(obj, link_object)

    carried = data.attributes[CORNER_NORMAL_ATTRIBUTE]
    assert (carried.domain, carried.data_type, carried.is_normal) == ("CORNER", "FLOAT_VECTOR", True)
    assert np.array_equal(carried.data, shown)
    assert copy.data.has_custom_normals
    assert "custom_normal" not in data.attributes


def test_mesh_without_custom_normals_gets_none(add_primitive, link_object):
    data, _info, copy = round_trip(add_primitive("cube"), link_object)
    assert CORNER_NORMAL_ATTRIBUTE not in data.attributes
    assert not copy.data.has_custom_normals


def test_vertex_groups_seams_creases_sharp_edges_and_materials(add_primitive, link_object):
    rng = np.random.default_rng(3)
    obj = add_primitive("grid", x_subdivisions=6, y_subdivisions=5)
    mesh = obj.data
    points, edges, faces = len(mesh.vertices), len(mesh.edges), len(mesh.polygons)
    weights = {"Arm": rng.random(points).astype(np.float32), "Leg": rng.random(points).astype(np.float32)}
    for name, values in weights.items():
        group = obj.vertex_groups.new(name=name)
        for index in np.flatnonzero(values > 0.4).tolist():
            group.add([index], float(values[index]), "REPLACE")
        values[values <= 0.4] = 0
    obj.vertex_groups.active_index = 0
    mesh.edges.foreach_set("use_seam", rng.random(edges) < 0.3)
    mesh.edges.foreach_set("use_edge_sharp", rng.random(edges) < 0.3)
    set_attribute(mesh, "crease_edge", "FLOAT", "EDGE", rng.random(edges, dtype=np.float32))
    set_attribute(mesh, "crease_vert", "FLOAT", "POINT", rng.random(points, dtype=np.float32))
    materials = (bpy.data.materials.new("Red"), bpy.data.materials.new("Blue"))
    for material in materials:
        mesh.materials.append(material)
    mesh.polygons.foreach_set("material_index", rng.integers(0, 2, faces).astype(np.int32))
    mesh.update()

    data, info, copy = round_trip(obj, link_object)

    for name, values in weights.items():
        assert np.array_equal(data.attributes[VERTEX_GROUP_PREFIX + name].data, values)
    assert vertex_group_names(data) == ["Arm", "Leg"]
    assert [group.name for group in copy.vertex_groups] == ["Arm", "Leg"]
    assert info.active_vertex_group == "Arm" and copy.vertex_groups.active.name == "Arm"
    assert info.materials == materials and tuple(copy.data.materials) == materials
    for prop in ("use_seam", "use_edge_sharp"):
        source, written = np.empty(edges, bool), np.empty(edges, bool)
        mesh.edges.foreach_get(prop, source)
        copy.data.edges.foreach_get(prop, written)
        assert source.any() and np.array_equal(source, written), prop
    assert {"crease_edge", "crease_vert", "sharp_edge", "material_index"} <= set(data.attributes)


@pytest.mark.parametrize("domain", ["POINT", "EDGE", "FACE", "CORNER"])
def test_every_numeric_attribute_type_on_every_domain(add_primitive, link_object, domain):
    rng = np.random.default_rng(4)
    obj = add_primitive("cube")
    mesh = obj.data
    for data_type, (_prop, shape, dtype) in ATTRIBUTE_LAYOUTS.items():
        size = {"POINT": mesh.vertices, "EDGE": mesh.edges, "FACE": mesh.polygons, "CORNER": mesh.loops}[domain]
        size = len(size)
        if np.dtype(dtype).kind == "f":
            values = rng.random((size, *shape), dtype=np.float32)
        elif np.dtype(dtype).kind == "b":
            values = rng.random((size, *shape)) < 0.5
        else:
            values = rng.integers(-100, 100, (size, *shape)).astype(dtype)
        set_attribute(mesh, f"my {data_type}", data_type, domain, values)

    data, _info, _copy = round_trip(obj, link_object)

    for data_type, (_prop, shape, dtype) in ATTRIBUTE_LAYOUTS.items():
        attribute = data.attributes[f"my {data_type}"]
        assert (attribute.domain, attribute.data_type, attribute.data.dtype) == (domain, data_type, dtype)
        assert attribute.data.shape[1:] == shape


def test_editor_state_is_not_carried(add_primitive, link_object):
    obj = add_primitive("cube")
    mesh = obj.data
    mesh.vertices[0].hide = True
    mesh.polygons[0].select = False
    mesh.edges.foreach_set("use_seam", np.ones(len(mesh.edges), bool))
    mesh.update()
    assert {".hide_vert", ".select_vert", ".select_poly"} <= set(mesh.attributes.keys())
    data, _info = read_mesh(obj)
    seams = seam_attribute_name()
    assert seams in data.attributes and data.attributes[seams].data.all()
    assert [name for name in data.attributes if name.startswith(".")] == ([seams] if seams.startswith(".") else [])


def test_evaluated_and_base_mesh_with_modifier_and_shape_key(add_primitive, link_object):
    obj = add_primitive("cube")
    group = obj.vertex_groups.new(name="Corner")
    group.add([0], 1.0, "REPLACE")
    obj.shape_key_add(name="Basis")
    lifted = obj.shape_key_add(name="Lift")
    lifted.data[0].co.z += 2
    lifted.value = 1.0
    obj.modifiers.new("Subdivide", "SUBSURF").levels = 1

    base, base_info = read_mesh(obj, evaluated=False)
    shown, shown_info = read_mesh(obj)

    assert (base.num_vertices, base.num_faces) == (8, 6)
    base_positions = np.array([v.co for v in obj.data.vertices], np.float32)
    assert np.array_equal(base.positions, base_positions)  # without the shape key
    base_weights = base.attributes[VERTEX_GROUP_PREFIX + "Corner"].data
    assert np.array_equal(base_weights, np.eye(8, dtype=np.float32)[0])
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph).to_mesh()
    shown_positions = np.array([v.co for v in evaluated.vertices], np.float32)
    shown_weights = np.array([sum(g.weight for g in v.groups) for v in evaluated.vertices], np.float32)
    obj.evaluated_get(depsgraph).to_mesh_clear()
    assert (shown.num_vertices, shown.num_faces) == (26, 24)
    assert np.array_equal(shown.positions, shown_positions)
    assert np.count_nonzero(shown_weights) > 1  # subdivision spread the weight
    assert np.allclose(shown.attributes[VERTEX_GROUP_PREFIX + "Corner"].data, shown_weights)
    for data, info in ((base, base_info), (shown, shown_info)):
        written = write_clean(data, link_object, info)
        again, _ = read_mesh(written, evaluated=info.evaluated)
        assert_same_mesh(data, again)


@pytest.mark.parametrize("mode", ["OBJECT", "EDIT"])
def test_reading_leaves_nothing_behind(add_primitive, mode):
    obj = add_primitive("cube")
    obj.vertex_groups.new(name="Group").add([1, 2], 0.5, "REPLACE")
    obj.shape_key_add(name="Basis")
    obj.modifiers.new("Subdivide", "SUBSURF")
    bpy.ops.object.mode_set(mode=mode)
    kinds = ("objects", "meshes", "node_groups", "shape_keys")
    before = {kind: set(getattr(bpy.data, kind)) for kind in kinds}
    read_mesh(obj)
    read_mesh(obj, evaluated=False)
    assert {kind: set(getattr(bpy.data, kind)) for kind in kinds} == before
    assert list(bpy.context.view_layer.objects) == [obj]
    assert [m.name for m in obj.modifiers] == ["Subdivide"]
    assert obj.mode == mode


def add_curve():
    bpy.ops.curve.primitive_bezier_circle_add()
    obj = bpy.context.object
    obj.data.extrude = 0.2
    return obj


def add_text():
    bpy.ops.object.text_add()
    obj = bpy.context.object
    obj.data.body = "Cut"
    return obj


def add_metaball():
    bpy.ops.object.metaball_add(type="BALL")
    return bpy.context.object


@pytest.mark.parametrize("make", [add_curve, add_text, add_metaball], ids=["curve", "text", "metaball"])
def test_curve_text_and_metaball_give_their_evaluated_mesh(scene, link_object, make):
    obj = make()
    data, info = read_mesh(obj)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    shown = obj.evaluated_get(depsgraph).to_mesh()
    counts = (len(shown.vertices), len(shown.edges), len(shown.polygons))
    obj.evaluated_get(depsgraph).to_mesh_clear()
    assert data.num_faces > 0
    assert (data.num_vertices, data.num_edges, data.num_faces) == counts
    written = write_clean(data, link_object, info)
    again, _ = read_mesh(written)
    assert_same_mesh(data, again)
    with pytest.raises(ValueError, match="base mesh"):
        read_mesh(obj, evaluated=False)


def test_object_without_mesh_is_refused(link_object):
    with pytest.raises(ValueError, match="no mesh"):
        read_mesh(link_object(None, "Empty"))


@pytest.mark.parametrize("evaluated", [True, False])
def test_edit_mode_changes_are_seen(add_primitive, evaluated):
    obj = add_primitive("cube")
    obj.vertex_groups.new(name="Group").add([0, 1, 2, 3, 4, 5, 6, 7], 0.25, "REPLACE")
    bpy.ops.object.mode_set(mode="EDIT")
    edit = bmesh.from_edit_mesh(obj.data)
    edit.verts.ensure_lookup_table()
    edit.verts[0].co.x = 7.0
    edit.faces.ensure_lookup_table()
    bmesh.ops.delete(edit, geom=[edit.faces[0]], context="FACES_ONLY")
    bmesh.update_edit_mesh(obj.data)

    data, _ = read_mesh(obj, evaluated=evaluated)

    assert obj.mode == "EDIT"
    assert data.num_faces == 5
    assert data.positions[:, 0].max() == 7.0
    assert np.array_equal(data.attributes[VERTEX_GROUP_PREFIX + "Group"].data, np.full(8, 0.25, np.float32))


def geometric_normal(polygon: np.ndarray) -> np.ndarray:
    """Newell's normal of a planar polygon. (`Mesh.polygon_normals` will not do: in 5.0
    it follows the custom normals.)"""
    normal = np.cross(polygon, np.roll(polygon, -1, axis=0)).sum(axis=0)
    return normal / np.linalg.norm(normal)


@pytest.mark.parametrize("custom_normals", [False, True], ids=["plain", "custom normals"])
def test_caps_are_flat_sharp_and_seamed(add_primitive, link_object, custom_normals):
    obj = add_primitive("uv_sphere", segments=10, ring_count=5)
    mesh = obj.data
    mesh.polygons.foreach_set("use_smooth", np.ones(len(mesh.polygons), bool))
    if custom_normals:
        mesh.normals_split_custom_set_from_vertices(np.tile([0.0, 0.0, 1.0], (len(mesh.vertices), 1)))
    mesh.update()
    data, info = read_mesh(obj)
    cap_faces, cap_edges = np.array([0, 3, 7]), np.array([1, 2, 11])

    written = write_clean(data, link_object, info, cap_faces=cap_faces, cap_edges=cap_edges).data

    smooth = np.empty(data.num_faces, bool)
    written.polygons.foreach_get("use_smooth", smooth)
    assert np.flatnonzero(~smooth).tolist() == cap_faces.tolist()
    for prop in ("use_edge_sharp", "use_seam"):
        flags = np.empty(data.num_edges, bool)
        written.edges.foreach_get(prop, flags)
        assert np.flatnonzero(flags).tolist() == cap_edges.tolist(), prop
    assert written.has_custom_normals == custom_normals
    corner_normals = np.empty((data.num_corners, 3), np.float32)
    written.corner_normals.foreach_get("vector", corner_normals.reshape(-1))
    for face in cap_faces:
        start, stop = data.face_offsets[face], data.face_offsets[face + 1]
        normal = geometric_normal(data.positions[data.corner_verts[start:stop]])
        np.testing.assert_allclose(
            corner_normals[start:stop], np.tile(normal, (stop - start, 1)), atol=NORMAL_TOLERANCE
        )
    if custom_normals:  # the other faces keep theirs
        other = np.setdiff1d(
            np.arange(data.num_corners),
            np.concatenate([np.arange(data.face_offsets[f], data.face_offsets[f + 1]) for f in cap_faces]),
        )
        np.testing.assert_allclose(corner_normals[other], np.tile([0, 0, 1], (len(other), 1)), atol=NORMAL_TOLERANCE)


def test_core_built_mesh_with_float64_positions_and_loose_edges(scene, link_object, object_from_mesh_data):
    data = MeshData.from_pydata(
        [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0.5, 0.5, 1), (3, 3, 3)],
        [(0, 1, 2, 3), (0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)],
        edges=[(4, 5)],
    )
    assert data.positions.dtype == np.float64
    data.add_attribute("weight", "POINT", np.linspace(0, 1, 6))
    written = write_clean(data, link_object)
    again, _ = read_mesh(written)
    assert np.array_equal(again.positions, data.positions.astype(np.float32))
    assert np.array_equal(again.edges, data.edges) and np.array_equal(again.corner_edges, data.corner_edges)
    assert np.array_equal(again.attributes["weight"].data, data.attributes["weight"].data.astype(np.float32))
    reference, _ = read_mesh(object_from_mesh_data(data, "Reference"))
    assert reference.num_edges == again.num_edges == 9


def test_bad_input_raises_and_leaves_no_mesh(add_primitive):
    data, _ = read_mesh(add_primitive("cube"))
    meshes = set(bpy.data.meshes)
    with pytest.raises(ValueError, match="cap face index 6"):
        write_mesh(data, "Bad", cap_faces=[6])
    with pytest.raises(ValueError, match="cap edge index -1"):
        write_mesh(data, "Bad", cap_edges=[-1])
    broken = MeshData(data.positions, data.corner_verts, data.face_offsets, data.edges, data.corner_edges)
    broken.attributes["wrong shape"] = Attribute("CORNER", np.zeros((data.num_corners, 3), np.float32), "FLOAT2")
    with pytest.raises(ValueError, match="wrong shape"):
        write_mesh(broken, "Bad")
    del broken.attributes["wrong shape"]
    broken.add_attribute(".select_vert", "POINT", np.zeros(data.num_vertices, bool))
    with pytest.raises(ValueError, match="taken"):
        write_mesh(broken, "Bad")
    assert set(bpy.data.meshes) == meshes


def test_vertex_groups_need_the_matching_mesh(add_primitive, link_object):
    cube = add_primitive("cube")
    cube.vertex_groups.new(name="Group").add([0], 1.0, "REPLACE")
    data, _ = read_mesh(cube)
    other = link_object(write_mesh(read_mesh(add_primitive("monkey"))[0], "Other"), "Other")
    with pytest.raises(ValueError, match="vertices"):
        apply_vertex_groups(other, data)
