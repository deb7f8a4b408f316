"""Real rigs built in Blender: Flap finds the roles, the bodies and the flight frame.

Each rig is built with bpy (tests/blender/rig_factory.py), read by the extension's own
scene reader, and run through the real `flap.inspect` operator. A creature faces -Y with
Z up and its left on +X, unless the armature object is turned.
"""

import importlib
import math

import addon_utils
import bpy
import numpy as np
import pytest

from tests.blender import rig_factory as rigs

ROLES = ("body", "head", "tail", "wing_left", "wing_right")
TIGHT = 2e-6  # relative: Blender keeps vertex positions in float32

# The bird of test 2: armature moved, turned 90° about Z, scaled 2; its meshes moved otherwise.
MOVED_LOCATION, MOVED_TURN, MOVED_SCALE = (3.0, -2.0, 5.0), math.radians(90), 2.0


def moved_bird(extra_mesh=False):
    return rigs.bird(
        "Moved", naming=rigs.side_camel, location=MOVED_LOCATION, rotation=(0, 0, MOVED_TURN), scale=MOVED_SCALE,
        mesh_transform=dict(location=(1.0, 0.5, -1.0), rotation=(0.3, 0.0, 0.5), parent=True),  # parented
        arms_transform=dict(location=(-2.0, 1.0, 0.0), rotation=(0.0, 0.2, -0.7), scale=0.5),  # not parented
        extra_mesh=extra_mesh,
    )


def flap_module(name):
    """A module of the enabled extension, `bl_ext.<repo>.flap` (imported lazily: the conftest
    enables it first, the installed or the development copy)."""
    (package,) = [addon.module for addon in bpy.context.preferences.addons
                  if addon.module.startswith("bl_ext.") and addon.module.endswith(".flap")]
    return importlib.import_module(f"{package}.{name}")


# --- helpers ------------------------------------------------------------------------


@pytest.fixture(autouse=True)
def at_the_density(empty_file):
    """These rigs' masses are checked against their boxes at the density (the default preset's
    Auto would lighten the bird, 96 N/m², to a pigeon's 60), and their wings where they are
    modelled (Balance would turn them: test_wing_sweep, test_game_rigs)."""
    as_modelled_at_the_density()


def as_modelled_at_the_density():
    bpy.context.scene.flap.mass_model = "density"
    bpy.context.scene.flap.wing_sweep = "rest"


def spec_of(armature=None):
    if armature is not None:
        bpy.context.scene.flap.armature = armature
    found, spec = flap_module("blender.scene_rig").creature_from_scene(bpy.context)
    if armature is not None:
        assert found == armature
    return spec


def roles_of(spec):
    return {role: sorted(bones) for role, bones in spec.source["roles"].items()}


def axes(spec):
    rotation = spec.creature_to_world[:3, :3]
    return rotation[:, 0], rotation[:, 1], rotation[:, 2]


def assert_frame(spec, forward, left, up, within=0.99):
    found = dict(zip(("forward", "left", "up"), axes(spec)))
    wanted = {"forward": forward, "left": left, "up": up}
    for name, axis in wanted.items():
        axis = np.asarray(axis, float) / np.linalg.norm(axis)
        assert found[name] @ axis > within, f"{name} is {np.round(found[name], 4)}, expected {axis}"
    rotation = spec.creature_to_world[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
    assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-9)


def assert_bodies_match(spec, creature):
    """Every role is one body made of exactly its parts: triangle count, area and mass."""
    assert sorted(b.name for b in spec.bodies) == sorted(creature.parts)
    for role in creature.parts:
        body = spec.body(role)
        assert sorted(body.bones) == creature.roles[role], role
        assert body.surface.count == creature.triangles(role), role
        assert body.surface.areas.sum() == pytest.approx(creature.area(role), rel=TIGHT), role
        assert body.mass == pytest.approx(creature.mass(role), rel=TIGHT), role


def inspect_lines():
    """Run the real operator; it must finish and fill the panel's inspection lines."""
    assert bpy.ops.flap.inspect() == {"FINISHED"}
    lines = [line.text for line in bpy.context.scene.flap.inspection]
    assert lines, "flap.inspect filled no inspection lines"
    return lines


