"""The study's wing controller: a 9-20-9 sigmoid network driving sine targets.

Genome layout (one row per creature, all float64): input→hidden weights (9×20),
hidden thresholds (20), hidden gains (20), hidden→output weights (20×9), output
thresholds (9), output gains (9). A unit's output is 1 / (1 + exp(-gain·(Σ w·x − threshold))).

Outputs o0..o8 give the four wing targets, eq. (5)-(9):
    H(t)   = Σ o0 over the control steps so far (radians of wingbeat phase)
    θR1 = A1·o1·sin(H − o2),  θL1 = A1·o3·sin(H − o4)   (flapping, A1 = 4π/9)
    θR2 = A2·o5·sin(H − o6),  θL2 = A2·o7·sin(H − o8)   (feathering, A2 = 2π/9)

The "modulated" controller (FlightSettings.controller) is a per-beat modulated
oscillator instead: the same network with 11 outputs, the phase advancing by a
bounded frequency every step and the wingbeat's shape latched once per beat
(ModulatedWings). The "mirrored" one is that oscillator with both wings beating one
stroke, and two outputs that steer by making them differ (MirroredWings). The paper's
flaw (2), outputs that barely change, is measured by flap_addon.modulation for all.

Every operation is elementwise or a sum along a fixed axis, so a creature's
numbers do not depend on how many others share the arrays.
"""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import portable_math
from .task import CONTROLLERS, FlightSettings

INPUTS = 9
OUTPUTS = 9  # the paper controller's
# Outputs of each controller: the paper's o0..o8, the modulated one's frequency and
# five wingbeat parameters per wing (ModulatedWings).
OUTPUT_COUNTS = {"paper": OUTPUTS, "modulated": 11, "mirrored": 8}
INPUT_NAMES = ("target_elevation", "target_azimuth", "target_distance", "right_flap", "left_flap",
               "right_flap_change", "left_flap_change", "body_pitch", "body_heading")
# Target order used everywhere: right flap, left flap, right feather, left feather.
TARGET_NAMES = ("right_flap", "left_flap", "right_feather", "left_feather")


# The wingbeat in physical terms, one value per creature and control step, for both
# controllers: frequency (Hz), and per wing (right, left) the flap's amplitude, offset
# (mean angle) and phase lag behind H, the feather's amplitude, offset and its phase
# lead over the flap (radians). θ1 = offset + amplitude·sin(H − lag),
# θ2 = offset + amplitude·sin(H − lag + lead).
WINGBEAT_NAMES = ("frequency",) + tuple(
    f"{side}_{name}" for name in ("flap_amplitude", "flap_offset", "flap_lag", "feather_amplitude",
                                  "feather_offset", "feather_lead") for side in ("right", "left"))


def output_count(variant: str = "paper") -> int:
    if variant not in OUTPUT_COUNTS:
        raise ValueError(f"Unknown controller '{variant}'; controllers are: {', '.join(CONTROLLERS)}")
    return OUTPUT_COUNTS[variant]


def genome_length(hidden: int, variant: str = "paper", inputs: int = INPUTS) -> int:
    """Genes of a network with `hidden` units for the controller `variant`."""
    outputs = output_count(variant)
    return inputs * hidden + 2 * hidden + hidden * outputs + 2 * outputs


def input_count(flight: FlightSettings) -> int:
    """The network's inputs under these FlightSettings: the study's nine, then roll and the
    torso's roll and pitch rates if asked."""
    return INPUTS + int(flight.roll_input) + 2 * int(flight.rate_inputs)


def genes(flight: FlightSettings) -> int:
    """Genes of a genome for these FlightSettings."""
    return genome_length(flight.hidden_units, flight.controller, input_count(flight))


def constant_genome(flight: FlightSettings, outputs: NDArray[np.float64]) -> NDArray[np.float64]:
    """The genome whose network gives `outputs` (each within 0..1) whatever it senses: every
    weight 0, every gain 1, each output's threshold at −logit(o), so that a flight of it is a
    fixed wingbeat, and a genome near it a wingbeat that its senses modulate a little."""
    hidden, variant, inputs = flight.hidden_units, flight.controller, input_count(flight)
    count = output_count(variant)
    wanted = np.clip(np.asarray(outputs, dtype=float), 1e-9, 1.0 - 1e-9)
    if wanted.shape != (count,):
        raise ValueError(f"The controller '{variant}' has {count} outputs, not {wanted.shape}")
    genome = np.zeros(genome_length(hidden, variant, inputs))
    start = inputs * hidden + hidden
    genome[start:start + hidden] = 1.0  # hidden gains
    genome[-2 * count:-count] = -np.log(wanted / (1.0 - wanted))  # output thresholds
    genome[-count:] = 1.0  # output gains
    return genome


