"""FlightSettings.controller: the paper's controller as it was, and the per-beat modulated oscillator."""

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.errors import SettingError
from flap_addon.evolution.run import EvolutionRun, builtin_creature
from flap_addon.flight import controller
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.flight.task import CONTROLLERS, FlightSettings
from flap_addon.study import modulation, replay

A1, A2 = 4 * math.pi / 9, 2 * math.pi / 9
QUICK = presets.settings("quick")  # 5 s flights, per-substep drag
MODULATED = QUICK.replace("flight", controller="modulated", duration=2.0)
LATCHED = [i for i, name in enumerate(controller.WINGBEAT_NAMES) if name != "frequency" and not name.endswith("lag")]


@pytest.fixture(scope="module")
def spec():
    return builtin_creature(QUICK)


def formula_genome(length):
    return np.array([((7 * n) % 11 - 5) / 4 for n in range(length)])


# --- the paper controller is unchanged ------------------------------------------------------

# First flown with the code before FlightSettings.controller existed (commit 18d525f), then
# again when the flight's arithmetic became the same on every CPU (flight/portable_math.py),
# and when the creature's build did too (creature/portable_linalg.py: OpenBLAS's SkylakeX
# kernels had built another paper creature than its Haswell ones):
# the genome formula_genome(418), the quick preset cut to 1 s, alone on one thread. Fitness,
# closest approach, and the head position and target angles after the last step.
BEFORE = {
    "substep": (26.602620883705395, 59.779650608415274,
                [0.1183245782469582, 0.784888259051381, 17.891580443704402],
                [-0.2753379371751328, 0.0917719298072598, -0.16914387971431896, 0.0016474772315682533]),
    "held": (39.52720027690903, 59.77963669189965,
             [0.06146096624782714, 0.6040713244338015, 17.8234357753959],
             [0.8120350087384536, 0.4190573676474836, 0.15638461997021597, 0.37575643542998155]),
}


@pytest.mark.parametrize("drag", sorted(BEFORE))
def test_the_paper_controller_flies_as_before(spec, drag):
    assert FlightSettings().controller == "paper"
    # the study's controller in every preset but natural flight's (whose wingbeat is the creature's own)
    assert all(presets.settings(name).flight.controller == "paper" for name in presets.available()
               if name != "natural")
    settings = QUICK.replace("flight", duration=1.0, drag=drag)
    flown = FlightSimulator(spec, settings.flight, capacity=1, threads=1).evaluate(formula_genome(418), trace=True)
    got = (float(flown.fitness[0]), float(flown.closest[0]), flown.trace["head"][-1, 0].tolist(),
           flown.trace["target_angles"][-1, 0].tolist())
    assert int(flown.steps[0]) == 60 and not flown.failed[0]
    if np.__version__ == "1.26.4":  # the pinned numpy the values were recorded with: bit for bit
        assert got == BEFORE[drag]
    else:  # another numpy's einsum may sum in another order
        assert got[0] == pytest.approx(BEFORE[drag][0], rel=1e-9)
        np.testing.assert_allclose(np.hstack(got[2:]), np.hstack(BEFORE[drag][2:]), rtol=1e-9, atol=1e-12)


def test_the_paper_wingbeat_in_physical_terms(spec):
    """The trace's wingbeat for the paper controller is eq. (5)-(8) read as amplitude, lag, lead."""
    settings = QUICK.replace("flight", duration=0.5)
    flown = FlightSimulator(spec, settings.flight, 1, threads=1).evaluate(formula_genome(418), trace=True)
    o, beat, phase = flown.trace["outputs"][:, 0], flown.trace["wingbeat"][:, 0], flown.trace["phase"][:, 0]
    assert o.shape == (30, 9) and beat.shape == (30, len(controller.WINGBEAT_NAMES))
    np.testing.assert_array_equal(phase, np.cumsum(o[:, 0]))
    w = dict(zip(controller.WINGBEAT_NAMES, beat.T))
    np.testing.assert_allclose(w["frequency"], o[:, 0] * 60 / (2 * math.pi), rtol=1e-12)
    for side, (amplitude, lag, feather, feather_phase) in {"right": (1, 2, 5, 6), "left": (3, 4, 7, 8)}.items():
        assert (w[f"{side}_flap_offset"] == 0).all() and (w[f"{side}_feather_offset"] == 0).all()
        np.testing.assert_allclose(w[f"{side}_flap_amplitude"], A1 * o[:, amplitude], rtol=1e-14)
        np.testing.assert_array_equal(w[f"{side}_flap_lag"], o[:, lag])
        np.testing.assert_allclose(w[f"{side}_feather_amplitude"], A2 * o[:, feather], rtol=1e-14)
        np.testing.assert_allclose(w[f"{side}_feather_lead"], o[:, lag] - o[:, feather_phase], rtol=1e-14)


