"""How far each way of computing the drag takes a flight from a fine reference.

RK4 is fourth order only if every force is evaluated where its stages are: drag held over
a control step ("held") or over a substep (numpy's "substep") is a first-order error in the
step, recomputed at every stage (the compiled kernel) it is not. Measured as the head's
distance after `duration` from the same genomes flown at REFERENCE_SUBSTEPS on the compiled
kernel (the converged one: numpy's per-substep flight at those substeps is itself a reported
row), for the bench (`python -m flap_addon bench`) and the closing notes of issue 15.
"""

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..creature.spec import CreatureSpec
from ..flight import compiled_aero
from ..flight.simulator import FlightSimulator
from ..flight.task import FlightSettings

REFERENCE_SUBSTEPS = 32
# (label, FlightSettings changes): the rules compared at the flight's own substeps
RULES = (("held", {"drag": "held", "kernel": "numpy"}), ("substep", {"drag": "substep", "kernel": "numpy"}),
         ("stage", {"drag": "substep", "kernel": "compiled"}))


def head_errors(spec: CreatureSpec, flight: FlightSettings, genomes: NDArray[np.float64],
                duration: float) -> dict[str, NDArray[np.float64]]:
    """Per rule (and "substep at 32": numpy's at the reference's substeps), each genome's
    largest head distance (m) from the reference over a flight of `duration` s, floor off."""
    refusal = compiled_aero.unavailable()
    if refusal is not None:
        raise compiled_aero.KernelUnavailable(f"the reference needs the compiled kernel: {refusal}")
    base = dataclasses.replace(flight, duration=duration, floor=flight.start[2] - 1e9, tilt_limit=0.0)

    def heads(**changes: Any) -> NDArray[np.float64]:
        simulator = FlightSimulator(spec, dataclasses.replace(base, **changes), len(genomes), threads=1)
        trace = simulator.evaluate(genomes, early_stop=False, trace=True).trace
        assert trace is not None  # asked for
        return trace["head"]

    reference = heads(drag="substep", kernel="compiled", substeps=REFERENCE_SUBSTEPS)
    flown = {label: heads(**changes) for label, changes in RULES}
    flown[f"substep at {REFERENCE_SUBSTEPS}"] = heads(drag="substep", kernel="numpy", substeps=REFERENCE_SUBSTEPS)
    return {label: np.sqrt(((heads_flown - reference) ** 2).sum(axis=2)).max(axis=0)
            for label, heads_flown in flown.items()}
