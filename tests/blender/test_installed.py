"""The built zip as a user installs it (the real Blender lane, `make test-blender`).

There Flap is `bl_ext.user_default.flap`, installed from build/extension/ by Blender's own
`blender --command extension install-file`, and its engine runs on the MuJoCo of the wheel
bundled in the zip, which Blender unpacked into its extensions' site-packages. With the
PyPI `bpy` module the development copy is under test, with the environment's MuJoCo, and
these tests are skipped.
"""

import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

import bpy
import pytest

ROOT = Path(__file__).resolve().parents[2]
INSTALLED_MODULE = "bl_ext.user_default.flap"


@pytest.fixture
def installed(extension_module):
    if extension_module != INSTALLED_MODULE:
        pytest.skip(f"{extension_module} (the development copy) is under test, not an installed zip")
    package = Path(importlib.import_module(extension_module).__file__).parent
    return package, tomllib.loads((package / "blender_manifest.toml").read_text(encoding="utf-8"))


def test_mujoco_is_the_bundled_wheel(installed, capsys):
    package, manifest = installed
    mujoco = importlib.import_module(f"{INSTALLED_MODULE}.flap_addon.flight.mujoco_model").mujoco
    site_packages = Path(bpy.utils.user_resource("EXTENSIONS"), ".local", "lib",
                         "python{}.{}".format(*sys.version_info[:2]), "site-packages")
    assert Path(mujoco.__file__).is_relative_to(site_packages)
    tag = "cp{}{}".format(*sys.version_info[:2])
    wheels = sorted(path.name for path in (package / "wheels").glob(f"*-{tag}-*.whl"))
    assert wheels == [f"mujoco_core-{mujoco.__version__}-{tag}-{tag}-"
                      "manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl"]
    assert f"./wheels/{wheels[0]}" in manifest["wheels"]

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/>"
                                           "<geom size='0.1'/></body></worldbody></mujoco>")
    data = mujoco.MjData(model)
    for _ in range(10):
        mujoco.mj_step(model, data)
    assert data.qvel[2] == pytest.approx(-9.81 * 10 * model.opt.timestep, rel=1e-6)  # free fall
    with capsys.disabled():
        print(f"\nmujoco {mujoco.__version__} from {wheels[0]}, in Blender {bpy.app.version_string} "
              f"(Python {sys.version.split()[0]})")


def test_the_compiled_kernel_loads_from_the_installed_extension(installed):
    """The zip carries the Linux library where compiled_aero looks, and it loads beside the
    bundled MuJoCo: flights under kernel "compiled" get it, not numpy."""
    package, _manifest = installed
    compiled_aero = importlib.import_module(f"{INSTALLED_MODULE}.flap_addon.flight.compiled_aero")
    assert compiled_aero.unavailable() is None
    path = compiled_aero.load().path
    assert path == package / "flap_addon" / "flight" / "kernel" / "flap_aero-linux-x64.so"
    # the file this process mapped: the installed copy, not the checkout's (tests/engine's)
    mapped = {fields[5] for fields in (line.split(maxsplit=5) for line in
                                       Path("/proc/self/maps").read_text().splitlines()) if len(fields) == 6}
    assert str(path.resolve()) in mapped


def test_the_installed_files_are_this_checkouts(installed):
    """A stale install (a zip built before the last change) would test old code."""
    package, _manifest = installed
    files = [path for path in package.rglob("*") if path.is_file()
             and "__pycache__" not in path.parts and path.parts[len(package.parts)] != "wheels"
             and path.name != "blender_manifest.toml"]  # the build adds the wheels to it
    assert any(path.name == "scene_rig.py" for path in files)
    differ = [str(rel) for rel in (path.relative_to(package) for path in files)
              if not (ROOT / rel).is_file() or (ROOT / rel).read_bytes() != (package / rel).read_bytes()]
    assert differ == []


HEADLESS = "import bpy; bpy.ops.flap.evolve(); bpy.ops.flap.bake(); bpy.ops.wm.save_mainfile()"


def test_the_headless_command_evolves_bakes_and_saves(installed, tmp_path):
    """`blender -b rig.blend --python-expr "…evolve(); …bake(); …save_mainfile()"`, as a farm runs it."""
    bpy.ops.flap.add_creature()
    flap = bpy.context.scene.flap
    flap.preset, flap.population, flap.duration, flap.generations = "quick", 6, 0.5, 2
    rig = tmp_path / "rig.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(rig))
    result = subprocess.run([bpy.app.binary_path, "-b", str(rig), "--python-expr", HEADLESS],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    generations = [line.split()[1] for line in result.stdout.splitlines() if line.startswith("generation")]
    assert generations == ["0", "1"]
    bpy.ops.wm.open_mainfile(filepath=str(rig))
    armature = bpy.data.objects["FlapCreatureRig"]
    assert armature.flap_run is not None and armature.animation_data.action.name.startswith("Flap Flight")
