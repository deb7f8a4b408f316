"""The natural-flight settings: the natural wingbeat, the wingbeat range, the objective's
factors, the rate inputs, the launch, the reflex, and the vacuum drift that says whether
the physics is honest."""

import dataclasses
import math

import numpy as np
import pytest

from flap_addon.creature.allometry import natural_wingbeat
from flap_addon.errors import SettingError
from flap_addon.evolution.gaits import gait_outputs
from flap_addon.evolution.run import builtin_creature
from flap_addon.flight import controller
from flap_addon.flight.aero_batch import VELOCITY_STAGE, AeroBatch
from flap_addon.flight.objective import natural_factor, servo_power
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.flight.task import FlightSettings
from flap_addon.flight.vacuum import HONEST_DRIFT, vacuum_drift, vacuum_flight
from flap_addon.presets import PresetLibrary

NATURAL = PresetLibrary().settings("natural")


@pytest.fixture(scope="module")
def creature():
    return builtin_creature(NATURAL)


def test_the_natural_wingbeat_is_pennycuicks_for_the_study_creature(creature):
    """2.07 kg, 2.4 m, 0.908 m² of wing: 1.67 Hz (DESIGN.md: about 1.7), and the relation's exponents."""
    assert creature.total_mass == pytest.approx(2.07) and creature.span == pytest.approx(2.4)
    frequency = natural_wingbeat(creature, 9.8, 1.28)
    assert frequency == pytest.approx(1.673, abs=0.001)
    assert natural_wingbeat(creature, 9.8 * 4, 1.28) == pytest.approx(2 * frequency, rel=1e-12)
    assert natural_wingbeat(creature, 9.8, 1.28 * 2 ** (8 / 3)) == pytest.approx(frequency / 2, rel=1e-12)
    assert math.isnan(natural_wingbeat(creature, 9.8, 0.0))


def test_the_wingbeat_range_is_set_from_the_natural_frequency(creature):
    flight = NATURAL.flight
    simulator = FlightSimulator(creature, flight, capacity=2)
    low, high = flight.wingbeat_range
    natural = natural_wingbeat(creature, flight.gravity, flight.air_density)
    genomes = np.array([controller.constant_genome(flight, gait_outputs(flight.controller, [o0] + [0.5] * 5)) for o0 in (0.0, 1.0)])
    flown = simulator.evaluate(genomes, early_stop=False, trace=True)
    frequency = flown.trace["wingbeat"][:, :, 0]
    np.testing.assert_allclose(frequency[:, 0], low * natural, rtol=1e-6)  # (outputs within 1e-9 of 0 and 1)
    np.testing.assert_allclose(frequency[:, 1], high * natural, rtol=1e-6)
    with pytest.raises(SettingError, match="wingbeat_range.*modulated"):
        dataclasses.replace(flight, controller="paper").validate()
    with pytest.raises(SettingError, match="wingbeat_range"):
        dataclasses.replace(flight, wingbeat_range=(2.0, 1.0)).validate()


def test_the_natural_factor_is_graded_and_within_zero_and_one():
    ahead = np.array([[5.0, 0.0, 0.0]] * 4)  # flying head first
    up = np.array([1.0, math.cos(math.radians(60)), 0.0, -1.0])
    still = np.zeros((5, 3))
    factors = natural_factor(up, np.zeros(4), 10.0, ahead, still[:4])
    assert factors[0] == 1.0 and 0 < factors[1] < 1 and factors[-1] == 0.0
    assert np.all(np.diff(factors) <= 0)
    spent = natural_factor(np.ones(3), np.array([0.0, 10.0, 30.0]), 10.0, ahead[:3], still[:3])
    np.testing.assert_allclose(spent, [1.0, 0.5, 0.25])
    # Tail first nothing, sideways half; hovering (under 1 m/s) forgiven in proportion.
    velocities = np.array([[-5.0, 0, 0], [0, 5.0, 0], [0, 0, -5.0], [-0.5, 0, 0], [0, 0, 0]])
    np.testing.assert_allclose(natural_factor(np.ones(5), np.zeros(5), 10.0, velocities, still), [0, 0.5, 0.5, 0.5, 1])
    # Steady: half turning at steady_rate about any axis, a fifth at twice it; no factor at 0.
    spins = np.array([[0.0, 0, 0], [2.0, 0, 0], [0, 0, -2.0], [0, 4.0, 0]])
    np.testing.assert_allclose(natural_factor(np.ones(4), np.zeros(4), 10.0, ahead, spins, steady_rate=2.0),
                               [1.0, 0.5, 0.5, 0.2])
    assert np.array_equal(natural_factor(np.ones(4), np.zeros(4), 10.0, ahead, spins), np.ones(4))
    assert np.array_equal(servo_power(np.array([[2.0, -3.0]]), np.array([[-1.0, -2.0]])), np.array([8.0]))