# --- genome and settings --------------------------------------------------------------------

def test_genome_length_follows_the_controller():
    assert set(controller.OUTPUT_COUNTS) == set(CONTROLLERS)
    assert controller.genome_length(20) == controller.genome_length(20, "paper") == 418
    assert controller.genome_length(20, "modulated") == 9 * 20 + 20 + 20 + 20 * 11 + 11 + 11 == 462
    net = controller.Network.from_genomes(np.zeros((3, 462)), 20, "modulated")
    assert net.outputs(np.zeros((3, 9))).shape == (3, 11)
    with pytest.raises(ValueError, match="has 462 genes, not 418 \\(controller 'modulated'\\)"):
        controller.Network.from_genomes(np.zeros(418), 20, "modulated")
    with pytest.raises(ValueError, match="Unknown controller 'cpg'; controllers are: paper, modulated"):
        controller.genome_length(20, "cpg")


def test_a_preset_file_chooses_the_controller_and_unknown_ones_are_named(tmp_path):
    path = tmp_path / "modulated.json"
    path.write_text(json.dumps({"flight": {"controller": "modulated"}}))
    settings = presets.settings(str(path))
    assert settings.flight.controller == "modulated"
    assert settings.flight == FlightSettings(controller="modulated")
    assert presets.RunSettings.from_dict(settings.to_dict()) == settings  # as champion.json stores it
    path.write_text(json.dumps({"flight": {"controller": "cpg"}}))
    with pytest.raises(SettingError, match="Setting 'controller' must be one of paper, modulated, mirrored, not 'cpg'"):
        presets.settings(str(path))


# --- the modulated oscillator ---------------------------------------------------------------

def plain_modulated_targets(outputs, control_step, flap=A1, feather=A2):
    """The modulated controller by hand, one creature, plain floats: (targets, beat per step)."""
    phase, beat, shape, targets, beats = 0.0, -1, None, [], []
    for o in outputs.tolist():
        phase += 2 * math.pi * control_step * (1.0 + 8.5 * o[0])  # 1..9.5 Hz
        if math.floor(phase / (2 * math.pi)) > beat:  # a new beat: latch its shape
            beat = math.floor(phase / (2 * math.pi))
            shape = []
            for wing in (0, 1):  # right, left
                flap_amplitude, feather_amplitude = flap * o[1 + wing], feather * o[5 + wing]
                shape.append((flap_amplitude, (flap - flap_amplitude) * (2 * o[3 + wing] - 1),
                              feather_amplitude, (feather - feather_amplitude) * (2 * o[7 + wing] - 1),
                              2 * math.pi * (o[9 + wing] - 0.5)))
        flaps = [b + a * math.sin(phase) for a, b, _, _, _ in shape]
        feathers = [d + c * math.sin(phase + lead) for _, _, c, d, lead in shape]
        targets.append(flaps + feathers)
        beats.append(beat)
    return np.array(targets), np.array(beats)


@pytest.fixture(scope="module")
def modulated_flights(spec):
    genomes = np.random.default_rng(4).uniform(-3, 3, (40, 462))
    simulator = FlightSimulator(spec, MODULATED.flight, 40, threads=1)
    return genomes, simulator.evaluate(genomes, trace=True)


def test_modulated_targets_match_a_hand_computation(modulated_flights):
    _, flown = modulated_flights
    checked = 0
    for creature in range(40):
        steps = int(flown.steps[creature])
        if steps < 10:
            continue
        outputs = flown.trace["outputs"][:steps, creature]
        want, _ = plain_modulated_targets(outputs, MODULATED.flight.control_step)
        np.testing.assert_allclose(flown.trace["target_angles"][:steps, creature], want, rtol=1e-12, atol=1e-14)
        checked += 1
    assert checked >= 20


def test_the_wingbeat_changes_only_at_beat_boundaries(modulated_flights):
    _, flown = modulated_flights
    changed_beats = 0
    for creature in np.flatnonzero(flown.airborne):
        beat = np.floor(flown.trace["phase"][:, creature] / (2 * math.pi))
        wingbeat = flown.trace["wingbeat"][:, creature][:, LATCHED]
        starts = np.flatnonzero(np.diff(beat)) + 1  # the steps where H passed a multiple of 2π
        assert len(starts) >= 1  # at least 1 Hz: a 2 s flight has two beats or more
        moved = np.flatnonzero((np.diff(wingbeat, axis=0) != 0).any(axis=1)) + 1
        assert set(moved) <= set(starts), creature
        changed_beats += len(moved)
    assert len(np.flatnonzero(flown.airborne)) >= 5
    assert changed_beats >= 10  # and they do change: the network's senses reshape the beats


