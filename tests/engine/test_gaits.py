"""Gait seeding: a grid of fixed wingbeats flown first, and the population started around the best."""

import dataclasses
import json

import numpy as np
import pytest

from flap_addon import cli
from flap_addon.errors import SettingError
from flap_addon.evolution.ga import RealCodedGA
from flap_addon.evolution.gaits import frequency_output, gait_outputs, grid_gaits, search_gaits
from flap_addon.evolution.run import EvolutionRun, builtin_creature
from flap_addon.flight import controller
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.presets import PresetLibrary, RunSettings
from flap_addon.run_record import RunRecord
from flap_addon.study.robustness import wingbeat_frequency

# The natural preset's physics and controller, its flights short enough for a test.
SHORT = PresetLibrary().settings("natural").replace("flight", duration=0.25).replace(
    "evolution", population=8, gait_seeds=3, initial_range=1e-9)
GRID = len(grid_gaits(SHORT.evolution.gait_wingbeats))  # the preset's gaits


@pytest.fixture(scope="module")
def creature():
    return builtin_creature(SHORT)


@pytest.mark.parametrize("variant", ["paper", "modulated", "mirrored"])
def test_a_constant_genome_gives_its_outputs_whatever_it_senses(variant):
    flight = dataclasses.replace(SHORT.flight, controller=variant)
    count = controller.output_count(variant)
    wanted = np.linspace(0.05, 0.95, count)
    network = controller.Network.from_genomes(controller.constant_genome(flight, wanted), flight.hidden_units,
                                              variant, controller.input_count(flight))
    senses = np.random.default_rng(3).normal(scale=10.0, size=(5, controller.input_count(flight)))
    np.testing.assert_allclose(network.outputs(senses), np.tile(wanted, (5, 1)), rtol=1e-12)


def test_a_gait_beats_both_wings_alike_on_either_steady_controller(creature):
    gait = np.array([0.5, 0.6, 0.6, 0.4, 0.7, 0.75])
    targets = {}
    for variant in ("modulated", "mirrored"):
        flight = SHORT.replace("flight", controller=variant).flight
        genome = controller.constant_genome(flight, gait_outputs(variant, gait))
        flown = FlightSimulator(creature, flight, 1, threads=1).evaluate(genome, early_stop=False, trace=True)
        targets[variant] = flown.trace["target_angles"][:, 0]  # (steps, 4): flaps R, L, feathers R, L
    flaps, feathers = targets["modulated"][:, 0:2], targets["modulated"][:, 2:4]
    assert np.ptp(flaps[:, 0]) > 0.5 and np.ptp(feathers[:, 0]) > 0.1  # it beats
    assert np.array_equal(flaps[:, 0], flaps[:, 1]) and np.array_equal(feathers[:, 0], feathers[:, 1])
    assert np.array_equal(targets["modulated"], targets["mirrored"])


@pytest.mark.parametrize("wingbeat_range", [(0.5, 1.5), (0.0, 0.0)])
def test_a_grid_wingbeat_beats_at_its_multiple_of_the_natural_one(creature, wingbeat_range):
    flight = dataclasses.replace(SHORT.flight, duration=4.0, wingbeat_range=wingbeat_range)
    simulator = FlightSimulator(creature, flight, 1, threads=1)
    multiple = SHORT.evolution.gait_wingbeats[-1]
    gait = np.r_[frequency_output(simulator, multiple), grid_gaits(SHORT.evolution.gait_wingbeats)[0, 1:]]
    flown = simulator.evaluate(controller.constant_genome(flight, gait_outputs("mirrored", gait)),
                               early_stop=False, trace=True).trace
    beat = wingbeat_frequency(flown["time"][:, 0], flown["target_angles"][:, 0, 0])
    assert beat == pytest.approx(multiple * simulator.natural_wingbeat, rel=0.02)


def test_gait_seeds_need_a_natural_wingbeat(creature):
    airless = dataclasses.replace(SHORT.flight, air_density=0.0, wingbeat_range=(0.0, 0.0))
    with pytest.raises(SettingError, match="'gait_seeds' needs the creature's natural wingbeat"):
        search_gaits(creature, airless, SHORT.evolution.gait_wingbeats, threads=1)


def test_the_first_population_is_the_same_draw_around_the_centres():
    settings = SHORT.evolution
    centres = np.random.default_rng(5).normal(size=(3, 20))
    plain, seeded = RealCodedGA(settings, 20, seed=7), RealCodedGA(settings, 20, seed=7, centres=centres)
    np.testing.assert_array_equal(seeded.population, plain.population + centres[[0, 1, 2, 0, 1, 2, 0, 1]])
    assert seeded.rng.bit_generator.state == plain.rng.bit_generator.state  # and the GA goes on alike


def test_the_best_gaits_are_the_grid_fittest_first_and_fly_as_scored(creature):
    genomes, fitness = search_gaits(creature, SHORT.flight, SHORT.evolution.gait_wingbeats, threads=1).best(GRID)
    assert len(genomes) == GRID and np.all(np.diff(fitness) <= 0) and fitness[0] > fitness[-1]
    alone = FlightSimulator(creature, SHORT.flight, 1, threads=1).evaluate(genomes[0]).fitness[0]
    assert alone == fitness[0]  # a flight does not depend on the others in its batch