def test_the_natural_objective_scores_a_flight_below_eq_10(creature):
    """The same flight under both objectives: never more under "natural", less once it flaps."""
    flight = dataclasses.replace(NATURAL.flight, duration=2.0)
    genomes = np.array([controller.constant_genome(flight, gait_outputs(flight.controller, [0.5, a] + [0.5] * 4)) for a in (0.0, 1.0)])
    natural = FlightSimulator(creature, flight, capacity=2).evaluate(genomes, early_stop=False)
    approach = FlightSimulator(creature, dataclasses.replace(flight, objective="approach"),
                               capacity=2).evaluate(genomes, early_stop=False)
    assert np.array_equal(natural.steps, approach.steps) and np.array_equal(natural.closest, approach.closest)
    assert np.all(np.abs(natural.fitness) <= np.abs(approach.fitness))
    assert natural.fitness[1] < 0.9 * approach.fitness[1]  # flapping costs power


def spin_torso(simulator, spin):
    """The creature at its start, level and at rest but for the torso spinning at `spin` (rad/s,
    the free joint's, in the torso's own axes), its sensors read."""
    air, rows = simulator.air, np.arange(1)
    air.reset(rows)
    air.qvel[0, 3:6] = spin
    air.batch.forward(rows, stage=VELOCITY_STAGE)
    return rows


def test_rate_inputs_are_the_torsos_roll_and_pitch_rates(creature):
    """Inputs 10 and 11: the torso spun about its own forward and left axes at known rates."""
    flight = dataclasses.replace(NATURAL.flight, duration=0.5)
    assert controller.input_count(flight) == controller.INPUTS + 3
    simulator = FlightSimulator(creature, flight, capacity=1)
    rows = spin_torso(simulator, (1.5, -0.7, 0.3))
    inputs, _ = simulator._inputs(rows, np.zeros((1, 2)))
    assert inputs.shape == (1, 12)
    np.testing.assert_allclose(inputs[0, 10:12], (1.5, -0.7), rtol=1e-12)


def test_a_launch_starts_the_flight_level_at_its_speed(creature):
    flight = dataclasses.replace(NATURAL.flight, launch_speed=9.0, duration=2 / 60)
    simulator = FlightSimulator(creature, flight, capacity=1)
    flown = simulator.evaluate(controller.constant_genome(flight, gait_outputs(flight.controller, [0.5] * 6)), early_stop=False, trace=True)
    np.testing.assert_array_equal(simulator.launch_velocity, [9.0, 0.0, 0.0])
    moved = flown.trace["com"][1, 0] - flown.trace["com"][0, 0]  # a control step apart
    assert moved[0] == pytest.approx(9.0 / 60, rel=0.05) and abs(moved[1]) < 1e-3
    with pytest.raises(SettingError, match="launch_speed"):
        dataclasses.replace(flight, launch_speed=400.0).validate()


