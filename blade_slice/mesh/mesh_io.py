"""Lossless, loop-free conversion between Blender meshes and core `MeshData`.

`read_mesh` fills a `MeshData` from an object with `foreach_get` only;
`write_mesh` builds a new mesh datablock from one with `foreach_set` only
(explicit edges, so no `calc_edges`); `apply_vertex_groups` recreates vertex
groups on the object that uses the written mesh.

What is carried: positions, faces, edges (`.edge_verts`, `.corner_edge`),
every attribute of a numeric type on every domain under its own name, type and
domain (UV maps, colour attributes, `sharp_face`, `sharp_edge`, seams,
`crease_edge`, `crease_vert`, `bevel_weight_*`, `material_index`, ...), vertex
groups (`VERTEX_GROUP_PREFIX`), custom normals (`CORNER_NORMAL_ATTRIBUTE`),
shape keys (`SHAPE_KEY_PREFIX`, when the mesh read has the base mesh's vertices),
and in `MeshInfo` the active / render UV map, the active / default colour
attribute, the active vertex group, the mesh's material slots, the shape keys'
settings and whether the modifier stack was applied. Geometry Nodes instances
are realized before an evaluated read. `apply_vertex_groups` and
`apply_shape_keys` restore what needs the object. See docs/scene-data.md.

What is not carried, on purpose: editor state stored as internal (".") attributes
- selection (`.select_*`), hiding (`.hide_*`), UV selection and pins
(`.uv_select_*`, `.vs.*`, `.es.*`, `.pn.*`), sculpt face sets and masks - and
`custom_normal`, Blender's encoded storage of custom normals (the normals
themselves travel as corner vectors). STRING attributes are skipped: they have
no numeric layout for `foreach_get`. A vertex assigned to a group with weight 0
comes back as not assigned. Freestyle edge/face marks are not attributes in 4.2
and are not carried.

Facts measured about Blender that shaped this module are in docs/mesh-io.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, cast

import bpy
import numpy as np
from numpy.typing import ArrayLike

from .. import compat
from ..core.mesh.mesh_data import MeshData
from ..core.mesh.ragged import corners_of_faces
from .face_offsets import read_face_offsets, write_face_offsets

# MeshData attribute names this module gives a meaning; neither can clash with
# a Blender attribute because ':' never appears in the names Blender makes.
VERTEX_GROUP_PREFIX = "blade_slice:vertex_group:"
"""POINT FLOAT attribute `VERTEX_GROUP_PREFIX + group name`: that group's weights."""
CORNER_NORMAL_ATTRIBUTE = "blade_slice:corner_normal"
"""CORNER FLOAT_VECTOR attribute (is_normal=True): custom split normals, only present when the source had them."""
SHAPE_KEY_PREFIX = "blade_slice:shape_key:"
"""POINT FLOAT_VECTOR attribute `SHAPE_KEY_PREFIX + key name`: that key's coordinates minus the positions read.
Offsets, not coordinates, so that moving a fragment's origin (its positions) moves every key with it."""

# data_type -> (foreach property, per-element shape, dtype of Blender's own storage),
# for the types this Blender has (4.2 has no INT16_2D).
ATTRIBUTE_LAYOUTS: dict[str, tuple[str, tuple[int, ...], type]] = {
    data_type: layout
    for data_type, layout in {
        "FLOAT": ("value", (), np.float32),
        "INT": ("value", (), np.int32),
        "INT8": ("value", (), np.int8),
        "BOOLEAN": ("value", (), np.bool_),
        "FLOAT2": ("vector", (2,), np.float32),
        "FLOAT_VECTOR": ("vector", (3,), np.float32),
        "FLOAT_COLOR": ("color", (4,), np.float32),
        "BYTE_COLOR": ("color", (4,), np.float32),
        "QUATERNION": ("value", (4,), np.float32),
        "FLOAT4X4": ("value", (16,), np.float32),
        "INT16_2D": ("value", (2,), np.int16),
        "INT32_2D": ("value", (2,), np.int32),
    }.items()
    if data_type in cast(bpy.types.EnumProperty, bpy.types.Attribute.bl_rna.properties["data_type"]).enum_items
}
# The attributes that make up the topology (MeshData holds them as its own arrays) and their types, which never
# change: reading and writing them need not ask each its type (an RNA enum read costs some microseconds).
_TOPOLOGY_TYPES = {"position": "FLOAT_VECTOR", ".edge_verts": "INT32_2D", ".corner_vert": "INT", ".corner_edge": "INT"}

