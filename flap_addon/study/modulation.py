"""How much a flown controller's outputs modulate its wingbeat (the study's flaw 2, as numbers).

The study found its network's outputs nearly constant: the wingbeat was a fixed
open-loop pattern. For one creature of a traced evaluation (FlightSimulator.evaluate
with trace=True) this reports, over the steps it flew after the first second (the
start's transient left out):

- the standard deviation of each network output (0..1; the outputs mean different
  things in the two controllers),
- the mean of each wingbeat parameter (circular for the phases): left against right
  is the wingbeat's asymmetry, which the study saw in its champion,
- the standard deviation of each wingbeat parameter in physical units
  (controller.WINGBEAT_NAMES: Hz and radians, the same meaning for both controllers,
  so the two are comparable); for the phases (lags and leads) the circular standard
  deviation sqrt(−2·ln R), R the length of the mean of exp(iφ), since a lead of π and
  one of −π are the same,
- the correlation of the left-right flap-amplitude difference (left − right) with the
  target's azimuth input (positive: target to the left): a wingbeat that steers by
  its sensing correlates; a fixed pattern has no variance, and the correlation is NaN;
- the same two per beat (beat_std, beat_azimuth_correlation): each parameter averaged
  over each whole wingbeat (H from one multiple of 2π to the next) first. The paper's
  outputs also change within a beat, following the wing's own angle among the inputs;
  that reshapes the stroke but is no beat-to-beat adaptation, and these leave it out.
  For the modulated controller, whose shape is latched per beat, they differ from the
  per-step numbers only by the frequency's changes within a beat.
"""

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..flight.controller import WINGBEAT_NAMES

if TYPE_CHECKING:  # the simulation (mujoco) is imported only by what flies
    from ..flight.simulator import Evaluation

SETTLE = 1.0  # s left out at the start
AZIMUTH = 1  # the target azimuth's column among the network inputs (controller.INPUT_NAMES)
PHASES = frozenset(name for name in WINGBEAT_NAMES if name.endswith(("_lag", "_lead")))


@dataclass(frozen=True)
class Modulation:
    steps: int  # control steps measured
    output_std: tuple[float, ...]  # per network output
    wingbeat_mean: dict[str, float]  # per WINGBEAT_NAMES entry (circular for a phase)
    wingbeat_std: dict[str, float]  # per WINGBEAT_NAMES entry
    flap_difference_std: float  # of left − right flap amplitude, rad
    azimuth_correlation: float  # of left − right flap amplitude with the target azimuth; NaN if either is constant
    beats: int  # whole wingbeats measured
    beat_std: dict[str, float]  # per WINGBEAT_NAMES entry, of its means over each whole beat
    beat_flap_difference_std: float  # of the beat means of left − right flap amplitude
    beat_azimuth_correlation: float  # of the beat means of left − right flap amplitude and of the azimuth

    def summary(self) -> str:
        w = self.wingbeat_std
        return (f"over {self.steps} steps: std frequency {w['frequency']:.3g} Hz, flap amplitude "
                f"R {w['right_flap_amplitude']:.3g} / L {w['left_flap_amplitude']:.3g} rad, "
                f"L−R {self.flap_difference_std:.3g} rad, correlation of L−R with azimuth "
                f"{self.azimuth_correlation:.2f} (per beat, {self.beats} beats: {self.beat_azimuth_correlation:.2f})")


def measure(evaluation: "Evaluation", control_step: float, creature: int = 0, settle: float = SETTLE) -> Modulation:
    """The modulation of creature `creature` of a traced evaluation."""
    trace = evaluation.trace
    if trace is None:
        raise ValueError("The evaluation has no trace: evaluate with trace=True")
    first, last = int(round(settle / control_step)), int(evaluation.steps[creature])
    flown = slice(first, max(first, last))
    outputs = trace["outputs"][flown, creature]
    wingbeat = trace["wingbeat"][flown, creature]
    azimuth = trace["inputs"][flown, creature, AZIMUTH]
    names = list(WINGBEAT_NAMES)
    difference = (wingbeat[:, names.index("left_flap_amplitude")]
                  - wingbeat[:, names.index("right_flap_amplitude")])
    beat = np.floor(trace["phase"][flown, creature] / (2 * math.pi))
    whole = np.unique(beat)[1:-1]  # the first and last beat measured may be cut
    names += ["difference", "azimuth"]
    columns = np.column_stack([wingbeat, difference, azimuth])
    means = np.array([[_mean(name, column[beat == b]) for name, column in zip(names, columns.T)]
                      for b in whole]).reshape(len(whole), len(names))
    return Modulation(len(outputs), tuple(_std(column) for column in outputs.T),
                      {name: _mean(name, column) for name, column in zip(WINGBEAT_NAMES, wingbeat.T)},
                      {name: _spread(name, column) for name, column in zip(WINGBEAT_NAMES, wingbeat.T)},
                      _std(difference), _correlation(difference, azimuth), len(whole),
                      {name: _spread(name, column) for name, column in zip(WINGBEAT_NAMES, means.T)},
                      _std(means[:, -2]), _correlation(means[:, -2], means[:, -1]))


def _mean(name: str, values: NDArray[np.float64]) -> float:
    if name in PHASES:
        return math.atan2(float(np.sin(values).mean()), float(np.cos(values).mean()))
    return float(values.mean())


def _spread(name: str, values: NDArray[np.float64]) -> float:
    """The standard deviation of a wingbeat parameter, circular for a phase."""
    if name not in PHASES or not len(values) or values.min() == values.max():
        return _std(values)
    length = math.hypot(float(np.sin(values).mean()), float(np.cos(values).mean()))
    return math.sqrt(-2 * math.log(min(length, 1.0))) if length > 0 else math.inf


def _std(values: NDArray[np.float64]) -> float:
    """The standard deviation; exactly 0 for a constant (np.std's mean would leave rounding noise)."""
    if not len(values):
        return math.nan
    return 0.0 if values.min() == values.max() else float(np.std(values))


def _correlation(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Pearson's r, NaN when there are fewer than two values or either does not vary."""
    if len(a) < 2 or a.min() == a.max() or b.min() == b.max():
        return math.nan
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum()) / math.sqrt(float((a * a).sum()) * float((b * b).sum()))
