"""The real-coded GA: its operators' statistics, elitism, failures, state and settings."""

import json
import math

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.errors import SettingError
from flap_addon.evolution.ga import FAILED, EvolutionSettings, RealCodedGA, blend_crossover, gaussian_mutation


def within(value, expected, sigma, k=5.0):
    """|value − expected| within k standard errors."""
    assert abs(value - expected) <= k * sigma, (value, expected, sigma)


def fresh_generation(ga, population):
    """The same GA (same settings and generator) with a population of the caller's, unscored."""
    return RealCodedGA.from_state(ga.settings, {**ga.state(), "population": population,
                                                "fitness": np.full(len(population), np.nan)})


def test_blx_alpha_children_are_uniform_on_the_widened_interval():
    rng = np.random.default_rng(1)
    samples, alpha = 200_000, 0.5
    mother = np.array([0.0, 2.0, -1.0, 3.0, 5.0])
    father = np.array([1.0, -2.0, -1.0, 3.5, 5.0 + 1e-3])
    children = blend_crossover(np.tile(mother, (samples, 1)), np.tile(father, (samples, 1)), alpha, rng)
    low, high = np.minimum(mother, father), np.maximum(mother, father)
    span = high - low
    a, b = low - alpha * span, high + alpha * span
    for gene in range(5):
        x = children[:, gene]
        if span[gene] == 0:
            assert (x == mother[gene]).all()  # equal parents: the child inherits the gene exactly
            continue
        width = b[gene] - a[gene]
        assert a[gene] <= x.min() < a[gene] + 1e-3 * width  # the whole widened interval is reached ...
        assert b[gene] - 1e-3 * width < x.max() < b[gene]  # ... and nothing beyond it
        within(x.mean(), (a[gene] + b[gene]) / 2, width / math.sqrt(12 * samples))
        # variance of U(a, b) is width²/12; its estimator's sd is width²·sqrt(1/180)/sqrt(n)
        within(x.var(), width**2 / 12, width**2 / math.sqrt(180 * samples))
        # and flat: ten equal bins hold a tenth each
        counts = np.histogram(x, bins=10, range=(a[gene], b[gene]))[0]
        assert np.all(np.abs(counts - samples / 10) < 5 * math.sqrt(samples * 0.1 * 0.9))
    # The widening is α of the parents' interval: no children outside the parents for α = 0.
    narrow = blend_crossover(np.tile(mother, (1000, 1)), np.tile(father, (1000, 1)), 0.0, rng)
    assert (narrow >= low).all() and (narrow <= high).all()


def test_mutation_touches_about_probability_times_genes_with_gaussian_sizes():
    rng = np.random.default_rng(2)
    genes, probability, scale = 400_000, 0.01, 0.5
    base = np.linspace(-1, 1, genes).reshape(1000, 400)
    mutated = gaussian_mutation(base, probability, scale, rng)
    changes = (mutated - base)[mutated != base]
    expected, sd = genes * probability, math.sqrt(genes * probability * (1 - probability))
    within(len(changes), expected, sd)
    within(changes.mean(), 0.0, scale / math.sqrt(len(changes)))
    within(changes.std(), scale, scale / math.sqrt(2 * len(changes)))
    # Gaussian, not uniform or Laplace: 68.27% within one sd, kurtosis 3.
    within(np.mean(np.abs(changes) < scale), 0.6827, math.sqrt(0.6827 * 0.3173 / len(changes)))
    within(np.mean(changes**4) / scale**4, 3.0, math.sqrt(96 / len(changes)))
    assert np.array_equal(gaussian_mutation(base, 0.0, scale, rng), base)


def test_the_ga_mutates_with_its_settings():
    settings = EvolutionSettings(population=50, elites=0, mutation_probability=0.02, mutation_scale=0.25)
    ga = RealCodedGA(settings, genes=1000, seed=3)
    parent = np.random.default_rng(0).uniform(-1, 1, 1000)
    ga = fresh_generation(ga, np.tile(parent, (50, 1)))  # all parents alike: crossover copies them
    ga.tell(np.arange(50.0))
    changes = (ga.population - parent)[ga.population != parent]
    within(len(changes), 50_000 * 0.02, math.sqrt(50_000 * 0.02 * 0.98))
    within(changes.std(), 0.25, 0.25 / math.sqrt(2 * len(changes)))


