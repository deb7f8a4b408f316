"""CreatureSettings.mass_model: the study's density, a given total, a bird's mass for the wings, or
"auto"; the wing loading the inspection reports; joints set against the lighter of their sides."""

import dataclasses
import math

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.creature import build, mass_model
from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.inspection import summary_lines
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.errors import SettingError


@pytest.fixture(scope="module")
def paper():
    return build_creature(paper_rig())


def shares(spec):
    return np.array([body.mass for body in spec.bodies]) / spec.total_mass


def test_the_paper_creature_has_a_birds_wing_loading_at_the_studys_density(paper):
    loading, area = mass_model.wing_loading(paper.bodies)
    # two 1.2 × 0.4 m wing plates, 1 cm thick: the shadow of each solid is its top face
    assert area == pytest.approx(2 * 1.2 * 0.4 - 0.05, rel=0.06)
    assert loading == pytest.approx(paper.total_mass * 9.80665 / area)
    assert 20 < loading < 25  # 22 N/m², a pigeon's half
    assert any(line.startswith("Wing loading: 22.4 N/m²") for line in summary_lines(paper))
    assert not paper.warnings


def test_a_total_mass_scales_every_body_alike(paper):
    heavier = build_creature(paper_rig(), CreatureSettings(mass_model="total", total_mass=5.0))
    assert heavier.total_mass == pytest.approx(5.0, rel=1e-12)
    np.testing.assert_allclose(shares(heavier), shares(paper), rtol=1e-12)
    factor = 5.0 / paper.total_mass
    for light, heavy in zip(paper.bodies, heavier.bodies):
        # off-diagonal entries of 1e-32 of the diagonal are the rotation's round-off, not a share
        np.testing.assert_allclose(heavy.inertia, light.inertia * factor, rtol=1e-12,
                                   atol=1e-15 * np.abs(heavy.inertia).max())
        np.testing.assert_allclose(heavy.com, light.com, rtol=1e-12, atol=1e-15)
    assert heavier.source["decisions"][-1].startswith("Mass: 5 kg as set (at 100 kg/m³ it would weigh 2.07 kg")
    with pytest.raises(SettingError, match="Mass model 'total' needs a total mass above 0 kg"):
        build_creature(paper_rig(), CreatureSettings(mass_model="total"))


def test_the_animal_model_weighs_a_bird_with_such_wings(paper):
    _, area = mass_model.wing_loading(paper.bodies)
    bird = build_creature(paper_rig(), CreatureSettings(mass_model="animal"))
    assert bird.total_mass == pytest.approx((area / 0.16) ** (1 / 0.72), rel=0.02)
    # real birds: a 0.35 kg pigeon has 0.063 m² of wing, a 10 kg mute swan 0.65 m²
    assert mass_model.animal_mass(0.063) == pytest.approx(0.35, rel=0.25)
    assert mass_model.animal_mass(0.65) == pytest.approx(10.0, rel=0.35)
    loading, _ = mass_model.wing_loading(bird.bodies)
    assert mass_model.wing_loading_warning(loading) is None


def test_auto_keeps_a_light_density_and_weighs_a_heavy_one_at_a_pigeons_wing_loading(paper):
    assert build_creature(paper_rig(), CreatureSettings(mass_model="auto")).total_mass == paper.total_mass
    dense = CreatureSettings(density=3000.0)  # 62 kg of solid plates: 671 N/m²
    stone = build_creature(paper_rig(), dense)
    assert any("Wing loading 671 N/m² is above flying animals' 5-250 N/m²" in w for w in stone.warnings)
    auto = build_creature(paper_rig(), dataclasses.replace(dense, mass_model="auto"))
    assert mass_model.wing_loading(auto.bodies)[0] == pytest.approx(60.0, rel=0.02)
    np.testing.assert_allclose(shares(auto), shares(paper), rtol=1e-9)
    assert not auto.warnings
    assert ("Mass: 5.56 kg, a pigeon's 60 N/m² on 0.908 m² of wings, what flapping here carries (at 3000 kg/m³ "
            "it would weigh 62.1 kg") in auto.source["decisions"][-1]


def test_flaps_default_preset_weighs_by_auto_and_the_paper_preset_by_density():
    assert presets.settings("default").creature.mass_model == "auto"
    assert presets.settings("paper").creature.mass_model == "density"
    assert CreatureSettings().mass_model == "density"  # and so a run stored before the setting existed


def test_a_joint_is_set_against_the_lighter_of_its_sides(paper):
    """Over a 1,000-times heavier head, the head joint's spring is set by what it moves: the rest."""
    head = paper.body("head")
    axis = np.array([0.0, -1.0, 0.0])
    own = build._moment_about_axis(head, axis)
    assert build._moved_moment(paper.bodies, head, axis) == own  # the paper creature: its head is lighter
    heavy = dataclasses.replace(head, mass=head.mass * 1000, inertia=head.inertia * 1000)
    bodies = tuple(heavy if body is head else body for body in paper.bodies)
    rest = sum(build._moment_about_point(other, other.pos - head.pos, axis) for other in bodies if other is not heavy)
    assert build._moved_moment(bodies, heavy, axis) == rest < build._moment_about_axis(heavy, axis)
    # the rest about the head's pitch axis: the torso's own moment and its mass times its distance squared
    torso = paper.body("body")
    lever = -head.pos  # from the head joint to the torso's centre of mass
    torso_part = axis @ (torso.inertia + torso.mass * (lever @ lever * np.eye(3) - np.outer(lever, lever))) @ axis
    assert rest > torso_part > 0
    omega = 2 * math.pi * CreatureSettings().elastic_frequency
    joints = {j.name: j for j in paper.joints}
    assert joints["head_pitch"].stiffness == pytest.approx(own * omega**2, rel=1e-12)


def test_where_a_model_sets_the_mass_each_wing_gets_at_least_five_percent():
    """A game rig's thin wings on a solid trunk are 2% of it at one density: too light for their
    area under explicit drag. Raised to 5% each, the torso and head give the difference alike."""
    factors = mass_model.factors({"body": 95.0, "head": 1.0, "wing_left": 2.0, "wing_right": 2.0}, target=10.0)
    masses = {"body": 95.0 * factors["body"], "head": 1.0 * factors["head"],
              "wing_left": 2.0 * factors["wing_left"], "wing_right": 2.0 * factors["wing_right"]}
    assert masses["wing_left"] == masses["wing_right"] == pytest.approx(0.5)
    assert sum(masses.values()) == pytest.approx(10.0)
    assert masses["body"] / masses["head"] == pytest.approx(95.0)
    heavy_wings = mass_model.factors({"body": 6.0, "wing_left": 2.0, "wing_right": 2.0}, target=5.0)
    assert set(heavy_wings.values()) == {0.5}  # wings over 5% keep the density's shares
