"""Fragment objects: where they go, what they are called, what they keep of their source.

A fragment takes over what the artist set on the source object: custom
properties, pass index, object colour, visibility and render settings,
constraints, and - when the cut read the base mesh - the modifier stack and
shape keys (see `mesh_io`). Children of a source move to the fragment that
holds their origin, keeping their world transform. Objects and collections
marked uncuttable are never cut.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterable, Sequence
from typing import Any, cast

import bpy
from mathutils import Matrix, Vector

from .. import compat
from ..core import MeshData
from ..mesh import mesh_io
from ..physics import collision_shapes

# Custom properties that record a fragment's lineage. The names are for people;
# the ids are for programs: an object name can later be taken by another object.
ROOT_KEY = "blade_slice_root"  # the name of the object the first cut started from
SOURCE_KEY = "blade_slice_source"  # the name of the object this fragment was cut from
CUTS_KEY = "blade_slice_cuts"  # how many cuts made this fragment
ID_KEY = "blade_slice_id"  # generated once per object that takes part in a cut, never reused
ROOT_ID_KEY = "blade_slice_root_id"
SOURCE_ID_KEY = "blade_slice_source_id"
LINEAGE_KEYS = frozenset({ROOT_KEY, SOURCE_KEY, CUTS_KEY, ID_KEY, ROOT_ID_KEY, SOURCE_ID_KEY})

# Registered on Object and Collection by `ui.register`.
UNCUTTABLE_PROPERTY = "blade_uncuttable"

# Object settings a fragment takes over: visibility, render, display, shape key display.
# Filtered by what this Blender has (4.2 has no `hide_surface_pick`).
_OBJECT_SETTINGS = tuple(
    name
    for name in (
        "pass_index",
        "color",
        "hide_viewport",
        "hide_select",
        "hide_render",
        "hide_surface_pick",
        "hide_probe_volume",
        "hide_probe_sphere",
        "hide_probe_plane",
        "visible_camera",
        "visible_diffuse",
        "visible_glossy",
        "visible_transmission",
        "visible_volume_scatter",
        "visible_shadow",
        "is_holdout",
        "is_shadow_catcher",
        "lightgroup",
        "shadow_terminator_normal_offset",
        "shadow_terminator_geometry_offset",
        "shadow_terminator_shading_offset",
        "display_type",
        "show_bounds",
        "display_bounds_type",
        "show_name",
        "show_axis",
        "show_texture_space",
        "show_wire",
        "show_all_edges",
        "show_transparent",
        "show_in_front",
        "show_only_shape_key",
        "use_shape_key_edit_mode",
        "rotation_mode",
    )
    if name in bpy.types.Object.bl_rna.properties
)


def fragment_name(source: bpy.types.Object) -> str:
    """Fragments are named after the original object; Blender numbers them."""
    return f"{source.get(ROOT_KEY, source.name)}_fragment"


def fragment_materials(
    source_materials: Sequence[bpy.types.Material | None], cap_material: bpy.types.Material, cap_index: int
) -> list[bpy.types.Material | None]:
    """The source's material slots, with the cap material at `cap_index`."""
    materials = list(source_materials) or [None]
    if cap_index >= len(materials):
        materials.append(cap_material)
    return materials


def keeps_modifiers(info: mesh_io.MeshInfo | None) -> bool:
    """Whether fragments get the source's modifier stack: when the cut did not apply it.

    Such a fragment also keeps the source's origin, since Mirror, Array, Screw or
    Simple Deform work about it."""
    return info is not None and not info.evaluated