def assert_inspection_names_roles(lines, creature):
    labels = {"body": "Body", "head": "Head", "tail": "Tail", "wing_left": "Left wing",
              "wing_right": "Right wing"}
    for role in creature.parts:
        line = next((text for text in lines if text.startswith(labels[role] + ":")), None)
        assert line is not None, f"no '{labels[role]}' line in {lines}"
        for bone in creature.roles[role]:
            assert bone in line, (bone, line)


# --- 1. a bird: wing chains, arm chains beside them, spine pointing up ---------------


def test_bird_with_wing_chains_arms_and_upright_spine():
    creature = rigs.bird()
    spec = spec_of()  # the active armature

    assert roles_of(spec) == creature.roles == {
        "body": sorted(["hips", "spine", "chest", "neck", "arm_L", "hand_L", "finger_01_L", "arm_R", "hand_R",
                        "finger_01_R"]),
        "head": ["head"],  # the neck goes with the body
        "tail": ["tail_01", "tail_02"],
        "wing_left": ["wing_fore_L", "wing_hand_L", "wing_upper_L"],
        "wing_right": ["wing_fore_R", "wing_hand_R", "wing_upper_R"],
    }
    assert spec.source["roots"]["wing_left"] == "wing_upper_L"
    assert spec.source["roots"] == creature.roots
    assert spec.source["found_by"]["wing_left"] == "name"
    assert spec.source["found_by"]["wing_right"] == "name"
    assert_frame(spec, forward=(0, -1, 0), left=(1, 0, 0), up=(0, 0, 1))
    assert spec.source["forward_from"] == "torso long axis"  # not the upright spine bones
    assert spec.warnings == ()

    # The whole wing chain is one body: every triangle of the wing box, none elsewhere.
    assert_bodies_match(spec, creature)
    for role in ("wing_left", "wing_right"):
        assert spec.body(role).mass_model == "solid"
        assert spec.body(role).mass == pytest.approx(rigs.DENSITY * 1.2 * 0.4 * 0.02, rel=TIGHT)
        assert spec.body(role).surface.areas.sum() == pytest.approx(2 * (1.2 * 0.4 + 1.2 * 0.02 + 0.4 * 0.02),
                                                                     rel=TIGHT)
    # The arms (their own mesh object) are in the body; the unskinned prop is not anywhere.
    assert spec.body("body").mass == pytest.approx(rigs.DENSITY * (0.3 * 0.8 * 0.3 + 2 * 0.2 * 0.12 * 0.06),
                                                   rel=TIGHT)
    assert sorted(spec.source["meshes"]) == ["BirdArms", "BirdMesh"]
    assert spec.total_mass == pytest.approx(creature.total_mass, rel=TIGHT)
    assert spec.span == pytest.approx(2 * 1.35, rel=TIGHT)
    # The wing joints sit at the heads of the upper wing bones.
    wing_left = spec.body("wing_left")
    np.testing.assert_allclose(spec.creature_to_world[:3, :3] @ wing_left.pos + spec.creature_to_world[:3, 3],
                               (0.15, -0.05, 1.05), atol=1e-9)

    lines = inspect_lines()
    assert_inspection_names_roles(lines, creature)
    assert bpy.context.scene.flap.inspected_armature == "Bird"


# --- 2. Left/Right camelCase, armature and meshes transformed ------------------------


