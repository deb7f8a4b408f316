"""Whole-creature physics of the flight simulation: momentum with drag off, servo stability.

Real MuJoCo, the paper creature. Internal forces (servos, joint limits, springs,
armature) cannot move the centre of mass or change the angular momentum: with drag
off the centre of mass must fall at g whatever the wings do. What remains is the
integrator's time-step error, which is why the default integrator is RK4: under
implicitfast at the study's 1/240 s, flapping alone moved the centre of mass by
decimetres a second.
"""

import math

import mujoco
import numpy as np
import pytest

from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.flight import controller
from flap_addon.flight.aero_batch import AeroBatch
from flap_addon.flight.simulator import WINGS, FlightSimulator
from flap_addon.flight.task import FlightSettings

G = 9.8
HIGH = (0.0, 0.0, 1000.0)  # start far above anything, so nothing ends a flight early


@pytest.fixture(scope="module")
def paper():
    return build_creature(paper_rig())


def wing_servos(model):
    """Actuator ids of the four wing servos, in controller.TARGET_NAMES order."""
    return np.array([model.actuator(WINGS[name]).id for name in controller.TARGET_NAMES])


def wing_dofs(model):
    return np.array([model.jnt_dofadr[model.joint(WINGS[name]).id] for name in controller.TARGET_NAMES])


def random_flapping(rng, count):
    """Sine targets in the study's range (eq. 5-8): flap up to 4π/9, feather up to 2π/9, 2-9 Hz,
    every wing its own amplitude, frequency and phase."""
    amplitude = rng.uniform(0.3, 1.0, (count, 4)) * np.array([4, 4, 2, 2]) * math.pi / 9
    return amplitude, rng.uniform(2.0, 9.0, (count, 4)), rng.uniform(0.0, 2 * math.pi, (count, 4))


def flap_in_vacuum(spec, flapping, substeps=4, seconds=1.0, integrator="rk4"):
    """Fly `flapping` targets (set once per 1/60 s control step) with drag off; the whole
    creature's centre of mass after every control step, (steps, n, 3), and its start."""
    amplitude, frequency, phase = flapping
    count = len(amplitude)
    flight = FlightSettings(air_density=0.0, substeps=substeps, drag="held", integrator=integrator)
    air = AeroBatch(spec, flight, count, HIGH, threads=1)
    rows, servos, torso = np.arange(count), wing_servos(air.model), air.model.body("body").id
    air.reset(rows)
    start = air.subtree_com[:, torso].copy()
    path = []
    for step in range(int(round(seconds / flight.control_step))):
        air.ctrl[rows[:, None], servos] = amplitude * np.sin(2 * math.pi * frequency * step * flight.control_step
                                                             + phase)
        air.advance(rows)
        assert not np.any(air.xfrc[rows]), "air density 0 must apply no drag at all"
        path.append(air.subtree_com[:, torso].copy())
    assert not np.any(air.warnings(rows))
    return np.array(path), start, flight


def free_fall(start, flight, steps):
    """Where a point released at rest is after each of `steps` control steps, as the
    integrator computes it: RK4 integrates a constant acceleration exactly (z0 - ½·g·t²);
    semi-implicit Euler (v += g·dt, then x += v·dt) gives z0 - g·dt²·n(n+1)/2 after n
    substeps, ½·g·dt·t lower."""
    n = flight.substeps * np.arange(1, steps + 1)
    if flight.integrator == "rk4":
        fall = 0.5 * G * (n * flight.timestep) ** 2
    else:
        fall = G * flight.timestep**2 * n * (n + 1) / 2
    return start[None, :, :] - fall[:, None, None] * np.array([0.0, 0.0, 1.0])


def vacuum_drift(spec, flapping, substeps, integrator="rk4"):
    """Largest distance of the centre of mass from its free-fall path within 1 s."""
    path, start, flight = flap_in_vacuum(spec, flapping, substeps, integrator=integrator)
    return float(np.linalg.norm(path - free_fall(start, flight, len(path)), axis=2).max())


# --- 7. drag off: the centre of mass falls at g -------------------------------------------