class FragmentMaker:
    """Makes the fragments of one source (`make`): each a new object for one half, beside the source (its
    collections, or `collections`), at its world placement, with what the artist set on the source (see the
    module's docstring).

    What they take over from the source is found once: its custom properties' keys, its object-level material
    slots, its lineage, and the settings (`_OBJECT_SETTINGS`, registered properties) in which it differs from a
    new object, compared on the first fragment and set as they are on the rest: every new object starts from the
    same defaults, and the source does not change while its pieces are made.
    """

    def __init__(
        self,
        source: bpy.types.Object,
        parented: bool,
        collections: Sequence[bpy.types.Collection] | None = None,
        info: mesh_io.MeshInfo | None = None,
        registered: RegisteredFields | None = None,
    ) -> None:
        """`registered`: the registered fields found so far (`RegisteredFields`), shared by a stroke's cuts."""
        self.source = source
        self.info = info
        self.collections = list(collections or users_collection(source))
        slots = enumerate(source.material_slots)
        self.object_slots = [(index, slot.material) for index, slot in slots if slot.link == "OBJECT"]
        self.source_data = source.data
        self.object_keys = _custom_keys(source)
        self.mesh_keys = _custom_keys(self.source_data) if self.source_data is not None else []
        self.hidden = source.hide_get()
        self.parent = source.parent if parented else None
        self.constraints = list(source.constraints)
        self.modifiers = keeps_modifiers(info)
        self._lineage: dict[str, object] | None = None  # on the first fragment: the source gets its id then
        # What the first fragment took of each kind of setting, found by comparing: the rest take the same.
        self._found: dict[str, list[_Setting]] = {}
        self._registered = {} if registered is None else registered

    def make(self, mesh: bpy.types.Mesh, data: MeshData, matrix_world: Matrix) -> bpy.types.Object:
        """A new object using `mesh` (written from `data`), placed at `matrix_world`; removed again if it fails."""
        source, info = self.source, self.info
        fragment = bpy.data.objects.new(mesh.name, mesh)
        try:
            for collection in self.collections:
                collection.objects.link(fragment)
            if self.object_slots:  # slots linked to the object keep their link and material
                slots = fragment.material_slots
                for index, material in self.object_slots:
                    if index < len(slots):
                        slots[index].link = "OBJECT"
                        slots[index].material = material
            _copy_custom_values(source, fragment, self.object_keys)
            self._take("object registered", source, fragment, self._differing_registered)
            if self.source_data is not None:
                _copy_custom_values(self.source_data, mesh, self.mesh_keys)
                self._take("mesh registered", self.source_data, mesh, self._differing_registered)
            self._take("object", source, fragment, _differing_object_settings)
            if self.hidden:
                fragment.hide_set(True)
            if self.parent is not None:
                fragment.parent = self.parent
                fragment.parent_type = source.parent_type
                fragment.parent_bone = source.parent_bone
            fragment.matrix_world = matrix_world
            for key, value in self._lineage_of_source().items():
                fragment[key] = value
            fragment[ID_KEY] = uuid.uuid4().hex
            mesh_io.apply_vertex_groups(fragment, data, info)  # groups live on the object, so after it exists
            if info is not None and info.shape_keys:
                mesh_io.apply_shape_keys(fragment, data, info)  # after the groups: a key may use one
                _copy_shape_key_animation(source, fragment)
            for constraint in self.constraints:
                fragment.constraints.copy(constraint)
            if self.modifiers:
                copy_modifiers(source, fragment)
        except Exception:
            remove_object(fragment)
            raise
        return fragment

    def _lineage_of_source(self) -> dict[str, object]:
        if self._lineage is None:
            source = self.source
            source_id = lineage_id(source)
            self._lineage = {
                ROOT_KEY: source.get(ROOT_KEY, source.name),
                SOURCE_KEY: source.name,
                CUTS_KEY: int(source.get(CUTS_KEY) or 0) + 1,
                ROOT_ID_KEY: source.get(ROOT_ID_KEY, source_id),
                SOURCE_ID_KEY: source_id,
            }
        return self._lineage

    def _differing_registered(self, source: bpy.types.bpy_struct, target: bpy.types.bpy_struct) -> list[_Setting]:
        return _differing_registered(source, target, self._registered)

    def _take(
        self,
        kind: str,
        source: bpy.types.bpy_struct,
        target: bpy.types.bpy_struct,
        find: Callable[[bpy.types.bpy_struct, bpy.types.bpy_struct], list[_Setting]],
    ) -> None:
        """The settings of `kind` on `target`: those the first fragment took, or, on the first, those `find`
        finds (and sets)."""
        found = self._found.get(kind)
        if found is None:
            self._found[kind] = find(source, target)
            return
        for path, name, value in found:
            owner = target
            for group in path:
                owner = getattr(owner, group)
            setattr(owner, name, value)


# A setting to take: the path of property groups to it, its name, its value.
_Setting = tuple[tuple[str, ...], str, Any]


def _custom_keys(source: bpy.types.ID) -> list[str]:
    """The custom properties a fragment takes: all but the lineage and the registered ones (4.2 lists set
    registered properties as custom ones)."""
    registered = source.bl_rna.properties
    keys = cast(Iterable[str], source.keys())  # 4.2's API types say keys() returns None
    return [key for key in keys if key not in LINEAGE_KEYS and key not in registered]


def _copy_custom_values(source: bpy.types.ID, target: bpy.types.ID, keys: Iterable[str]) -> None:
    """The custom properties `keys` with their UI data (range, description, subtype)."""
    for key in keys:
        value = target[key] = source[key]
        if isinstance(value, (int, float, str)) or hasattr(value, "to_list"):
            # fake-bpy-module types id_properties_ui as returning None; it returns an IDPropertyUIManager.
            ui = cast(Any, target.id_properties_ui(key))
            ui.update_from(source.id_properties_ui(key))


