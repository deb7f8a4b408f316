"""Fixed wingbeats to start evolution from: a grid of them flown, the best kept as seeds.

Evolved from random networks under the natural objective, the study's creature finds flight
on one seed in two, and the fliers it finds roll over and over: a tumbler that stays up is the
stepping stone that evolution climbs (docs/natural-flight.md). Some fixed wingbeats (constant
network outputs) fly upright the whole flight, but a random population rarely holds one.
EvolutionSettings.gait_seeds flies a grid of them first and starts the population around the
best: evolution then begins with creatures that stay up and upright, and learns to steer them.
"""

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..creature.spec import CreatureSpec
from ..errors import SettingError
from ..flight import controller
from ..flight.simulator import FlightSimulator
from ..flight.task import FlightSettings
from .ga import EvolutionSettings

# The values of a symmetric wingbeat besides its frequency (EvolutionSettings.gait_wingbeats), in
# network output units (0..1; controller.modulated_parameters): the flap's amplitude and offset,
# the feather's amplitude and offset, and the feather's lead. Chosen where the study's
# creature's upright fliers were found (docs/natural-flight.md).
GAIT_SHAPES = ((0.5, 0.6, 0.7, 0.8), (0.4, 0.55, 0.7), (0.2, 0.4, 0.6, 0.8), (0.6, 0.8, 1.0), (0.5, 0.75, 1.0))


def grid_gaits(wingbeats: Sequence[float]) -> NDArray[np.float64]:
    """(n, 6) every wingbeat of the grid, in its order: its frequency (one of `wingbeats`,
    multiples of the natural wingbeat), then its shape (GAIT_SHAPES, output units)."""
    return np.array(list(itertools.product(wingbeats, *GAIT_SHAPES)), dtype=float).reshape(-1, 6)


def frequency_output(simulator: FlightSimulator, multiple: float) -> float:
    """The output o0 that beats `multiple` times the creature's natural wingbeat, within 0..1."""
    natural = simulator.natural_wingbeat
    if not natural > 0:
        raise SettingError(f"Setting 'gait_seeds' needs the creature's natural wingbeat, and creature "
                           f"'{simulator.spec.name}' has none (no wing area, or no air or gravity): set it to 0")
    low, high = simulator.wingbeat_limits
    return float(np.clip((multiple * natural - low) / (high - low), 0.0, 1.0))


def gait_outputs(variant: str, gait: NDArray[np.float64]) -> NDArray[np.float64]:
    """The network outputs of controller `variant` that beat both wings as `gait` (6 values)."""
    frequency, flap, flap_offset, feather, feather_offset, lead = gait
    if variant == "modulated":  # each parameter once per wing (right, left)
        return np.array([frequency] + [value for value in gait[1:] for _ in range(2)])
    if variant == "mirrored":  # shared, and the two steering outputs at their middle
        return np.array([frequency, flap, flap_offset, feather, feather_offset, lead, 0.5, 0.5])
    raise ValueError(f"Gaits need the controller 'modulated' or 'mirrored', not '{variant}'")


def search_words(evolution: EvolutionSettings) -> str:
    """What a run with `evolution.gait_seeds` does before its first generation (a minute or so),
    for the progress shown meanwhile."""
    return (f"flying {len(grid_gaits(evolution.gait_wingbeats)):,} fixed wingbeats to start around the "
            f"{evolution.gait_seeds} best")


@dataclass(frozen=True)
class GaitSearch:
    """The grid flown once each from the plain start, in grid order: what a run starts around,
    and whether any of it stays up (a creature none of whose fixed wingbeats does is one
    evolution is unlikely to make fly: the run says so)."""

    creature: str
    multiples: NDArray[np.float64]  # (G,) each gait's wingbeat, a multiple of the natural one
    genomes: NDArray[np.float64]  # (G, genes) controller.constant_genome of each gait
    fitness: NDArray[np.float64]  # (G,)
    airborne: NDArray[np.bool_]  # (G,) above the floor the whole flight
    seconds: NDArray[np.float64]  # (G,) how long above it

    def best(self, count: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The genomes of the `count` fittest gaits, fittest first (ties in grid order), and
        their fitness."""
        chosen = np.argsort(-self.fitness, kind="stable")[:count]
        return self.genomes[chosen], self.fitness[chosen]

    @property
    def summary(self) -> dict[str, int | float]:
        """What a run keeps of it (its checkpoint's `gait_search`)."""
        return {"flown": len(self.fitness), "airborne": int(self.airborne.sum()),
                "longest": float(self.seconds.max())}

    @property
    def warning(self) -> str | None:
        """Said when no gait stays up: None when one does."""
        return no_flier_warning(self.creature, self.summary)


def no_flier_warning(creature: str, summary: Mapping[str, int | float]) -> str | None:
    """GaitSearch.warning from what a run keeps of its search (GaitSearch.summary)."""
    if summary["airborne"]:
        return None
    return (f"None of the {summary['flown']:,} fixed wingbeats of the gait search kept '{creature}' up the "
            f"whole flight (the longest {summary['longest']:.1f} s): evolution starts from creatures that fall "
            "and rarely finds flight. Its wings may be too far behind its centre of mass, or too small for "
            "its weight (docs/natural-flight.md, Which game rigs fly)")


def search_gaits(spec: CreatureSpec, flight: FlightSettings, wingbeats: Sequence[float],
                 threads: int = 0) -> GaitSearch:
    """Every gait of the grid at `wingbeats` (EvolutionSettings.gait_wingbeats), each flown once
    from the plain start under `flight`."""
    gaits = grid_gaits(wingbeats)
    simulator = FlightSimulator(spec, flight, capacity=len(gaits), threads=threads)
    multiples = gaits[:, 0].copy()
    gaits[:, 0] = [frequency_output(simulator, multiple) for multiple in multiples]  # in output units
    genomes = np.array([controller.constant_genome(flight, gait_outputs(flight.controller, gait)) for gait in gaits])
    flown = simulator.evaluate(genomes)
    return GaitSearch(spec.name, multiples, genomes, flown.fitness, flown.airborne,
                      flown.steps * flight.control_step)
