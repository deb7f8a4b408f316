"""Blender tests: Flap enabled once as a real extension, every test on an empty file.

Which Flap: in the real Blender program with Flap installed in the user repository
(`make test-blender` installs the built zip there), the installed copy,
`bl_ext.user_default.flap`, with the MuJoCo of its bundled wheel; otherwise (the PyPI
`bpy` module) the development copy, `bl_ext.flap_dev.flap` (tools/blender_session.py).
"""

import os

import bpy
import mujoco
import pytest

from tools import blender_session

INSTALLED_MODULE = "bl_ext.user_default.flap"


def _installed():
    """Flap is installed in the real Blender's user repository (never used with `bpy`)."""
    if blender_session.in_bpy_module():
        return False
    for repo in bpy.context.preferences.extensions.repos:
        if repo.module == "user_default" and repo.enabled:
            return os.path.isfile(os.path.join(repo.directory, "flap", "blender_manifest.toml"))
    return False


if _installed():
    MODULE = INSTALLED_MODULE

    def enable_extension():
        """Enable the installed Flap (wheels first, as Blender does) and return its module."""
        return blender_session.enable_module(MODULE)

    def disable_extension():
        blender_session.disable_module(MODULE)
else:
    MODULE = blender_session.MODULE
    enable_extension = blender_session.enable_extension
    disable_extension = blender_session.disable_extension


def pytest_report_header(config):
    return f"Flap under test: {MODULE} (Blender {bpy.app.version_string})"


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
        # process-global: Flap's compiled kernel installs itself there (compiled_aero.py)
        "MuJoCo's passive callback": mujoco.get_mjcb_passive(),
        "MuJoCo's control callback": mujoco.get_mjcb_control(),
    }


_STATE_BEFORE_ENABLE = {}


@pytest.fixture(scope="session", autouse=True)
def extension_module():
    """Enable Flap once for the session; the module name (`MODULE`)."""
    _STATE_BEFORE_ENABLE.update(blender_state())
    return enable_extension()


@pytest.fixture(scope="session")
def flap_session():
    """The (enable, disable) functions for the Flap under test; enable returns `MODULE`."""
    return enable_extension, disable_extension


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