def test_the_ga_breeds_within_the_widened_hull_of_its_parents():
    settings = EvolutionSettings(population=30, elites=0, mutation_probability=0.0, blx_alpha=0.5)
    ga = RealCodedGA(settings, genes=200, seed=4)
    before = ga.population.copy()
    ga.tell(np.random.default_rng(5).normal(size=30))
    low, high = before.min(axis=0), before.max(axis=0)
    reach = 0.5 * (high - low)
    assert ((ga.population >= low - reach) & (ga.population <= high + reach)).all()
    assert ((ga.population < low) | (ga.population > high)).any()  # α > 0 does reach beyond


def selection_counts(settings, fitness, rounds, seed):
    """How often each member is chosen as a parent, read off its children: members are
    one-hot genomes, BLX-0 without mutation keeps a child's nonzero genes at its parents."""
    size = len(fitness)
    ga = RealCodedGA(settings, genes=size, seed=seed)
    counts = np.zeros(size, int)
    for _ in range(rounds):
        ga = fresh_generation(ga, np.eye(size))
        ga.tell(fitness)
        for child in ga.population[settings.elites:]:
            parents = np.flatnonzero(child)
            if len(parents) == 1 and child[parents[0]] == 1.0:
                counts[parents[0]] += 2  # both tournaments chose the same member
            else:
                assert len(parents) == 2
                counts[parents] += 1
    return counts


def test_tournament_selection_matches_the_analytic_probabilities():
    size, k = 10, 3
    settings = EvolutionSettings(population=size, elites=0, tournament_size=k, blx_alpha=0.0,
                                 mutation_probability=0.0)
    fitness = np.array([5.0, -1.0, 30.0, 2.0, 7.5, 0.0, 12.0, -8.0, 3.0, 100.0])
    counts = selection_counts(settings, fitness, rounds=1500, seed=6)
    total = counts.sum()
    assert total == 1500 * size * 2
    # k entrants drawn with replacement; member of rank r (1 = best) wins with
    # probability ((N − r + 1)^k − (N − r)^k) / N^k.
    rank = np.empty(size, int)
    rank[np.argsort(-fitness)] = np.arange(1, size + 1)
    probability = ((size - rank + 1.0)**k - (size - rank)**k) / size**k
    assert probability.sum() == pytest.approx(1.0)
    expected = total * probability
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert chi2 < 33.7  # 9 degrees of freedom, p = 1e-4
    assert counts[9] > counts[2] > counts[6] > counts[7]


def test_a_failed_fitness_never_wins_against_a_scored_one():
    size, k = 10, 2
    settings = EvolutionSettings(population=size, elites=0, tournament_size=k, blx_alpha=0.0,
                                 mutation_probability=0.0)
    fitness = np.array([np.nan, 1.0, FAILED, 2.0, np.nan, -50.0, 3.0, FAILED, -1e300, 4.0])
    counts = selection_counts(settings, fitness, rounds=1500, seed=7)
    failed = [0, 2, 4, 7]
    # A failed member is chosen only when every entrant failed: (4/10)² of tournaments.
    share = counts[failed].sum() / counts.sum()
    within(share, 0.4**2, math.sqrt(0.16 * 0.84 / counts.sum()))
    # Were nan left as nan, argmax would pick it over any score: a nan member wins when drawn.
    assert share < 0.26
    # The worst scored member still beats every failure.
    assert counts[8] > counts[failed].max()
    ga = RealCodedGA(settings, genes=3, seed=0)
    genomes, scored = ga.tell(fitness)
    assert scored[[0, 4]].tolist() == [FAILED, FAILED]  # nan is stored as the failure it is


