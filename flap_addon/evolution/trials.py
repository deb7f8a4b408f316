"""The flights a genome is scored by: each trial start under each trial drag rule.

The study flew each genome once. A champion found that way can be a numerical
accident: chaotic flight that a 1 cm nudge of the start, or the other drag rule,
turns into a fall. Scoring each genome over several starts (the plain one and
fixed perturbed ones, drawn once from the run's seed) and drag rules rewards
flight that does not depend on either.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..creature.spec import CreatureSpec
from ..flight.simulator import Evaluation, FlightSimulator
from ..presets import RunSettings
from .champion import Champion
from .ga import FAILED, EvolutionSettings

_STREAM = 0x5747  # the trial starts' own stream of the seed: the GA's numbers are untouched


def trial_starts(settings: EvolutionSettings, seed: int) -> NDArray[np.float64]:
    """(start_trials, 6) start perturbations of a run (EvolutionSettings): none for the
    first, each axis of the rest uniform within the jitters."""
    starts = np.zeros((settings.start_trials, 6))
    rng = np.random.default_rng([seed, _STREAM])
    jitter = np.repeat([settings.start_position_jitter, settings.start_velocity_jitter], 3)
    starts[1:] = rng.uniform(-1.0, 1.0, (settings.start_trials - 1, 6)) * jitter
    return starts


@dataclass(frozen=True)
class TrialsEvaluation:
    """Per genome over its trials: the aggregated fitness, failed if any trial failed,
    airborne if every trial was, and the worst trial's closest approach."""

    fitness: NDArray[np.float64]
    failed: NDArray[np.bool_]
    airborne: NDArray[np.bool_]
    closest: NDArray[np.float64]

    @classmethod
    def of(cls, evaluations: list[Evaluation], trials: int, rule: str) -> "TrialsEvaluation":
        """From one evaluation per drag rule, each of every genome `trials` times in a row."""
        def per_genome(field: str) -> NDArray[np.float64] | NDArray[np.bool_]:
            rows: NDArray[np.float64] | NDArray[np.bool_] = np.concatenate(
                [np.asarray(getattr(e, field)).reshape(-1, trials) for e in evaluations], axis=1)
            return rows

        fitness = per_genome("fitness")
        failed = per_genome("failed").any(axis=1)
        scores = fitness.mean(axis=1) if rule == "mean" else fitness.min(axis=1)
        return cls(np.where(failed, FAILED, scores), failed, per_genome("airborne").all(axis=1),
                   per_genome("closest").max(axis=1))


class Trials:
    """Scores up to `capacity` genomes at a time as the run's settings say."""

    def __init__(self, spec: CreatureSpec, settings: RunSettings, seed: int, capacity: int, threads: int = 0,
                 control: str = "auto"):
        evolution = settings.evolution
        self.starts = trial_starts(evolution, seed)
        self.drags = evolution.trial_drags or (settings.flight.drag,)
        self.rule = evolution.trial_fitness
        self.simulators = [FlightSimulator(spec, settings.flight.with_drag(drag), capacity * len(self.starts),
                                           threads, control=control)  # control: FlightSimulator's
                           for drag in self.drags]

    def evaluate(self, genomes: NDArray[np.float64], early_stop: bool = True) -> TrialsEvaluation:
        """Every genome's trials; `early_stop` False flies each the whole duration (for timing)."""
        count = len(self.starts)
        flown = np.repeat(np.atleast_2d(genomes), count, axis=0)
        starts = None if count == 1 else np.tile(self.starts, (len(flown) // count, 1))
        evaluations = [simulator.evaluate(flown, early_stop, starts=starts) for simulator in self.simulators]
        return TrialsEvaluation.of(evaluations, count, self.rule)


def replayed_fitness(champion: Champion, spec: CreatureSpec, threads: int = 1) -> float:
    """A champion's fitness flown again over the trials its run scored it by (for a run of
    one flight: that flight)."""
    trials = Trials(spec, champion.settings, champion.seed, capacity=1, threads=threads)
    return float(trials.evaluate(champion.genome[None]).fitness[0])


def reproduces(champion: Champion, spec: CreatureSpec, threads: int = 1) -> bool:
    """Whether a champion scores exactly its recorded fitness again (`replayed_fitness`)."""
    return replayed_fitness(champion, spec, threads) == champion.fitness


def flight_count(settings: RunSettings) -> int:
    """How many flights its run scores a genome by."""
    return settings.evolution.flights_per_genome
