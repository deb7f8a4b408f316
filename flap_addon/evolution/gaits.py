"""Fixed wingbeats to start evolution from: a grid of them flown, the best kept as seeds.

Evolved from random networks under the natural objective, the study's creature finds flight
on one seed in two, and the fliers it finds roll over and over: a tumbler that stays up is the
stepping stone that evolution climbs (docs/natural-flight.md). Some fixed wingbeats (constant
network outputs) fly upright the whole flight, but a random population rarely holds one.
EvolutionSettings.gait_seeds flies a grid of them first and starts the population around the
best: evolution then begins with creatures that stay up and upright, and learns to steer them.
"""

import itertools

import numpy as np
from numpy.typing import NDArray

from ..creature.spec import CreatureSpec
from ..flight import controller
from ..flight.simulator import FlightSimulator
from ..flight.task import FlightSettings

# The values of each parameter of a symmetric wingbeat that the grid flies, in network output
# units (0..1; controller.modulated_parameters): its frequency within the controller's range,
# the flap's amplitude and offset, the feather's amplitude and offset, and the feather's lead.
# With `natural`'s wingbeat range of 0.5-2× the natural frequency, 0.3-0.667 is 0.95-1.5×.
# Chosen where the study's creature's upright fliers were found (docs/natural-flight.md).
GAIT_GRID = ((0.3, 0.5, 0.667), (0.5, 0.6, 0.7, 0.8), (0.4, 0.55, 0.7), (0.2, 0.4, 0.6, 0.8),
             (0.6, 0.8, 1.0), (0.5, 0.75, 1.0))


def grid_gaits() -> NDArray[np.float64]:
    """(n, 6) every wingbeat of GAIT_GRID, in its order."""
    return np.array(list(itertools.product(*GAIT_GRID)), dtype=float)


def gait_outputs(variant: str, gait: NDArray[np.float64]) -> NDArray[np.float64]:
    """The network outputs of controller `variant` that beat both wings as `gait` (6 values)."""
    frequency, flap, flap_offset, feather, feather_offset, lead = gait
    if variant == "modulated":  # each parameter once per wing (right, left)
        return np.array([frequency] + [value for value in gait[1:] for _ in range(2)])
    if variant == "mirrored":  # shared, and the two steering outputs at their middle
        return np.array([frequency, flap, flap_offset, feather, feather_offset, lead, 0.5, 0.5])
    raise ValueError(f"Gaits need the controller 'modulated' or 'mirrored', not '{variant}'")


def best_gaits(spec: CreatureSpec, flight: FlightSettings, count: int,
               threads: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The constant genomes (controller.constant_genome) of the `count` fittest wingbeats of the
    grid, fittest first (ties in grid order), each flown once from the plain start under
    `flight`, and their fitness."""
    genomes = np.array([controller.constant_genome(flight, gait_outputs(flight.controller, gait))
                        for gait in grid_gaits()])
    fitness = FlightSimulator(spec, flight, capacity=len(genomes), threads=threads).evaluate(genomes).fitness
    best = np.argsort(-fitness, kind="stable")[:count]
    return genomes[best], fitness[best]
