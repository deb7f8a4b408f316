"""The 9-20-9 network and the sine targets of eq. (5)-(9), against plain-Python arithmetic."""

import math

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.evolution.run import builtin_creature
from flap_addon.flight import controller
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.flight.task import FlightSettings

A1, A2 = 4 * math.pi / 9, 2 * math.pi / 9


def plain_outputs(genome, inputs, hidden):
    """The network by hand: loops over the genome in its documented order, math.exp."""
    genome, at = [float(x) for x in genome], 0

    def take(count):
        nonlocal at
        at += count
        return genome[at - count:at]

    input_weights, thresholds, gains = take(9 * hidden), take(hidden), take(hidden)
    output_weights, output_thresholds, output_gains = take(hidden * 9), take(9), take(9)
    assert at == len(genome)
    units = []
    for j in range(hidden):
        total = 0.0
        for i in range(9):
            total += input_weights[i * hidden + j] * inputs[i]
        units.append(1.0 / (1.0 + math.exp(-gains[j] * (total - thresholds[j]))))
    outputs = []
    for k in range(9):
        total = 0.0
        for j in range(hidden):
            total += output_weights[j * 9 + k] * units[j]
        outputs.append(1.0 / (1.0 + math.exp(-output_gains[k] * (total - output_thresholds[k]))))
    return outputs


def test_genome_length_and_layout():
    assert controller.genome_length(20) == 418 == 9 * 20 + 20 + 20 + 20 * 9 + 9 + 9
    assert controller.genome_length(2) == 58
    net = controller.Network.from_genomes(np.arange(418.0), hidden=20)
    for i in range(9):
        for j in range(20):
            assert net.input_weights[0, i, j] == i * 20 + j  # input i -> hidden j
    assert net.hidden_thresholds[0].tolist() == list(range(180, 200))
    assert net.hidden_gains[0].tolist() == list(range(200, 220))
    for j in range(20):
        for k in range(9):
            assert net.output_weights[0, j, k] == 220 + j * 9 + k  # hidden j -> output k
    assert net.output_thresholds[0].tolist() == list(range(400, 409))
    assert net.output_gains[0].tolist() == list(range(409, 418))
    with pytest.raises(ValueError, match="A genome for 20 hidden units has 418 genes, not 417"):
        controller.Network.from_genomes(np.zeros(417), hidden=20)


def test_outputs_match_a_hand_computation():
    # A tiny known genome: 2 hidden units, every gene a different simple number.
    genome = np.array([((7 * n) % 11 - 5) / 4 for n in range(58)])
    inputs = [0.3, -0.7, 1.1, 0.25, -0.5, 0.05, -0.02, 0.4, -2.0]
    got = controller.Network.from_genomes(genome, hidden=2).outputs(np.array([inputs]))[0]
    want = plain_outputs(genome, inputs, hidden=2)
    assert got.tolist() == pytest.approx(want, rel=1e-14, abs=0)
    # Spot-check one unit written out in full: hidden unit 1 and output 4.
    h = [1 / (1 + math.exp(-genome[20 + j] * (sum(genome[i * 2 + j] * inputs[i] for i in range(9)) - genome[18 + j])))
         for j in range(2)]
    o4 = 1 / (1 + math.exp(-genome[49 + 4] * (genome[22 + 4] * h[0] + genome[22 + 9 + 4] * h[1] - genome[40 + 4])))
    assert got[4] == pytest.approx(o4, rel=1e-14)
    # The full-size network too, for a random genome and input.
    rng = np.random.default_rng(7)
    genome, inputs = rng.uniform(-3, 3, 418), rng.normal(size=9)
    got = controller.Network.from_genomes(genome, hidden=20).outputs(inputs[None])[0]
    assert got.tolist() == pytest.approx(plain_outputs(genome, inputs, hidden=20), rel=1e-13, abs=1e-300)


def test_gain_scales_the_activation_and_saturation_is_exact():
    genome = np.zeros(58)
    genome[18:20] = 0.0  # hidden thresholds
    genome[20:22] = 1.0  # hidden gains
    genome[49:58] = [0, 1, 2, 4, -1, 1000, 1, 1, 1]  # output gains
    genome[40:49] = -1.0  # output thresholds: activation = 0·… − (−1) = 1
    out = controller.Network.from_genomes(genome, 2).outputs(np.zeros((1, 9)))[0]
    assert out[0] == 0.5  # gain 0: always one half
    assert out[1] == pytest.approx(1 / (1 + math.exp(-1)), rel=1e-15)
    assert out[2] == pytest.approx(1 / (1 + math.exp(-2)), rel=1e-15)
    assert out[3] == pytest.approx(1 / (1 + math.exp(-4)), rel=1e-15)
    assert out[4] == pytest.approx(1 / (1 + math.exp(1)), rel=1e-15)
    assert out[5] == 1.0
    genome[54] = -1000.0  # exp overflows: exactly 0, not nan
    with np.errstate(all="raise"):
        assert controller.Network.from_genomes(genome, 2).outputs(np.zeros((1, 9)))[0, 5] == 0.0