# Attributes that become vertex groups and shape keys, which need the object: not mesh attributes.
_OBJECT_LEVEL_PREFIXES = (VERTEX_GROUP_PREFIX, SHAPE_KEY_PREFIX)
# Internal attributes that are user data, not editor state.
_CARRIED_INTERNAL_ATTRIBUTES = frozenset({compat.INTERNAL_SEAM_ATTRIBUTE})
_MESH_DOMAINS = frozenset({"POINT", "EDGE", "FACE", "CORNER"})
# Object types whose evaluated geometry converts to a mesh: the types that can be read and cut.
MESH_LIKE_TYPES = frozenset({"MESH", "CURVE", "SURFACE", "FONT", "META"})

_WEIGHT_READER_NAME = "blade_slice vertex group reader"
_TEMP_WEIGHT_ATTRIBUTE = "blade_slice:weights"
_REALIZER_NAME = "blade_slice instance realizer"


@dataclass(frozen=True)
class ShapeKeyInfo:
    """One shape key's settings; its coordinates travel as a `SHAPE_KEY_PREFIX` attribute."""

    name: str
    relative_key: str
    value: float
    slider_min: float
    slider_max: float
    vertex_group: str
    mute: bool
    interpolation: str


@dataclass(frozen=True)
class MeshInfo:
    """What a mesh has besides arrays, for `write_mesh` / `apply_vertex_groups` / `apply_shape_keys` to restore."""

    active_uv_map: str | None = None
    render_uv_map: str | None = None
    active_color: str | None = None
    default_color: str | None = None
    active_vertex_group: str | None = None
    materials: tuple[bpy.types.Material | None, ...] = ()  # per mesh material slot
    evaluated: bool = True  # the geometry read includes the modifier stack
    shape_keys: tuple[ShapeKeyInfo, ...] = ()  # the reference key first
    shape_keys_relative: bool = True
    shape_key_eval_time: float = 0.0


# -- reading -------------------------------------------------------------------


def read_mesh(
    obj: bpy.types.Object,
    depsgraph: bpy.types.Depsgraph | None = None,
    evaluated: bool = True,
) -> tuple[MeshData, MeshInfo]:
    """Read `obj` as it is shown (modifiers, shape keys, edit-mode changes) or, with
    `evaluated=False`, its base mesh. Curves, surfaces, text and metaballs give their
    evaluated mesh; they have no base mesh. A mesh shown as it is (`shows_base_mesh`) is read
    from the base mesh, without the evaluated copy `to_mesh` makes."""
    if obj.type not in MESH_LIKE_TYPES:
        raise ValueError(f"object {obj.name!r} is {type_phrase(obj)}, which has no mesh to read")
    if not evaluated and obj.type != "MESH":
        raise ValueError(f"object {obj.name!r} is {type_phrase(obj)}: only mesh objects have a base mesh")
    if obj.mode == "EDIT":
        obj.update_from_editmode()
    group_names = [group.name for group in obj.vertex_groups] if obj.type == "MESH" else []
    evaluate = evaluated and not shows_base_mesh(obj)
    if depsgraph is None:
        depsgraph = bpy.context.evaluated_depsgraph_get()
    with (
        _instances_realized(obj, depsgraph, evaluate),
        _source_mesh(obj, depsgraph, evaluate, as_datablock=bool(group_names)) as mesh,
    ):
        data = _read_mesh_data(mesh)
        info = _read_mesh_info(mesh, evaluated)
        if group_names:
            weights = _read_vertex_group_weights(mesh, group_names, depsgraph)
            for name, values in zip(group_names, weights):
                data.add_attribute(VERTEX_GROUP_PREFIX + name, "POINT", values, "FLOAT")
            active = obj.vertex_groups.active
            info = dataclasses.replace(info, active_vertex_group=active.name if active else None)
    if _carries_shape_keys(obj, evaluated):
        info = _read_shape_keys(_shape_keys(obj), data, info)
    return data, info