def _differing_registered(
    source: bpy.types.bpy_struct,
    target: bpy.types.bpy_struct,
    known: RegisteredFields,
    path: tuple[str, ...] = (),
) -> list[_Setting]:
    """Properties defined with `bpy.props` in which `target` differs from `source`, field by field into property
    groups (collections are left out), each set on `target` as it is found; `known` as `_registered_fields`."""
    found: list[_Setting] = []
    same_type = type(source) is type(target)
    for name, is_group in _registered_fields(source, known):
        # A text's curve and its fragments' meshes differ in what is registered on them.
        if not same_type and name not in target.bl_rna.properties:
            continue
        if is_group:
            found += _differing_registered(getattr(source, name), getattr(target, name), known, (*path, name))
        else:
            found += _differing(source, target, (name,), path)
    return found


# The registered fields of a struct type, found so far by type: a cut's, or a stroke's (nothing registers
# properties while a stroke's cuts run, and the fields cost 15-26 us a type to find).
RegisteredFields = dict[type, list[tuple[str, bool]]]
# The registered fields of each struct type, under its properties' names: registering a property changes them.
_REGISTERED_FIELDS: dict[tuple[type, tuple[str, ...]], list[tuple[str, bool]]] = {}


def _registered_fields(struct: bpy.types.bpy_struct, known: RegisteredFields) -> list[tuple[str, bool]]:
    """(name, is a property group) of each writable property of `struct` defined with `bpy.props`, but
    collections; found once per type and property names (looking at each property costs more: docs/speed.md),
    and kept in `known` by type."""
    fields = known.get(type(struct))
    if fields is not None:
        return fields
    properties = struct.bl_rna.properties
    key = (type(struct), tuple(properties.keys()))
    fields = _REGISTERED_FIELDS.get(key)
    if fields is None:
        fields = _REGISTERED_FIELDS[key] = [
            (prop.identifier, prop.type == "POINTER" and prop.is_readonly)
            for prop in properties
            if prop.is_runtime and prop.type != "COLLECTION" and (not prop.is_readonly or prop.type == "POINTER")
        ]
    known[type(struct)] = fields
    return fields


def _differing_object_settings(source: bpy.types.bpy_struct, target: bpy.types.bpy_struct) -> list[_Setting]:
    return _differing(source, target, _OBJECT_SETTINGS)


def _differing(
    source: bpy.types.bpy_struct, target: bpy.types.bpy_struct, names: Iterable[str], path: tuple[str, ...] = ()
) -> list[_Setting]:
    """Each setting of `names` that differs between `source` and `target`, set on `target` as it is found: setting
    one runs its update (a new object has the defaults, which most sources keep)."""
    found: list[_Setting] = []
    for name in names:
        value = getattr(source, name)
        if value != getattr(target, name):
            setattr(target, name, value)
            found.append((path, name, value))
    return found


def lineage_id(obj: bpy.types.Object) -> str:
    """The object's lineage id, given to it now if it has none."""
    lineage = obj.get(ID_KEY)
    if lineage is None:
        lineage = obj[ID_KEY] = uuid.uuid4().hex
    return str(lineage)


def find_by_lineage_id(lineage: str) -> bpy.types.Object | None:
    """The object whose lineage id is `lineage` (a fragment's `SOURCE_ID_KEY` or `ROOT_ID_KEY`), if it still exists."""
    return next((obj for obj in bpy.data.objects if obj.get(ID_KEY) == lineage), None)


def copy_modifiers(source: bpy.types.Object, target: bpy.types.Object) -> None:
    """The source's modifier stack on `target`, in order and with every setting (Blender's own copy)."""
    with bpy.context.temp_override(
        object=source, active_object=source, selected_objects=[target], selected_editable_objects=[target]
    ):
        for modifier in source.modifiers:
            bpy.ops.object.modifier_copy_to_selected(modifier=modifier.name)


def _copy_shape_key_animation(source: bpy.types.Object, fragment: bpy.types.Object) -> None:
    """Key values keep their action and drivers: the fragment's keys have the source's names."""
    keys = mesh_io.mesh_of(fragment).shape_keys if fragment.type == "MESH" else None
    source_keys = mesh_io.mesh_of(source).shape_keys if source.type == "MESH" else None
    animation = source_keys.animation_data if source_keys is not None else None
    if keys is None or animation is None:
        return
    target = keys.animation_data_create()
    compat.share_action(target, animation)
    for driver in animation.drivers:
        target.drivers.from_existing(src_driver=driver)


# -- children ------------------------------------------------------------------