def test_camel_case_sides_and_transformed_objects():
    plain = rigs.bird("Plain", naming=rigs.side_camel, extra_mesh=False)
    unscaled = spec_of(plain.armature)

    location, scale = MOVED_LOCATION, MOVED_SCALE
    moved = moved_bird()
    assert moved.meshes[0].parent == moved.armature and moved.meshes[1].parent is None
    spec = spec_of(moved.armature)
    assert spec.warnings == ()

    assert moved.roles == {
        "body": sorted(["hips", "spine", "chest", "neck", "LeftArm", "LeftHand", "LeftFinger1", "RightArm",
                        "RightHand", "RightFinger1"]),
        "head": ["head"],
        "tail": ["tail_01", "tail_02"],
        "wing_left": ["LeftWing1", "LeftWing2", "LeftWing3"],
        "wing_right": ["RightWing1", "RightWing2", "RightWing3"],
    }
    assert moved.roots["wing_right"] == "RightWing1"
    assert roles_of(unscaled) == plain.roles
    assert roles_of(spec) == moved.roles == plain.roles
    assert spec.source["roots"] == moved.roots
    assert spec.source["found_by"]["wing_left"] == "name"

    turned = rigs.rotation_z(math.degrees(MOVED_TURN))
    assert_frame(unscaled, forward=(0, -1, 0), left=(1, 0, 0), up=(0, 0, 1))
    assert_frame(spec, forward=turned @ (0, -1, 0), left=turned @ (1, 0, 0), up=(0, 0, 1))
    np.testing.assert_allclose(turned @ (0, -1, 0), (1, 0, 0), atol=1e-12)
    np.testing.assert_allclose(axes(spec)[0], turned @ axes(unscaled)[0], atol=1e-6)
    np.testing.assert_allclose(axes(spec)[1], turned @ axes(unscaled)[1], atol=1e-6)
    np.testing.assert_allclose(spec.creature_to_world[:3, 3],
                               np.array(location) + scale * turned @ unscaled.creature_to_world[:3, 3], atol=1e-5)

    # All parts are solids: mass goes with the cube of the scale, span with the scale.
    assert all(b.mass_model == "solid" for b in spec.bodies)
    assert unscaled.total_mass == pytest.approx(plain.total_mass, rel=TIGHT)
    # The moved mesh's vertices were rotated into its own frame and rounded to float32 there:
    # the thin wing boxes (2 cm) lose a few parts per million of their volume.
    moved_tolerance = 2e-5
    assert spec.total_mass == pytest.approx(scale**3 * unscaled.total_mass, rel=moved_tolerance)
    for role in ROLES:
        assert spec.body(role).mass == pytest.approx(scale**3 * unscaled.body(role).mass, rel=moved_tolerance)
        assert spec.body(role).surface.areas.sum() == pytest.approx(
            scale**2 * unscaled.body(role).surface.areas.sum(), rel=moved_tolerance)
    assert spec.span == pytest.approx(scale * unscaled.span, rel=moved_tolerance)
    assert unscaled.span == pytest.approx(2.7, rel=TIGHT)

    lines = inspect_lines()
    assert_inspection_names_roles(lines, moved)
    assert bpy.context.scene.flap.inspected_armature == "Moved"


# --- 3. wing bones naming no side: sides by position ---------------------------------


@pytest.mark.parametrize("turn", [0, 180])
@pytest.mark.parametrize("on_left", ["wing", "wing_b"])
def test_wing_sides_by_position(turn, on_left):
    chains = {"wing": ("wing", "wing.001"), "wing_b": ("wing_b", "wing_b.001")}
    on_right = "wing_b" if on_left == "wing" else "wing"
    creature = rigs.unnamed_wings(left_chain=chains[on_left], right_chain=chains[on_right],
                                  rotation=(0, 0, math.radians(turn)))
    spec = spec_of()
    assert spec.warnings == ()

    assert roles_of(spec) == creature.roles
    assert spec.source["roles"]["wing_left"][0] == on_left  # the chain on the armature's +X
    assert spec.source["roots"] == creature.roots
    assert "side by position" in spec.source["found_by"]["wing_left"]
    assert "side by position" in spec.source["found_by"]["wing_right"]
    turned = rigs.rotation_z(turn)
    assert_frame(spec, forward=turned @ (0, -1, 0), left=turned @ (1, 0, 0), up=(0, 0, 1))
    if turn == 180:  # the creature's left is now world -X
        assert axes(spec)[1] @ (-1, 0, 0) > 0.99
        wing_left_com = spec.creature_to_world[:3, :3] @ (spec.body("wing_left").pos + spec.body("wing_left").com)
        assert (wing_left_com + spec.creature_to_world[:3, 3])[0] < -0.3
    assert_bodies_match(spec, creature)

    assert_inspection_names_roles(inspect_lines(), creature)


# --- 4. a bat: no bone named wing, a membrane found by skinned area ------------------


