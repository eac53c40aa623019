"""What scripts use comes from the package's top, and the README's "From Python" names exactly that."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

import blade_slice  # noqa: E402

README = Path(__file__).resolve().parents[2] / "README.md"
PUBLIC = {
    "slice_object",
    "shatter_object",
    "shatter_objects",
    "cut_along_stroke",
    "blade_stay",
    "add_slice_listener",
    "remove_slice_listener",
    "SliceOptions",
    "SliceError",
    "FractureOptions",
    "OutputOptions",
}

pytestmark = pytest.mark.usefixtures("registered_addon")


def from_python_section() -> str:
    text = README.read_text()
    return text[text.index("## From Python") : text.index("The engine itself needs only numpy")]


def test_the_package_top_exports_the_public_names():
    assert set(blade_slice.__all__) == PUBLIC | {"register", "unregister"}
    for name in PUBLIC:
        assert getattr(blade_slice, name) is not None, name
    with pytest.raises(AttributeError):
        blade_slice.not_a_name  # noqa: B018


def test_the_readme_documents_exactly_the_public_names():
    used = set(re.findall(r"blade_slice\.([A-Za-z_]+)", from_python_section()))
    assert used == PUBLIC, (sorted(used - PUBLIC), sorted(PUBLIC - used))


def test_the_public_names_cut_a_cube(scene):
    bpy.ops.mesh.primitive_cube_add()
    pieces = blade_slice.slice_object(bpy.context.active_object, (0, 0, 0.2), (0, 0, 1), physics=False)
    assert len(pieces) == 2
    options = blade_slice.FractureOptions(pattern="VORONOI")
    shattered = blade_slice.shatter_object(pieces.upper[0], 4, fracture=options, physics=False)
    assert len(shattered) == 4
    with pytest.raises(blade_slice.SliceError):
        blade_slice.slice_object(None, (0, 0, 0), (0, 0, 1))