# Parent types that deform the child's mesh without a modifier (Blender's virtual modifiers).
_DEFORMING_PARENTS = frozenset({"ARMATURE", "LATTICE", "CURVE"})


def shows_base_mesh(obj: bpy.types.Object) -> bool:
    """Whether the mesh shown is the base mesh itself: a mesh object outside edit mode with no modifier shown,
    no shape keys and no parent that deforms it."""
    if obj.type != "MESH" or obj.mode == "EDIT" or mesh_of(obj).shape_keys is not None:
        return False
    if obj.parent is not None and obj.parent_type in _DEFORMING_PARENTS:
        return False
    return not any(modifier.show_viewport for modifier in obj.modifiers)


def type_phrase(obj: bpy.types.Object) -> str:
    """The object's type with its article, for messages: "an empty", "an armature", "a grease pencil"."""
    kind = obj.type.lower().replace("_", " ")
    return f"{'an' if kind[0] in 'aeiou' else 'a'} {kind}"


def _carries_shape_keys(obj: bpy.types.Object, evaluated: bool) -> bool:
    """Shape keys travel when the mesh read has the base mesh's vertices: the base mesh itself, or an
    evaluated mesh without modifiers (then it shows the keys' mix, and the fragments show that mix too).
    Modifiers applied by the cut bake the keys into the positions."""
    keys = mesh_of(obj).shape_keys if obj.type == "MESH" else None
    return keys is not None and (not evaluated or not any(modifier.show_viewport for modifier in obj.modifiers))


def mesh_of(obj: bpy.types.Object) -> bpy.types.Mesh:
    """The mesh of a mesh object (`Object.data` is typed as any kind of data)."""
    assert obj.type == "MESH", obj.type
    return cast(bpy.types.Mesh, obj.data)


def _shape_keys(obj: bpy.types.Object) -> bpy.types.Key:
    """The shape keys of a mesh object that has them."""
    keys = mesh_of(obj).shape_keys
    assert keys is not None, obj.name
    return keys


def _new_socket_pair(tree: bpy.types.NodeTree) -> None:
    """A geometry input and output on a new node group."""
    interface = tree.interface
    assert interface is not None
    interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")


def _read_shape_keys(keys: bpy.types.Key, data: MeshData, info: MeshInfo) -> MeshInfo:
    positions = data.positions.astype(np.float32)
    for block in keys.key_blocks:
        coordinates = np.empty((len(block.data), 3), np.float32)
        block.data.foreach_get("co", coordinates.reshape(-1))
        data.add_attribute(SHAPE_KEY_PREFIX + block.name, "POINT", coordinates - positions, "FLOAT_VECTOR")
    shape_keys = tuple(
        ShapeKeyInfo(
            block.name,
            block.relative_key.name,
            block.value,
            block.slider_min,
            block.slider_max,
            block.vertex_group,
            block.mute,
            block.interpolation,
        )
        for block in keys.key_blocks
    )
    return dataclasses.replace(
        info, shape_keys=shape_keys, shape_keys_relative=keys.use_relative, shape_key_eval_time=keys.eval_time
    )


