"""flight/stability.py: a creature that would blow up is refused before it flies, naming the joint."""

import pytest

from flap_addon import presets, rig
from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.errors import SpecError
from flap_addon.evolution.run import builtin_creature
from flap_addon.flight import stability
from flap_addon.flight.task import FlightSettings


@pytest.mark.parametrize("preset", ["paper", "default", "quick", "tuned"])
def test_the_builtin_creature_is_stable_and_falls_as_free_fall(preset):
    spec = builtin_creature(presets.settings(preset))
    stability.check_stable(spec)
    rollout = stability._Rollout(spec, FlightSettings())
    assert rollout.run(rollout.square_wave(range(rollout.model.nu))) is None
    assert rollout.run(lambda _time: [0.0] * rollout.model.nu) is None  # held still
    assert stability.free_fall_error(rollout.drop, FlightSettings().gravity) < 1e-9


@pytest.mark.parametrize("settings, joint, how", [
    (CreatureSettings(servo_frequency=300.0), "wing_left_flap", " with its servos held still in vacuum"),
    (CreatureSettings(elastic_frequency=200.0), "tail_pitch", " with its servos held still in vacuum"),
    # held still or driven, as MuJoCo's build rounds (Blender 4.3's Python 3.13 wheel: held)
    (CreatureSettings(servo_armature=0.0), "wing_left_flap",
     "( with its servos held still in vacuum|: driving servo 'wing_left_flap' across its range)"),
])
def test_a_creature_built_to_explode_is_refused_naming_the_joint(settings, joint, how):
    spec = build_creature(paper_rig(), settings)
    with pytest.raises(SpecError, match=rf"not stable{how}.*joint '{joint}' rings at [0-9.e+]+ Hz against what it "
                                        r"moves, where a step of 0.00417 s follows up to about 107 Hz"):
        stability.check_stable(spec)
    with pytest.raises(SpecError, match="not stable"):  # and so through the seam every build goes through
        rig.creature(paper_rig(), settings)


def test_the_ringing_estimate_is_the_servo_against_both_sides():
    """The flap servo is set for 20 Hz against the wing alone, with an armature of 30% of it; the
    rest of the creature, only 1.4 times the wing about that axis and free to move, yields
    to it, so the servo meets less than the wing and rings faster: 29 Hz, well under 107."""
    ringing = stability._Rollout(builtin_creature(presets.settings("paper")), FlightSettings()).ringing()
    assert ringing.startswith("joint 'wing_left_flap' rings at")
    frequency = float(ringing.split(" rings at ")[1].split(" Hz")[0])
    assert 20 < frequency < 40
