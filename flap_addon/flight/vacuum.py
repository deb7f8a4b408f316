"""Vacuum drift: how far a flight's physics is from honest.

With no air and no floor nothing outside the creature pushes it, so its centre of mass
must fall exactly as free fall whatever its wings do. Flown that way for the flight's
duration, any departure is numerical: momentum made from nothing by a step too long for
the servos' stiffness, which evolution finds and uses (25-29 m in 20 s for champions of
the study's physics: docs/natural-flight.md). `vacuum_drift` measures it for genomes.
"""

import dataclasses

import numpy as np
from numpy.typing import NDArray

from ..creature.spec import CreatureSpec
from .simulator import FlightSimulator
from .task import FlightSettings

# m: the most a centre of mass may drift from free fall in a flight of the `natural` preset
# (issue 14; 20 s of flight toward a target 60 m away).
HONEST_DRIFT = 0.5


def vacuum_flight(flight: FlightSettings) -> FlightSettings:
    """The same physics and controller with no aerodynamic force, no floor and no tilt rule
    (every drag coefficient at 0, not the air: the air's density sets the natural wingbeat)."""
    return dataclasses.replace(flight, drag_coefficient=0.0, bluff_drag_coefficient=None,
                               floor=flight.start[2] - 1e9, tilt_limit=0.0)


def vacuum_drift(spec: CreatureSpec, flight: FlightSettings, genomes: NDArray[np.float64],
                 threads: int = 1) -> NDArray[np.float64]:
    """(n,) the largest distance (m, simulated) of each genome's centre of mass from free fall
    over the flight's duration, flown in vacuum (vacuum_flight); inf for a failed simulation."""
    genomes = np.atleast_2d(genomes)
    simulator = FlightSimulator(spec, vacuum_flight(flight), capacity=len(genomes), threads=threads)
    evaluation = simulator.evaluate(genomes, early_stop=False, trace=True)
    assert evaluation.trace is not None  # flown with trace=True
    simulator.air.reset(np.arange(len(genomes)))
    start = simulator.air.subtree_com[0, 1].copy()  # the torso's subtree: the whole creature
    time = evaluation.trace["time"][:, 0]
    fall = time[:, None] * simulator.launch_velocity
    fall[:, 2] -= 0.5 * flight.gravity * time * time
    offset = evaluation.trace["com"] - (start + fall)[:, None, :]  # (steps, n, 3)
    drift: NDArray[np.float64] = np.sqrt((offset * offset).sum(axis=2)).max(axis=0)
    drift[evaluation.failed] = np.inf
    return drift
