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
  needs costs reward;
- head first: 1 − w·(1 − cos θ)/2, θ the angle between the torso's forward axis and its
  velocity, w = min(1, speed / HEAD_FIRST_SPEED): nothing for flying backwards, half for
  sideways, and hovering (slower than HEAD_FIRST_SPEED) forgiven in proportion. Evolved
  without it, upright creatures learnt to fly tail first;
- steady (FlightSettings.steady_rate ω₀ above 0): 1 / (1 + (|ω| / ω₀)²), ω the torso's
  angular velocity: half the reward turning at ω₀. A bird's body holds still under its
  beating wings; evolved without it, creatures that reach the target wobbled and rolled
  over and over about their long axis (docs/natural-flight.md).
"""

import numpy as np
from numpy.typing import NDArray


HEAD_FIRST_SPEED = 1.0  # m/s: slower than this, flying other than head first is forgiven in proportion


def natural_factor(up_z: NDArray[np.float64], power: NDArray[np.float64], power_budget: float,
                   velocity: NDArray[np.float64], spin: NDArray[np.float64],
                   steady_rate: float = 0.0) -> NDArray[np.float64]:
    """(n,) factors from each torso's up axis's world z component, the servos' power (W), the
    torso's velocity (n, 3) in its own axes (forward first) and its angular velocity `spin`
    (n, 3, rad/s); `power_budget` (W) is the mass times FlightSettings.power_scale, and
    `steady_rate` FlightSettings.steady_rate (0: no steady factor)."""
    upright = np.maximum(up_z, 0.0)
    speed = np.sqrt((velocity * velocity).sum(axis=1))
    backward = 0.5 * (1.0 - velocity[:, 0] / np.maximum(speed, 1e-12))
    head_first = 1.0 - np.minimum(speed / HEAD_FIRST_SPEED, 1.0) * backward
    factor: NDArray[np.float64] = upright * head_first / (1.0 + power / power_budget)
    if steady_rate > 0:
        factor /= 1.0 + (spin * spin).sum(axis=1) / (steady_rate * steady_rate)
    return factor


def servo_power(force: NDArray[np.float64], velocity: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n,) the mechanical power (W) of each creature's servos, (n, servos) torques and speeds."""
    power: NDArray[np.float64] = np.abs(force * velocity).sum(axis=1)
    return power
