"""The README names what exists: every command-line option and operator setting it gives is there, as named."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.pipeline.cli import build_parser  # noqa: E402

README = (Path(__file__).resolve().parents[2] / "README.md").read_text()
# dev.py's own flags (`dev.py test --env NAME`, ruff's `--check`) are not the bake's.
DEVELOPER_FLAGS = {"--env", "--check", "--all"}  # dev.py test --env, dev.py bench --all

pytestmark = pytest.mark.usefixtures("registered_addon")


def bake_flags() -> set[str]:
    commands = next(action for action in build_parser()._actions if action.dest == "command")
    bake = commands.choices["bake"]
    return {flag for action in bake._actions for flag in action.option_strings if flag.startswith("--")}


def test_the_readme_names_every_bake_option_and_no_other():
    named = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", README)) - DEVELOPER_FLAGS
    flags = bake_flags()
    assert named - flags == set(), "named in the README but not an option"
    assert flags - named - {"--output", "--help"} == set(), "options the README does not name"  # it shows -o
    assert re.search(r"(?<![\w-])-o(?![\w-])", README)


def test_the_readme_names_the_operators_settings_as_the_redo_panel_shows_them():
    settings = {prop.name for prop in bpy.ops.blade.slice.get_rna_type().properties if prop.identifier != "rna_type"}
    for name in ("Separate Parts", "Sliver Size", "Separation Speed", "Keep Original", "Use Modifiers"):
        assert name in settings
        assert name.lower() in README.lower(), name
    collision = bpy.ops.blade.slice.get_rna_type().properties["collision_shape"]
    shapes = {item.name.lower() for item in collision.enum_items}
    listed = re.search(r"collision\s+shape \(([^)]*)\)", README)
    assert listed and {shape.strip() for shape in listed.group(1).split(",")} == shapes
