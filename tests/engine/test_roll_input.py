"""FlightSettings.roll_input: a tenth network input, the torso's roll."""

import math

import numpy as np

from flap_addon import controller, presets
from flap_addon.evolution import builtin_creature
from flap_addon.simulator import FlightSimulator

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
