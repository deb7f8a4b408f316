"""CreatureSettings.forward_axis: the flight frame along an armature axis the user chose."""

import numpy as np
import pytest

from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.errors import SettingError

from tests.engine.test_build import rotation_about, transformed


def frame(spec):
    return spec.creature_to_world[:3, :3]


def test_the_paper_creatures_own_axis_gives_the_auto_frame():
    auto = build_creature(paper_rig())
    chosen = build_creature(paper_rig(), CreatureSettings(forward_axis="-y"))  # it is modelled facing -Y
    np.testing.assert_allclose(frame(chosen), frame(auto), atol=1e-12)
    assert chosen.source["forward_from"] == "the armature's -Y axis (chosen)"


def test_the_chosen_axis_turns_with_the_armature():
    turn = rotation_about([0, 0, 1], 0.9)
    turned = build_creature(transformed(paper_rig(), turn, np.zeros(3)), CreatureSettings(forward_axis="-y"))
    np.testing.assert_allclose(frame(turned)[:, 0], turn @ [0, -1, 0], atol=1e-9)


def test_backwards_flies_upside_down_and_says_so_and_along_the_wings_is_refused():
    backwards = build_creature(paper_rig(), CreatureSettings(forward_axis="+y"))
    np.testing.assert_allclose(frame(backwards)[:, 0], [0, 1, 0], atol=1e-12)
    assert any("mirrored" in warning for warning in backwards.warnings)
    with pytest.raises(SettingError, match=r"Forward axis \+X of armature .* runs from one wing to the other"):
        build_creature(paper_rig(), CreatureSettings(forward_axis="+x"))
    with pytest.raises(SettingError, match="forward_axis"):
        CreatureSettings(forward_axis="sideways").validate()