def test_a_run_with_gait_seeds_starts_at_the_fittest_gaits(creature, tmp_path):
    centres, fitness = search_gaits(creature, SHORT.flight, SHORT.evolution.gait_wingbeats, threads=1).best(3)
    run = EvolutionRun.start(tmp_path / "run", creature, SHORT, seed=1, threads=1)
    rows = np.arange(8) % 3
    assert np.abs(run.ga.population - centres[rows]).max() <= 1e-9
    first = FlightSimulator(creature, SHORT.flight, 8, threads=1).evaluate(run.ga.ask()).fitness  # plain start
    np.testing.assert_allclose(first, fitness[rows], rtol=1e-6)


def test_the_grid_flies_the_wingbeats_its_setting_names(creature):
    search = search_gaits(creature, SHORT.flight, (1.2, 0.8), threads=1)
    assert len(search.multiples) == 2 * len(grid_gaits((1.0,))) == 864
    assert np.array_equal(np.unique(search.multiples), [0.8, 1.2])
    assert np.array_equal(search.multiples[:432], np.full(432, 1.2))  # in the setting's order
    assert np.array_equal(grid_gaits((1.2, 0.8))[:, 1:], np.tile(grid_gaits((1.0,))[:, 1:], (2, 1)))


def test_gait_seeds_need_a_wingbeat_to_fly():
    with pytest.raises(SettingError, match="'gait_seeds' \\(3\\) needs at least one wingbeat in 'gait_wingbeats'"):
        SHORT.replace("evolution", gait_wingbeats=())
    assert SHORT.replace("evolution", gait_seeds=0, gait_wingbeats=()).evolution.gait_wingbeats == ()


def test_gait_wingbeats_outside_the_wingbeat_range_are_refused():
    with pytest.raises(SettingError, match="'gait_wingbeats' asks for 0.4, 1.6 times the natural wingbeat, outside "
                                           "'wingbeat_range' \\(0.5-1.5\\)"):
        SHORT.replace("evolution", gait_wingbeats=(0.4, 1.0, 1.6))
    assert SHORT.replace("evolution", gait_wingbeats=(0.5, 1.5)).evolution.gait_wingbeats == (0.5, 1.5)


def test_a_run_stored_before_the_setting_flies_the_grid_it_flew():
    stored = SHORT.to_dict()
    del stored["evolution"]["gait_wingbeats"]  # as every run before 2026-12-22 stored its settings
    assert RunSettings.from_dict(stored).evolution.gait_wingbeats == (0.95, 1.2, 1.45)


def test_gait_seeds_need_a_steady_controller():
    with pytest.raises(SettingError, match="'gait_seeds' needs the controller 'modulated' or 'mirrored'"):
        SHORT.replace("flight", controller="paper", wingbeat_range=(0, 0))


def test_a_run_whose_gaits_all_fall_says_so_and_keeps_saying_it_when_resumed(creature, tmp_path):
    # no gait can stay above a floor just under the start: each comes down within the flight
    falling = SHORT.replace("flight", floor=SHORT.flight.start[2] - 0.05, duration=0.5)
    search = search_gaits(creature, falling.flight, SHORT.evolution.gait_wingbeats, threads=1)
    assert search.summary["flown"] == GRID and search.summary["airborne"] == 0
    assert 0 < search.summary["longest"] < 0.5
    assert f"None of the {GRID:,} fixed wingbeats of the gait search kept '{creature.name}' up" in search.warning
    run = EvolutionRun.start(tmp_path / "run", creature, falling, seed=1, threads=1)
    assert run.gait_warning == search.warning
    run.step()
    assert EvolutionRun.resume(tmp_path / "run", threads=1).gait_warning == search.warning
    assert RunRecord.pack(tmp_path / "run").gait_warning == search.warning  # what Blender's Results show


def test_a_run_with_a_gait_that_flies_gives_no_warning(creature, tmp_path):
    search = search_gaits(creature, SHORT.flight, SHORT.evolution.gait_wingbeats, threads=1)
    assert search.summary["airborne"] > 0 and search.warning is None
    run = EvolutionRun.start(tmp_path / "run", creature, SHORT, seed=1, threads=1)
    assert run.gait_warning is None
    run.step()
    assert RunRecord.pack(tmp_path / "run").gait_warning is None


def test_the_command_line_prints_the_warning_after_the_search(creature, tmp_path, capsys):
    falling = SHORT.replace("flight", floor=SHORT.flight.start[2] - 0.05, duration=0.5)
    preset = tmp_path / "falling.json"
    preset.write_text(json.dumps(falling.to_dict()))
    assert cli.main(["evolve", "--preset", str(preset), "--generations", "1", "--threads", "1",
                     "--out", str(tmp_path / "run")]) == 0
    lines = capsys.readouterr().out.splitlines()
    warned = [index for index, line in enumerate(lines) if line.startswith(f"Warning: None of the {GRID:,} fixed")]
    assert len(warned) == 1 and lines[warned[0] + 1].startswith("generation     0")  # before generation 1's line
