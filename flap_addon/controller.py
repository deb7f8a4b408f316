"""The study's wing controller: a 9-20-9 sigmoid network driving sine targets.

Genome layout (one row per creature, all float64): input→hidden weights (9×20),
hidden thresholds (20), hidden gains (20), hidden→output weights (20×9), output
thresholds (9), output gains (9). A unit's output is 1 / (1 + exp(-gain·(Σ w·x − threshold))).

Outputs o0..o8 give the four wing targets, eq. (5)-(9):
    H(t)   = Σ o0 over the control steps so far (radians of wingbeat phase)
    θR1 = A1·o1·sin(H − o2),  θL1 = A1·o3·sin(H − o4)   (flapping, A1 = 4π/9)
    θR2 = A2·o5·sin(H − o6),  θL2 = A2·o7·sin(H − o8)   (feathering, A2 = 2π/9)

Every operation is elementwise or a sum along a fixed axis, so a creature's
numbers do not depend on how many others share the arrays.
"""

from dataclasses import dataclass

import numpy as np

INPUTS = 9
OUTPUTS = 9
INPUT_NAMES = ("target_elevation", "target_azimuth", "target_distance", "right_flap", "left_flap",
               "right_flap_change", "left_flap_change", "body_pitch", "body_heading")
# Target order used everywhere: right flap, left flap, right feather, left feather.
TARGET_NAMES = ("right_flap", "left_flap", "right_feather", "left_feather")


def genome_length(hidden: int) -> int:
    return INPUTS * hidden + 2 * hidden + hidden * OUTPUTS + 2 * OUTPUTS


@dataclass(frozen=True)
class Network:
    """The networks of a batch of creatures, unpacked from their genomes."""

    input_weights: np.ndarray  # (n, 9, hidden)
    hidden_thresholds: np.ndarray  # (n, hidden)
    hidden_gains: np.ndarray  # (n, hidden)
    output_weights: np.ndarray  # (n, hidden, 9)
    output_thresholds: np.ndarray  # (n, 9)
    output_gains: np.ndarray  # (n, 9)

    @classmethod
    def from_genomes(cls, genomes: np.ndarray, hidden: int) -> "Network":
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        if genomes.shape[1] != genome_length(hidden):
            raise ValueError(f"A genome for {hidden} hidden units has {genome_length(hidden)} genes, "
                             f"not {genomes.shape[1]}")
        sizes = (INPUTS * hidden, hidden, hidden, hidden * OUTPUTS, OUTPUTS, OUTPUTS)
        parts = np.split(genomes, np.cumsum(sizes)[:-1], axis=1)
        count = len(genomes)
        return cls(parts[0].reshape(count, INPUTS, hidden).copy(), parts[1].copy(), parts[2].copy(),
                   parts[3].reshape(count, hidden, OUTPUTS).copy(), parts[4].copy(), parts[5].copy())

    def take(self, rows: np.ndarray) -> "Network":
        return Network(*(getattr(self, name)[rows] for name in self.__dataclass_fields__))

    def outputs(self, inputs: np.ndarray) -> np.ndarray:
        """(n, 9) inputs -> (n, 9) outputs in 0..1."""
        hidden = _sigmoid(self.hidden_gains, (inputs[:, :, None] * self.input_weights).sum(axis=1)
                          - self.hidden_thresholds)
        return _sigmoid(self.output_gains, (hidden[:, :, None] * self.output_weights).sum(axis=1)
                        - self.output_thresholds)


def _sigmoid(gain: np.ndarray, activation: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):  # exp overflows to inf, giving exactly 0
        return 1.0 / (1.0 + np.exp(-gain * activation))


def wing_targets(outputs: np.ndarray, phase: np.ndarray, flap_amplitude: float,
                 feather_amplitude: float) -> np.ndarray:
    """(n, 9) outputs and (n,) phase H(t) -> (n, 4) target angles, in TARGET_NAMES order."""
    amplitude = np.array([flap_amplitude, flap_amplitude, feather_amplitude, feather_amplitude])
    return amplitude * outputs[:, 1::2] * np.sin(phase[:, None] - outputs[:, 2::2])
