"""The "natural" objective's factors: what, besides approaching the target, makes a flight
one an animal would fly.

Eq. (10) rewards nearing and facing the target, however the creature gets there, and its
champions tumble and buzz (docs/reproduction.md). The natural objective multiplies each
step's eq. (10) term by factors in [0, 1], as the MuJoCo fly model's tasks multiply theirs,
each graded so that evolution can climb it, none a cliff:

- upright: the cosine of the torso's tilt from vertical, nothing from sideways on (a
  bird banks in a turn, and is never on its back);
- energy: 1 / (1 + P / (m · power_scale)), with P the servos' mechanical power (the sum
  of |torque · joint speed|: a muscle spends on negative work too) and m the creature's
  mass: half the reward at `power_scale` W/kg, so a wingbeat harder or faster than flight
  needs costs reward.
"""

import numpy as np
from numpy.typing import NDArray


def natural_factor(up_z: NDArray[np.float64], power: NDArray[np.float64],
                   power_budget: float) -> NDArray[np.float64]:
    """(n,) factors from each torso's up axis's world z component and the servos' power (W);
    `power_budget` (W) is the mass times FlightSettings.power_scale."""
    factor: NDArray[np.float64] = np.maximum(up_z, 0.0) / (1.0 + power / power_budget)
    return factor


def servo_power(force: NDArray[np.float64], velocity: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n,) the mechanical power (W) of each creature's servos, (n, servos) torques and speeds."""
    power: NDArray[np.float64] = np.abs(force * velocity).sum(axis=1)
    return power
