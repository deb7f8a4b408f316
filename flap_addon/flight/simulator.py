"""Fly a batch of genomes on `mujoco.batch`: controller, drag, fitness, deaths.

Every control step the networks set the servo targets, the creatures fly one
control step in an `AeroBatch` (physics and drag), and the fitness term of
eq. (10) is added. Creatures whose head falls to the floor stop costing
time. A state MuJoCo had to reset (its warning counters rise), a non-finite
state or a non-finite control marks the creature failed: it scores worst and
stops, and the run goes on. So does an explosion: a body faster than
FlightSettings.speed_limit at the end of a control step, or moved further
during one than that speed allows (so a blow-up between two control steps is
caught too); such a creature is also `exploded`.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..creature.allometry import natural_wingbeat
from ..creature.spec import CreatureSpec
from ..errors import SettingError
from ..evolution.ga import FAILED
from . import compiled_control, controller, portable_math
from .aero_batch import AeroBatch
from .drag import DragModel, DragSurfaces, NumpyDrag
from .objective import natural_factor, servo_power
from .task import FlightSettings

WINGS = {"right_flap": "wing_right_flap", "left_flap": "wing_left_flap",
         "right_feather": "wing_right_feather", "left_feather": "wing_left_feather"}
# inputs, outputs: the network's; wingbeat: controller.WINGBEAT_NAMES; phase: H, radians
TRACE_FIELDS = ("time", "head", "com", "orientation", "target_angles", "angles", "fitness",
                "inputs", "outputs", "wingbeat", "phase")


@dataclass
class Evaluation:
    """What each creature of a batch did."""

    fitness: NDArray[np.float64]  # (n,), FAILED (-inf) for a failed simulation
    failed: NDArray[np.bool_]  # (n,)
    exploded: NDArray[np.bool_]  # (n,) failed because a body went faster than FlightSettings.speed_limit
    steps: NDArray[np.int64]  # (n,) control steps flown (above the floor)
    closest: NDArray[np.float64]  # (n,) smallest head-to-target distance, m
    duration_steps: int  # control steps of a whole flight
    trace: dict[str, NDArray[np.float64]] | None = None  # per control step, (steps, n, ...), when asked for
    poses: "Poses | None" = None  # per physics substep, when asked for

    @property
    def airborne(self) -> NDArray[np.bool_]:
        """Whether each creature flew the whole duration."""
        whole: NDArray[np.bool_] = self.steps == self.duration_steps
        return whole


@dataclass
class Poses:
    """Every body's world pose at the start and after every physics substep.

    Sample k is at time k·timestep. A creature that stopped (fell or failed) after
    `samples[i]` samples keeps its last pose in the rest.
    """

    timestep: float  # s between samples
    bodies: tuple[str, ...]  # the spec's bodies, in order
    position: NDArray[np.float64]  # (samples, n, bodies, 3): each body frame's origin (MuJoCo xpos)
    orientation: NDArray[np.float64]  # (samples, n, bodies, 4): its rotation, w x y z (xquat)
    samples: NDArray[np.int64]  # (n,) samples each creature flew, the start included

    @property
    def time(self) -> NDArray[np.float64]:
        return np.arange(len(self.position)) * self.timestep


def head_body(spec: CreatureSpec) -> str:
    """The body whose position and heading the fitness uses."""
    return "head" if any(b.name == "head" for b in spec.bodies) else "body"


class FlightSimulator:
    """Evaluates genomes on a creature, up to `capacity` at once."""

    def __init__(self, spec: CreatureSpec, flight: FlightSettings, capacity: int, threads: int = 0,
                 drag_model: Callable[[DragSurfaces, int], DragModel] = NumpyDrag, control: str = "auto"):
        """`control`: who runs the control step: "auto" the compiled kernel where it runs and
        holds the flight (compiled_control.supports; `self.control` "compiled"), inside
        MuJoCo's step under the compiled drag, else between its calls; "numpy" always numpy's
        loop (the reference). All fly the same bits."""
        missing = [joint for joint in WINGS.values() if joint not in {s.joint for s in spec.servos}]
        if missing:
            raise ValueError(f"Creature '{spec.name}' has no servo on {', '.join(missing)}")
        self.spec, self.flight, self.capacity = spec, flight, capacity
        head = spec.body(head_body(spec))
        scale = spec.scene_scale  # the task is in the scene's lengths, the creature in simulated ones
        start = np.asarray(flight.start, float) * scale
        start_offset = start - spec.in_creature_frame(head, head.com)
        self.air = AeroBatch(spec, flight, capacity, start_offset, threads, drag_model)
        model = self.air.model
        self._head = model.body(head.name).id
        self._torso = model.body("body").id
        self._servo_columns = np.array([model.actuator(WINGS[name]).id for name in controller.TARGET_NAMES])
        self._angle_columns = np.array([model.jnt_qposadr[model.joint(WINGS[name]).id]
                                        for name in controller.TARGET_NAMES])
        self._target = np.asarray(flight.target, float) * scale
        self._floor = flight.floor * scale
        self._upright = math.cos(math.radians(flight.tilt_limit))  # least z of the torso's up axis
        self._start_distance = max(float(np.linalg.norm(self._target - start)), 1e-9)
        air = self.air
        self._qpos, self._ctrl, self._xipos, self._xmat = air.qpos, air.ctrl, air.xipos, air.xmat
        self._subtree_com, self._xquat = air.subtree_com, air.xquat
        self._bodies = slice(1, model.nbody)
        # the furthest a body's centre of mass may move in a control step (squared)
        self._reach = (flight.speed_limit * flight.control_step) ** 2
        self.natural_wingbeat = natural_wingbeat(spec, flight.gravity, flight.air_density)  # Hz
        self._frequencies = self._wingbeat_frequencies()
        self._power_budget = spec.total_mass * flight.power_scale  # W
        if control not in ("auto", "numpy"):
            raise ValueError(f"control must be 'auto' or 'numpy', not {control!r}")
        fits = compiled_control.supports(flight.hidden_units, controller.input_count(flight), flight.controller,
                                         model.nbody, model.nu, model.nsensordata)
        self.control = "compiled" if control == "auto" and fits and compiled_control.functions() else "numpy"

    def _wingbeat_frequencies(self) -> tuple[float, float] | None:
        """The modulated controller's range (Hz) from FlightSettings.wingbeat_range; None: its own."""
        low, high = self.flight.wingbeat_range
        if (low, high) == (0.0, 0.0):
            return None
        if not self.natural_wingbeat > 0:
            raise SettingError(f"Setting 'wingbeat_range' needs the creature's natural wingbeat, and creature "
                               f"'{self.spec.name}' has none (no wing area, or no air or gravity): set it to (0, 0)")
        return (low * self.natural_wingbeat, high * self.natural_wingbeat)

    @property
    def wingbeat_limits(self) -> tuple[float, float]:
        """The wingbeat frequencies (Hz) the modulated and mirrored controllers' o0 spans, 0 to 1."""
        return self._frequencies or controller.FREQUENCY_RANGE

    def evaluate(self, genomes: NDArray[np.float64], early_stop: bool = True, trace: bool = False,
                 poses: bool = False, starts: NDArray[np.float64] | None = None) -> Evaluation:
        """Fly each genome once from the start, for at most the duration.

        `trace` records every control step, `poses` every body's pose after every physics
        substep; neither changes the flight by a bit (both fly numpy's loop). `starts` (n, 6)
        perturbs each creature's start: position offset (m) and velocity (m/s), see
        AeroBatch.reset. The batch's state afterwards is not part of the result: inside
        MuJoCo's step a creature that stopped flies on to the end of its call.
        """
        flight = self.flight
        genomes = np.atleast_2d(genomes)
        count = len(genomes)
        if count > self.capacity:
            raise ValueError(f"{count} genomes for a batch of {self.capacity}")
        ids = np.arange(count, dtype=np.int64)
        self.air.reset(ids, self._starts(count, starts))
        total_steps = flight.control_steps
        state = _Flight(
            controller.Network.from_genomes(genomes, flight.hidden_units, flight.controller,
                                            controller.input_count(flight)),
            controller.wing_controller(flight, count, self._frequencies), early_stop, np.zeros(count),
            np.zeros(count, bool), np.zeros(count, bool), np.zeros(count, np.int64), np.full(count, np.inf),
            self._qpos[:count][:, self._angle_columns[:2]].copy(), self.air.warnings(ids).astype(np.int64),
            {name: [] for name in TRACE_FIELDS} if trace else None,
            _PoseRecorder(self.air, count, total_steps * flight.substeps + 1) if poses else None)
        functions = compiled_control.functions() if self.control == "compiled" and not (trace or poses) else None
        loop = None if functions is None else self._compiled_loop(functions, state, genomes)
        if loop is not None and self.air.control_id is not None and compiled_control.inside_mujoco():
            with loop.inside(self.air.control_id):
                step, alive = 0, ids
                while len(alive) and step < total_steps:
                    chunk = min(compiled_control.INSIDE_CHUNK, total_steps - step)
                    self.air.advance_steps(alive, chunk)
                    step += chunk
                    alive = alive[loop.settle(alive, step)]
        else:
            alive = ids
            for step in range(total_steps):
                rows = alive
                if loop is not None:
                    loop.control(rows)
                    self.air.advance(rows)
                    flying = loop.score(rows)
                else:
                    flying = self._numpy_step(state, step, rows)
                alive = rows[flying]
                if not len(alive):
                    break
        state.fitness[state.failed] = FAILED
        traced = {name: np.array(values) for name, values in state.records.items()} \
            if state.records is not None else None
        poses_flown = None if state.recorder is None else state.recorder.poses(self.spec, flight.timestep)
        return Evaluation(state.fitness, state.failed, state.exploded, state.steps, state.closest, total_steps,
                          traced, poses_flown)

    def _numpy_step(self, state: "_Flight", step: int, rows: NDArray[np.int64]) -> NDArray[np.bool_]:
        """One control step of creatures `rows` in numpy (the reference): their servo targets,
        the physics, the step judged and scored into `state`; which of them fly on."""
        flight, recorder = self.flight, state.recorder
        net = state.network.take(rows) if len(rows) < len(state.fitness) else state.network
        inputs, flaps = self._inputs(rows, state.previous_flaps[rows])
        outputs = net.outputs(inputs)
        targets = state.wings.targets(rows, outputs)
        if flight.roll_reflex or flight.pitch_reflex:
            self._add_reflexes(rows, targets)
        state.previous_flaps[rows] = flaps
        before = self._xipos[rows, self._bodies]
        bad = ~np.isfinite(targets).all(axis=1)
        self._ctrl[rows[:, None], self._servo_columns] = np.where(bad[:, None], 0.0, targets)
        self.air.advance(rows, None if recorder is None else recorder.after_substep(rows))
        now = self.air.warnings(rows)
        bad |= now != state.warnings[rows]
        state.warnings[rows] = now
        head = self._xipos[rows, self._head]
        bad |= ~np.isfinite(head).all(axis=1)
        fast = self._too_fast(rows, before)
        state.exploded[rows] |= fast
        bad |= fast
        to_target = self._target - head
        distance = np.sqrt((to_target * to_target).sum(axis=1))
        forward = self._xmat[rows, self._head][:, 0::3]
        facing = (forward * to_target).sum(axis=1) / np.maximum(distance, 1e-12)
        landed = head[:, 2] <= self._floor
        if flight.tilt_limit > 0:  # tipped over: as good as on the floor
            landed |= self._xmat[rows, self._torso][:, 8] < self._upright
        flying: NDArray[np.bool_] = ~bad & ~(landed & state.early_stop)
        gain = 900.0 / (1.0 + distance * distance) + np.sign(facing) * facing * facing
        if flight.objective == "natural":
            gain *= natural_factor(self._xmat[rows, self._torso][:, 8],
                                   servo_power(self.air.actuator_force[rows], self.air.actuator_velocity[rows]),
                                   self._power_budget, self.air.sensors[rows, 0:3], self.air.sensors[rows, 3:6],
                                   flight.steady_rate)
        state.fitness[rows] += np.where(flying, gain, 0.0)
        state.steps[rows] += flying & ~landed
        state.closest[rows] = np.where(flying, np.minimum(state.closest[rows], distance), state.closest[rows])
        state.failed[rows] |= bad
        if state.records is not None:
            self._record(state.records, (step + 1) * flight.control_step, rows, len(state.fitness), state.fitness,
                         {"target_angles": targets, "inputs": inputs, "outputs": outputs,
                          "wingbeat": state.wings.wingbeat(rows, outputs), "phase": state.wings.phase[rows]})
        return flying

    def _compiled_loop(self, functions: compiled_control.Functions, state: "_Flight",
                       genomes: NDArray[np.float64]) -> compiled_control.CompiledLoop:
        """The control step in C over `state`'s arrays (and scratch of its own)."""
        count = len(genomes)
        arrays = {"genomes": np.ascontiguousarray(genomes, dtype=np.float64), **_wing_state(state.wings, count),
                  "previous_flaps": state.previous_flaps, "before": np.empty((count, self.air.model.nbody - 1, 3)),
                  "fitness": state.fitness, "closest": state.closest, "steps": state.steps,
                  "failed": state.failed, "exploded": state.exploded, "warnings": state.warnings,
                  "bad": np.zeros(count, bool), "flying": np.ones(count, bool), "calls": np.zeros(count, np.int64),
                  "scored": np.zeros(count, np.int64), "datas": np.zeros(count, np.uint64)}
        return compiled_control.CompiledLoop(functions, self._compiled_settings(state), self._compiled_batch(),
                                             arrays)

    def _compiled_settings(self, state: "_Flight") -> dict[str, object]:
        """compiled_control.Flight's scalar fields for an evaluation."""
        flight, model, wings = self.flight, self.air.model, state.wings
        low, high = self._frequencies or controller.FREQUENCY_RANGE
        flap_share, feather_share = controller.STEERING_SHARES
        return {
            "inputs": controller.input_count(flight), "hidden": flight.hidden_units,
            "outputs": controller.output_count(flight.controller), "genes": controller.genes(flight),
            "controller": compiled_control.CONTROLLER_CODES[flight.controller],
            "steering_offsets": int(flight.steering_offsets), "roll_input": int(flight.roll_input),
            "rate_inputs": int(flight.rate_inputs), "natural": int(flight.objective == "natural"),
            "early_stop": int(state.early_stop), "tilt_check": int(flight.tilt_limit > 0),
            "reflexes": int(bool(flight.roll_reflex or flight.pitch_reflex)), "head": self._head,
            "torso": self._torso, "bodies": model.nbody, "actuators": model.nu, "sensors": model.nsensordata,
            "warning_kinds": self.air.batch.warning.shape[1], "substeps": flight.substeps,
            "callbacks_per_substep": 4 if flight.integrator == "rk4" else 1,  # mj_step's control callbacks
            "control_steps": flight.control_steps, "count": len(state.fitness),
            "servo_columns": tuple(int(c) for c in self._servo_columns),
            "angle_columns": tuple(int(c) for c in self._angle_columns[:2]),
            "flap_amplitude": flight.flap_amplitude, "feather_amplitude": flight.feather_amplitude,
            "control_step": flight.control_step, "frequency_low": low, "frequency_high": high,
            "steering": wings.steering if isinstance(wings, controller.ModulatedWings) else 0.0,
            "flap_share": flap_share, "feather_share": feather_share, "roll_reflex": flight.roll_reflex,
            "pitch_reflex": flight.pitch_reflex, "reflex_lead": flight.reflex_lead,
            "target": tuple(float(v) for v in self._target), "floor": self._floor, "upright": self._upright,
            "start_distance": self._start_distance, "reach": self._reach,
            "speed_squared": flight.speed_limit * flight.speed_limit, "power_budget": self._power_budget,
            "steady_rate": flight.steady_rate}

    def _compiled_batch(self) -> dict[str, NDArray[np.float64]]:
        """The batch arrays the compiled control step reads and writes, by its names."""
        air = self.air
        return {"qpos": air.qpos, "ctrl": air.ctrl, "xipos": air.xipos, "xmat": air.xmat,
                "sensordata": air.sensors, "force": air.actuator_force, "velocity": air.actuator_velocity,
                "warning": air.batch.warning}

    def _add_reflexes(self, rows: NDArray[np.intp], targets: NDArray[np.float64]) -> None:
        """FlightSettings.roll_reflex and pitch_reflex on the feather targets (TARGET_NAMES
        order), in place, within the feather's amplitude."""
        flight = self.flight
        spin = self._torso_spin(rows)
        roll = self._torso_roll(rows) + flight.reflex_lead * spin[:, 0]
        pitch = self._torso_pitch(rows) - flight.reflex_lead * spin[:, 1]  # (+ spin about left: nose down)
        ailerons, both = flight.roll_reflex * roll, flight.pitch_reflex * pitch
        limit = flight.feather_amplitude
        targets[:, 2] = np.clip(targets[:, 2] + both + ailerons, -limit, limit)
        targets[:, 3] = np.clip(targets[:, 3] + both - ailerons, -limit, limit)

    def _torso_roll(self, rows: NDArray[np.intp]) -> NDArray[np.float64]:
        """The torso's roll, radians (0 upright, + right wing down): from its left and up axes' z
        (xmat row-major: [7], [8])."""
        axes = self._xmat[rows, self._torso]
        roll: NDArray[np.float64] = portable_math.atan2(axes[:, 7], axes[:, 8])
        return roll

    def _torso_pitch(self, rows: NDArray[np.intp]) -> NDArray[np.float64]:
        """The torso's pitch, radians (nose up +): its forward axis against the horizontal."""
        forward = self._xmat[rows, self._torso][:, 0::3]
        pitch: NDArray[np.float64] = portable_math.atan2(forward[:, 2],
                                                         np.sqrt(forward[:, 0] ** 2 + forward[:, 1] ** 2))
        return pitch

    def _torso_spin(self, rows: NDArray[np.intp]) -> NDArray[np.float64]:
        """(n, 2) the torso's gyro (its body comes first) about its forward and left axes, rad/s."""
        spin: NDArray[np.float64] = self.air.sensors[rows, 3:5]
        return spin

    def _starts(self, count: int, starts: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
        """The (count, 6) starts AeroBatch.reset takes: the perturbations, plus the launch."""
        if self.flight.launch_speed == 0:
            return None if starts is None else np.asarray(starts, float).reshape(count, 6)
        launched = np.zeros((count, 6)) if starts is None else np.array(starts, float).reshape(count, 6)
        launched[:, 3:] += self.launch_velocity
        return launched

    @property
    def launch_velocity(self) -> NDArray[np.float64]:
        """(3,) m/s: FlightSettings.launch_speed level along the creature's heading (the
        simulation's x: it flies in the creature frame); a physical speed, not scaled."""
        return np.array([self.flight.launch_speed, 0.0, 0.0])

    def _too_fast(self, rows: NDArray[np.intp], before: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether a body of each creature exploded in the control step just flown: its centre of
        mass faster than the speed limit now, or moved further since `before` (its positions
        then) than the limit allows, which only a speed above it somewhere between can do."""
        moved = (self._xipos[rows, self._bodies] - before).reshape(len(rows), -1)
        moved *= moved
        distances = moved[:, 0::3] + moved[:, 1::3]
        distances += moved[:, 2::3]
        fast: NDArray[np.bool_] = self.air.too_fast(rows, self.flight.speed_limit) | \
            (distances.max(axis=1) > self._reach)
        return fast

    def _inputs(self, rows: NDArray[np.intp],
                previous_flaps: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The network's nine inputs (PAPER.md), angles in radians, distance in start distances;
        then the torso's roll with FlightSettings.roll_input, and its roll and pitch rates
        (rad/s, its own axes: the torso's gyro) with rate_inputs."""
        head_axes = self._xmat[rows, self._head].reshape(-1, 3, 3)  # columns: forward, left, up
        to_target = self._target - self._xipos[rows, self._head]
        local = (head_axes * to_target[:, :, None]).sum(axis=1)
        distance = np.sqrt((local * local).sum(axis=1))
        elevation = portable_math.atan2(local[:, 2], np.sqrt(local[:, 0] * local[:, 0] + local[:, 1] * local[:, 1]))
        azimuth = portable_math.atan2(local[:, 1], local[:, 0])
        flaps = self._qpos[rows[:, None], self._angle_columns[:2]]
        torso_forward = self._xmat[rows, self._torso][:, 0::3]
        heading = portable_math.atan2(torso_forward[:, 1], torso_forward[:, 0])
        columns = [elevation, azimuth, distance / self._start_distance, flaps, flaps - previous_flaps,
                   self._torso_pitch(rows), heading]
        if self.flight.roll_input:
            columns.append(self._torso_roll(rows))
        if self.flight.rate_inputs:
            columns.extend(self._torso_spin(rows).T)
        return np.column_stack(columns), flaps

    def _record(self, records: dict[str, list[NDArray[np.float64]]], time: float, rows: NDArray[np.intp], count: int,
                fitness: NDArray[np.float64], controls: dict[str, NDArray[np.float64]]) -> None:
        """Trace rows for every creature of the evaluation (fallen ones keep their last values).

        `controls`: the values of this step's flying creatures `rows`, by trace field.
        """
        for name, values in controls.items():
            full = records[name][-1].copy() if records[name] else np.zeros((count,) + values.shape[1:])
            full[rows] = values
            records[name].append(full)
        records["time"].append(np.full(count, time))
        records["head"].append(self._xipos[:count, self._head].copy())
        records["com"].append(self._subtree_com[:count, self._torso].copy())
        records["orientation"].append(self._xquat[:count, self._torso].copy())
        records["angles"].append(self._qpos[:count][:, self._angle_columns].copy())
        records["fitness"].append(fitness.copy())


@dataclass
class _Flight:
    """One evaluation's state as its control steps go, (count, ...) arrays; the compiled control
    step writes the same arrays."""

    network: controller.Network
    wings: "controller.PaperWings | controller.ModulatedWings"
    early_stop: bool
    fitness: NDArray[np.float64]
    failed: NDArray[np.bool_]
    exploded: NDArray[np.bool_]
    steps: NDArray[np.int64]
    closest: NDArray[np.float64]  # m, the nearest to the target so far
    previous_flaps: NDArray[np.float64]  # (count, 2): the flap angles at the last control step
    warnings: NDArray[np.int64]  # MuJoCo's warning counters' sums when last looked at
    records: dict[str, list[NDArray[np.float64]]] | None  # the trace, when asked for
    recorder: "_PoseRecorder | None"  # the poses, when asked for


def _wing_state(wings: "controller.PaperWings | controller.ModulatedWings", count: int) -> dict[str, NDArray[np.float64]]:
    """The wing controller's own arrays, which the compiled control step advances in place
    (the paper controller has only a phase: the rest are scratch)."""
    if isinstance(wings, controller.ModulatedWings):
        return {"phase": wings.phase, "beats": wings.beats, "latched": wings.latched,
                "frequency": wings.frequency, "offsets": wings.offsets}
    return {"phase": wings.phase, "beats": np.zeros(count), "latched": np.zeros((count, 10)),
            "frequency": np.zeros(count), "offsets": np.zeros((count, 4))}


class _PoseRecorder:
    """Copies every body's xpos and xquat after each substep into preallocated arrays."""

    def __init__(self, air: AeroBatch, count: int, capacity: int):
        self._air, self._count = air, count
        bodies = slice(1, air.model.nbody)
        self._position, self._orientation = air.xpos[:, bodies], air.xquat[:, bodies]
        nbody = air.model.nbody - 1
        self.position = np.empty((capacity, count, nbody, 3))
        self.orientation = np.empty((capacity, count, nbody, 4))
        self.samples = np.ones(count, int)
        self.filled = 0
        self._take()  # the start (the reset computed the positions)

    def _take(self) -> None:
        self.position[self.filled] = self._position[:self._count]
        self.orientation[self.filled] = self._orientation[:self._count]
        self.filled += 1

    def after_substep(self, rows: NDArray[np.intp]) -> Callable[[], None]:
        def record() -> None:
            self._take()
            self.samples[rows] += 1
        return record

    def poses(self, spec: CreatureSpec, timestep: float) -> Poses:
        used = slice(0, self.filled)
        return Poses(timestep, tuple(body.name for body in spec.bodies), self.position[used],
                     self.orientation[used], self.samples)
