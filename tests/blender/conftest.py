"""Blender tests: Flap enabled once as a real extension, every test on an empty file."""

import bpy
import pytest

from tools.blender_session import enable_extension


def _subclasses(cls):
    found = set()
    stack = [cls]
    while stack:
        for sub in stack.pop().__subclasses__():
            if sub not in found:
                found.add(sub)
                stack.append(sub)
    return found


def blender_state():
    """Everything an add-on's register() can add to Blender and unregister() must remove.

    Compared before the first enable and after a disable, so a leak of any kind fails
    without the test naming Flap's classes. Timers are not listed by bpy, see
    test_registration.py.
    """
    rna_properties = set()
    menu_extensions = {}
    for name in dir(bpy.types):
        cls = getattr(bpy.types, name)
        rna = getattr(cls, "bl_rna", None)
        if rna is not None:
            rna_properties.update((name, prop) for prop in rna.properties.keys())
        # Menu/Panel/Header.append() keeps the original draw first, then the added ones.
        draw_funcs = getattr(getattr(cls, "draw", None), "_draw_funcs", None)
        if draw_funcs and len(draw_funcs) > 1:
            menu_extensions[name] = draw_funcs[1:]
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    return {
        "bpy.types": set(dir(bpy.types)),
        "registered classes": {
            cls for cls in _subclasses(bpy.types.bpy_struct) if getattr(cls, "is_registered", False)
        },
        "RNA properties": rna_properties,
        "menu extensions": menu_extensions,
        "handlers": {
            name: list(handlers)
            for name in dir(bpy.app.handlers)
            if isinstance(handlers := getattr(bpy.app.handlers, name), list)
        },
        "add-on keymap items": [
            (keymap.name, item.idname) for keymap in keyconfig.keymaps for item in keymap.keymap_items
        ],
        "flap operators": dir(bpy.ops.flap),
    }


_STATE_BEFORE_ENABLE = {}


@pytest.fixture(scope="session", autouse=True)
def extension_module():
    """Enable Flap once for the session; the module name, `bl_ext.flap_dev.flap`."""
    _STATE_BEFORE_ENABLE.update(blender_state())
    return enable_extension()


@pytest.fixture(scope="session")
def state_before_enable(extension_module):
    """`blender_state()` as it was before Flap was first enabled."""
    return _STATE_BEFORE_ENABLE


@pytest.fixture(name="blender_state", scope="session")
def _blender_state_fixture():
    """The `blender_state` function, for tests to take snapshots of their own."""
    return blender_state


@pytest.fixture(autouse=True)
def empty_file(extension_module):
    """Start every test from an empty file. `read_homefile` keeps extensions enabled;
    `read_factory_settings` would disable them."""
    bpy.ops.wm.read_homefile(use_empty=True)