@dataclass(frozen=True)
class Network:
    """The networks of a batch of creatures, unpacked from their genomes."""

    input_weights: NDArray[np.float64]  # (n, inputs, hidden)
    hidden_thresholds: NDArray[np.float64]  # (n, hidden)
    hidden_gains: NDArray[np.float64]  # (n, hidden)
    output_weights: NDArray[np.float64]  # (n, hidden, outputs)
    output_thresholds: NDArray[np.float64]  # (n, outputs)
    output_gains: NDArray[np.float64]  # (n, outputs)

    @classmethod
    def from_genomes(cls, genomes: NDArray[np.float64], hidden: int, variant: str = "paper",
                     inputs: int = INPUTS) -> "Network":
        """The layout of the module's docstring, with the variant's number of outputs."""
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        outputs, wanted = output_count(variant), genome_length(hidden, variant, inputs)
        if genomes.shape[1] != wanted:
            raise ValueError(f"A genome for {hidden} hidden units has {wanted} genes, not {genomes.shape[1]} "
                             f"(controller '{variant}')")
        sizes = (inputs * hidden, hidden, hidden, hidden * outputs, outputs, outputs)
        parts = np.split(genomes, np.cumsum(sizes)[:-1], axis=1)
        count = len(genomes)
        return cls(parts[0].reshape(count, inputs, hidden).copy(), parts[1].copy(), parts[2].copy(),
                   parts[3].reshape(count, hidden, outputs).copy(), parts[4].copy(), parts[5].copy())

    def take(self, rows: NDArray[np.intp]) -> "Network":
        return Network(*(getattr(self, name)[rows] for name in self.__dataclass_fields__))

    def outputs(self, inputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, inputs) inputs -> (n, outputs) outputs in 0..1."""
        hidden = _sigmoid(self.hidden_gains, (inputs[:, :, None] * self.input_weights).sum(axis=1)
                          - self.hidden_thresholds)
        return _sigmoid(self.output_gains, (hidden[:, :, None] * self.output_weights).sum(axis=1)
                        - self.output_thresholds)


def _sigmoid(gain: NDArray[np.float64], activation: NDArray[np.float64]) -> NDArray[np.float64]:
    with np.errstate(over="ignore"):  # exp overflows to inf, giving exactly 0
        output: NDArray[np.float64] = 1.0 / (1.0 + portable_math.exp(-gain * activation))
        return output


def wing_targets(outputs: NDArray[np.float64], phase: NDArray[np.float64], flap_amplitude: float,
                 feather_amplitude: float) -> NDArray[np.float64]:
    """(n, 9) outputs and (n,) phase H(t) -> (n, 4) target angles, in TARGET_NAMES order."""
    amplitude = np.array([flap_amplitude, flap_amplitude, feather_amplitude, feather_amplitude])
    targets: NDArray[np.float64] = amplitude * outputs[:, 1::2] * portable_math.sin(phase[:, None] - outputs[:, 2::2])
    return targets


def wing_controller(flight: FlightSettings, count: int,
                    frequencies: tuple[float, float] | None = None) -> "PaperWings | ModulatedWings":
    """The state that turns each step's outputs into targets, for `count` creatures;
    `frequencies` (Hz) the modulated controller's range (FREQUENCY_RANGE if None)."""
    if flight.controller == "paper":
        return PaperWings(flight, count)
    if flight.controller == "modulated":
        return ModulatedWings(flight, count, frequencies or FREQUENCY_RANGE)
    if flight.controller == "mirrored":
        return MirroredWings(flight, count, frequencies or FREQUENCY_RANGE)
    raise ValueError(f"Unknown controller '{flight.controller}'; controllers are: {', '.join(CONTROLLERS)}")