def test_bat_wings_found_by_skinned_area_are_shells():
    creature = rigs.bat()
    spec = spec_of()
    assert spec.warnings == ()

    assert roles_of(spec) == creature.roles
    assert spec.source["roots"] == creature.roots
    assert "tail" not in spec.source["roles"]
    for role in ("wing_left", "wing_right"):
        assert "skinned area" in spec.source["found_by"][role]
        wing = spec.body(role)
        assert "shell" in wing.mass_model
        area = 1.05 * 0.7
        assert wing.surface.areas.sum() == pytest.approx(area, rel=TIGHT)
        assert wing.mass == pytest.approx(rigs.DENSITY * rigs.SHEET_THICKNESS * area, rel=TIGHT)
    assert spec.body("body").mass_model == "solid"
    assert_frame(spec, forward=(0, -1, 0), left=(1, 0, 0), up=(0, 0, 1))
    assert_bodies_match(spec, creature)
    assert spec.span == pytest.approx(2.4, rel=TIGHT)

    # The sheet thickness setting scales the shells only.
    bpy.context.scene.flap.shell_thickness = 0.02
    thicker = spec_of()
    assert thicker.body("wing_left").mass == pytest.approx(2 * spec.body("wing_left").mass, rel=1e-6)
    assert thicker.body("body").mass == pytest.approx(spec.body("body").mass, rel=TIGHT)
    bpy.context.scene.flap.shell_thickness = rigs.SHEET_THICKNESS

    assert_inspection_names_roles(inspect_lines(), creature)


# --- 5. through Blender's glTF exporter and importer ---------------------------------


@pytest.fixture
def gltf():
    """Blender's glTF add-on enabled (the bpy module has it on already; left as found)."""
    _default, was_loaded = addon_utils.check("io_scene_gltf2")
    addon_utils.enable("io_scene_gltf2", default_set=True)
    yield
    if not was_loaded:
        addon_utils.disable("io_scene_gltf2", default_set=True)


@pytest.mark.parametrize("build, shading, bone_heuristic", [
    pytest.param(rigs.bird, "smooth", "BLENDER", id="bird-smooth-BLENDER"),
    pytest.param(rigs.bird, "smooth", "TEMPERANCE", id="bird-smooth-TEMPERANCE"),
    pytest.param(lambda: moved_bird(extra_mesh=True), "smooth", "FORTUNE", id="moved-bird-smooth-FORTUNE"),
    pytest.param(rigs.bird, "flat", "BLENDER", id="bird-flat-BLENDER"),
])
def test_gltf_round_trip_keeps_roles_frame_and_masses(gltf, tmp_path, build, shading, bone_heuristic):
    """Blender's glTF importer re-orients the bones (per `bone_heuristic`), parents the
    meshes to the armature and, for flat shading, splits every face's corners."""
    creature = build()
    for mesh in bpy.data.meshes:
        mesh.shade_smooth() if shading == "smooth" else mesh.shade_flat()
    before = spec_of(creature.armature)
    path = tmp_path / "bird.glb"
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB")
    assert path.stat().st_size > 0

    bpy.ops.wm.read_homefile(use_empty=True)
    as_modelled_at_the_density()  # the new file's scene has the panel's defaults again
    assert len(bpy.data.objects) == 0
    bpy.ops.import_scene.gltf(filepath=str(path), bone_heuristic=bone_heuristic)
    armatures = [obj for obj in bpy.context.scene.objects if obj.type == "ARMATURE"]
    assert len(armatures) == 1
    after = spec_of(armatures[0])
    assert after.warnings == ()

    assert roles_of(after) == roles_of(before)
    assert after.source["roots"] == before.source["roots"]
    for found, wanted in zip(axes(after), axes(before)):
        assert found @ wanted > 0.999, (found, wanted)
    assert sorted(b.name for b in after.bodies) == sorted(b.name for b in before.bodies)
    for body in before.bodies:
        imported = after.body(body.name)
        assert imported.mass_model == body.mass_model, body.name
        assert imported.mass == pytest.approx(body.mass, rel=1e-3), body.name
        assert imported.surface.areas.sum() == pytest.approx(body.surface.areas.sum(), rel=1e-3), body.name
    assert after.span == pytest.approx(before.span, rel=1e-3)

    assert_inspection_names_roles(inspect_lines(), creature)


def test_edge_split_modifier_keeps_solids_solid():
    """The rig is read from the evaluated mesh: an Edge Split modifier (before the Armature
    modifier) splits the boxes' corners without changing their shape or weights."""
    creature = rigs.bird()
    creature.meshes[0].modifiers.new("Split", "EDGE_SPLIT")
    creature.meshes[0].modifiers.move(1, 0)
    assert [m.type for m in creature.meshes[0].modifiers] == ["EDGE_SPLIT", "ARMATURE"]
    spec = spec_of()
    assert roles_of(spec) == creature.roles
    for role in ROLES:
        assert spec.body(role).mass_model == "solid", role
        assert spec.body(role).mass == pytest.approx(creature.mass(role), rel=TIGHT), role