def test_in_vacuum_no_triangle_feels_the_air(creature):
    flight = dataclasses.replace(NATURAL.flight, bluff_drag_coefficient=0.35)
    air = AeroBatch(creature, vacuum_flight(flight), 1, threads=1)
    assert air.surfaces.count > 0 and np.array_equal(air.surfaces.coefficient, np.zeros(air.surfaces.count))


def test_the_study_physics_drifts_in_vacuum_and_the_natural_preset_does_not(creature):
    """DESIGN.md: flown without air, wingbeats at the study's 9.5 Hz push the centre of mass
    metres off free fall at 4 substeps; the natural preset's soft servos and natural wingbeat
    keep 40 random controllers within HONEST_DRIFT over the whole 20 s, at its 2 substeps."""
    rng = np.random.default_rng(14)
    natural = NATURAL.flight
    genomes = rng.uniform(-3, 3, (40, controller.genes(natural)))
    drift = vacuum_drift(creature, natural, genomes, threads=2)
    assert np.all(np.isfinite(drift)) and drift.max() < HONEST_DRIFT
    study = PresetLibrary().settings("default")
    buzzing = controller.constant_genome(study.flight, [1.0] * 9)  # the fastest, fullest wingbeat the study allows
    assert vacuum_drift(builtin_creature(study), study.flight, buzzing)[0] > 10 * drift.max()


def test_the_feather_reflexes_answer_roll_oppositely_and_pitch_alike(creature):
    """Spun about its forward axis (right wing going down) and its left axis (nose going down),
    at rest level, the torso's roll and pitch read reflex_lead ahead are the rates times the
    lead: the feathers move by roll_reflex × roll, opposite on the two wings, and by
    pitch_reflex × pitch on both, within their amplitude."""
    flight = dataclasses.replace(NATURAL.flight, roll_reflex=-1.0, pitch_reflex=-8.0, reflex_lead=0.3, duration=0.5)
    simulator = FlightSimulator(creature, flight, capacity=1)
    rows = spin_torso(simulator, (0.2, 0.1, 0.0))
    targets = np.zeros((1, 4))
    simulator._add_reflexes(rows, targets)
    roll, pitch = simulator._torso_roll(rows)[0] + 0.3 * 0.2, simulator._torso_pitch(rows)[0] - 0.3 * 0.1
    assert abs(roll - 0.06) < 0.01 and abs(pitch + 0.03) < 0.01  # level at rest: the lead's share alone
    np.testing.assert_allclose(targets[0], [0.0, 0.0, -8.0 * pitch - roll, -8.0 * pitch + roll], rtol=1e-12)
    spin_torso(simulator, (0.0, -5.0, 0.0))  # nose up fast: the feathers stop at their amplitude
    targets[:] = 0.0
    simulator._add_reflexes(rows, targets)
    np.testing.assert_allclose(targets[0, 2:], -flight.feather_amplitude)


def test_the_mirrored_controller_beats_both_wings_as_one_and_steers_by_two_outputs():
    shared = np.array([0.4, 0.7, 0.2, 0.5, 0.6, 0.9])  # frequency, then the stroke's five
    level = controller.mirrored_outputs(np.array([[*shared, 0.5, 0.5]]))[0]
    np.testing.assert_array_equal(level, [shared[0]] + [value for value in shared[1:] for _ in "RL"])
    steered = controller.mirrored_outputs(np.array([[*shared, 1.0, 0.0]]))[0]
    flap, feather = controller.STEERING_SHARES
    # the right wing beats harder, the left softer; the right feathers less, the left more
    np.testing.assert_allclose(steered[1:3], [0.7 + flap, 0.7 - flap])
    np.testing.assert_allclose(steered[7:9], [0.6 - feather, 0.6 + feather])
    np.testing.assert_array_equal(np.delete(steered, [1, 2, 7, 8]), np.delete(level, [1, 2, 7, 8]))
    assert controller.mirrored_outputs(np.array([[*shared[:1], 0.99, *shared[2:], 1.0, 0.5]]))[0, 1] == 1.0  # clipped
