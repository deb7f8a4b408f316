"""A creature is checked stable before anything flies it.

A joint whose spring or servo is too stiff for the moments it moves rings faster than the
physics step can follow and blows up: once, a head's spring did so at step 33 of a drop
with zero controls, and every creature of every generation failed. So every new creature
falls for half a second in vacuum with its servos held at zero, then with all of them driven
by full-range square waves (the hardest targets a controller can set), and the creature is
refused, naming the joint (each servo is then driven alone to find it), if MuJoCo finds a
bad state, a number turns non-finite, a body passes the flight's speed limit, or the drop is
not free fall. About 40 ms for a game rig.
"""

from collections.abc import Callable

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..creature.spec import CreatureSpec
from ..errors import SpecError
from .mujoco_model import compile_model
from .task import FlightSettings

CHECK_SECONDS = 0.5  # 120 steps at 1/240 s: blow-ups seen took 2-33
SQUARE_WAVE_HZ = 5.0  # about a wingbeat: each half-period a jump across the joint's whole range
RK4_REACH = 2.8  # ω·Δt: RK4 is stable for an undamped oscillator up to 2√2
FREE_FALL_TOLERANCE = 1e-6  # relative: the torso's centre of mass falls ½gt² whatever the joints do


class _Rollout:
    """One creature in vacuum under given servo targets, watched step by step."""

    def __init__(self, spec: CreatureSpec, flight: FlightSettings):
        self.model = compile_model(spec, timestep=flight.timestep, gravity=flight.gravity, integrator=flight.integrator)
        self.data = mujoco.MjData(self.model)
        self.speed_limit = flight.speed_limit
        self.ranges = self.model.actuator_ctrlrange.copy()
        self.drop = (0.0, 0.0)  # set by a sound run()

    def run(self, targets: Callable[[float], NDArray[np.float64]]) -> str | None:
        """None if the creature stayed sound, else what went wrong and which joint rings.
        A sound run leaves `drop`: how far the whole creature's centre of mass fell, and in what time."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        start = float(self.data.subtree_com[0][2])
        steps = int(round(CHECK_SECONDS / self.model.opt.timestep))
        for step in range(steps):
            self.data.ctrl[:] = targets(step * self.model.opt.timestep)
            mujoco.mj_step(self.model, self.data)
            problem = self._problem()
            if problem:
                return f"{problem} after {step + 1} steps; {self.ringing()}"
        self.drop = (start - float(self.data.subtree_com[0][2]), steps * self.model.opt.timestep)
        return None

    def ringing(self) -> str:
        """The joint whose spring and servo ring fastest against what they move: MuJoCo's
        dof_invweight0 is the inverse of the moment a torque at the joint meets, both sides counted."""
        stiffness = self.model.jnt_stiffness[1:].copy()  # hinges after the free joint, one dof each
        for actuator in range(self.model.nu):
            stiffness[self.model.actuator_trnid[actuator, 0] - 1] += self.model.actuator_gainprm[actuator, 0]
        frequency = np.sqrt(stiffness * self.model.dof_invweight0[6:]) / (2 * np.pi)
        worst = int(np.argmax(frequency))
        step = self.model.opt.timestep
        return (f"joint '{self.model.joint(1 + worst).name}' rings at {frequency[worst]:.3g} Hz against what it "
                f"moves, where a step of {step:.3g} s follows up to about {RK4_REACH / (2 * np.pi * step):.3g} Hz")

    def _problem(self) -> str | None:
        if self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            return "MuJoCo found a bad acceleration (it resets such a state)"
        if not (np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all()):
            return "a position or speed turned non-finite"
        speeds = np.linalg.norm(self.data.sensordata.reshape(-1, 6)[:, :3], axis=1)  # velocimeter, gyro per body
        if speeds.max(initial=0.0) > self.speed_limit:
            return f"a body reached {speeds.max():.3g} m/s, past the speed limit {self.speed_limit:g} m/s"
        return None

    def square_wave(self, servos: NDArray[np.intp]) -> Callable[[float], NDArray[np.float64]]:
        def targets(time: float) -> NDArray[np.float64]:
            values = np.zeros(self.model.nu)
            high = int(time * SQUARE_WAVE_HZ * 2) % 2 == 0
            values[servos] = self.ranges[servos, 1 if high else 0]
            return values
        return targets


def check_stable(spec: CreatureSpec, flight: FlightSettings = FlightSettings()) -> None:
    """Raise a SpecError naming the joint if the creature blows up (module docstring)."""
    rollout = _Rollout(spec, flight)
    held = rollout.run(lambda _time: np.zeros(rollout.model.nu))
    if held is None:
        fallen = free_fall_error(rollout.drop, flight.gravity)
        held = (f"its centre of mass fell {fallen:.3g} times off free fall; {rollout.ringing()}"
                if fallen > FREE_FALL_TOLERANCE else None)
    if held:
        raise SpecError(f"Creature '{spec.name}' is not stable with its servos held still in vacuum: {held}. "
                        "Lower the servo or elastic frequency, or raise the servo armature")
    problem = rollout.run(rollout.square_wave(np.arange(rollout.model.nu)))
    if problem is None:
        return
    for servo in range(rollout.model.nu):  # which one: each alone
        alone = rollout.run(rollout.square_wave(np.array([servo])))
        if alone:
            raise SpecError(f"Creature '{spec.name}' is not stable: driving servo '{rollout.model.actuator(servo).name}' "
                            f"across its range, {alone}. Lower the servo frequency or set a motor force limit")
    raise SpecError(f"Creature '{spec.name}' is not stable with every servo driven across its range: {problem}. "
                    "Lower the servo frequency or set a motor force limit")


def free_fall_error(drop: tuple[float, float], gravity: float) -> float:
    """Relative error of a centre of mass's drop (m, in s) against ½gt² (vacuum, no contact)."""
    fallen, elapsed = drop
    expected = 0.5 * gravity * elapsed**2
    return abs(fallen - expected) / expected