def test_modulated_targets_stay_in_the_joints_ranges(modulated_flights):
    _, flown = modulated_flights
    limits = np.array([A1, A1, A2, A2])
    assert (np.abs(flown.trace["target_angles"]) <= limits).all()
    # Every corner of the outputs' cube too: offsets at their ends, amplitudes at their largest.
    corners = np.array([[float(bit) for bit in f"{n:011b}"] for n in range(2 ** 11)])
    wings = controller.ModulatedWings(FlightSettings(controller="modulated"), len(corners))
    rows = np.arange(len(corners))
    worst = np.zeros(4)
    for _ in range(120):  # 2 s: every phase of a beat at 1 and 8 Hz
        worst = np.maximum(worst, np.abs(wings.targets(rows, corners)).max(axis=0))
    assert (worst <= limits).all()
    assert worst[0] == pytest.approx(A1, rel=1e-3) and worst[2] == pytest.approx(A2, rel=1e-3)
    parameters = controller.modulated_parameters(corners, A1, A2)
    assert (parameters[:, 0:2] + np.abs(parameters[:, 2:4]) <= A1).all()
    assert (parameters[:, 4:6] + np.abs(parameters[:, 6:8]) <= A2).all()
    assert {*parameters[:, 2].tolist()} == {-A1, 0.0, A1}  # wing held at either end, or a centred full stroke
    assert (np.abs(parameters[:, 8:10]) <= math.pi).all()


def test_a_modulated_creature_scores_the_same_alone_and_among_40(spec, modulated_flights):
    genomes, together = modulated_flights
    alone = FlightSimulator(spec, MODULATED.flight, 1, threads=1)
    for i in list(np.flatnonzero(together.airborne)[:4]) + [int(np.argmin(together.steps))]:
        flown = alone.evaluate(genomes[i], trace=True)
        assert flown.fitness.tobytes() == together.fitness[i:i + 1].tobytes()
        for name in ("target_angles", "wingbeat", "head"):
            assert flown.trace[name][:, 0].tobytes() == together.trace[name][:len(flown.trace[name]), i].tobytes()


def run_files(directory):
    directory = Path(directory)
    history = [line.split(",")[:4] + line.split(",")[5:] for line in
               (directory / "history.csv").read_text().splitlines()]  # wall-time seconds left out
    record = json.loads((directory / "champion.json").read_text())
    with np.load(directory / "checkpoint.npz") as data:
        arrays = {key: data[key].tobytes() for key in data.files if key != "header"}
        header = json.loads(str(data["header"]))["ga"]
    return history, record["genome"], record["fitness"], record["settings"], header, arrays


def test_a_modulated_evolution_resumes_exactly_and_its_champion_replays(tmp_path, spec):
    settings = MODULATED.replace("evolution", population=8)
    unbroken = EvolutionRun.start(tmp_path / "unbroken", spec, settings, seed=3, threads=1)
    for _ in range(3):
        unbroken.step()
    broken = EvolutionRun.start(tmp_path / "broken", spec, settings, seed=3, threads=1)
    broken.step()
    resumed = EvolutionRun.resume(tmp_path / "broken", threads=1)
    while resumed.generation < 3:
        resumed.step()
    assert run_files(tmp_path / "unbroken") == run_files(tmp_path / "broken")
    _, genome, fitness, stored, _, _ = run_files(tmp_path / "unbroken")
    assert len(genome) == 462 and stored["flight"]["controller"] == "modulated"
    record, flown = replay.replay(tmp_path / "unbroken")
    assert float(flown.fitness[0]) == fitness == record.fitness


# --- measuring the modulation ---------------------------------------------------------------