class PaperWings:
    """Eq. (5)-(9): H(t) the running sum of o0, the targets from this step's outputs."""

    def __init__(self, flight: FlightSettings, count: int):
        self._flight = flight
        self.phase = np.zeros(count)  # H(t), radians

    def targets(self, rows: NDArray[np.intp], outputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """(len(rows), 9) outputs of creatures `rows` -> (len(rows), 4) targets; H advances."""
        self.phase[rows] += outputs[:, 0]
        return wing_targets(outputs, self.phase[rows], self._flight.flap_amplitude,
                            self._flight.feather_amplitude)

    def wingbeat(self, rows: NDArray[np.intp], outputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """The step's wingbeat in WINGBEAT_NAMES terms: θ1 = A1·o1·sin(H − o2), θ2 = A2·o5·sin(H − o6)."""
        flap, feather = self._flight.flap_amplitude, self._flight.feather_amplitude
        zero = np.zeros(len(rows))
        o = outputs
        return np.column_stack([o[:, 0] / (2 * math.pi * self._flight.control_step),
                                flap * o[:, 1], flap * o[:, 3], zero, zero, o[:, 2], o[:, 4],
                                feather * o[:, 5], feather * o[:, 7], zero, zero,
                                o[:, 2] - o[:, 6], o[:, 4] - o[:, 8]])


# Wingbeat frequencies the modulated controller's o0 maps to (Hz): the beat always ends
# within a second, so the wingbeat is re-shaped at least once a second; the top is about
# the paper's (o0 ≤ 1 rad a 1/60 s step: 9.55 Hz).
FREQUENCY_RANGE = (1.0, 9.5)
# s: steered offsets (FlightSettings.steering_offsets) follow the network's as a first-order lag
# of this time constant, as a wing's posture follows a bird's intent. Followed at once, a
# network's outputs flicking between extremes every 1/60 s drove the wings at 30 Hz and pushed
# 40 random controllers up to 6.1 m off free fall in vacuum in 20 s (0.15 m through this lag).
STEERING_TIME = 0.1


def modulated_parameters(outputs: NDArray[np.float64], flap_amplitude: float,
                         feather_amplitude: float) -> NDArray[np.float64]:
    """(n, 11) outputs -> (n, 10) wingbeat parameters, each a (right, left) pair:
    flap amplitude, flap offset, feather amplitude, feather offset, feather lead.

    With A the joint's amplitude setting: amplitude a = A·o in 0..A, offset (the stroke's
    mean angle) b = (A − a)·(2o − 1) within the room the amplitude leaves, so that
    |b| + a ≤ A (targets stay within ±A without clipping); a full stroke is centred, as
    the paper's, and a smaller one can be biased up or down. The feather's phase lead
    over the flap is φ = 2π·(o − ½) in ±π.
    """
    flap = flap_amplitude * outputs[:, 1:3]
    feather = feather_amplitude * outputs[:, 5:7]
    return np.column_stack([flap, (flap_amplitude - flap) * (2 * outputs[:, 3:5] - 1),
                            feather, (feather_amplitude - feather) * (2 * outputs[:, 7:9] - 1),
                            2 * math.pi * (outputs[:, 9:11] - 0.5)])


class ModulatedWings:
    """A per-beat modulated oscillator (a central pattern generator with sensory modulation).

    Every step the phase advances by the network's frequency, f = f_min + (f_max − f_min)·o0
    (`frequencies`, FREQUENCY_RANGE unless FlightSettings.wingbeat_range sets them from the
    creature's natural wingbeat): H += 2π·f·Δt. When H passes a multiple of 2π (and at the start) a
    new beat begins and the step's outputs o1..o10 are latched as its shape
    (modulated_parameters); within a beat the shape stays, so each beat is one clean stroke
    decided by what the creature sensed at its start:
        θ1 = b1 + a1·sin(H),   θ2 = b2 + a2·sin(H + φ)   (each wing its own a, b, φ)
    clipped to ±A1 and ±A2 (a guard only: |b| + a ≤ A already). With
    FlightSettings.steering_offsets the offsets b1, b2 follow every step's outputs within
    the room the beat's amplitudes leave, through a lag of STEERING_TIME (the wingbeat trace
    keeps the latched ones).
    """

    def __init__(self, flight: FlightSettings, count: int, frequencies: tuple[float, float] = FREQUENCY_RANGE):
        self._flight = flight
        self._frequencies = frequencies
        self.phase = np.zeros(count)  # H, radians
        self.beats = np.full(count, -1.0)  # the beat (⌊H/2π⌋) whose shape is latched; -1: none yet
        self.latched = np.zeros((count, 10))  # modulated_parameters of that beat
        self.frequency = np.zeros(count)  # Hz, this step's
        self.offsets = np.full((count, 4), np.nan)  # steered flap R, L and feather R, L offsets; nan: none yet
        self.steering = 1.0 - math.exp(-flight.control_step / STEERING_TIME)  # of the way each step
        self._limits = np.array([flight.flap_amplitude] * 2 + [flight.feather_amplitude] * 2)

    def targets(self, rows: NDArray[np.intp], outputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """(len(rows), 11) outputs of creatures `rows` -> (len(rows), 4) targets; H advances."""
        flight = self._flight
        low, high = self._frequencies
        frequency = low + (high - low) * outputs[:, 0]
        phase = self.phase[rows] + 2 * math.pi * flight.control_step * frequency
        beat = np.floor(phase / (2 * math.pi))
        starts = beat > self.beats[rows]
        if starts.any():
            self.latched[rows[starts]] = modulated_parameters(outputs[starts], flight.flap_amplitude,
                                                              flight.feather_amplitude)
            self.beats[rows[starts]] = beat[starts]
        self.phase[rows], self.frequency[rows] = phase, frequency
        p = self.latched[rows]  # (a copy)
        if flight.steering_offsets:
            p[:, [2, 3, 6, 7]] = self._steered(rows, p, outputs)
        flap = p[:, 2:4] + p[:, 0:2] * portable_math.sin(phase[:, None])
        feather = p[:, 6:8] + p[:, 4:6] * portable_math.sin(phase[:, None] + p[:, 8:10])
        return np.clip(np.column_stack([flap, feather]), -self._limits, self._limits)

    def _steered(self, rows: NDArray[np.intp], latched: NDArray[np.float64],
                 outputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """(len(rows), 4) offsets moved toward this step's outputs' (within the room the beat's
        amplitudes leave), by STEERING_TIME's share of the way; the first ones as they are."""
        wanted = np.column_stack([(self._flight.flap_amplitude - latched[:, 0:2]) * (2 * outputs[:, 3:5] - 1),
                                  (self._flight.feather_amplitude - latched[:, 4:6]) * (2 * outputs[:, 7:9] - 1)])
        now = self.offsets[rows]
        steered: NDArray[np.float64] = np.where(np.isnan(now), wanted, now + self.steering * (wanted - now))
        self.offsets[rows] = steered
        return steered

    def wingbeat(self, rows: NDArray[np.intp], outputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """The step's wingbeat in WINGBEAT_NAMES terms (no flap lag: both wings share H)."""
        p, zero = self.latched[rows], np.zeros((len(rows), 2))
        return np.column_stack([self.frequency[rows], p[:, 0:4], zero, p[:, 4:10]])


# The most the mirrored controller's steering outputs move one wing's flap amplitude and feather
# offset outputs from the shared ones (each way, the other wing the opposite). Steering is
# fine work: beating one wing 0.005 harder and the other 0.005 softer turns the study's
# creature round 417° in 20 s, and feathering them 0.005 apart rolls it 30° in 4 s
# (docs/natural-flight.md), so at a share of 0.25 a network held its steering outputs within
# 0.01 of their middle or tumbled.
STEERING_SHARES = (0.02, 0.005)  # flap amplitude, feather offset


def mirrored_outputs(outputs: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, 8) mirrored outputs -> (n, 11) modulated ones. o0: frequency; o1..o5: the shared
    flap amplitude, flap offset, feather amplitude, feather offset and feather lead; o6 and
    o7 steer: the right wing's flap amplitude and feather offset move by
    2·share·(o − ½) from the shared ones (STEERING_SHARES) and the left wing's the other way
    (within 0..1), as a bird banks by beating one wing harder and twisting the pair like ailerons."""
    shared = outputs[:, 1:6]
    steer = np.zeros_like(shared)
    flap_share, feather_share = STEERING_SHARES
    steer[:, 0] = 2 * flap_share * (outputs[:, 6] - 0.5)
    steer[:, 3] = 2 * feather_share * (outputs[:, 7] - 0.5)
    right, left = np.clip(shared + steer, 0.0, 1.0), np.clip(shared - steer, 0.0, 1.0)
    pairs = np.stack([right, left], axis=2).reshape(len(outputs), 10)  # (right, left) per parameter
    return np.column_stack([outputs[:, 0], pairs])


class MirroredWings(ModulatedWings):
    """The modulated oscillator with both wings' stroke from shared outputs (mirrored_outputs):
    a bird's wings beat as one, and steer by small differences. A network of the modulated
    controller beats its two wings independently; with this one it cannot beat them unevenly
    by chance, and steers by hundredths (STEERING_SHARES): with it, and the population started
    at upright gaits, the natural preset's champions fly upright where the modulated
    controller's rolled over (docs/natural-flight.md). Its wingbeat is the latched beat's, as
    the modulated one's is, so only the targets read the outputs."""

    def targets(self, rows: NDArray[np.intp], outputs: NDArray[np.float64]) -> NDArray[np.float64]:
        return super().targets(rows, mirrored_outputs(outputs))
