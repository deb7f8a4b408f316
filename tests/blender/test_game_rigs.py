"""Downloaded game rigs (Quaternius' flying monsters, ../shared/rigs/quaternius/) become sound creatures.

Each is imported by Blender's own glTF importer, as a user would, and read by the extension's
scene reader with the default settings. These rigs stand upright, facing -Y, and skin most of
their trunk to the neck: once the head took it, a 140 kg head on a 21 g torso that blew up.
"""

from pathlib import Path

import bpy
import numpy as np
import pytest

from tests.blender import rig_factory
from tests.blender.test_bake import fcurves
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


def actions_now():
    """Every action's keys, as plain numbers: a bake must leave the game's own as they were."""
    return {action.name: [(curve.data_path, curve.array_index, tuple(point.co[:]) + tuple(point.handle_left[:]))
                          for curve in fcurves(action) for point in curve.keyframe_points]
            for action in bpy.data.actions}


def test_rigifys_bird_metarig_skinned_with_automatic_weights_is_a_sound_bird(tmp_path):
    armature = rig_factory.rigify_bird(tmp_path)
    spec = spec_of(armature)
    masses = {body.name: body.mass for body in spec.bodies}
    assert max(masses, key=masses.get) == "body" and min(masses.values()) >= 0.01 * spec.total_mass, masses
    assert spec.source["roots"]["head"] == "head" and {"neck.001", "neck.002"} <= set(roles_of(spec)["body"])
    assert {"Wing.L", "Wing.001.L", "Wing.002.L"} <= set(roles_of(spec)["wing_left"])
    loading, _area = flap_module("flap_addon.creature.mass_model").wing_loading(spec.bodies)
    assert 5 < loading < 250 and not spec.warnings, (loading, spec.warnings)
    np.testing.assert_allclose(spec.creature_to_world[:3, 2], [0, 0, 1], atol=1e-5)  # its rest pose is 11° nose-up


@pytest.mark.parametrize("name", NAMED_WINGS + ["Hywirl", "Rigify bird"])
def test_two_generations_of_the_default_preset_fly_without_failures_and_bake_facing_plus_x_upright(name, tmp_path):
    armature = rig_factory.rigify_bird(tmp_path) if name == "Rigify bird" else import_rig(name)
    bpy.context.scene.flap.preset = "default"  # this test's (natural, the sidebar's default, flies 1,296 gaits first)
    game_actions = actions_now()
    assert game_actions or name == "Rigify bird", "the rig brings its game animations"
    run_record, scene_rig = flap_module("flap_addon.run_record"), flap_module("blender.scene_rig")
    run_storage = flap_module("blender.run_storage")
    _found, spec = scene_rig.creature_from_scene(bpy.context)
    settings = bpy.context.scene.flap.run_settings(bpy.context)
    assert settings.creature.mass_model == "auto" and settings.evolution.population == 40
    run = flap_module("flap_addon.evolution.run").EvolutionRun.start(tmp_path, spec, settings, seed=0, threads=1)
    stats = [run.step() for _ in range(2)]
    assert [s.failures for s in stats] == [0, 0]  # no explosion, no state MuJoCo had to reset
    run_storage.store_run(armature, run_record.RunRecord.pack(tmp_path))
    at_rest = np.array(armature.matrix_world)
    to_creature = np.linalg.inv(at_rest[:3, :3]) @ spec.creature_to_world[:3, :3]  # the creature's axes, armature's frame
    assert bpy.ops.flap.bake() == {"FINISHED"}
    bpy.context.scene.frame_set(bpy.context.scene.frame_start)
    flying = np.array(armature.matrix_world)[:3, :3] @ to_creature
    np.testing.assert_allclose(flying, np.eye(3), atol=1e-3)  # forward +X, left +Y, up +Z
    after = actions_now()
    assert {key: after[key] for key in game_actions} == game_actions
    assert len(after) == len(game_actions) + 1  # the bake's own action beside them


def test_a_rig_with_no_bone_named_wing_flies_the_largest_skinned_side_chains_as_wings():
    """Hywirl has arms and fingers and no bone named wing: its arms, which carry its wings'
    skin, are the wings, and the inspection says how they were found."""
    spec = spec_of(import_rig("Hywirl"))
    for side, suffix in (("wing_left", ".L"), ("wing_right", ".R")):
        assert spec.source["roots"][side] == f"Shoulder{suffix}"
        assert {f"UpperArm{suffix}", f"LowerArm{suffix}", f"Index3{suffix}"} <= set(roles_of(spec)[side])
        assert spec.source["found_by"][side] == "skinned area"
    assert spec.body("wing_left").mass == pytest.approx(spec.body("wing_right").mass, rel=0.1)
    assert any(line.startswith("Left wing: Shoulder.L") and "[skinned area]" in line for line in inspect_lines())