def adopt_children(source: bpy.types.Object, pieces: Sequence[bpy.types.Object]) -> None:
    """Parent each child of `source` to the piece that holds its origin (else the nearest piece), keeping its world
    transform. Children parented to vertices of the source become object children: the vertices are gone."""
    for child in source.children:
        if collision_shapes.is_collision_helper(child):  # the source's own collision shape stays with it
            continue
        world = child.matrix_world.copy()
        heir = _piece_holding(pieces, world.translation)
        child.parent = heir
        child.parent_type = "OBJECT"
        child.matrix_parent_inverse = heir.matrix_world.inverted() @ world @ child.matrix_basis.inverted()


def _piece_holding(pieces: Sequence[bpy.types.Object], point: Vector) -> bpy.types.Object:
    """The piece whose surface encloses `point`, else the piece nearest to it."""
    best, best_distance = pieces[0], float("inf")
    for piece in pieces:
        inverse = piece.matrix_world.inverted()
        closest: tuple[bool, Vector, Vector, int] | None = piece.closest_point_on_mesh(inverse @ point)
        assert closest is not None, "closest_point_on_mesh returns a tuple"  # 4.2's API types say None
        found, location, normal, _index = closest
        if not found:
            continue
        local = inverse @ point
        if (local - location).dot(normal) < 0.0:
            return piece
        distance = (piece.matrix_world @ location - point).length
        if distance < best_distance:
            best, best_distance = piece, distance
    return best


# -- protection ----------------------------------------------------------------


def uncuttable_reason(
    obj: bpy.types.Object, protected: dict[bpy.types.Collection, bpy.types.Collection] | None = None
) -> str | None:
    """Why `obj` must not be cut (it or one of its collections is marked uncuttable), or None.

    `protected` is `protected_collections()`, for callers that check many objects."""
    if getattr(obj, UNCUTTABLE_PROPERTY, False):
        return f"{obj.name} is marked uncuttable"
    if collision_shapes.is_collision_helper(obj):
        return f"{obj.name} holds the collision shape of {obj.parent.name if obj.parent else 'a piece'}"
    protected = protected_collections() if protected is None else protected
    for collection in users_collection(obj) if protected else ():
        marked = protected.get(collection)
        if marked is not None:
            return f"{obj.name} is in the collection {marked.name}, which is marked uncuttable"
    return None


def users_collection(obj: bpy.types.Object) -> tuple[bpy.types.Collection, ...]:
    """`obj.users_collection`, in its order, each collection asked for the object by name: Blender's property
    copies every collection's list of objects (25 us for a scene of 36 objects, growing with them)."""
    name = obj.name

    def holds(objects: bpy.types.CollectionObjects | bpy.types.SceneObjects) -> bool:
        found = objects.get(name)
        return found is not None and (found == obj or obj in objects[:])  # a linked object of the same name

    in_collections = tuple(collection for collection in bpy.data.collections if holds(collection.objects))
    return in_collections + tuple(scene.collection for scene in bpy.data.scenes if holds(scene.collection.objects))


def protected_collections() -> dict[bpy.types.Collection, bpy.types.Collection]:
    """Each collection marked uncuttable or inside one, with the marked collection."""
    protected: dict[bpy.types.Collection, bpy.types.Collection] = {}
    for collection in bpy.data.collections:
        if getattr(collection, UNCUTTABLE_PROPERTY, False):
            for inner in (collection, *collection.children_recursive):
                protected.setdefault(inner, collection)
    return protected


# -- removing ------------------------------------------------------------------


def remove_object(obj: bpy.types.Object, update_view_layer: bool = True) -> None:
    """Remove an object with its collision helpers and, if nothing else uses it, its mesh.

    Without `update_view_layer` the caller updates the view layer later (a stroke, once after its cuts)."""
    collision_shapes.remove_collision_helpers(obj)
    mesh = mesh_io.mesh_of(obj) if obj.type == "MESH" else None
    # Both in one removal (the mesh with its shape keys): each looks for users through every ID of the file.
    bpy.data.batch_remove([obj] if mesh is None or mesh.users > 1 else [obj, mesh])
    # Until the view layer updates, its object list still holds a None where the object was.
    view_layer = bpy.context.view_layer
    if view_layer is not None and update_view_layer:
        view_layer.update()


def retire_source(
    source: bpy.types.Object, keep: bool, context: bpy.types.Context, update_view_layer: bool = True
) -> None:
    """Remove the source, or hide it when the artist keeps it (its data is never changed); `update_view_layer`
    as in `remove_object`."""
    if source.mode == "EDIT":
        with context.temp_override(active_object=source, object=source, selected_objects=[source]):
            bpy.ops.object.mode_set(mode="OBJECT")
    if keep:
        source.hide_set(True)
        source.hide_render = True
        return
    remove_object(source, update_view_layer)
