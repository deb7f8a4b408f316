"""The flight task and its physics: time steps, air, start, target, controller scale.

Defaults are the study's values (PAPER.md); every number is a setting so that a
preset file can change it.
"""

import math
from dataclasses import dataclass

from ..errors import SettingError, require_non_negative, require_positive, require_whole

DRAG_RULES = ("substep", "held")
INTEGRATORS = ("rk4", "implicitfast", "implicit", "euler")
CONTROLLERS = ("paper", "modulated")


@dataclass(frozen=True)
class FlightSettings:
    control_step: float = 1 / 60  # s, one network evaluation and one fitness term
    substeps: int = 4  # physics steps per control step (1/240 s)
    # MuJoCo's integrator. "rk4": flapping in vacuum leaves the centre of mass falling
    # at g to 0.4%; the cheaper "implicitfast" let wingbeats alone push it (model.py).
    integrator: str = "rk4"
    gravity: float = 9.8  # m/s²
    air_density: float = 1.28  # kg/m³
    drag_coefficient: float = 1.1  # Cd of every triangle
    # "substep": drag recomputed every physics step; "held": once per control step (the study)
    drag: str = "substep"
    duration: float = 20.0  # s, at most
    start: tuple[float, float, float] = (0.0, 0.0, 20.0)  # head position, Blender frame (z up)
    target: tuple[float, float, float] = (40.0, 40.0, 40.0)
    floor: float = 10.0  # m; the evaluation ends when the head is this low
    flap_amplitude: float = 4 * math.pi / 9  # rad, eq. (5)-(6)
    feather_amplitude: float = 2 * math.pi / 9  # rad, eq. (7)-(8)
    hidden_units: int = 20
    # Degrees: neighbouring triangles whose normals differ by less are merged into one
    # drag panel (0 = exact, one panel per triangle); for dense artist meshes.
    drag_merge_angle: float = 0.0
    # "paper": eq. (5)-(9), the targets set afresh by every step's outputs; "modulated": a
    # wingbeat oscillator whose frequency the network sets every step and whose shape
    # (amplitudes, offsets, feather lead per wing) it sets once per beat (controller.py).
    controller: str = "paper"
    # A tenth network input: the torso's roll (radians, 0 upright). The study's nine inputs
    # include pitch and heading but no roll, so its controllers cannot sense being upside down.
    roll_input: bool = False
    # Degrees: the evaluation also ends, as at the floor, when the torso's up axis leans
    # further than this from vertical (0: never). The study had no such rule, and its
    # champions tumble; a creature that flips over has failed, as a bird would.
    tilt_limit: float = 0.0

    def validate(self) -> None:
        require_positive(self, "control_step", "duration", "flap_amplitude", "feather_amplitude")
        require_non_negative(self, "gravity", "air_density", "drag_coefficient", "drag_merge_angle", "tilt_limit")
        if self.tilt_limit >= 180:
            raise SettingError(f"Setting 'tilt_limit' must be below 180 degrees, not {self.tilt_limit}")
        require_whole(self, "substeps", "hidden_units")
        if self.drag_merge_angle >= 90:
            raise SettingError(f"Setting 'drag_merge_angle' must be below 90 degrees, not {self.drag_merge_angle}")
        if self.integrator not in INTEGRATORS:
            raise SettingError(f"Setting 'integrator' must be one of {', '.join(INTEGRATORS)}, "
                               f"not '{self.integrator}'")
        if self.controller not in CONTROLLERS:
            raise SettingError(f"Setting 'controller' must be one of {', '.join(CONTROLLERS)}, "
                               f"not '{self.controller}'")
        if self.drag not in DRAG_RULES:
            raise SettingError(f"Setting 'drag' must be one of {', '.join(DRAG_RULES)}, not '{self.drag}'")
        for name in ("start", "target"):
            point = getattr(self, name)
            if len(point) != 3 or not all(math.isfinite(x) for x in point):
                raise SettingError(f"Setting '{name}' must be three finite numbers (x, y, z), not {point}")
        if not math.isfinite(self.floor):
            raise SettingError(f"Setting 'floor' must be a finite height, not {self.floor}")
        if self.start[2] <= self.floor:
            raise SettingError(f"The start height {self.start[2]} m must be above the floor ({self.floor} m)")

    @property
    def timestep(self) -> float:
        return self.control_step / self.substeps

    @property
    def control_steps(self) -> int:
        return int(round(self.duration / self.control_step))
