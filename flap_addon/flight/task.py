"""The flight task and its physics: time steps, air, start, target, controller scale.

Defaults are the study's values (PAPER.md); every number is a setting so that a
preset file can change it.
"""

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

from ..errors import SettingError
from ..limits import LIMITS
from ..schema import (FINITE, NON_NEGATIVE, POINT, POSITIVE, Flag, Kind, Listing, Nullable, Number, Text,
                      check_settings, number_text)

DRAG_RULES = ("substep", "held")
INTEGRATORS = ("rk4", "implicitfast", "implicit", "euler")
CONTROLLERS = ("paper", "modulated", "mirrored")
AERO_MODELS = ("drag", "lift")
OBJECTIVES = ("approach", "natural")
KERNELS = ("numpy", "compiled")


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
    # (amplitudes, offsets, feather lead per wing) it sets once per beat (controller.py);
    # "mirrored": that oscillator with one stroke for both wings and two outputs to steer.
    controller: str = "paper"
    # A tenth network input: the torso's roll (radians, 0 upright). The study's nine inputs
    # include pitch and heading but no roll, so its controllers cannot sense being upside down.
    roll_input: bool = False
    # Degrees: the evaluation also ends, as at the floor, when the torso's up axis leans
    # further than this from vertical (0: never). The study had no such rule, and its
    # champions tumble; a creature that flips over has failed, as a bird would.
    tilt_limit: float = 0.0
    # m/s: a body whose centre of mass moves faster than this has exploded (the simulation
    # blew up, no flight does it), and the creature fails, as when MuJoCo resets it. The
    # fastest animals reach ~90 m/s in a dive (the peregrine), but this bounds every body,
    # not the creature: tumbling, the study's creature whips its head and tail past that
    # (up to 111 m/s in the champions of docs/runs, 105 m/s in 30 generations of the
    # default preset), so the bound is the speed of sound, where the drag law (incompressible
    # air) means nothing and which no flapping animal nears. Explosions seen: 74,000 m/s.
    speed_limit: float = 340.0
    # Each triangle's force, along its normal (drag.py): "drag", the study's, ½·ρ·Cd·A·v_n²,
    # which gives a plate at a small angle of attack α almost nothing (∝ sin²α); "lift", a
    # flat plate's, ½·ρ·Cd·A·|v|²·sin α (∝ sin α, the study's at 90°), so wings lift and glide.
    aero: str = "drag"
    # Two more network inputs: the torso's roll rate and pitch rate (rad/s, its own axes),
    # what a bird's inner ear and eyes tell it to stabilise by.
    rate_inputs: bool = False
    # The modulated controller's wingbeat frequencies, as multiples of the creature's natural
    # (allometric) wingbeat (creature/allometry.py); (0, 0): controller.FREQUENCY_RANGE's fixed
    # 1-9.5 Hz, whatever the creature's size.
    wingbeat_range: tuple[float, float] = (0.0, 0.0)
    # "approach": eq. (10), approaching and facing the target; "natural": eq. (10)'s term
    # multiplied each step by factors in [0, 1] for flight as an animal flies (objective.py):
    # upright, head first, and sparing with the servos' power.
    objective: str = "approach"
    power_scale: float = 20.0  # W/kg: the servos' mechanical power at which "natural" halves the reward
    steady_rate: float = 0.0  # rad/s: the torso's turn rate at which "natural" halves the reward (0: no such factor)
    # m/s: the creature starts flying level at this speed, head first (0: from rest, the study's
    # start). A bird is filmed in flight, not dropped: from rest it has first to fall to
    # gather the speed its wings lift at.
    launch_speed: float = 0.0
    # The modulated controller's stroke offsets (each wing's mean flap and feather angle)
    # follow the network every control step instead of once a beat: a wingbeat's rhythm and
    # size are kept for the beat, its posture steers at once, as a bird trims its wings.
    steering_offsets: bool = False
    # Reflexes under the network, as a bird's vestibular reflexes work under its intent: the
    # feather targets move by roll_reflex × e_roll, opposite on the two wings (as ailerons
    # do), and by pitch_reflex × e_pitch, alike on both, with e the torso's roll (right wing
    # down +) or pitch (nose up +) read reflex_lead seconds ahead by its rate; rad per rad,
    # 0: none. A flapping creature of the study's build pitches over in 0.2-0.5 s, before
    # a slow wingbeat's next beat could react (docs/natural-flight.md).
    roll_reflex: float = 0.0
    pitch_reflex: float = 0.0
    reflex_lead: float = 0.1  # s
    # The Cd of what is not a lifting surface (None: drag_coefficient, as every triangle's): the
    # torso, the head, and the wings' and tail's edges (drag.bluff_triangles). Under "lift",
    # 0.35 gives a sphere Hoerner's drag coefficient of 0.47 (test_lift.py).
    bluff_drag_coefficient: float | None = None
    # Which code computes the drag: "numpy" (drag.NumpyDrag), called from Python as `drag`
    # says; "compiled" (compiled_aero.py), inside MuJoCo's step at every stage of RK4 (or of
    # the integrator), more exact than per substep and cheaper (a generation 0.66-0.70 of numpy's
    # per substep: docs/performance.md). A run records the one it flew with, so each champion
    # replays with its own.
    kernel: str = "numpy"

    FIELDS: ClassVar[dict[str, Kind]] = {
        "control_step": POSITIVE, "substeps": Number(1, whole=True), "integrator": Text(INTEGRATORS),
        "gravity": NON_NEGATIVE, "air_density": NON_NEGATIVE, "drag_coefficient": NON_NEGATIVE,
        "drag": Text(DRAG_RULES), "duration": Number(0, above=True, limit=LIMITS["duration"]),
        "start": POINT, "target": POINT, "floor": FINITE, "flap_amplitude": POSITIVE,
        "feather_amplitude": POSITIVE, "hidden_units": Number(1, whole=True, limit=LIMITS["hidden_units"]),
        "drag_merge_angle": Number(0, 90, below=True), "controller": Text(CONTROLLERS), "roll_input": Flag(),
        "tilt_limit": Number(0, 180, below=True), "speed_limit": POSITIVE, "aero": Text(AERO_MODELS),
        "rate_inputs": Flag(), "wingbeat_range": Listing(NON_NEGATIVE, length=2, wanted="two numbers (low, high)"),
        "objective": Text(OBJECTIVES), "power_scale": POSITIVE, "steady_rate": NON_NEGATIVE,
        "launch_speed": NON_NEGATIVE, "steering_offsets": Flag(), "roll_reflex": FINITE, "pitch_reflex": FINITE,
        "reflex_lead": NON_NEGATIVE, "bluff_drag_coefficient": Nullable(NON_NEGATIVE),
        "kernel": Text(KERNELS),
    }

    def validate(self) -> None:
        check_settings(self, self.FIELDS)
        if self.start[2] <= self.floor:
            raise SettingError(f"The start height {self.start[2]} m must be above the floor ({self.floor} m)")
        steps = self.duration / self.control_step * self.substeps
        limit = LIMITS["physics_steps"]
        if steps > limit.value:
            raise SettingError(f"A flight of {self.duration:g} s at a control step of {self.control_step:g} s "
                               f"and {self.substeps} substeps is {number_text(steps)} physics steps; at most "
                               f"{number_text(limit.value)} (the limit: {limit.reason}): shorten 'duration' or "
                               "lengthen 'control_step'")
        if self.launch_speed >= self.speed_limit:
            raise SettingError(f"Setting 'launch_speed' ({self.launch_speed:g} m/s) must be below 'speed_limit' "
                               f"({self.speed_limit:g} m/s), past which a creature counts as exploded")
        low, high = self.wingbeat_range
        if (low, high) != (0.0, 0.0):
            if not 0 < low < high:
                raise SettingError(f"Setting 'wingbeat_range' must be (0, 0) or two multiples of the natural "
                                   f"wingbeat, low below high and above 0, not ({low:g}, {high:g})")
            if self.controller == "paper":
                raise SettingError("Setting 'wingbeat_range' needs the controller 'modulated' or 'mirrored' (the "
                                   f"paper controller's wingbeat is its own output), not '{self.controller}'")
        if self.kernel == "compiled" and self.drag != "substep":
            raise SettingError(f"Setting 'kernel' 'compiled' computes the drag at every stage of each substep, "
                               f"which needs 'drag' 'substep', not '{self.drag}' (held drag is numpy's)")
        if self.control_steps < 1:
            raise SettingError(f"Setting 'duration' must be at least one control step ({self.control_step:g} s), "
                               f"not {self.duration:g}")

    def with_drag(self, rule: str) -> "FlightSettings":
        """These settings under the drag rule `rule` (DRAG_RULES): held drag is numpy's, so under
        it a compiled kernel's settings fly numpy's; per substep they keep their kernel."""
        return dataclasses.replace(self, drag=rule, kernel=self.kernel if rule == "substep" else "numpy")

    @property
    def timestep(self) -> float:
        return self.control_step / self.substeps

    @property
    def control_steps(self) -> int:
        return int(round(self.duration / self.control_step))