# --- 6. the user's overrides ---------------------------------------------------------


def test_head_override_names_a_bone_detection_missed():
    creature = rigs.bird(rename={"neck": "throat", "head": "cranium"}, extra_mesh=False)
    settings = bpy.context.scene.flap
    settings.tail_bone = ""  # empty: the tail is still detected from its names

    with pytest.raises(RuntimeError, match="No head found"):
        bpy.ops.flap.inspect()

    settings.head_bone = "cranium"  # the head starts there: the throat above it stays with the body
    spec = spec_of()
    assert roles_of(spec) == creature.roles
    assert roles_of(spec)["head"] == ["cranium"] and "throat" in roles_of(spec)["body"]
    assert spec.source["found_by"]["head"] == "override 'cranium'"
    assert spec.source["found_by"]["tail"] == "name"
    assert spec.source["roots"]["head"] == "cranium"
    assert_frame(spec, forward=(0, -1, 0), left=(1, 0, 0), up=(0, 0, 1))
    assert_bodies_match(spec, creature)
    assert_inspection_names_roles(inspect_lines(), creature)


def test_overrides_win_over_names_deepest_first():
    creature = rigs.bird(extra_mesh=False)
    settings = bpy.context.scene.flap
    settings.tail_bone = ""
    assert roles_of(spec_of()) == creature.roles

    # 'tail_01' is named like a tail, the override makes it body; the deeper tail override
    # (on its child) wins for its own subtree.
    settings.tail_bone = "tail_02"
    settings.body_bone = "tail_01"
    spec = spec_of()
    # tail_02 alone would weigh 0.8% of the bird: under 1%, it stays part of the body, and says so
    assert spec.source["decisions"][-1] == ("The tail (tail_02) would weigh 0.8% of the creature, under 1%: "
                                            "it stays part of the body")
    assert "tail" not in roles_of(spec) and [b.name for b in spec.bodies] == ["body", "head", "wing_left", "wing_right"]
    assert roles_of(spec)["body"] == sorted(creature.roles["body"] + ["tail_01", "tail_02"])
    assert {role: bones for role, bones in roles_of(spec).items() if role not in ("body", "tail")} == {
        role: bones for role, bones in creature.roles.items() if role not in ("body", "tail")}
    assert spec.source["found_by"]["body"] == "override 'tail_01'"
    assert any("The tail (tail_02) would weigh" in line for line in inspect_lines())


def _scene_state():
    armature = bpy.data.objects["Bird"]
    return {
        "objects": sorted((obj.name, obj.type, tuple(map(tuple, obj.matrix_world))) for obj in bpy.data.objects),
        "meshes": sorted((m.name, len(m.vertices), len(m.polygons)) for m in bpy.data.meshes),
        "bones": [(b.name, tuple(b.head_local), tuple(b.tail_local)) for b in armature.data.bones],
        "pose": [(b.name, tuple(b.rotation_quaternion), tuple(b.location)) for b in armature.pose.bones],
        "pose_position": armature.data.pose_position,
        "mode": bpy.context.mode,
        "active": bpy.context.view_layer.objects.active.name,
        "selected": sorted(obj.name for obj in bpy.context.selected_objects),
        "inspection": [line.text for line in bpy.context.scene.flap.inspection],
        "inspected_armature": bpy.context.scene.flap.inspected_armature,
        "overrides": bpy.context.scene.flap.overrides(),
    }


def test_override_naming_a_missing_bone_is_an_error_and_changes_nothing():
    rigs.bird()
    armature = bpy.data.objects["Bird"]
    pose_bone = armature.pose.bones["wing_upper_L"]
    pose_bone.rotation_mode = "QUATERNION"
    pose_bone.rotation_quaternion = (0.9, 0.0, 0.3, 0.0)
    inspect_lines()
    settings = bpy.context.scene.flap
    settings.wing_left_bone = "wing_missing_L"
    state = _scene_state()

    with pytest.raises(RuntimeError) as error:
        bpy.ops.flap.inspect()
    assert "wing_missing_L" in str(error.value)
    assert "does not exist" in str(error.value)
    assert _scene_state() == state
    with pytest.raises(flap_module("flap_addon.errors").RigError, match="wing_missing_L"):
        flap_module("blender.scene_rig").creature_from_scene(bpy.context)
    assert _scene_state() == state
