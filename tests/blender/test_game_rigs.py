"""Downloaded game rigs (Quaternius' flying monsters, ../shared/rigs/quaternius/) become sound creatures.

Each is imported by Blender's own glTF importer, as a user would, and read by the extension's
scene reader with the default settings. These rigs stand upright, facing -Y, and skin most of
their trunk to the neck: once the head took it, a 140 kg head on a 21 g torso that blew up.
"""

from pathlib import Path

import bpy
import numpy as np
import pytest

from tests.blender.test_rigs import flap_module, inspect_lines, roles_of, spec_of

CORPUS = Path(__file__).resolve().parents[2].parent / "shared" / "rigs" / "quaternius"
NAMED_WINGS = ["Alpaking", "Armabee_Evolved", "Demon", "Glub", "Goleling_Evolved", "Squidle"]


def import_rig(name):
    path = CORPUS / f"{name}.gltf"
    if not path.is_file():
        pytest.skip(f"the rig corpus is not at {CORPUS}")
    assert bpy.ops.import_scene.gltf(filepath=str(path)) == {"FINISHED"}
    (armature,) = [obj for obj in bpy.data.objects if obj.type == "ARMATURE"]
    bpy.context.view_layer.objects.active = armature
    return armature


@pytest.mark.parametrize("name", NAMED_WINGS)
def test_a_game_rig_has_its_trunk_as_the_heaviest_body_and_stands_upright(name):
    armature = import_rig(name)
    spec = spec_of(armature)
    masses = {body.name: body.mass for body in spec.bodies}
    assert max(masses, key=masses.get) == "body", masses
    assert min(masses.values()) >= 0.01 * spec.total_mass, masses
    assert "Neck" in roles_of(spec)["body"] and roles_of(spec)["head"] == ["Head"]
    rotation = spec.creature_to_world[:3, :3]
    up, forward = rotation[:, 2], rotation[:, 0]
    np.testing.assert_allclose(up, [0, 0, 1], atol=0.1)  # it flies as it stands, not beak-down
    np.testing.assert_allclose(forward, [0, -1, 0], atol=0.1)  # the way glTF characters face in Blender
    assert not any("mirrored" in warning for warning in spec.warnings), spec.warnings
    lines = inspect_lines()
    assert any(line.startswith("Decided: Neck 'Neck' goes with the body") for line in lines), lines


def test_an_override_that_changes_nothing_says_so_and_a_head_heavier_than_the_trunk_is_refused():
    armature = import_rig("Glub")
    bpy.context.scene.flap.head_bone = "Head"  # what detection found already
    spec = spec_of(armature)
    assert spec.source["found_by"]["head"] == "override 'Head', which changed nothing: detection gave the same bones"
    bpy.context.scene.flap.head_bone = "Neck"  # the head starts at the neck, which carries Glub's trunk
    error = flap_module("flap_addon.errors").RigError
    with pytest.raises(error, match=r"the head \(Neck, Head\) weighs .* more than the body .* the torso must be the "
                                    r"heaviest part\. Set Flap ▸ Roles ▸ Head to a bone further out"):
        spec_of(armature)
