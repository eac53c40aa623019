"""Where artists start blade mode: the Object menu, the sidebar's Blade tab, the shortcut.

Headless nothing is drawn, so menus and panels draw into a layout stand-in that
records what they put where (`VIEW3D_PT_blade.draw(stand_in, context)`).
Background mode has the add-on keyconfig (measured on bpy 4.2 and 5.0), so
the shortcut is checked in it and, after `keyconfigs.update()`, in the user
keyconfig Blender matches events against. Blender's default keymap is not
loaded headless (12 items), so clashes are looked up in the data it is built from.
"""

from __future__ import annotations

import os
from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.cut import shatter  # noqa: E402
from blade_slice.physics import slow_motion  # noqa: E402
from blade_slice.ui import blade_mode, keymap, operators, panels  # noqa: E402

MODULES = (slow_motion, operators, shatter, blade_mode, panels)
# Keymaps whose items also reach a 3D viewport in Object Mode.
KEYMAPS_IN_OBJECT_MODE = ("Window", "Screen", "Frames", "3D View Generic", "3D View", "Object Mode", "Object Non-modal")


@pytest.fixture(scope="module", autouse=True)
def registered():
    for module in MODULES:
        module.register()
    yield
    for module in reversed(MODULES):
        module.unregister()


@pytest.fixture
def view3d():
    bpy.ops.wm.read_factory_settings()
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    return SimpleNamespace(window=window, area=area, regions={r.type: r for r in area.regions})


class RecordingLayout:
    """A `UILayout` stand-in: every item drawn goes to a shared list, with the settings it was drawn under."""

    def __init__(self, items=None, parent=None):
        self.items = [] if items is None else items
        self.operator_context = parent.operator_context if parent else "INVOKE_DEFAULT"
        self.active = parent.active if parent else True

    def operator(self, idname, **options):
        self.items.append(
            SimpleNamespace(
                kind="operator", name=idname, context=self.operator_context, active=self.active, options=options
            )
        )

    def prop(self, data, name, **options):
        self.items.append(SimpleNamespace(kind="prop", data=data, name=name, active=self.active, options=options))

    def menu(self, idname, **options):
        self.items.append(SimpleNamespace(kind="menu", name=idname, options=options))

    def separator(self, **options):
        self.items.append(SimpleNamespace(kind="separator"))

    def row(self, **options):
        return RecordingLayout(self.items, self)

    column = row

    def of(self, kind):
        return [item for item in self.items if item.kind == kind]


def drawn(draw, context):
    """What `draw(self, context)` puts in a fresh layout."""
    layout = RecordingLayout()
    draw(SimpleNamespace(layout=layout), context)
    return layout


def test_the_object_menu_gets_the_blade_menu_while_registered():
    draw_funcs = bpy.types.VIEW3D_MT_object.draw._draw_funcs
    assert panels.draw_object_menu in draw_funcs
    layout = drawn(panels.draw_object_menu, bpy.context)
    assert [item.name for item in layout.of("menu")] == [panels.VIEW3D_MT_blade.bl_idname]
    panels.unregister()
    try:
        assert panels.draw_object_menu not in bpy.types.VIEW3D_MT_object.draw._draw_funcs
        assert not hasattr(bpy.types, "VIEW3D_MT_blade")
    finally:
        panels.register()


def test_the_blade_menu_and_tab_start_blade_mode_in_the_main_region(view3d):
    with bpy.context.temp_override(window=view3d.window, area=view3d.area, region=view3d.regions["UI"]):
        for draw in (bpy.types.VIEW3D_MT_blade.draw, bpy.types.VIEW3D_PT_blade.draw):
            layout = drawn(draw, bpy.context)
            names = [item.name for item in layout.of("operator")]
            assert names[0] == "blade.mode" and {"blade.slice", "blade.shatter"} <= set(names)
            for item in layout.of("operator"):
                assert item.context == "INVOKE_REGION_WIN"  # not the menu's or sidebar's region
                assert hasattr(bpy.types, "BLADE_OT_" + item.name.split(".")[1])  # registered
    panel = bpy.types.VIEW3D_PT_blade
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category) == ("VIEW_3D", "UI", "Blade")
    assert panel.is_registered


