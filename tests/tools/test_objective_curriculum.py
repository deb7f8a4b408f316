"""tools/objective_curriculum.py: a run's population goes on under other settings, scored afresh."""

import json

import numpy as np
import pytest

from flap_addon.errors import SettingError
from flap_addon.evolution.run import Checkpoint, EvolutionRun, builtin_creature
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.presets import PresetLibrary
from tools import objective_curriculum

FIRST = PresetLibrary().settings("quick").replace("evolution", population=6).replace("flight", duration=1.0)


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    directory = tmp_path_factory.mktemp("first")
    run = EvolutionRun.start(directory, builtin_creature(FIRST), FIRST, seed=4, threads=1)
    for _ in range(2):
        run.step()
    return directory


def test_the_population_goes_on_scored_afresh_under_the_new_settings(first_run, tmp_path):
    preset = tmp_path / "other.json"
    other = FIRST.replace("flight", drag_coefficient=0.6)  # the same genome, scored otherwise
    preset.write_text(json.dumps(other.to_dict()))
    last = Checkpoint.read(first_run / "checkpoint.npz").ga
    assert np.isfinite(last["fitness"]).sum() == FIRST.evolution.elites  # the elites' old fitness
    run = objective_curriculum.continued(first_run, tmp_path / "next", str(preset))
    np.testing.assert_array_equal(run.ga.population, last["population"])
    assert run.ga.pending().all() and run.champion is None and run.generation == 0
    run.step()
    expected = FlightSimulator(builtin_creature(FIRST), other.flight, capacity=len(last["population"]),
                               threads=1).evaluate(last["population"]).fitness
    assert run.champion is not None and run.champion.fitness == float(np.max(expected))
    assert run.champion.settings == other
    resumed = EvolutionRun.resume(tmp_path / "next", threads=1)  # a run like any other
    assert resumed.generation == 1 and resumed.champion.fitness == run.champion.fitness


def test_a_preset_with_other_genomes_is_refused_by_name(first_run, tmp_path):
    with pytest.raises(SettingError, match="genes and preset 'natural' needs"):
        objective_curriculum.continued(first_run, tmp_path / "next", "natural")
    assert not (tmp_path / "next").exists()
