"""FlightSettings.roll_input: a tenth network input, the torso's roll."""

import math

import numpy as np

from flap_addon import presets
from flap_addon.evolution.run import builtin_creature
from flap_addon.flight import controller
from flap_addon.flight.simulator import FlightSimulator

SETTINGS = presets.settings("quick").replace("flight", duration=1.0, roll_input=True)


def test_the_roll_input_adds_one_input_and_reads_the_torsos_roll():
    flight = SETTINGS.flight
    assert controller.genes(flight) == controller.genome_length(20) + 20
    genomes = np.random.default_rng(3).uniform(-3, 3, (2, controller.genes(flight)))
    simulator = FlightSimulator(builtin_creature(SETTINGS), flight, capacity=2, threads=1)
    trace = simulator.evaluate(genomes, trace=True).trace
    assert trace["inputs"].shape[-1] == 10
    w, x, y, z = np.moveaxis(trace["orientation"][:-1], -1, 0)  # the state each next input was read from
    left_z, up_z = 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    roll = np.vectorize(math.atan2)(left_z, up_z)
    assert np.allclose(trace["inputs"][1:, :, 9], roll, atol=1e-12)
    assert np.abs(roll).max() > 0.01  # random flapping does roll it


def test_a_tilt_limit_ends_the_flight_of_a_creature_that_tips_over():
    import pytest

    from flap_addon.errors import SettingError

    flight = SETTINGS.flight
    genomes = np.random.default_rng(5).uniform(-3, 3, (6, controller.genes(flight)))
    free = FlightSimulator(builtin_creature(SETTINGS), flight, capacity=6, threads=1).evaluate(genomes, trace=True)
    limited_settings = SETTINGS.replace("flight", tilt_limit=60.0)
    limited = FlightSimulator(builtin_creature(SETTINGS), limited_settings.flight, capacity=6,
                              threads=1).evaluate(genomes)
    w, x, y, z = np.moveaxis(free.trace["orientation"], -1, 0)
    up_z = 1 - 2 * (x * x + y * y)
    tipped = (up_z < math.cos(math.radians(60.0))).any(axis=0)
    assert tipped.any() and not tipped.all()  # the rule matters for some of them
    assert np.array_equal(limited.steps < free.steps, tipped)
    assert (limited.fitness[~tipped] == free.fitness[~tipped]).all()
    with pytest.raises(SettingError, match="tilt_limit"):
        SETTINGS.replace("flight", tilt_limit=180.0)