def read_shown_faces(
    obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, corner vertices and face offsets of `obj` as shown, Geometry Nodes instances included:
    what a hit test needs, without attributes."""
    with _instances_realized(obj, depsgraph, evaluated=True):
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        try:
            return read_topology(mesh, "position"), read_topology(mesh, ".corner_vert"), read_face_offsets(mesh)
        finally:
            evaluated.to_mesh_clear()


@contextlib.contextmanager
def _instances_realized(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph, evaluated: bool) -> Iterator[None]:
    """While open, an evaluated object with Geometry Nodes ends its stack with Realize Instances, so that
    instances it makes (Instance on Points) are part of its mesh. Removed again on the way out."""
    if not evaluated or not any(modifier.type == "NODES" and modifier.show_viewport for modifier in obj.modifiers):
        yield
        return
    # 4.2's API types offer no tree type ("DUMMY" only).
    tree = bpy.data.node_groups.new(_REALIZER_NAME, "GeometryNodeTree")  # type: ignore[arg-type, unused-ignore]
    modifier = None
    try:
        _new_socket_pair(tree)
        realize = tree.nodes.new("GeometryNodeRealizeInstances")
        tree.links.new(tree.nodes.new("NodeGroupInput").outputs[0], realize.inputs["Geometry"])
        tree.links.new(realize.outputs["Geometry"], tree.nodes.new("NodeGroupOutput").inputs[0])
        modifier = cast(bpy.types.NodesModifier, obj.modifiers.new(_REALIZER_NAME, "NODES"))
        modifier.node_group = tree
        depsgraph.update()
        yield
    finally:
        if modifier is not None:
            obj.modifiers.remove(modifier)
        bpy.data.node_groups.remove(tree)
        depsgraph.update()


@contextlib.contextmanager
def _source_mesh(
    obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph, evaluated: bool, as_datablock: bool
) -> Iterator[bpy.types.Mesh]:
    """The mesh to read; with `as_datablock`, one in `bpy.data` (an object can use it)."""
    if not evaluated and obj.mode != "EDIT":
        yield mesh_of(obj)
        return
    if evaluated and not as_datablock:
        obj_eval = obj.evaluated_get(depsgraph)
        try:
            yield obj_eval.to_mesh(preserve_all_data_layers=True, depsgraph=depsgraph)
        finally:
            obj_eval.to_mesh_clear()
        return
    # A copy; in edit mode the base mesh itself cannot be read: its `attributes`
    # show the edit-mesh layers, without "position" and the topology.
    if evaluated:
        copy = bpy.data.meshes.new_from_object(
            obj.evaluated_get(depsgraph), preserve_all_data_layers=True, depsgraph=depsgraph
        )
    else:
        copy = bpy.data.meshes.new_from_object(obj)  # the original object: no modifiers, no shape keys
    try:
        yield copy
    finally:
        bpy.data.meshes.remove(copy)


def read_attribute(attribute: bpy.types.Attribute, data_type: str | None = None) -> np.ndarray:
    """One attribute's values as an array of Blender's own dtype, one row per element (`data_type`: the
    attribute's, when the caller knows it)."""
    prop, shape, dtype = ATTRIBUTE_LAYOUTS[data_type or attribute.data_type]
    elements = _elements(attribute)
    values: np.ndarray = np.empty((len(elements), *shape), dtype)
    elements.foreach_get(prop, values.reshape(-1))
    return values


def _elements(attribute: bpy.types.Attribute) -> Any:
    """An attribute's `data`; the API's types give it to each typed attribute class, not to `Attribute`."""
    return cast(Any, attribute).data


def read_fragment_geometry(obj: bpy.types.Object) -> MeshData:
    """The positions and topology of a fragment's own mesh, without attributes: what its collision shape is
    built from. This add-on wrote that mesh from a core result, so it is valid by construction and not checked
    again (a full `read_mesh` with its checks cost 70 ms of a 130k-triangle cut with physics)."""
    return read_geometry(mesh_of(obj), trusted=True)


def read_geometry(mesh: bpy.types.Mesh, trusted: bool = False) -> MeshData:
    """The mesh's positions, faces and edges as a `MeshData` without attributes; checked (ValueError naming what
    is wrong) unless `trusted`."""
    return MeshData(
        positions=read_topology(mesh, "position"),
        corner_verts=read_topology(mesh, ".corner_vert"),
        face_offsets=read_face_offsets(mesh),
        edges=read_topology(mesh, ".edge_verts"),
        corner_edges=read_topology(mesh, ".corner_edge"),
        trusted=trusted,
    )


def _read_mesh_data(mesh: bpy.types.Mesh) -> MeshData:
    attributes = mesh.attributes
    data = read_geometry(mesh)
    for attribute in attributes:
        name = attribute.name  # each an RNA read: the domain and type only of those that may be carried
        if _is_carried_name(name):
            domain, data_type = attribute.domain, attribute.data_type
            if domain in _MESH_DOMAINS and data_type in ATTRIBUTE_LAYOUTS:
                data.add_attribute(name, domain, read_attribute(attribute, data_type), data_type)
    if mesh.has_custom_normals:
        normals = np.empty((len(mesh.loops), 3), np.float32)
        mesh.corner_normals.foreach_get("vector", normals.reshape(-1))
        data.add_attribute(CORNER_NORMAL_ATTRIBUTE, "CORNER", normals, "FLOAT_VECTOR", is_normal=True)
    return data


def _is_carried_name(name: str) -> bool:
    """Whether an attribute of this name is carried, if of a mesh domain and a type `ATTRIBUTE_LAYOUTS` has."""
    if name in _TOPOLOGY_TYPES or name == compat.CUSTOM_NORMAL_ATTRIBUTE:  # carried as CORNER_NORMAL_ATTRIBUTE
        return False
    return not name.startswith(".") or name in _CARRIED_INTERNAL_ATTRIBUTES


def _read_mesh_info(mesh: bpy.types.Mesh, evaluated: bool) -> MeshInfo:
    uv_layers = mesh.uv_layers
    render_uv = next((layer.name for layer in uv_layers if layer.active_render), None)
    colors = mesh.color_attributes
    return MeshInfo(
        active_uv_map=uv_layers.active.name if uv_layers.active else None,
        render_uv_map=render_uv,
        active_color=colors.active_color_name or None,
        default_color=colors.default_color_name or None,
        # Evaluated meshes hold evaluated copies; the originals are what a new mesh can use.
        materials=tuple(m.original if m is not None else None for m in mesh.materials),
        evaluated=evaluated,
    )


def _read_vertex_group_weights(
    source: bpy.types.Mesh, names: Sequence[str], depsgraph: bpy.types.Depsgraph
) -> list[np.ndarray]:
    """Each group's weight per vertex of `source` (0 where unassigned), through a throwaway
    object whose only modifier is a node tree storing every group as a float attribute.
    Vertex group names live on the mesh, so that object sees the groups."""
    stored_names = [f"{_TEMP_WEIGHT_ATTRIBUTE}{i}" for i in range(len(names))]
    tree = _weights_to_attributes_tree(names, stored_names)
    reader = bpy.data.objects.new(_WEIGHT_READER_NAME, source)
    try:
        cast(bpy.types.NodesModifier, reader.modifiers.new(_WEIGHT_READER_NAME, "NODES")).node_group = tree
        scene = depsgraph.scene
        assert scene is not None  # a depsgraph always evaluates a scene
        scene.collection.objects.link(reader)
        depsgraph.update()
        reader_eval = reader.evaluated_get(depsgraph)
        mesh = reader_eval.to_mesh()
        try:
            return [read_attribute(mesh.attributes[name]) for name in stored_names]
        finally:
            reader_eval.to_mesh_clear()
    finally:
        bpy.data.objects.remove(reader)
        bpy.data.node_groups.remove(tree)
        depsgraph.update()  # else the view layer lists the removed object as None


def _weights_to_attributes_tree(group_names: Sequence[str], stored_names: Sequence[str]) -> bpy.types.NodeTree:
    # 4.2's API types offer no tree type ("DUMMY" only).
    tree = bpy.data.node_groups.new(_WEIGHT_READER_NAME, "GeometryNodeTree")  # type: ignore[arg-type, unused-ignore]
    _new_socket_pair(tree)
    geometry = tree.nodes.new("NodeGroupInput").outputs[0]
    for group_name, stored_name in zip(group_names, stored_names):
        # Any: the API's types know neither these nodes' settings nor their sockets' values.
        weight: Any = tree.nodes.new("GeometryNodeInputNamedAttribute")
        weight.data_type = "FLOAT"
        weight.inputs["Name"].default_value = group_name
        store: Any = tree.nodes.new("GeometryNodeStoreNamedAttribute")
        store.data_type = "FLOAT"
        store.domain = "POINT"
        store.inputs["Name"].default_value = stored_name
        tree.links.new(geometry, store.inputs["Geometry"])
        tree.links.new(weight.outputs["Attribute"], store.inputs["Value"])
        geometry = store.outputs["Geometry"]
    tree.links.new(geometry, tree.nodes.new("NodeGroupOutput").inputs[0])
    return tree


# -- writing -------------------------------------------------------------------


def write_mesh(
    data: MeshData,
    name: str,
    info: MeshInfo | None = None,
    cap_faces: np.ndarray | None = None,
    cap_edges: np.ndarray | None = None,
    *,
    checked: bool = False,
) -> bpy.types.Mesh:
    """A new mesh datablock holding `data`. Vertex groups need an object: see
    `apply_vertex_groups`. `cap_faces` are shaded flat (and, with custom normals,
    get their face normal); `cap_edges` are marked sharp and as UV seams.
    `checked`: `data` and the caps are a core cut's result, of a mesh `read_mesh` gave: valid, and with attributes
    it can write; they are not checked again."""
    cap_faces = _checked_indices(cap_faces, data.num_faces, "cap face", checked)
    cap_edges = _checked_indices(cap_edges, data.num_edges, "cap edge", checked)
    if not checked:
        data.validate()
        _check_attributes(data)
    marks = _marks(data, cap_faces, cap_edges)
    mesh = bpy.data.meshes.new(name)
    try:
        _write_topology(mesh, data)
        for attr_name, attr in data.attributes.items():
            if attr_name != CORNER_NORMAL_ATTRIBUTE and not attr_name.startswith(_OBJECT_LEVEL_PREFIXES):
                values = attr.data
                if attr_name in marks:
                    values = values.copy()
                    values[marks.pop(attr_name)[1]] = True
                _new_attribute(mesh, attr_name, attr.domain, attr.data_type, values)
        for mark_name, (domain, indices) in marks.items():
            flags = np.zeros(data.domain_size(domain), np.bool_)
            flags[indices] = True
            _new_attribute(mesh, mark_name, domain, "BOOLEAN", flags)
        mesh.update()
        if CORNER_NORMAL_ATTRIBUTE in data.attributes:
            _set_custom_normals(mesh, data, cap_faces)
        if info is not None:
            _apply_mesh_info(mesh, info)
    except BaseException:
        bpy.data.meshes.remove(mesh)
        raise
    return mesh


def write_attribute(attribute: bpy.types.Attribute, values: np.ndarray, data_type: str | None = None) -> None:
    """Set all of an attribute's values; converts to Blender's own dtype only when needed (`data_type`: the
    attribute's, when the caller knows it)."""
    prop, _shape, dtype = ATTRIBUTE_LAYOUTS[data_type or attribute.data_type]
    _elements(attribute).foreach_set(prop, np.ascontiguousarray(values, dtype).reshape(-1))


def _write_topology(mesh: bpy.types.Mesh, data: MeshData) -> None:
    mesh.vertices.add(data.num_vertices)
    mesh.edges.add(data.num_edges)
    mesh.loops.add(data.num_corners)
    mesh.polygons.add(data.num_faces)
    attributes = mesh.attributes
    for name, values in (
        ("position", data.positions),
        (".edge_verts", data.edges),
        (".corner_vert", data.corner_verts),
        (".corner_edge", data.corner_edges),
    ):
        if len(values):  # an empty domain has no attribute to write (a mesh of loose edges has no corners)
            write_attribute(attributes[name], values, _TOPOLOGY_TYPES[name])
    write_face_offsets(mesh, data.face_offsets)


def _check_attributes(data: MeshData) -> None:
    for attr_name, attr in data.attributes.items():
        if attr_name in _TOPOLOGY_TYPES:
            raise ValueError(f"attribute name {attr_name!r} is reserved for the mesh topology")
        if attr.data_type not in ATTRIBUTE_LAYOUTS:
            raise ValueError(
                f"attribute {attr_name!r} has type {attr.data_type!r}, which cannot be written; "
                f"writable types: {sorted(ATTRIBUTE_LAYOUTS)}"
            )
        shape = ATTRIBUTE_LAYOUTS[attr.data_type][1]
        if attr.data.shape[1:] != shape:
            raise ValueError(
                f"attribute {attr_name!r} of type {attr.data_type} needs rows of shape {shape}, "
                f"got data of shape {attr.data.shape}"
            )
        if attr_name.startswith(VERTEX_GROUP_PREFIX) and (attr.domain, attr.data_type) != ("POINT", "FLOAT"):
            raise ValueError(
                f"vertex group attribute {attr_name!r} must be POINT FLOAT, got {attr.domain} {attr.data_type}"
            )
        if attr_name.startswith(SHAPE_KEY_PREFIX) and (attr.domain, attr.data_type) != ("POINT", "FLOAT_VECTOR"):
            raise ValueError(
                f"shape key attribute {attr_name!r} must be POINT FLOAT_VECTOR, got {attr.domain} {attr.data_type}"
            )


def _checked_indices(indices: ArrayLike | None, count: int, what: str, known_valid: bool = False) -> np.ndarray:
    checked = np.asarray(indices if indices is not None else (), dtype=np.int64).reshape(-1)
    if not known_valid and checked.size and (checked.min() < 0 or checked.max() >= count):
        bad = int(checked[(checked < 0) | (checked >= count)][0])
        raise ValueError(f"{what} index {bad} is outside 0..{count - 1}")
    return checked


def _marks(data: MeshData, cap_faces: np.ndarray, cap_edges: np.ndarray) -> dict[str, tuple[str, np.ndarray]]:
    """The boolean attributes set True at the caps, as name: (domain, indices), for those with indices; ValueError
    for one that `data` has with another domain or type. (Through attributes: `MeshEdge.use_seam` and the like cost
    0.1-0.4 s per 260k faces.)"""
    marks = {
        name: (domain, indices)
        for name, domain, indices in (
            ("sharp_face", "FACE", cap_faces),
            ("sharp_edge", "EDGE", cap_edges),
            (compat.seam_attribute_name(), "EDGE", cap_edges),
        )
        if indices.size
    }
    for name, (domain, _) in marks.items():
        attribute = data.attributes.get(name)
        if attribute is not None and (attribute.domain, attribute.data_type) != (domain, "BOOLEAN"):
            raise ValueError(
                f"attribute {name!r} must be a {domain} BOOLEAN, got {attribute.domain} {attribute.data_type}"
            )
    return marks


def _new_attribute(mesh: bpy.types.Mesh, name: str, domain: str, data_type: str, values: np.ndarray) -> None:
    created = mesh.attributes.new(name, cast(Any, data_type), cast(Any, domain))
    if created.name != name:  # Blender renames instead of replacing
        raise ValueError(f"attribute name {name!r} is taken by Blender's own {name!r}")
    write_attribute(created, values, data_type)


def _set_custom_normals(mesh: bpy.types.Mesh, data: MeshData, flat_faces: np.ndarray) -> None:
    normals = np.array(data.attributes[CORNER_NORMAL_ATTRIBUTE].data, dtype=np.float32)
    if flat_faces.size:
        # Custom normals would override the face normal a flat face should show.
        face_normals = np.empty((len(mesh.polygons), 3), np.float32)
        mesh.polygon_normals.foreach_get("vector", face_normals.reshape(-1))
        corners, face_of, _ = corners_of_faces(data.face_offsets, flat_faces)
        normals[corners] = face_normals[flat_faces[face_of]]
    compat.set_custom_normals(mesh, normals)


_EMPTY_TOPOLOGY = {
    "position": ((0, 3), np.float32),
    ".corner_vert": ((0,), np.int32),
    ".edge_verts": ((0, 2), np.int32),
    ".corner_edge": ((0,), np.int32),
}


def read_topology(mesh: bpy.types.Mesh, name: str) -> np.ndarray:
    """One of the mesh's topology attributes (`_EMPTY_TOPOLOGY`'s names), empty when its domain is.

    Blender has no such attribute for a domain without elements (a mesh without faces).
    """
    attribute = mesh.attributes.get(name)
    if attribute is not None:
        return read_attribute(attribute, _TOPOLOGY_TYPES[name])
    shape, dtype = _EMPTY_TOPOLOGY[name]
    return np.zeros(shape, dtype)


def _apply_mesh_info(mesh: bpy.types.Mesh, info: MeshInfo) -> None:
    uv_layers = mesh.uv_layers
    if info.active_uv_map is not None and info.active_uv_map in uv_layers:
        uv_layers.active = uv_layers[info.active_uv_map]
    if info.render_uv_map is not None and info.render_uv_map in uv_layers:
        uv_layers[info.render_uv_map].active_render = True
    # Names, not membership: Blender makes the first colour-typed attribute on any
    # domain active and default, and keeps whatever name it is given.
    colors = mesh.color_attributes
    colors.active_color_name = info.active_color or ""
    colors.default_color_name = info.default_color or ""
    for material in info.materials:
        mesh.materials.append(material)


def apply_vertex_groups(obj: bpy.types.Object, data: MeshData, info: MeshInfo | None = None) -> None:
    """Create on `obj` (a new object using the mesh written from `data`) one vertex
    group per `VERTEX_GROUP_PREFIX` attribute of `data`, in order (none: nothing to do)."""
    groups = [
        (attr_name[len(VERTEX_GROUP_PREFIX) :], attr)
        for attr_name, attr in data.attributes.items()
        if attr_name.startswith(VERTEX_GROUP_PREFIX)
    ]
    if not groups:
        return
    if obj.type != "MESH" or len(mesh_of(obj).vertices) != data.num_vertices:
        raise ValueError(f"object {obj.name!r} does not hold a mesh with the {data.num_vertices} vertices of the data")
    if obj.vertex_groups:
        raise ValueError(f"object {obj.name!r} already has vertex groups")
    mesh = mesh_of(obj)
    with bpy.context.temp_override(object=obj, active_object=obj):
        for group_name, attr in groups:
            weights = mesh.attributes.new(_TEMP_WEIGHT_ATTRIBUTE, "FLOAT", "POINT")
            write_attribute(weights, attr.data)
            mesh.attributes.active = weights
            # Converts the active attribute into a vertex group of the same name, without a Python loop.
            bpy.ops.geometry.attribute_convert(mode="VERTEX_GROUP")
            obj.vertex_groups[_TEMP_WEIGHT_ATTRIBUTE].name = group_name
    if info is not None and info.active_vertex_group is not None and info.active_vertex_group in obj.vertex_groups:
        obj.vertex_groups.active = obj.vertex_groups[info.active_vertex_group]


def apply_shape_keys(obj: bpy.types.Object, data: MeshData, info: MeshInfo) -> None:
    """Recreate on `obj` (a new object using the mesh written from `data`, with its vertex groups) the shape
    keys of `info`, their coordinates from `SHAPE_KEY_PREFIX` attributes. The base mesh gets the reference
    key's coordinates, as in any mesh with shape keys."""
    if not info.shape_keys:
        return
    mesh = mesh_of(obj)
    if mesh.shape_keys is not None:
        raise ValueError(f"object {obj.name!r} already has shape keys")
    positions = data.positions.astype(np.float32)
    coordinates = [positions + data.attributes[SHAPE_KEY_PREFIX + key.name].data for key in info.shape_keys]
    write_attribute(mesh.attributes["position"], coordinates[0])
    blocks = [obj.shape_key_add(name=key.name, from_mix=False) for key in info.shape_keys]
    keys = _shape_keys(obj)
    for block, key, values in zip(blocks, info.shape_keys, coordinates):
        block.data.foreach_set("co", values.reshape(-1))
        block.relative_key = keys.key_blocks[key.relative_key]
        block.slider_min, block.slider_max = key.slider_min, key.slider_max
        block.value = key.value
        block.vertex_group = key.vertex_group
        block.mute = key.mute
        block.interpolation = cast(Any, key.interpolation)
    keys.use_relative = info.shape_keys_relative
    keys.eval_time = info.shape_key_eval_time
    mesh.update()