def test_centre_of_mass_falls_at_g_when_the_wings_hold_still(paper):
    """Any attitude, wings held at random angles by their servos: the creature falls as one
    body, along z0 - ½·g·t² (checks gravity's sign and size and that zero air density means
    no drag)."""
    rng = np.random.default_rng(70)
    count = 6
    flight = FlightSettings(air_density=0.0)
    air = AeroBatch(paper, flight, count, HIGH, threads=1)
    model, rows = air.model, np.arange(count)
    servos, torso = wing_servos(model), model.body("body").id
    air.reset(rows)
    quaternion = rng.normal(size=(count, 4))
    air.qpos[rows, 3:7] = quaternion / np.linalg.norm(quaternion, axis=1, keepdims=True)
    angles = rng.uniform(-1, 1, (count, 4)) * model.actuator_ctrlrange[servos, 1]
    air.qpos[rows[:, None], model.jnt_qposadr[model.actuator_trnid[servos, 0]]] = angles
    air.ctrl[rows[:, None], servos] = angles
    air.batch.forward(rows, stage=mujoco.mjtStage.mjSTAGE_VEL)
    start = air.subtree_com[:, torso].copy()
    path = []
    for _ in range(60):
        air.advance(rows)
        path.append(air.subtree_com[:, torso].copy())
    path = np.array(path)
    np.testing.assert_allclose(path, free_fall(start, flight, 60), rtol=0, atol=1e-9)
    np.testing.assert_allclose(path[-1, :, 2], start[:, 2] - 0.5 * G * 1.0**2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(air.qvel[rows, 2], -G * 1.0, rtol=1e-9)


def test_centre_of_mass_falls_at_g_whatever_the_wings_do(paper):
    """Random flapping up to 9 Hz and ±80° (the wing joints reach 30-67 rad/s): no force of
    the creature's own moves its centre of mass off the free-fall path. What is left is the
    integrator's error, and it shrinks with the fourth power of the step, as an error of
    RK4 must (a real force would not). Measured, largest of 8 flights over 1 s: 0.096 m at
    the study's 1/240 s, 0.2 mm at 1/960 s; implicitfast 0.35 m at 1/240 s."""
    flapping = random_flapping(np.random.default_rng(71), 8)
    coarse, fine = (vacuum_drift(paper, flapping, substeps) for substeps in (4, 16))
    assert fine < 1e-3 and coarse < 0.15
    assert coarse / fine > 100  # 4^4 = 256 for a fourth-order error
    assert vacuum_drift(paper, flapping, 4, integrator="implicitfast") > 3 * coarse


# --- 8. force-limited servos stay stable; the torso does not spin up -----------------------


def bang_bang(rng, count):
    """Wing targets switching between the extremes of their ranges at 1-6 Hz, each wing at its
    own rate and phase (left and right out of step: the torso gets every reaction)."""
    return rng.uniform(1.0, 6.0, (count, 4)), rng.uniform(0.0, 2 * math.pi, (count, 4))


def fly_bang_bang(spec, flight, seconds, seed=80, count=8):
    """Torso angular speed (gyro) and fastest wing-joint speed after every control step,
    (steps, n) each, and the warning counts."""
    air = AeroBatch(spec, flight, count, HIGH, threads=1)
    model, rows = air.model, np.arange(count)
    servos, dofs = wing_servos(model), wing_dofs(model)
    spin_sensor = model.sensor_adr[model.sensor("body_spin").id]
    extreme = model.actuator_ctrlrange[servos, 1]
    frequency, phase = bang_bang(np.random.default_rng(seed), count)
    air.reset(rows)
    spin, joints = [], []
    for step in range(int(round(seconds / flight.control_step))):
        wave = np.sin(2 * math.pi * frequency * step * flight.control_step + phase)
        air.ctrl[rows[:, None], servos] = extreme * np.where(wave >= 0, 1.0, -1.0)
        air.advance(rows)
        spin.append(np.linalg.norm(air.sensors[:, spin_sensor:spin_sensor + 3], axis=1))
        joints.append(np.abs(air.qvel[:, dofs]).max(axis=1))
        if not (np.isfinite(air.qpos).all() and np.isfinite(air.qvel).all()):
            pytest.fail(f"non-finite state at step {step}")
    return np.array(spin), np.array(joints), air.warnings(rows)


@pytest.mark.parametrize("limit", [100.0, 300.0])
def test_force_limited_servos_stay_stable_when_saturated(limit):
    """20 s of bang-bang targets on servos limited to `limit` N·m, in the study's air.

    The torso (roll inertia 0.002 kg·m² against 0.2 per wing) counter-rotates against its
    wings: angular momentum allows it about the wings' own joint speed, not more, and
    nothing near a quarter turn per 1/240 s step, where the integrator stops meaning
    anything. A numerical spin-up (DESIGN.md: limits without armature) breaks both and ends
    in a MuJoCo reset. Measured: torso up to 89 rad/s (100 N·m) and 160 rad/s (300 N·m), at
    most 1.22× the fastest wing joint; with servo_armature=0 all 8 reset at both limits."""
    spec = build_creature(paper_rig(), CreatureSettings(motor_force_limit=limit))
    assert all(servo.force_limit == limit for servo in spec.servos)
    flight = FlightSettings()
    spin, joints, warnings = fly_bang_bang(spec, flight, 20.0)
    assert not np.any(warnings)
    assert np.all(joints.max(axis=0) > 50)  # the servos really are driven hard
    assert np.all(spin.max(axis=0) < 1.5 * joints.max(axis=0))
    assert spin.max() < (math.pi / 2) / flight.timestep  # 377 rad/s
    half = len(spin) // 2  # bounded, not growing: the second 10 s are no worse than the first
    assert np.all(spin[half:].max(axis=0) < 1.5 * spin[:half].max(axis=0))


@pytest.mark.parametrize("limit", [100.0, 300.0])
def test_force_limited_servos_survive_random_genomes(limit):
    """The evolution's own controllers, genes U(±3) (DESIGN.md: the initialisation that takes
    off), flown the whole 20 s: none fails."""
    spec = build_creature(paper_rig(), CreatureSettings(motor_force_limit=limit))
    simulator = FlightSimulator(spec, FlightSettings(start=HIGH, floor=-1e9), 8, threads=1)
    genomes = np.random.default_rng(81).uniform(-3, 3, (8, controller.genome_length(20)))
    evaluation = simulator.evaluate(genomes, early_stop=False)
    assert not np.any(evaluation.failed)
    assert np.all(evaluation.steps == 1200) and np.all(np.isfinite(evaluation.fitness))
    assert np.isfinite(simulator.air.qvel[:8]).all()


def test_force_limited_servos_stay_stable_with_drag_off():
    """Without air nothing damps the creature: under implicitfast 3 of these 8 blew up
    within 10 s (its angular momentum, which no internal force can change, grew until
    MuJoCo reset the state); under RK4 none does."""
    spec = build_creature(paper_rig(), CreatureSettings(motor_force_limit=100.0))
    _, _, warnings = fly_bang_bang(spec, FlightSettings(air_density=0.0), 10.0)
    assert not np.any(warnings)
