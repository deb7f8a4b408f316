"""Perturbed starts: the simulator's start offsets, and a genome scored over several starts."""

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.errors import SettingError
from flap_addon.evolution.run import EvolutionRun, builtin_creature
from flap_addon.evolution.trials import trial_starts
from flap_addon.flight.simulator import FlightSimulator

SMALL = presets.settings("quick").replace("evolution", population=6).replace("flight", duration=1.0)


@pytest.fixture(scope="module")
def spec():
    return builtin_creature(SMALL)


def genomes(count, seed=4):
    from flap_addon.flight import controller
    return np.random.default_rng(seed).uniform(-3, 3, (count, controller.genome_length(20)))


def test_a_zero_perturbation_is_the_plain_start_and_a_shift_moves_the_whole_flight(spec):
    simulator = FlightSimulator(spec, SMALL.flight, capacity=3, threads=1)
    flown = genomes(1)
    plain = simulator.evaluate(flown, trace=True)
    starts = np.array([[0.0] * 6, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    shifted = simulator.evaluate(np.repeat(flown, 3, axis=0), starts=starts, trace=True)
    assert shifted.fitness[0] == plain.fitness[0] and shifted.fitness[2] == plain.fitness[0]
    first = shifted.trace["head"][0]  # after one control step: the target looks a little other
    assert np.allclose(first[1] - first[0], [0.0, 0.0, 1.0], atol=0.02)


def test_a_start_velocity_is_the_whole_creatures(spec):
    flight = SMALL.flight.__class__(**{**SMALL.flight.__dict__, "air_density": 0.0, "duration": 0.5})
    simulator = FlightSimulator(spec, flight, capacity=1, threads=1)
    still = simulator.evaluate(genomes(1), trace=True)
    moving = simulator.evaluate(genomes(1), trace=True, starts=np.array([[0, 0, 0, 0.1, -0.05, 0]]))
    drift = moving.trace["com"][-1, 0] - still.trace["com"][-1, 0]
    assert drift == pytest.approx([0.05, -0.025, 0.0], abs=1e-4)  # 0.5 s in vacuum: v·t (RK4 error aside)


def test_trial_starts_are_fixed_by_the_seed_and_the_first_is_plain():
    settings = SMALL.evolution.__class__(start_trials=4)
    starts = trial_starts(settings, seed=7)
    assert starts.shape == (4, 6) and not starts[0].any()
    assert np.array_equal(starts, trial_starts(settings, seed=7))
    assert not np.array_equal(starts, trial_starts(settings, seed=8))
    assert np.abs(starts[1:, :3]).max() <= 0.01 and np.abs(starts[1:, 3:]).max() <= 0.1


@pytest.mark.parametrize("rule", ["mean", "min"])
def test_a_genome_scores_its_trials_together(tmp_path, spec, rule):
    settings = SMALL.replace("evolution", start_trials=3, trial_fitness=rule)
    run = EvolutionRun.start(tmp_path, spec, settings, seed=3, threads=1)
    run.step()
    alone = FlightSimulator(spec, settings.flight, capacity=3, threads=1)
    flown = alone.evaluate(np.repeat(run.champion.genome[None], 3, axis=0), starts=run.trials.starts)
    aggregate = np.mean if rule == "mean" else np.min
    assert run.champion.fitness == aggregate(flown.fitness)
    assert run.champion.airborne == bool(flown.airborne.all())
    assert run.champion.closest == flown.closest.max()


def test_trial_settings_are_checked_by_name():
    with pytest.raises(SettingError, match="trial_fitness"):
        SMALL.replace("evolution", trial_fitness="median")
    with pytest.raises(SettingError, match="start_trials"):
        SMALL.replace("evolution", start_trials=0)


def test_a_genome_can_be_scored_under_both_drag_rules(tmp_path, spec):
    settings = SMALL.replace("evolution", start_trials=2, trial_drags=("substep", "held"), trial_fitness="min")
    run = EvolutionRun.start(tmp_path, spec, settings, seed=3, threads=1)
    run.step()
    genome = np.repeat(run.champion.genome[None], 2, axis=0)
    scores = [FlightSimulator(spec, settings.replace("flight", drag=rule).flight, capacity=2, threads=1)
              .evaluate(genome, starts=run.trials.starts).fitness for rule in ("substep", "held")]
    assert run.champion.fitness == np.min(np.concatenate(scores))
    with pytest.raises(SettingError, match="trial_drags"):
        SMALL.replace("evolution", trial_drags=("substep", "substep"))
