"""The packaged extension, as a user gets it.

The zip is built and validated by the same code as `dev.py build`, then installed
into a fresh Blender process whose HOME is a temporary folder (the real user
configuration is never touched), used, disabled, enabled and disabled again.

Run as a script, this file is that process's probe:
    python test_extension.py ZIP REPORT_JSON
It writes what it observed to REPORT_JSON; the tests below judge the report.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import subprocess
import sys
import tempfile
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
CLI_COMMAND = "blade_slice"  # blender -c blade_slice ...
CLI_BAKE_OPTIONS = ("--pieces", "4", "--seed", "7")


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
        # Without physics: pieces with physics are shown one launch step back until Bullet takes them (docs/physics.md).
        result = bpy.ops.blade.slice(plane_co=(0, 0, 0), plane_no=(0, 0, 1), physics=False)
    except Exception as error:  # the report carries it to the test
        return {"error": f"{type(error).__name__}: {error}"}
    bpy.context.view_layer.update()
    z_ranges = {}
    for obj in scene.objects:
        if obj.type == "MESH" and obj.name not in before:
            z = [(obj.matrix_world @ vertex.co).z for vertex in obj.data.vertices]
            z_ranges[obj.name] = [min(z), max(z)] if z else []
    return {"result": sorted(result), "new mesh objects": z_ranges}


class CliCommands:
    """Records what is registered through `bpy.utils.register_cli_command`; Blender itself lists nothing."""

    def __init__(self):
        import bpy

        self.registered, self.unregistered = [], []
        self._register, self._unregister = bpy.utils.register_cli_command, bpy.utils.unregister_cli_command
        bpy.utils.register_cli_command, bpy.utils.unregister_cli_command = self.register, self.unregister

    def register(self, command_id, execute):
        handle = self._register(command_id, execute)
        self.registered.append((command_id, execute, handle))
        return handle

    def unregister(self, handle):
        self.unregistered.append(handle)
        self._unregister(handle)

    def live(self) -> list[tuple[str, object]]:
        """(id, callback) of the commands registered and not yet unregistered."""
        return [
            (command_id, execute)
            for command_id, execute, handle in self.registered
            if not any(handle is gone for gone in self.unregistered)
        ]

    def blender_has(self, command_id: str) -> bool:
        """Ask Blender: registering the id again warns about a duplicate exactly when it is taken."""
        with tempfile.TemporaryFile() as captured:
            saved = os.dup(2)
            os.dup2(captured.fileno(), 2)
            try:
                handle = self._register(command_id, lambda argv: 0)
                self._unregister(handle)
            finally:
                os.dup2(saved, 2)
                os.close(saved)
            captured.seek(0)
            return f'duplicate command "{command_id}"' in captured.read().decode(errors="replace")


def run_cli_command(execute, folder: Path) -> dict:
    """Bake through the registered callback, as `blender -c blade_slice bake ...` does; and one failure."""
    import bpy

    source, output = folder / "ball.blend", folder / "ball_pieces.blend"
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # keeps the preferences: add-on enabled
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    bpy.ops.wm.save_as_mainfile(filepath=str(source), copy=True)
    errors = io.StringIO()
    with contextlib.redirect_stderr(errors):
        code = execute(["bake", str(source), "-o", str(output), *CLI_BAKE_OPTIONS, "--quiet"])
        failure_code = execute(["bake", str(folder / "missing.glb"), "-o", str(folder / "never.blend")])
    return {
        "input": str(source),
        "output": str(output),
        "exit code": code,
        "failure exit code": failure_code,
        "stderr": errors.getvalue(),
        "add-on still enabled": ADDON_MODULE in bpy.context.preferences.addons,
        "operator still registered": hasattr(bpy.types, SLICE_OPERATOR_TYPE),
    }


def probe(zip_path: str) -> dict:
    import bpy

    def operator_registered() -> bool:
        return hasattr(bpy.types, SLICE_OPERATOR_TYPE)

    commands = CliCommands()
    report = {"before install": registry_snapshot(), "cli before install": commands.blender_has(CLI_COMMAND)}
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    report["enabled add-ons"] = sorted(bpy.context.preferences.addons.keys())
    report["operator after install"] = operator_registered()
    report["cli commands after install"] = sorted(i for i, _ in commands.live())
    report["cli after install"] = commands.blender_has(CLI_COMMAND)
    report["slice"] = slice_default_cube()
    report["cli bake"] = run_cli_command(dict(commands.live())[CLI_COMMAND], Path(sys.argv[2]).parent)
    bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
    report["after disable"] = registry_snapshot()
    report["operator after disable"] = operator_registered()
    report["cli commands after disable"] = sorted(i for i, _ in commands.live())
    report["cli after disable"] = commands.blender_has(CLI_COMMAND)
    bpy.ops.preferences.addon_enable(module=ADDON_MODULE)
    report["operator after enabling again"] = operator_registered()
    report["cli after enabling again"] = commands.blender_has(CLI_COMMAND)
    bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
    report["after disabling again"] = registry_snapshot()
    report["cli after disabling again"] = commands.blender_has(CLI_COMMAND)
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


def test_the_cli_command_is_registered_with_the_addon_and_only_then(report: dict) -> None:
    assert not report["cli before install"]
    # (Blender's own extension manager registers its "extension" command meanwhile.)
    assert report["cli commands after install"].count(CLI_COMMAND) == 1
    assert report["cli after install"]  # Blender itself holds the id
    assert CLI_COMMAND not in report["cli commands after disable"] and not report["cli after disable"]
    assert report["cli after enabling again"] and not report["cli after disabling again"]


def test_the_cli_command_bakes_like_python_dash_m(report: dict, tmp_path: Path) -> None:
    """`blender -c blade_slice bake ...` and `python -m blade_slice bake ...` run the same `cli.main`."""
    import bpy
    import numpy as np

    outcome = report["cli bake"]
    assert outcome["exit code"] == 0, outcome["stderr"]
    assert outcome["add-on still enabled"] and outcome["operator still registered"]  # loading reset no preferences
    assert outcome["failure exit code"] == 1
    summary, error = outcome["stderr"].strip().splitlines()  # of the bake, then of the failure
    assert summary.startswith("4 pieces from 1 object(s) (Sphere 4) in ")  # --quiet keeps the summary
    assert (
        error
        == f"blender -c blade_slice bake: error: input file not found: {Path(outcome['input']).parent / 'missing.glb'}"
    )

    module_output = tmp_path / "module_pieces.blend"
    completed = subprocess.run(
        [sys.executable, "-m", "blade_slice", "bake", outcome["input"], "-o", module_output, *CLI_BAKE_OPTIONS],
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert completed.returncode == 0, completed.stderr

    def pieces(path) -> list:
        bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
        objects = sorted((o for o in bpy.data.objects if "blade_slice_cuts" in o), key=lambda o: o.name)
        return [np.array([o.matrix_world @ v.co for v in o.data.vertices]) for o in objects]

    through_blender, through_python = pieces(outcome["output"]), pieces(module_output)
    assert len(through_blender) == 4
    for a, b in zip(through_blender, through_python, strict=True):
        np.testing.assert_array_equal(a, b)


def test_disable_leaves_nothing_behind(report: dict) -> None:
    assert not report["operator after disable"]
    assert leftovers(report["before install"], report["after disable"]) == {}


def test_enable_disable_again_leaves_nothing_behind(report: dict) -> None:
    assert report["operator after enabling again"]
    assert leftovers(report["before install"], report["after disabling again"]) == {}


if __name__ == "__main__":
    zip_arg, report_arg = sys.argv[1:]
    Path(report_arg).write_text(json.dumps(probe(zip_arg), indent=1))
