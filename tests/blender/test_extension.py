"""The packaged extension, as a user gets it.

The zip is built and validated by the same code as `dev.py build`, then installed
into a fresh Blender process whose HOME is a temporary folder (the real user
configuration is never touched), used, disabled, enabled and disabled again.

Run as a script, this file is that process's probe:
    python test_extension.py ZIP REPORT_JSON
It writes what it observed to REPORT_JSON; the tests below judge the report.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tomllib
import zipfile
from collections import Counter
from pathlib import Path

import pytest

ADDON_MODULE = "bl_ext.user_default.blade_slice"
SLICE_OPERATOR_TYPE = "BLADE_OT_slice"
# The types whose RNA properties an add-on commonly extends.
EXTENDED_TYPES = ("Scene", "Object", "Mesh", "Collection", "ViewLayer", "WindowManager")
# The default cube spans -1..1; a half cut at z=0 may touch the plane but not cross it.
PLANE_TOLERANCE = 1e-4


# The probe: runs inside the fresh Blender process.


def qualified_name(function: object) -> str:
    return f"{getattr(function, '__module__', '?')}.{getattr(function, '__qualname__', repr(function))}"


def registry_snapshot() -> dict[str, list[str]]:
    """Everything an add-on can register that Python can list, as strings to compare."""
    import bpy

    handlers = [
        f"{name}: {qualified_name(function)}"
        for name in dir(bpy.app.handlers)
        if isinstance(functions := getattr(bpy.app.handlers, name), list)
        for function in functions
    ]
    properties = [
        f"{type_name}.{key}"
        for type_name in EXTENDED_TYPES
        for key in getattr(bpy.types, type_name).bl_rna.properties.keys()
    ]
    # Menu/Panel/Header.append() adds to the draw function's _draw_funcs, which the first
    # append creates holding the class's own draw: that one stays after remove().
    draw_functions = [
        f"{name}: {qualified_name(function)}"
        for name in dir(bpy.types)
        for function in getattr(getattr(getattr(bpy.types, name), "draw", None), "_draw_funcs", ())
        if getattr(function, "__qualname__", None) != f"{name}.draw"
    ]
    keymap_items = [
        f"{keymap.name}: {item.idname}"
        for keymap in bpy.context.window_manager.keyconfigs.addon.keymaps
        for item in keymap.keymap_items
    ]
    return {
        "types": dir(bpy.types),
        "handlers": handlers,
        "properties": properties,
        "draw functions": draw_functions,
        "add-on keymap items": keymap_items,
    }


def slice_default_cube() -> dict:
    """Cut the default cube at z=0; report the new mesh objects' world z ranges."""
    import bpy

    scene = bpy.context.scene
    before = {obj.name for obj in scene.objects}
    try:
        result = bpy.ops.blade.slice(plane_co=(0, 0, 0), plane_no=(0, 0, 1))
    except Exception as error:  # the report carries it to the test
        return {"error": f"{type(error).__name__}: {error}"}
    bpy.context.view_layer.update()
    z_ranges = {}
    for obj in scene.objects:
        if obj.type == "MESH" and obj.name not in before:
            z = [(obj.matrix_world @ vertex.co).z for vertex in obj.data.vertices]
            z_ranges[obj.name] = [min(z), max(z)] if z else []
    return {"result": sorted(result), "new mesh objects": z_ranges}


def probe(zip_path: str) -> dict:
    import bpy

    def operator_registered() -> bool:
        return hasattr(bpy.types, SLICE_OPERATOR_TYPE)

    report = {"before install": registry_snapshot()}
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    report["enabled add-ons"] = sorted(bpy.context.preferences.addons.keys())
    report["operator after install"] = operator_registered()
    report["slice"] = slice_default_cube()
    bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
    report["after disable"] = registry_snapshot()
    report["operator after disable"] = operator_registered()
    bpy.ops.preferences.addon_enable(module=ADDON_MODULE)
    report["operator after enabling again"] = operator_registered()
    bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
    report["after disabling again"] = registry_snapshot()
    return report


# The tests: run in pytest.


def leftovers(before: dict[str, list[str]], after: dict[str, list[str]]) -> dict[str, list[str]]:
    """What after holds beyond before, per kind; empty when nothing was left behind."""
    extra = {kind: sorted((Counter(after[kind]) - Counter(before[kind])).elements()) for kind in before}
    return {kind: names for kind, names in extra.items() if names}


def installed_bpy_dir() -> Path:
    # find_spec locates the package without importing it (bpy is slow to import).
    return Path(importlib.util.find_spec("bpy").origin).parent


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import dev  # the repository root is on pytest's pythonpath; the probe process must not see it

    return dev.build_extension(installed_bpy_dir(), tmp_path_factory.mktemp("dist"))


@pytest.fixture(scope="module")
def report(extension_zip: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    scratch = tmp_path_factory.mktemp("blender-home")
    report_path = scratch / "report.json"
    env = {key: value for key, value in os.environ.items() if not key.startswith(("BLENDER_USER_", "PYTHON"))}
    env.update(HOME=str(scratch), XDG_CONFIG_HOME=str(scratch / ".config"))
    # cwd and environment keep the repository off sys.path: an absolute `import blade_slice`
    # inside the add-on must fail here as it would for a user.
    completed = subprocess.run(
        [sys.executable, __file__, extension_zip, report_path],
        cwd=scratch,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return json.loads(report_path.read_text())


def test_zip_manifest_matches_the_project_version(extension_zip: Path) -> None:
    import dev

    with zipfile.ZipFile(extension_zip) as archive:
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    project = tomllib.loads((dev.ROOT / "pyproject.toml").read_text())["project"]
    assert (manifest["id"], manifest["version"]) == (project["name"], project["version"])


def test_install_enables_the_addon(report: dict) -> None:
    assert ADDON_MODULE in report["enabled add-ons"]
    assert report["operator after install"]


def test_slice_cuts_the_default_cube_in_two(report: dict) -> None:
    outcome = report["slice"]
    assert "error" not in outcome, outcome.get("error")
    assert outcome["result"] == ["FINISHED"]
    z_ranges = outcome["new mesh objects"]
    assert len(z_ranges) == 2 and all(z_ranges.values()), z_ranges
    lower, upper = sorted(z_ranges.values())
    assert lower[0] < -PLANE_TOLERANCE and lower[1] <= PLANE_TOLERANCE, z_ranges
    assert upper[0] >= -PLANE_TOLERANCE and upper[1] > PLANE_TOLERANCE, z_ranges


def test_disable_leaves_nothing_behind(report: dict) -> None:
    assert not report["operator after disable"]
    assert leftovers(report["before install"], report["after disable"]) == {}


def test_enable_disable_again_leaves_nothing_behind(report: dict) -> None:
    assert report["operator after enabling again"]
    assert leftovers(report["before install"], report["after disabling again"]) == {}


if __name__ == "__main__":
    zip_arg, report_arg = sys.argv[1:]
    Path(report_arg).write_text(json.dumps(probe(zip_arg), indent=1))
