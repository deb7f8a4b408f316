"""A batch of simulations of one creature in still air, on `mujoco.batch`.

One persistent batch holds a simulation per creature. Each body's twist at its
centre of mass comes from a velocimeter and a gyro on a site there (body axes);
the drag wrenches go into `xfrc_applied` (world axes, at the centre of mass)
every physics substep ("substep") or once per control step ("held"). Under the compiled
kernel (FlightSettings.kernel) the model carries its drag surfaces instead, and MuJoCo's
passive callback applies them at every RK4 stage of every substep (compiled_aero.py); its
model is then marked for the control step inside MuJoCo's step too (compiled_control.py).
"""

from collections import deque
from collections.abc import Callable

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..creature.spec import CreatureSpec
from . import compiled_aero, compiled_control
from .drag import DragModel, DragSurfaces, NumpyDrag
from .drag_merge import merged_surfaces
from .mujoco_model import build_mjspec, compiled
from .task import FlightSettings

VELOCITY_STAGE = int(mujoco.mjtStage.mjSTAGE_VEL)
# MuJoCo's own messages about unstable simulations, newest last. Each one is also
# counted in the simulation's warning counters, which is how a death is detected;
# kept here instead of being printed and appended to MUJOCO_LOG.TXT in the cwd.
RECENT_MUJOCO_WARNINGS: deque[str] = deque(maxlen=20)


