"""Flap registers as an extension and unregisters without leaving anything behind."""

import importlib
from contextlib import contextmanager

import bpy
import mujoco


def test_settings_live_at_scene_flap():
    settings_type = bpy.types.Scene.bl_rna.properties["flap"].fixed_type
    assert settings_type.identifier == "FlapSettings"
    assert bpy.context.scene.flap.armature is None


def test_enable_is_idempotent(extension_module, flap_session):
    enable_extension, _disable = flap_session
    repos = bpy.context.preferences.extensions.repos
    count = len(repos)
    assert enable_extension() == extension_module
    assert len(repos) == count
    repo_module = extension_module.split(".")[1]  # bl_ext.<repo>.flap
    assert [repo.module for repo in repos].count(repo_module) == 1


@contextmanager
def _recording_timers():
    """bpy cannot list its timers, so record the ones registered meanwhile."""
    registered = []
    original = bpy.app.timers.register

    def register(function, *args, **kwargs):
        registered.append(function)
        return original(function, *args, **kwargs)

    bpy.app.timers.register = register
    try:
        yield registered
    finally:
        bpy.app.timers.register = original


def _assert_nothing_left(state_before_enable, state):
    assert not hasattr(bpy.types.Scene, "flap")
    assert [name for name in dir(bpy.types) if name.startswith("FLAP_")] == []
    assert dir(bpy.ops.flap) == []
    for key in state_before_enable:  # one at a time, so pytest's diff shows what leaked
        assert state[key] == state_before_enable[key], f"{key} differ"


def test_disable_leaves_nothing_behind(blender_state, state_before_enable, flap_session, extension_module):
    enable_extension, disable_extension = flap_session
    try:
        disable_extension()
        _assert_nothing_left(state_before_enable, blender_state())

        with _recording_timers() as timers:
            enable_extension()
            assert hasattr(bpy.types.Scene, "flap")
            # a flight under the compiled kernel installs MuJoCo's passive and control callbacks
            kernel = importlib.import_module(f"{extension_module}.flap_addon.flight.compiled_aero").load()
            assert mujoco.get_mjcb_passive() is kernel.passive and mujoco.get_mjcb_control() is kernel.control
            disable_extension()
        _assert_nothing_left(state_before_enable, blender_state())
        assert [timer for timer in timers if bpy.app.timers.is_registered(timer)] == []
    finally:
        enable_extension()
    assert bpy.context.scene.flap.armature is None