def test_a_fixed_pattern_measures_as_unmodulated(spec):
    settings = QUICK.replace("flight", duration=2.0)
    paper = FlightSimulator(spec, settings.flight, 1, threads=1).evaluate(
        controller.constant_genome(settings.flight, [0.5, 0.9, 0.1, 0.8, 0.2, 0.6, 0.4, 0.5, 0.3]), trace=True)
    measured = modulation.measure(paper, settings.flight.control_step)
    assert measured.steps == 60  # 2 s, the first one left out
    assert max(measured.output_std) == 0 and max(measured.wingbeat_std.values()) == 0
    assert measured.wingbeat_mean["right_flap_amplitude"] == pytest.approx(4 / 9 * math.pi * 0.9, rel=1e-9)
    assert measured.wingbeat_mean["left_flap_amplitude"] == pytest.approx(4 / 9 * math.pi * 0.8, rel=1e-9)
    assert measured.flap_difference_std == 0 and math.isnan(measured.azimuth_correlation)
    # o0 = 0.5 rad a step: H goes from 30.5 to 60 rad over the steps measured, beats 4 to 9
    assert measured.beats == 4 and max(measured.beat_std.values()) < 1e-15
    flight = settings.replace("flight", controller="modulated").flight
    modulated = FlightSimulator(spec, flight, 1, threads=1).evaluate(
        controller.constant_genome(flight, [0.5] * 11), trace=True)
    assert max(modulation.measure(modulated, flight.control_step).wingbeat_std.values()) == 0


def test_the_measure_by_hand():
    rng = np.random.default_rng(2)
    steps, outputs = 150, rng.uniform(size=(150, 2, 11))
    wingbeat, inputs = rng.normal(size=(150, 2, 13)), rng.normal(size=(150, 2, 9))
    names = list(controller.WINGBEAT_NAMES)
    inputs[:, 1, 1] = wingbeat[:, 1, names.index("left_flap_amplitude")] - wingbeat[:, 1, names.index("right_flap_amplitude")]
    phase = np.cumsum(np.full((150, 2), 2 * math.pi / 10), axis=0) + 0.1  # ten steps a beat
    flown = SimpleNamespace(trace={"outputs": outputs, "wingbeat": wingbeat, "inputs": inputs, "phase": phase},
                            steps=np.array([steps, 100]))
    first = modulation.measure(flown, 1 / 60, creature=0)
    assert first.steps == 90
    np.testing.assert_allclose(first.output_std, outputs[60:, 0].std(axis=0), rtol=1e-12)
    lead = wingbeat[60:, 0, 12]  # a phase: its circular standard deviation
    assert first.wingbeat_std["left_feather_lead"] == pytest.approx(
        math.sqrt(-2 * math.log(abs(np.exp(1j * lead).mean()))), rel=1e-12)
    assert first.wingbeat_std["left_feather_amplitude"] == pytest.approx(wingbeat[60:, 0, 8].std(), rel=1e-12)
    assert first.wingbeat_mean["left_feather_amplitude"] == pytest.approx(wingbeat[60:, 0, 8].mean(), rel=1e-12)
    assert first.wingbeat_mean["left_feather_lead"] == pytest.approx(np.angle(np.exp(1j * lead).mean()), rel=1e-12)
    difference = wingbeat[60:, 0, 2] - wingbeat[60:, 0, 1]
    assert first.flap_difference_std == pytest.approx(difference.std())
    assert first.azimuth_correlation == pytest.approx(np.corrcoef(difference, inputs[60:, 0, 1])[0, 1], rel=1e-12)
    # Steps 60..149 are beats 6 (steps 59..68: cut at the start) to 15 (steps 149..158: cut at
    # the end): the eight whole beats 7..14 are steps 69..148, ten a beat.
    assert first.beats == 8
    beat_means = wingbeat[69:149, 0].reshape(8, 10, 13).mean(axis=1)
    assert first.beat_std["frequency"] == pytest.approx(beat_means[:, 0].std(), rel=1e-12)
    assert first.beat_flap_difference_std == pytest.approx((beat_means[:, 2] - beat_means[:, 1]).std(), rel=1e-9)
    azimuth_means = inputs[69:149, 0, 1].reshape(8, 10).mean(axis=1)
    assert first.beat_azimuth_correlation == pytest.approx(
        np.corrcoef(beat_means[:, 2] - beat_means[:, 1], azimuth_means)[0, 1], rel=1e-9)
    # A lead wavering about ±π (the same phase) spreads by its wavering, not by 2π.
    wingbeat[:, 0, 11] = np.where(np.arange(150) % 2, math.pi - 0.1, -math.pi + 0.1)
    assert modulation.measure(flown, 1 / 60).wingbeat_std["right_feather_lead"] == pytest.approx(0.1, rel=0.01)
    second = modulation.measure(flown, 1 / 60, creature=1)  # fell after 100 steps: only those count
    assert second.steps == 40 and second.azimuth_correlation == pytest.approx(1.0, rel=1e-12)
    with pytest.raises(ValueError, match="no trace"):
        modulation.measure(SimpleNamespace(trace=None, steps=np.array([1])), 1 / 60)