class AeroBatch:
    """`capacity` simulations of `spec`, its torso origin placed at `position`.

    `drag_model` is the drag implementation: any class built as
    `drag_model(surfaces, capacity)` with `wrenches(twists)` as `NumpyDrag` has, so a
    compiled one can be slotted in and checked against the numpy reference. Under the
    compiled kernel it is not used: the drag is inside MuJoCo's step.
    """

    model: mujoco.MjModel
    batch: mujoco.batch.Batch
    # The batch's own state, (capacity, ...) each, bound: writes reach the simulations.
    qpos: NDArray[np.float64]
    qvel: NDArray[np.float64]
    ctrl: NDArray[np.float64]
    xfrc: NDArray[np.float64]
    sensors: NDArray[np.float64]
    xipos: NDArray[np.float64]
    xmat: NDArray[np.float64]
    subtree_com: NDArray[np.float64]
    xquat: NDArray[np.float64]
    xpos: NDArray[np.float64]
    actuator_force: NDArray[np.float64]
    actuator_velocity: NDArray[np.float64]

    def __init__(self, spec: CreatureSpec, flight: FlightSettings, capacity: int,
                 position: ArrayLike = (0.0, 0.0, 0.0), threads: int = 0,
                 drag_model: Callable[[DragSurfaces, int], DragModel] = NumpyDrag):
        flight.validate()
        mujoco.set_mju_user_warning(RECENT_MUJOCO_WARNINGS.append)
        self.spec, self.flight, self.capacity = spec, flight, capacity
        # triangles merged into panels when drag_merge_angle > 0
        self.surfaces = DragSurfaces.from_bodies(spec.bodies, flight.air_density, flight.drag_coefficient,
                                                 surfaces=merged_surfaces(spec.bodies, flight.drag_merge_angle),
                                                 aero=flight.aero, bluff_coefficient=flight.bluff_drag_coefficient)
        self.compiled = compiled_aero.kernel_for(flight) == "compiled"  # else numpy, said once
        model_spec = build_mjspec(spec, position=position, timestep=flight.timestep,
                                  gravity=flight.gravity, integrator=flight.integrator)
        self.control_id: float | None = None  # compiled_control.MODEL_FIELD's id, under the compiled kernel
        if self.compiled:
            bodies = np.arange(1, len(spec.bodies) + 1)  # the model's, checked below
            model_spec.add_numeric(name=compiled_aero.TABLE_NAME,
                                   data=compiled_aero.table(self.surfaces, bodies).tolist())
            self.control_id = float(id(self))  # unique among the living, whichever copy of Flap made it
            model_spec.add_numeric(name=compiled_control.MODEL_FIELD, data=[compiled_control.MODEL_MAGIC,
                                                                             self.control_id])
            model_spec.nuserdata = 1  # each simulation's row + 1, for the control callback
        self.model = compiled(model_spec, spec)
        self.batch = mujoco.batch.Batch(self.model, capacity, threads, persistent=True)
        self.drag = drag_model(self.surfaces, capacity)
        self.bodies = np.array([self.model.body(b.name).id for b in spec.bodies])
        if not np.array_equal(self.bodies, np.arange(1, self.model.nbody)):
            raise ValueError("the creature's bodies must be the model's bodies after the world, in order")
        self._body_slice = slice(1, self.model.nbody)  # a slice: views, not copies
        bind = self.batch.bind
        self.qpos, self.qvel, self.ctrl, self.xfrc = bind("qpos"), bind("qvel"), bind("ctrl"), bind("xfrc_applied")
        self.sensors, self.xipos, self.xmat = bind("sensordata"), bind("xipos"), bind("xmat")
        self.subtree_com, self.xquat, self.xpos = bind("subtree_com"), bind("xquat"), bind("xpos")
        self.actuator_force, self.actuator_velocity = bind("actuator_force"), bind("actuator_velocity")
        self._userdata = bind("userdata") if self.compiled else None
        # (physics steps per call, calls) for one control step
        self._schedule = (1, flight.substeps) if flight.drag == "substep" and not self.compiled \
            else (flight.substeps, 1)

    def reset(self, rows: NDArray[np.intp], starts: NDArray[np.float64] | None = None) -> None:
        """Back to the model's initial state, with derived fields current and no drag applied.

        `starts` (len(rows), 6), if given, moves each creature by (dx, dy, dz) and sets it
        moving at (vx, vy, vz) m/s as a whole: a perturbed start.
        """
        if starts is None:
            self.batch.reset(rows, stage=VELOCITY_STAGE)
        else:
            self.batch.reset(rows, stage=int(mujoco.mjtStage.mjSTAGE_NONE))
            self.qpos[rows, :3] += starts[:, :3]  # the torso's free joint: position, then velocity
            self.qvel[rows, :3] = starts[:, 3:]
            self.batch.forward(rows, stage=VELOCITY_STAGE)
        self.xfrc[rows] = 0.0
        if self._userdata is not None:  # the reset cleared the simulations' rows
            self._userdata[rows, 0] = rows + 1.0

    def advance(self, rows: NDArray[np.intp], after_substep: Callable[[], None] | None = None) -> None:
        """One control step of physics for these simulations, drag as the settings say.

        `after_substep()`, if given, is called after every physics substep (to read the
        state, never to change it). Held drag then steps one substep a call instead of
        all at once: the same arithmetic (the batch continues from the stages it
        computed), checked bit for bit by tests/engine/test_bake_motion.py.
        """
        steps_per_call, calls = self._schedule
        chunks = (steps_per_call,) if after_substep is None else (1,) * steps_per_call
        for _ in range(calls):
            if not self.compiled:
                self.apply_drag(rows)
            for nstep in chunks:
                self.batch.step(rows, nstep=nstep, stage=VELOCITY_STAGE)
                if after_substep is not None:
                    after_substep()

    def advance_steps(self, rows: NDArray[np.intp], steps: int) -> None:
        """`steps` control steps of physics in one call, under the compiled kernel only (no drag
        between the substeps): the control step inside MuJoCo's (compiled_control.py) sets
        the controls as they go."""
        if not self.compiled:
            raise ValueError("control steps flown in one call need the compiled kernel")
        self.batch.step(rows, nstep=steps * self.flight.substeps, stage=VELOCITY_STAGE)

    def apply_drag(self, rows: NDArray[np.intp]) -> None:
        """Drag wrenches from the current state into xfrc_applied."""
        count = len(self.bodies)
        twists = self.sensors[rows].reshape(-1, count, 6)
        local = self.drag.wrenches(twists).reshape(-1, count, 2, 1, 3)  # [force, torque] rows
        axes = self.xmat[rows, self._body_slice].reshape(-1, count, 1, 3, 3)
        self.xfrc[rows, self._body_slice] = (axes * local).sum(axis=4).reshape(-1, count, 6)

    def too_fast(self, rows: NDArray[np.intp], speed: float) -> NDArray[np.bool_]:
        """Whether a body's centre of mass moves faster than `speed` (m/s) in each simulation,
        from the velocimeters the drag reads (a speed that is not finite is not counted)."""
        squares = self.sensors[rows]  # per body: velocity (3), spin (3)
        squares *= squares
        speeds = squares[:, 0::6] + squares[:, 1::6]  # (the strided sums: a third cheaper than a reshape's)
        speeds += squares[:, 2::6]
        fast: NDArray[np.bool_] = speeds.max(axis=1) > speed * speed
        return fast

    def warnings(self, rows: NDArray[np.intp]) -> NDArray[np.int64]:
        """How many times MuJoCo found each simulation's state bad (and reset it)."""
        counts: NDArray[np.int64] = self.batch.warning[rows, :, 1].sum(axis=1)
        return counts