def test_wing_targets_are_equations_5_to_8():
    assert (FlightSettings().flap_amplitude, FlightSettings().feather_amplitude) == (A1, A2)
    paper = presets.settings("paper").flight
    assert (paper.flap_amplitude, paper.feather_amplitude) == (A1, A2)
    assert controller.TARGET_NAMES == ("right_flap", "left_flap", "right_feather", "left_feather")
    o = [0.3, 0.9, 0.1, 0.2, 0.7, 0.6, 0.4, 0.8, 0.05]
    for phase in (0.0, 1.3, 17.25):
        got = controller.wing_targets(np.array([o]), np.array([phase]), A1, A2)[0]
        assert got.tolist() == pytest.approx([A1 * o[1] * math.sin(phase - o[2]),  # eq. (5) θR1
                                              A1 * o[3] * math.sin(phase - o[4]),  # eq. (6) θL1
                                              A2 * o[5] * math.sin(phase - o[6]),  # eq. (7) θR2
                                              A2 * o[7] * math.sin(phase - o[8])],  # eq. (8) θL2
                                             rel=1e-14, abs=1e-16)
    # o0 does not enter the targets directly: it only advances H(t).
    changed = np.array([[0.99] + o[1:]])
    assert np.array_equal(controller.wing_targets(changed, np.array([1.3]), A1, A2),
                          controller.wing_targets(np.array([o]), np.array([1.3]), A1, A2))


def test_simulator_phase_is_the_running_sum_of_o0():
    o = [0.8, 0.95, 0.3, 0.1, 1.2 / 2, 0.9, 0.25, 0.15, 0.7]
    genome = controller.constant_genome(FlightSettings(), o)
    net_out = controller.Network.from_genomes(genome, 20).outputs(np.ones((1, 9)))[0]
    assert net_out.tolist() == pytest.approx(o, rel=1e-14)
    o = net_out.tolist()
    settings = presets.settings("quick").replace("flight", duration=1.0)
    sim = FlightSimulator(builtin_creature(settings), settings.flight, capacity=1, threads=1)
    result = sim.evaluate(genome, trace=True)
    targets, angles = result.trace["target_angles"][:, 0], result.trace["angles"][:, 0]
    assert len(targets) == 60 and not result.failed[0]
    phase, want = 0.0, []
    for step in range(60):
        phase += o[0]  # eq. (9): H(t) is the sum of o0 over the steps so far, this one included
        want.append([A1 * o[1] * math.sin(phase - o[2]), A1 * o[3] * math.sin(phase - o[4]),
                     A2 * o[5] * math.sin(phase - o[6]), A2 * o[7] * math.sin(phase - o[8])])
    np.testing.assert_allclose(targets, want, rtol=1e-12, atol=1e-13)
    # The targets drive the joints they name: the right wing flaps ~9.5 times wider than
    # the left (o1 = 0.95 against o3 = 0.1), the right feather ~6 times wider than the left.
    swing = angles[20:].max(axis=0) - angles[20:].min(axis=0)
    assert swing[0] > 4 * swing[1] and swing[2] > 3 * swing[3]
    assert swing[0] > 1.0  # radians: the servo really follows a ±1.33 rad target


def test_a_creatures_outputs_do_not_depend_on_the_batch():
    rng = np.random.default_rng(11)
    genomes, inputs = rng.uniform(-3, 3, (40, 418)), rng.normal(size=(40, 9))
    inputs[:, 2] = np.abs(inputs[:, 2])
    net = controller.Network.from_genomes(genomes, 20)
    together = net.outputs(inputs)
    phase = rng.uniform(0, 50, 40)
    targets = controller.wing_targets(together, phase, A1, A2)
    for i in range(40):
        alone = controller.Network.from_genomes(genomes[i], 20).outputs(inputs[i:i + 1])
        assert alone.tobytes() == together[i:i + 1].tobytes()
        assert controller.wing_targets(alone, phase[i:i + 1], A1, A2).tobytes() == targets[i:i + 1].tobytes()
    rows = np.array([39, 3, 17])  # the simulator's subsets of survivors
    assert net.take(rows).outputs(inputs[rows]).tobytes() == together[rows].tobytes()