@pytest.mark.parametrize("region_type", ["UI", "HEADER"])
def test_invoked_from_the_sidebar_or_a_menu_blade_mode_gets_the_viewport_region(view3d, region_type, monkeypatch):
    regions = []
    # Headless, invoking runs execute(); it records where it ran instead of refusing.
    monkeypatch.setattr(
        blade_mode.BLADE_OT_mode, "execute", lambda self, context: regions.append(context.region.type) or {"CANCELLED"}
    )
    region = view3d.regions[region_type]
    with bpy.context.temp_override(window=view3d.window, area=view3d.area, region=region):
        assert bpy.ops.blade.mode.poll()
        bpy.ops.blade.mode("INVOKE_REGION_WIN")
        bpy.ops.blade.mode("INVOKE_DEFAULT")
    assert regions == ["WINDOW", region_type]  # which is why the menus set INVOKE_REGION_WIN


def test_the_slow_motion_panel_shows_the_scenes_settings_greyed_when_off(view3d):
    panel = bpy.types.VIEW3D_PT_blade_slow_motion
    assert panel.bl_parent_id == "VIEW3D_PT_blade" and panel.is_registered
    settings = bpy.context.scene.blade_slow_motion
    header = drawn(panel.draw_header, bpy.context)
    assert [(item.data, item.name) for item in header.of("prop")] == [(settings, "enabled")]
    for enabled in (True, False):
        settings.enabled = enabled
        layout = drawn(panel.draw, bpy.context)
        props = layout.of("prop")
        assert {item.name for item in props} == {"target_scale", "ramp_frames", "start_playback"}
        for item in props:
            assert item.data == settings and item.name in settings.bl_rna.properties
            assert item.active == enabled


def keymap_items(keyconfig, name):
    return [item for item in keyconfig.keymaps[name].keymap_items if item.idname == "blade.mode"]


def test_the_shortcut_is_in_the_addon_keymap_while_registered(view3d):
    keyconfigs = bpy.context.window_manager.keyconfigs
    assert keyconfigs.addon is not None  # also in background mode
    keymap.register()
    try:
        (item,) = keymap_items(keyconfigs.addon, "Object Mode")
        assert keyconfigs.addon.keymaps["Object Mode"].space_type == "EMPTY"  # like Blender's own
        assert (item.type, item.value, item.ctrl, item.shift, item.alt, item.oskey) == (
            keymap.SHORTCUT["type"],
            "PRESS",
            True,
            True,
            False,
            False,
        )
        keyconfigs.update()  # what Blender matches events against
        (user_item,) = keymap_items(keyconfigs.user, "Object Mode")
        assert user_item.active and user_item.type == item.type
    finally:
        keymap.unregister()
    assert keymap_items(keyconfigs.addon, "Object Mode") == []
    keyconfigs.update()
    assert keymap_items(keyconfigs.user, "Object Mode") == []


def default_keymap_data():
    """Blender's default keymap as data: (keymap name, options, {"items": [(idname, event, properties)]}).

    Background mode does not load it into `keyconfigs.default`; the preset
    that does builds it from this data.
    """
    preset = bpy.utils.preset_find("Blender", "keyconfig")
    module = bpy.utils.execfile(os.path.join(os.path.dirname(preset), "keymap_data", "blender_default.py"))
    return module.generate_keymaps(module.Params())


def takes_the_shortcut(event) -> bool:
    shortcut = keymap.SHORTCUT
    if event.get("type") != shortcut["type"] or event.get("value") not in {"PRESS", "ANY", "CLICK"}:
        return False
    if event.get("any"):
        return True
    wanted = {"ctrl": shortcut["ctrl"], "shift": shortcut["shift"], "alt": False, "oskey": False}
    # A modifier of -1 matches it pressed or not.
    return all(event.get(key, False) in (-1, value) for key, value in wanted.items())


def test_the_shortcut_is_free_where_blade_mode_starts():
    data = default_keymap_data()
    in_object_mode = [
        (name, idname, event)
        for name, _, body in data
        if name in KEYMAPS_IN_OBJECT_MODE
        for idname, event, _ in body["items"]
    ]
    assert {name for name, _, _ in in_object_mode} == set(KEYMAPS_IN_OBJECT_MODE)
    assert [(name, idname) for name, idname, event in in_object_mode if takes_the_shortcut(event)] == []
    # The check itself: Edit Mode's Ctrl Shift B is mesh.bevel.
    mesh_items = next(body["items"] for name, _, body in data if name == "Mesh")
    assert [idname for idname, event, _ in mesh_items if takes_the_shortcut(event)] == ["mesh.bevel"]
