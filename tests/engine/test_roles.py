"""Role detection on rigs built as plain arrays (no Blender)."""

import dataclasses

import numpy as np
import pytest

from flap_addon.creature.paper_creature import paper_rig
from flap_addon.creature.roles import detect_roles, name_tokens, role_word, side_word
from flap_addon.errors import RigError
from flap_addon.rig import Bone


@pytest.mark.parametrize("name, tokens", [
    ("DEF-wingUpper.L.001", ["wing", "upper", "l", "001"]),
    ("LeftWing", ["left", "wing"]),
    ("LWing", ["l", "wing"]),
    ("mixamorig:Neck", ["neck"]),
    ("wing_R", ["wing", "r"]),
    ("spine.003", ["spine", "003"]),
])
def test_name_tokens(name, tokens):
    assert name_tokens(name) == tokens


@pytest.mark.parametrize("name, role", [
    ("wing.L", "wing"), ("Wing_Root.R", "wing"), ("forehead", "head"), ("Neck", "head"),
    ("tail_feather.001", "tail"), ("spine.002", "body"), ("Hips", "body"), ("upper_arm.L", None),
    ("finger_01_L", None), ("feather_primary", None),
])
def test_role_words(name, role):
    assert role_word(name) == role


@pytest.mark.parametrize("name, side", [
    ("wing.L", "left"), ("wing_R", "right"), ("LeftWing2", "left"), ("wingRight", "right"),
    ("L_wing", "left"), ("wing", None), ("wing.001", None), ("Lower_R", "right"),
])
def test_side_words(name, side):
    assert side_word(name) == side


def renamed(rig, names):
    """The rig with bones renamed (parents follow)."""
    bones = tuple(dataclasses.replace(b, name=names.get(b.name, b.name),
                                      parent=names.get(b.parent, b.parent)) for b in rig.bones)
    return dataclasses.replace(rig, bones=bones)


def test_paper_creature_roles():
    roles = detect_roles(paper_rig())
    assert roles.bones == {"body": ("body",), "head": ("head",), "tail": ("tail",),
                           "wing_left": ("wing.L",), "wing_right": ("wing.R",)}
    assert roles.roots["wing_left"] == "wing.L"
    assert roles.found_by["wing_left"] == "name"


def test_sides_by_position_follow_the_rigs_up():
    rig = renamed(paper_rig(), {"wing.L": "wing_a", "wing.R": "wing_b"})
    roles = detect_roles(rig)
    assert roles.bones["wing_left"] == ("wing_a",)  # +X is left for a creature facing -Y, Z up
    assert "side by position" in roles.found_by["wing_left"]
    upside_down = dataclasses.replace(rig, up_hint=np.array([0.0, 0.0, -1.0]))
    assert detect_roles(upside_down).bones["wing_left"] == ("wing_b",)


def test_wings_by_skinned_area_when_no_bone_says_wing():
    rig = renamed(paper_rig(), {"wing.L": "arm.L", "wing.R": "arm.R"})
    roles = detect_roles(rig)
    assert roles.bones["wing_left"] == ("arm.L",)
    assert roles.bones["wing_right"] == ("arm.R",)
    assert roles.found_by["wing_left"] == "skinned area"


def test_an_override_takes_the_bone_and_its_chain():
    rig = renamed(paper_rig(), {"head": "nub"})  # no head word any more
    with pytest.raises(RigError, match="No head found"):
        detect_roles(rig)
    roles = detect_roles(rig, {"head": "nub"})
    assert roles.bones["head"] == ("nub",)
    assert roles.found_by["head"] == "override 'nub'"


def test_override_of_a_missing_bone_names_it():
    with pytest.raises(RigError, match="Head override: bone 'skull' does not exist in armature"):
        detect_roles(paper_rig(), {"head": "skull"})


def test_non_deform_bones_are_skipped_but_keep_the_chain():
    rig = paper_rig()
    control = Bone("ctrl_wing.L", "body", rig.bones[3].head, rig.bones[3].tail, deform=False)
    bones = list(rig.bones)
    bones[3] = dataclasses.replace(bones[3], name="wing_tip.L", parent="ctrl_wing.L")
    rig = dataclasses.replace(rig, bones=tuple(bones) + (control,))
    roles = detect_roles(rig)
    assert roles.bones["wing_left"] == ("wing_tip.L",)
    assert "ctrl_wing.L" not in roles.role_of_bone()


def test_only_one_wing_names_the_missing_side():
    rig = renamed(paper_rig(), {"wing.R": "arm.R"})
    with pytest.raises(RigError, match=r"Only one wing found .*left wing \(wing.L\), no right wing"):
        detect_roles(rig)