def test_a_game_rig_flown_at_a_pigeons_span_is_baked_back_at_its_own_size(tmp_path):
    """Physical Span 0.65 m: Alpaking, 4.3 m as modelled (wider with its wings held as it flies
    them, under natural's Balance), is built and flown at 0.65 m, and the bake brings it back:
    the armature keeps its scale, and its torso starts where the simulation started it, scaled
    back into the scene (the scene is the flight's scale model)."""
    armature = import_rig("Alpaking")
    own_span = spec_of(armature).span
    assert own_span > 4.30
    bpy.context.scene.flap.physical_span = 0.65
    spec = spec_of(armature)
    scale = spec.scene_scale
    assert spec.span == pytest.approx(0.65, rel=1e-9) and scale == pytest.approx(0.65 / own_span, rel=1e-6)
    settings = bpy.context.scene.flap.run_settings(bpy.context)
    settings = settings.replace("evolution", population=4, gait_seeds=0).replace("flight", duration=1.0)
    run = flap_module("flap_addon.evolution.run").EvolutionRun.start(tmp_path, spec, settings, seed=0, threads=1)
    run.step()
    flap_module("blender.run_storage").store_run(armature, flap_module("flap_addon.run_record").RunRecord.pack(tmp_path))
    at_rest = np.linalg.inv(np.array(armature.matrix_world))
    torso_in_armature = at_rest @ np.append(spec.creature_to_world[:3, 3] / scale, 1.0)  # the torso's centre of mass
    assert bpy.ops.flap.bake() == {"FINISHED"}
    scene = bpy.context.scene
    scene.frame_set(scene.frame_start)
    flying = np.array(armature.matrix_world)
    np.testing.assert_allclose(np.linalg.det(flying[:3, :3]), 1.0, rtol=1e-5)  # the rig at its own size
    head = spec.body("head")
    started = (np.array(settings.flight.start) * scale - spec.in_creature_frame(head, head.com)) / scale
    np.testing.assert_allclose((flying @ torso_in_armature)[:3], started, atol=1e-3)


@pytest.mark.parametrize("name", ["Alpaking", "Glub"])
def test_the_natural_preset_keeps_a_game_rig_honest_in_vacuum(name):
    """20 random controllers of the natural preset on a game rig, flown 20 s without air, stay
    within HONEST_DRIFT of free fall (at the 8 Hz servos first tried, Alpaking's went 1.6 m)."""
    armature = import_rig(name)
    bpy.context.scene.flap.preset = "natural"
    spec = spec_of(armature)
    flight = bpy.context.scene.flap.run_settings(bpy.context).flight
    assert flight.objective == "natural" and flight.aero == "lift"
    vacuum, controller = flap_module("flap_addon.flight.vacuum"), flap_module("flap_addon.flight.controller")
    genomes = np.random.default_rng(14).uniform(-3, 3, (20, controller.genes(flight)))
    drift = vacuum.vacuum_drift(spec, flight, genomes, threads=2)
    assert np.all(np.isfinite(drift)) and drift.max() < vacuum.HONEST_DRIFT, drift


def test_a_game_rigs_wings_are_levelled_and_swept_to_trim_and_baked_there(tmp_path):
    """Under natural (Wing Pose: Balance) Glub's wings, modelled pitched 54° nose up, 0.76 m behind
    its weight and at its height, are levelled to 20° about their span and turned 49.3° forward at
    the shoulders; at the flight's first frame the baked wing bones lie turned so, and the
    inspection says why."""
    armature = import_rig("Glub")
    bpy.context.scene.flap.preset = "natural"
    assert bpy.context.scene.flap.wing_sweep == "balance"
    spec = spec_of(armature)
    assert np.degrees(spec.wing_sweep) == pytest.approx(49.3, abs=0.05)
    lines = inspect_lines()
    assert "Decided: Wings levelled: each turned about its span from pitched 54.3° and 54.3° nose up as modelled to " \
           "20°, as a flier holds them (a wing pitched more than 25° is held as at rest, and lifts less than it drags); " \
           "their planform 0.92 → 1.5 m², the mass weighed on the first" in lines, lines
    assert "Decided: Wings swept 49.3° forward at the shoulders, so that their centre of area is over the centre of " \
           "mass (before, their centre of area 0.76 m behind the centre of mass and 0.01 m above it)" in lines, lines
    settings = bpy.context.scene.flap.run_settings(bpy.context)
    settings = settings.replace("evolution", population=4, gait_seeds=0).replace("flight", duration=0.5)
    run = flap_module("flap_addon.evolution.run").EvolutionRun.start(tmp_path, spec, settings, seed=0, threads=1)
    run.step()
    flap_module("blender.run_storage").store_run(armature, flap_module("flap_addon.run_record").RunRecord.pack(tmp_path))
    creature_axes = np.linalg.inv(np.array(armature.matrix_world)[:3, :3]) @ spec.creature_to_world[:3, :3]
    creature_axes /= np.linalg.norm(creature_axes, axis=0)
    assert bpy.ops.flap.bake() == {"FINISHED"}
    bpy.context.scene.frame_set(bpy.context.scene.frame_start)
    wing_sweep = flap_module("flap_addon.creature.wing_sweep")
    for body, bone in spec.root_bones().items():
        if body not in wing_sweep.WINGS:
            continue
        posed, rest = (np.array(m)[:3, :3] for m in (armature.pose.bones[bone].matrix, armature.data.bones[bone].matrix_local))
        turned = (posed / np.linalg.norm(posed, axis=0)) @ (rest / np.linalg.norm(rest, axis=0)).T  # armature axes
        expected = creature_axes @ wing_sweep.flown_turn(spec, body) @ creature_axes.T
        np.testing.assert_allclose(turned, expected, atol=2e-3, err_msg=bone)
