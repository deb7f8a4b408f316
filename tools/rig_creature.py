"""A creature file from a glTF rig, built with a preset's creature settings in the real `bpy`.

    .venv/bin/python tools/rig_creature.py ../shared/rigs/quaternius/Alpaking.gltf \\
        --preset natural --out build/natural-rigs/Alpaking.creature.npz

As a user would make it: a factory-empty scene, the rig imported by Blender's own glTF
importer, its armature and skinned meshes read in rest pose by the extension's scene reader
(blender/scene_rig.py `read_rig`, loaded from this checkout as a package, not registered), the
creature built by `flap_addon.creature.build.build_creature` with the preset's `creature`
section (no bone overrides: the panel's defaults, as Flap ▸ Inspect with that preset builds
it), checked stable under the preset's flight settings (flap_addon.flight.stability) and saved
as OUT (for `python -m flap_addon evolve --creature OUT`). Prints the creature's inspection
(masses, wing loading, decisions). docs/runs/rigs/README.md made its rigs' creatures this
way with --preset default.
"""

import argparse
import importlib
import importlib.util
import sys
from dataclasses import fields
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402

from flap_addon import presets, rig  # noqa: E402  (needs the root on sys.path)
from flap_addon.creature.allometry import natural_wingbeat  # noqa: E402
from flap_addon.creature.build import build_creature  # noqa: E402
from flap_addon.creature.inspection import summary_lines  # noqa: E402
from flap_addon.flight.stability import check_stable  # noqa: E402

PACKAGE = "flap_checkout"  # the checkout imported as the package Blender would import, unregistered


def scene_rig_module():
    """blender/scene_rig.py of this checkout (it imports `..flap_addon`: the checkout as a package)."""
    if PACKAGE not in sys.modules:
        spec = importlib.util.spec_from_file_location(PACKAGE, ROOT / "__init__.py",
                                                      submodule_search_locations=[str(ROOT)])
        assert spec is not None and spec.loader is not None
        package = importlib.util.module_from_spec(spec)
        sys.modules[PACKAGE] = package
        spec.loader.exec_module(package)
    return importlib.import_module(f"{PACKAGE}.blender.scene_rig")


def import_gltf(path: Path):
    """A factory-empty scene with the glTF imported; its one armature, made active."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if bpy.ops.import_scene.gltf(filepath=str(path)) != {"FINISHED"}:
        raise SystemExit(f"Blender's glTF importer did not import {path}")
    armatures = [obj for obj in bpy.data.objects if obj.type == "ARMATURE"]
    if len(armatures) != 1:
        raise SystemExit(f"{path} holds {len(armatures)} armatures, not one")
    bpy.context.view_layer.objects.active = armatures[0]
    return armatures[0]


def _plain(value, kind):
    """A dataclass of the checkout package's flap_addon.rig as this process's flap_addon.rig's."""
    return kind(**{field.name: getattr(value, field.name) for field in fields(kind)})


def read_rig(path: Path) -> rig.Rig:
    """The rig of a glTF file, as the extension reads the scene (rest pose, world space)."""
    armature = import_gltf(path)
    read = scene_rig_module().read_rig(bpy.context, armature)
    return rig.Rig(read.name, tuple(_plain(bone, rig.Bone) for bone in read.bones),
                   tuple(_plain(mesh, rig.SkinnedMesh) for mesh in read.meshes), read.up_hint, read.axes)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gltf", type=Path, help="the rig (.gltf or .glb)")
    parser.add_argument("--preset", default="default", help="whose creature (and flight) settings (default: default)")
    parser.add_argument("--out", type=Path, required=True, help="the creature file to write (.creature.npz)")
    args = parser.parse_args(argv)
    if not args.gltf.is_file():
        raise SystemExit(f"No rig at {args.gltf}")
    settings = presets.settings(args.preset)
    spec = build_creature(read_rig(args.gltf), settings.creature)
    print(f"{args.gltf.name}, preset '{args.preset}' (creature settings {presets.load(args.preset).get('creature', {})}):")
    for line in summary_lines(spec):
        print(f"  {line}")
    flight = settings.flight
    print(f"  Natural wingbeat: {natural_wingbeat(spec, flight.gravity, flight.air_density):.2f} Hz (allometric, "
          f"creature.allometry); servo frequency {settings.creature.servo_frequency:g} Hz")
    check_stable(spec, settings.flight)  # a SpecError names the joint that blows up
    print(f"  Stable under preset '{args.preset}''s flight settings (servos held and driven, in vacuum)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    spec.save(args.out)
    print(f"Written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