def test_elites_are_carried_unchanged_with_their_fitness():
    settings = EvolutionSettings(population=10, elites=3, mutation_probability=1.0, mutation_scale=1.0)
    ga = RealCodedGA(settings, genes=418, seed=8)
    before = ga.population.copy()
    fitness = np.array([3.0, FAILED, 9.0, -2.0, 9.5, 0.0, np.nan, 1.0, 8.0, 2.0])
    scored_genomes, scored = ga.tell(fitness)
    assert np.array_equal(scored_genomes, before)
    assert np.array_equal(ga.population[:3], before[[4, 2, 8]])  # best first, bit for bit
    assert ga.fitness[:3].tolist() == [9.5, 9.0, 8.0]
    assert np.isnan(ga.fitness[3:]).all()
    assert np.array_equal(ga.ask(), ga.population[3:])  # only the children are flown
    assert not any((child == before).all(axis=1).any() for child in ga.population[3:])  # all mutated
    ga.tell(np.arange(7.0))  # 7 values for the 7 children; the elites keep theirs
    assert ga.fitness[:3].tolist() == [9.5, 9.0, 8.0]
    with pytest.raises(ValueError, match="tell\\(\\) needs 7 fitness values"):
        ga.tell(np.arange(10.0))

    again = RealCodedGA(EvolutionSettings(population=10, elites=3, reevaluate_elites=True), genes=418, seed=8)
    again.tell(fitness)
    assert np.array_equal(again.population[:3], before[[4, 2, 8]])
    assert np.isnan(again.fitness).all() and len(again.ask()) == 10


def test_initial_genes_are_uniform_in_the_initial_range():
    settings = EvolutionSettings(population=100, initial_range=2.5)
    genes = RealCodedGA(settings, genes=418, seed=9).population
    count = genes.size
    assert genes.shape == (100, 418)
    assert -2.5 <= genes.min() < -2.49 and 2.49 < genes.max() < 2.5
    within(genes.mean(), 0.0, 5 / math.sqrt(12 * count))
    within(genes.var(), 25 / 12, 25 / math.sqrt(180 * count))
    counts = np.histogram(genes, bins=10, range=(-2.5, 2.5))[0]
    assert np.all(np.abs(counts - count / 10) < 5 * math.sqrt(count * 0.09))
    assert not np.array_equal(genes, RealCodedGA(settings, genes=418, seed=10).population)
    assert np.array_equal(genes, RealCodedGA(settings, genes=418, seed=9).population)


def sphere(genomes):
    return -(genomes**2).sum(axis=1)


def test_state_round_trip_continues_bit_identically():
    settings = EvolutionSettings(population=12, elites=2, tournament_size=3)
    ga = RealCodedGA(settings, genes=50, seed=12)
    for _ in range(3):
        ga.tell(sphere(ga.ask()))
    state = ga.state()
    # as a checkpoint stores it: arrays apart, the rest through JSON
    stored = json.loads(json.dumps({"generation": state["generation"], "rng": state["rng"]}))
    copy = RealCodedGA.from_state(settings, {**stored, "population": state["population"].copy(),
                                             "fitness": state["fitness"].copy()})
    assert copy.generation == ga.generation == 3
    for _ in range(4):
        asked, asked_copy = ga.ask(), copy.ask()
        assert asked.tobytes() == asked_copy.tobytes()
        a, b = ga.tell(sphere(asked)), copy.tell(sphere(asked_copy))
        assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()
    assert ga.population.tobytes() == copy.population.tobytes()
    assert ga.rng.bit_generator.state == copy.rng.bit_generator.state
    # the copy is independent: the state was copied, not shared
    ga.tell(sphere(ga.ask()))
    assert ga.generation == copy.generation + 1


@pytest.mark.parametrize("name, value", [
    ("population", 1), ("population", 2.5), ("elites", -1), ("elites", 1.5), ("tournament_size", 0),
    ("tournament_size", "4"), ("blx_alpha", -0.1), ("blx_alpha", math.inf), ("mutation_scale", math.nan),
    ("mutation_probability", 1.5), ("mutation_probability", math.nan), ("initial_range", 0.0),
])
def test_bad_settings_are_named(name, value):
    with pytest.raises(SettingError, match=f"Setting '{name}' must be"):
        RealCodedGA(EvolutionSettings(**{name: value}), genes=10, seed=0)
    with pytest.raises(SettingError, match=f"Setting '{name}' must be"):
        presets.RunSettings().replace("evolution", **{name: value})
