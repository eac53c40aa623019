"""Shared fixtures for tests that need Blender (bpy); every test here is skipped without bpy.

Helpers come as fixtures (conftest modules are not importable by name when
several test folders have one). Each fixture below starts the test from a fresh
empty scene (factory settings, no objects):

- `scene`: that scene.
- `link_object(data, name)`: a new object for a datablock (mesh, curve, ..., or
  None for an empty), linked to the scene, selected and active.
- `add_primitive(kind, **options)`: the object `bpy.ops.mesh.primitive_<kind>_add`
  makes, e.g. `add_primitive("uv_sphere", segments=8)`.
- `object_from_mesh_data(mesh_data, name)`: a mesh object with the positions,
  faces and loose edges of a core `MeshData`, built with `Mesh.from_pydata`, so it
  does not depend on the add-on's own mesh writer (attributes are not copied).
- `view3d`: the startup screen (factory settings) without its cube: its window, 3D
  view area, WINDOW region and region_3d, for blade mode and view tests.

`registered_addon` registers the whole add-on for a test module that asks for it
(`pytestmark = pytest.mark.usefixtures("registered_addon")`).
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

from blade_slice import compat  # noqa: E402

# Once pytest has written its report, leave without the teardown that crashes bpy 4.2,
# so that the run's real result is what counts.
_exit_status = 0


def pytest_sessionfinish(session, exitstatus):
    global _exit_status
    _exit_status = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if compat.TEARDOWN_CRASHES:
        compat.leave_without_teardown(_exit_status)


@pytest.fixture(scope="module")
def registered_addon():
    import blade_slice

    blade_slice.register()
    yield
    blade_slice.unregister()


@pytest.fixture
def view3d():
    bpy.ops.wm.read_factory_settings()
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return SimpleNamespace(window=window, area=area, region=region, region_3d=area.spaces.active.region_3d)


@pytest.fixture
def scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def _link_object(data, name: str = "Object"):
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    for other in bpy.context.selected_objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    return obj


def _add_primitive(kind: str, **options):
    operator = getattr(bpy.ops.mesh, f"primitive_{kind}_add")
    if operator(**options) != {"FINISHED"}:
        raise RuntimeError(f"primitive_{kind}_add({options}) did not finish")
    return bpy.context.object


def _object_from_mesh_data(mesh_data, name: str = "Mesh"):
    faces = mesh_data.faces()
    face_edges = {frozenset(edge) for face in faces for edge in zip(face, face[1:] + face[:1])}
    loose_edges = [tuple(edge) for edge in mesh_data.edges.tolist() if frozenset(edge) not in face_edges]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(mesh_data.positions.tolist(), loose_edges, faces)
    mesh.update()
    return _link_object(mesh, name)


@pytest.fixture
def link_object(scene):
    return _link_object


@pytest.fixture
def add_primitive(scene):
    return _add_primitive


@pytest.fixture
def object_from_mesh_data(scene):
    return _object_from_mesh_data
