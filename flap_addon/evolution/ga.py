"""The real-coded genetic algorithm (PAPER.md), as ask/tell with serialisable state.

Each generation keeps the best `elites` unchanged and fills the rest with
children of tournament-selected parents: blend crossover BLX-α, then Gaussian
mutation of each gene with a small probability. A failed evaluation scores -inf
and so never wins a tournament. All randomness comes from the GA's own
`numpy.random.Generator`, whose state is part of the saved state.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import SettingError
from ..flight.task import DRAG_RULES
from ..limits import LIMITS
from ..schema import NON_NEGATIVE, Flag, Kind, Listing, Number, Text, check_settings

FAILED = -math.inf
TRIAL_FITNESS = ("mean", "min")


@dataclass(frozen=True)
class EvolutionSettings:
    population: int = 40
    elites: int = 2  # carried over unchanged
    tournament_size: int = 2
    blx_alpha: float = 0.5
    mutation_probability: float = 0.01  # per gene
    mutation_scale: float = 0.5  # standard deviation of a mutation
    initial_range: float = 3.0  # genes start uniform in ±this (DESIGN.md: it decides take-off)
    # 0: the first population is random (the study's). K: it starts around the K fittest fixed
    # wingbeats of a grid flown first (gaits.py), in turn, each gene within ±initial_range of
    # theirs; for the modulated and mirrored controllers.
    gait_seeds: int = 0
    # The grid's wingbeat frequencies, multiples of the creature's natural (allometric) wingbeat.
    # A champion keeps near the wingbeat it was seeded at, so a seed at the top of the range
    # ends pinned at the controller's ceiling (docs/natural-flight.md).
    gait_wingbeats: tuple[float, ...] = (0.95, 1.2, 1.45)
    reevaluate_elites: bool = False  # evaluation is deterministic, so by default they keep their score
    # Flights per genome: the unperturbed start, then start_trials - 1 starts perturbed by
    # up to the jitters (fixed for the run, drawn from its seed); the genome scores the
    # mean or the min of their fitness. 1: the study's single flight.
    start_trials: int = 1
    start_position_jitter: float = 0.01  # m, each axis uniform in ±this
    start_velocity_jitter: float = 0.1  # m/s, each axis uniform in ±this
    trial_fitness: str = "mean"  # "mean" or "min"
    # Drag rules every trial start is flown under ("substep", "held"); empty: the flight's own.
    trial_drags: tuple[str, ...] = ()

    FIELDS: ClassVar[dict[str, Kind]] = {
        "population": Number(2, whole=True), "elites": Number(0, whole=True), "tournament_size": Number(1, whole=True),
        "blx_alpha": Number(0, limit=LIMITS["blx_alpha"]), "mutation_probability": Number(0, 1),
        "mutation_scale": NON_NEGATIVE, "initial_range": Number(0, above=True, limit=LIMITS["initial_range"]),
        "gait_seeds": Number(0, whole=True),
        "gait_wingbeats": Listing(Number(0, above=True), distinct=True,
                                  wanted="a list of wingbeats (multiples of the natural one)"),
        "reevaluate_elites": Flag(), "start_trials": Number(1, whole=True), "start_position_jitter": NON_NEGATIVE,
        "start_velocity_jitter": NON_NEGATIVE, "trial_fitness": Text(TRIAL_FITNESS),
        "trial_drags": Listing(Text(DRAG_RULES), distinct=True, wanted="a list of drag rules (substep, held)"),
    }

    def validate(self) -> None:
        check_settings(self, self.FIELDS)
        if self.gait_seeds and not self.gait_wingbeats:
            raise SettingError(f"Setting 'gait_seeds' ({self.gait_seeds}) needs at least one wingbeat in "
                               "'gait_wingbeats' to fly its grid at: give one, or set 'gait_seeds' to 0")
        # The population is what the panel shows: say what it needs in its terms.
        needed = max(self.elites + 1, self.tournament_size)
        if self.population < needed:
            raise SettingError(f"Setting 'population' must be at least {needed}, not {self.population}: every "
                               f"generation keeps its {self.elites} best creatures unchanged (setting 'elites') "
                               f"and breeds at least one new one from tournaments of {self.tournament_size} "
                               "(setting 'tournament_size'); raise the population or lower those settings")
        flights = self.population * self.flights_per_genome
        limit = LIMITS["flights_per_generation"]
        if flights > limit.value:
            raise SettingError(f"A population of {self.population:,} flying {self.flights_per_genome} "
                               "flight(s) each (start_trials × trial drag rules) is "
                               f"{flights:,} flights a generation; at most {limit.value:,} "
                               f"(the limit: {limit.reason}): lower the population or the flights per genome")

    @property
    def flights_per_genome(self) -> int:
        """Every trial start under every trial drag rule (the flight's own when there are none)."""
        return self.start_trials * max(1, len(self.trial_drags))


class GAState(TypedDict):
    """What RealCodedGA.state() gives: arrays and JSON-ready values."""

    generation: int
    population: NDArray[np.float64]
    fitness: NDArray[np.float64]
    rng: Mapping[str, Any]  # the bit generator's state


class RealCodedGA:
    """ask() gives the genomes to evaluate; tell() their fitness, in the same order."""

    def __init__(self, settings: EvolutionSettings, genes: int, seed: int,
                 centres: NDArray[np.float64] | None = None):
        """The first population uniform in ±initial_range, around the genomes `centres` in turn
        if given (gaits.GaitSearch.best), else around 0; the same draw either way."""
        settings.validate()
        self.settings = settings
        self.rng = np.random.default_rng(seed)
        self.generation = 0
        self.population = self.rng.uniform(-settings.initial_range, settings.initial_range,
                                           (settings.population, genes))
        if centres is not None:
            self.population += centres[np.arange(settings.population) % len(centres)]
        self.fitness = np.full(settings.population, np.nan)  # nan: not evaluated yet

    def ask(self) -> NDArray[np.float64]:
        """The members of the current population that need an evaluation."""
        asked: NDArray[np.float64] = self.population[self.pending()]
        return asked

    def tell(self, fitness: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Score the asked genomes and breed the next population.

        Returns the generation just scored: its genomes and their fitness.
        """
        pending = self.pending()
        fitness = np.asarray(fitness, dtype=float)
        if fitness.shape != (pending.sum(),):
            raise ValueError(f"tell() needs {pending.sum()} fitness values, got {fitness.shape}")
        self.fitness[pending] = np.where(np.isnan(fitness), FAILED, fitness)
        scored = (self.population.copy(), self.fitness.copy())
        self._breed()
        return scored

    def pending(self) -> NDArray[np.bool_]:
        """Which members of the current population still need an evaluation (a mask)."""
        unscored: NDArray[np.bool_] = np.isnan(self.fitness)
        return unscored

    def _breed(self) -> None:
        settings = self.settings
        order = np.argsort(-self.fitness, kind="stable")
        elites = self.population[order[:settings.elites]]
        children = settings.population - settings.elites
        mothers = self.population[self._tournament(children)]
        fathers = self.population[self._tournament(children)]
        offspring = blend_crossover(mothers, fathers, settings.blx_alpha, self.rng)
        offspring = gaussian_mutation(offspring, settings.mutation_probability, settings.mutation_scale, self.rng)
        kept = np.full(settings.elites, np.nan) if settings.reevaluate_elites else self.fitness[order[:settings.elites]]
        self.population = np.vstack([elites, offspring])
        self.fitness = np.concatenate([kept, np.full(children, np.nan)])
        self.generation += 1

    def _tournament(self, count: int) -> NDArray[np.int64]:
        """Indices of `count` winners, each the fittest of tournament_size drawn at random."""
        entrants = self.rng.integers(0, self.settings.population, (count, self.settings.tournament_size))
        winners: NDArray[np.int64] = entrants[np.arange(count), np.argmax(self.fitness[entrants], axis=1)]
        return winners

    def state(self) -> GAState:
        """Everything needed to continue exactly: arrays and JSON-ready values."""
        return {"generation": self.generation, "population": self.population.copy(),
                "fitness": self.fitness.copy(), "rng": self.rng.bit_generator.state}

    @classmethod
    def from_state(cls, settings: EvolutionSettings, state: Mapping[str, Any]) -> "RealCodedGA":
        ga = cls.__new__(cls)
        ga.settings = settings
        ga.rng = np.random.default_rng()
        ga.rng.bit_generator.state = state["rng"]
        ga.generation = int(state["generation"])
        ga.population = np.array(state["population"], dtype=float)
        ga.fitness = np.array(state["fitness"], dtype=float)
        return ga


def blend_crossover(mothers: NDArray[np.float64], fathers: NDArray[np.float64], alpha: float,
                    rng: np.random.Generator) -> NDArray[np.float64]:
    """BLX-α: each gene uniform on the parents' interval widened by α of its length each side."""
    low, high = np.minimum(mothers, fathers), np.maximum(mothers, fathers)
    reach = alpha * (high - low)
    children: NDArray[np.float64] = rng.uniform(low - reach, high + reach)
    return children


def gaussian_mutation(genomes: NDArray[np.float64], probability: float, scale: float,
                      rng: np.random.Generator) -> NDArray[np.float64]:
    mutated = rng.random(genomes.shape) < probability
    mutants: NDArray[np.float64] = genomes + mutated * rng.normal(0.0, scale, genomes.shape)
    return mutants
