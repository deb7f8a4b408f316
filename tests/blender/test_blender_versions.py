"""What differs between the Blenders Flap supports (4.2 LTS to 5.3, `make test-matrix`), told
apart by feature, never by version number."""

import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import bpy
import mujoco

from tools import blender_session

ROOT = Path(__file__).resolve().parents[2]


def test_the_bpy_module_is_told_from_the_blender_program():
    """4.2's bpy module has no `bpy.app.module` (4.4 added it); tests that start a Blender of their own (a
    Python that imports bpy, or the program) must still know which one they are in."""
    if blender_session.in_bpy_module():
        assert not bpy.app.binary_path  # the module has no program to start
        done = subprocess.run([sys.executable, "-c", "import bpy; print(bpy.app.version_string)"],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0 and bpy.app.version_string in done.stdout, done.stderr
    else:
        done = subprocess.run([bpy.app.binary_path, "--version"], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0 and bpy.app.version_string in done.stdout


def _file_path_properties():
    """(operator, property) of every FILE_PATH string property of Flap's operators."""
    found = set()
    for name in dir(bpy.ops.flap):
        for prop in getattr(bpy.ops.flap, name).get_rna_type().properties:
            if prop.type == "STRING" and prop.subtype == "FILE_PATH":
                found.add((name, prop.identifier))
    return found


def test_file_path_properties_take_blend_relative_paths_on_every_blender():
    """4.5 and newer warn about a '//' path unless the property declares it takes one; 4.2
    drops a property given that option, so each is still there, declared where Blender can."""
    assert _file_path_properties() == {("apply_preset", "filepath"), ("export_mjcf", "filepath")}
    for name, identifier in _file_path_properties():
        prop = getattr(bpy.ops.flap, name).get_rna_type().properties[identifier]
        assert getattr(prop, "is_path_supports_blend_relative", True), (name, identifier)


def test_blend_relative_paths_are_resolved_without_a_warning(tmp_path):
    bpy.ops.flap.add_creature()
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "creature.blend"))
    shutil.copy(ROOT / "presets" / "quick.json", tmp_path / "mine.json")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert bpy.ops.flap.export_mjcf(filepath="//creature.xml") == {"FINISHED"}
        assert bpy.ops.flap.apply_preset(filepath="//mine.json") == {"FINISHED"}
    assert [str(warning.message) for warning in caught] == []
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "creature.xml")).nbody == 6
    assert Path(bpy.context.scene.flap.preset) == tmp_path / "mine.json"
