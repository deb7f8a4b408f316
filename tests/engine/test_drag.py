"""Per-triangle drag against analytic values, the slow reference and MuJoCo's own kinematics.

Plates are built here from scratch (a rectangle cut into a grid of quads, each split
into two triangles, one-sided: every normal the same), so the expected values never
come from the code under test. Each check would fail if a sign, a frame or a factor
of the drag were wrong.
"""

import math

import mujoco
import numpy as np
import pytest

from flap_addon.creature.build import build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.creature.spec import BodySpec, CreatureSpec, DragSurface
from flap_addon.flight.aero_batch import AeroBatch
from flap_addon.flight.drag import DragSurfaces, NumpyDrag, reference_wrenches
from flap_addon.flight.mujoco_model import ROOT_JOINT
from flap_addon.flight.task import FlightSettings

RHO, CD = 1.28, 1.1  # the study's air and drag coefficient
HALF_RHO_CD = 0.5 * RHO * CD


# --- helpers: plates, one-body creatures, random states ----------------------------------


def plate_surface(width, length, columns, rows, normal=(0.0, 0.0, 1.0)):
    """A width × length rectangle in the body's x-y plane, centred on the origin, cut into
    columns × rows quads of two triangles; rotated so that its normal is `normal`."""
    xs = np.linspace(-width / 2, width / 2, columns + 1)
    ys = np.linspace(-length / 2, length / 2, rows + 1)
    corners = []
    for i in range(columns):
        for j in range(rows):
            a, b = (xs[i], ys[j], 0.0), (xs[i + 1], ys[j], 0.0)
            c, d = (xs[i + 1], ys[j + 1], 0.0), (xs[i], ys[j + 1], 0.0)
            corners += [(a, b, c), (a, c, d)]  # counter-clockwise seen from +z
    corners = np.array(corners)
    doubled = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    areas = 0.5 * np.linalg.norm(doubled, axis=1)
    normals = doubled / (2 * areas[:, None])
    turn = rotation_between((0.0, 0.0, 1.0), normal)
    return DragSurface(centroids=corners.mean(axis=1) @ turn.T, normals=normals @ turn.T, areas=areas,
                       closed=np.zeros(len(areas), bool))


def rotation_between(a, b):
    """A rotation taking unit vector a to unit vector b (a half-turn about x when opposite)."""
    a, b = np.asarray(a, float), np.asarray(b, float) / np.linalg.norm(b)
    axis, cosine = np.cross(a, b), float(a @ b)
    if np.linalg.norm(axis) < 1e-12:
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + k + k @ k / (1 + cosine)


def plate_creature(surface, mass, inertia_diagonal):
    """A creature of one free body whose only drag surface is `surface`: no joints, no servos,
    no mesh (its drag triangles are all MuJoCo needs to know of it)."""
    body = BodySpec(name="body", bones=("plate",), parent=None, pos=np.zeros(3), mass=mass, com=np.zeros(3),
                    inertia=np.diag(inertia_diagonal), mass_model="shell", vertices=np.zeros((0, 3)),
                    faces=np.zeros((0, 3), np.int64), surface=surface)
    return CreatureSpec(name="plate", bodies=(body,), joints=(), servos=(), creature_to_world=np.eye(4))


def plate_drag(surface):
    return NumpyDrag(DragSurfaces.from_bodies(plate_creature(surface, 1.0, (1, 1, 1)).bodies, RHO, CD), 1)


def twist(v=(0, 0, 0), w=(0, 0, 0)):
    return np.concatenate([v, w]).reshape(1, 1, 6).astype(float)


def random_rotations(rng, count):
    """Uniformly random rotation matrices (from normalised Gaussian quaternions)."""
    q = rng.normal(size=(count, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


def assert_close_per_body(actual, expected, relative):
    """(bodies, 6) wrenches equal to `relative` of each body's largest component."""
    scale = np.abs(expected).max(axis=1, keepdims=True)
    assert np.all(scale > 1e-3), "a state with next to no drag proves nothing"
    error = np.abs(actual - expected) / scale
    assert error.max() < relative, f"relative error {error.max():.3g}"


@pytest.fixture(scope="module")
def paper():
    return build_creature(paper_rig())


# --- 1. terminal velocity of a plate falling face first ---------------------------------

PLATE_MASS, PLATE_SIDE = 0.1, 1.0  # kg, m: terminal speed 1.18 m/s, reached in ~0.12 s
TERMINAL = math.sqrt(2 * PLATE_MASS * 9.8 / (RHO * CD * PLATE_SIDE**2))


@pytest.mark.parametrize("rule", ["substep", "held"])
@pytest.mark.parametrize("normal", [+1.0, -1.0], ids=["normal_up", "normal_down"])
def test_falling_plate_reaches_the_analytic_terminal_velocity(rule, normal):
    """sqrt(2mg/(ρ·Cd·A)) whichever way the one-sided plate faces: drag opposes the motion
    (a sign error accelerates the fall, a wrong ½, ρ, Cd or area moves the speed)."""
    surface = plate_surface(PLATE_SIDE, PLATE_SIDE, 2, 2, normal=(0.0, 0.0, normal))
    assert surface.areas.sum() == pytest.approx(PLATE_SIDE**2, rel=1e-12)
    inertia = PLATE_MASS * PLATE_SIDE**2 / 12 * np.array([1.0, 1.0, 2.0])
    air = AeroBatch(plate_creature(surface, PLATE_MASS, inertia), FlightSettings(drag=rule), 1,
                    position=(0.0, 0.0, 100.0), threads=1)
    rows = np.arange(1)
    air.reset(rows)
    speeds = []
    for _ in range(3 * 60):  # 3 s, 25 time constants
        air.advance(rows)
        speeds.append(-air.qvel[0, 2])
    assert air.warnings(rows)[0] == 0
    speeds = np.array(speeds)
    assert speeds[5] < 0.9 * TERMINAL  # it starts from rest...
    assert np.all(np.diff(speeds) > -1e-12)  # ...speeds up without overshoot...
    assert speeds[-1] == pytest.approx(TERMINAL, rel=1e-9)  # ...and settles (the issue asks 1%; 1e-15 measured)
    # Face first all the way: no spin, no sideways drift, body velocimeter agrees.
    np.testing.assert_allclose(air.qvel[0, 3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(air.qvel[0, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(air.sensors[0, :3], [0.0, 0.0, -speeds[-1]], atol=1e-12)
    # At terminal speed drag carries the weight exactly, upward.
    np.testing.assert_allclose(air.xfrc[0, air.bodies[0]], [0, 0, PLATE_MASS * 9.8, 0, 0, 0], atol=1e-9)


# --- 2, 3. motions that stay in the plate's plane feel nothing ---------------------------


def test_edge_on_plate_feels_no_drag():
    rng = np.random.default_rng(2)
    surface = plate_surface(0.8, 1.3, 4, 6)  # normal +z
    drag = plate_drag(surface)
    for v in rng.normal(0.0, 10.0, (20, 2)):
        assert np.array_equal(drag.wrenches(twist(v=(v[0], v[1], 0.0))), np.zeros((1, 1, 6)))
    assert np.abs(drag.wrenches(twist(v=(0.0, 0.0, 3.0)))).max() > 1.0  # not a plate without drag
    # A plate standing edge-on (normal along x) falls freely: the discrete free fall
    # v_n = -g·n·dt to rounding, and no drag wrench is ever applied.
    vertical = plate_surface(0.8, 1.3, 4, 6, normal=(1.0, 0.0, 0.0))
    flight = FlightSettings()
    air = AeroBatch(plate_creature(vertical, 0.1, (0.01, 0.02, 0.01)), flight, 1, position=(0, 0, 100), threads=1)
    rows = np.arange(1)
    air.reset(rows)
    for _ in range(60):
        air.advance(rows)
        assert not np.any(air.xfrc[0])
    np.testing.assert_allclose(air.qvel[0], [0, 0, -9.8 * 240 * flight.timestep, 0, 0, 0], rtol=1e-12, atol=1e-12)


def test_plate_spinning_about_its_normal_feels_no_drag():
    rng = np.random.default_rng(3)
    surface = plate_surface(0.8, 1.3, 4, 6)  # normal +z
    drag = plate_drag(surface)
    for w, v in zip(rng.normal(0.0, 20.0, 20), rng.normal(0.0, 5.0, (20, 2))):
        assert np.array_equal(drag.wrenches(twist(v=(v[0], v[1], 0.0), w=(0.0, 0.0, w))), np.zeros((1, 1, 6)))
    # Spin about the normal of a tilted plate too (a frame mix-up would show here).
    normal = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    tilted = plate_drag(plate_surface(0.8, 1.3, 4, 6, normal=normal))
    np.testing.assert_allclose(tilted.wrenches(twist(w=7.0 * normal)), 0.0, atol=1e-12)


# --- 4. a plate spinning about an in-plane axis is damped by the analytic torque ---------


def spin_damping(divisions, width=0.6, length=1.4, spin=9.0):
    """Relative error of the damping torque of a width × length plate spinning about its
    width axis (x), cut into divisions × divisions quads, against
    -½ρCd·ω|ω|·w·∫r²|r|dr over [-L/2, L/2] = -½ρCd·ω|ω|·w·L⁴/32; and the torque about the
    other in-plane axis (y) relative to it, which only the triangles' skew makes."""
    wrench = plate_drag(plate_surface(width, length, divisions, divisions)).wrenches(twist(w=(spin, 0, 0)))[0, 0]
    exact = -HALF_RHO_CD * spin * abs(spin) * width * length**4 / 32
    np.testing.assert_allclose(wrench[:3], 0.0, atol=1e-12 * abs(exact))  # symmetric: no net force
    assert wrench[5] == 0.0  # nothing about the normal
    return (wrench[3] - exact) / exact, wrench[4] / exact


SPIN_LEVELS = (1, 2, 4, 8, 16, 32, 64)


def test_spinning_plate_damping_converges_to_the_analytic_integral():
    errors, skew = np.array([spin_damping(n) for n in SPIN_LEVELS]).T
    # Centroid quadrature of the convex |r|³ falls short (-85% on one quad, -2.1% on 8×8,
    # -0.5% on 16×16, -0.03% on 64×64): the error shrinks fourfold per halving, as must the
    # spurious torque about y from all diagonals leaning one way.
    assert np.all(errors < 0) and np.all(np.abs(errors[1:]) < np.abs(errors[:-1]))
    np.testing.assert_allclose(errors[1:-1] / errors[2:], 4.0, rtol=1e-6)
    np.testing.assert_allclose(skew[2:-1] / skew[3:], 4.0, rtol=1e-6)
    assert abs(errors[SPIN_LEVELS.index(16)]) < 0.01 and abs(errors[-1]) < 5e-4  # the issue: 1% on a fine mesh
    assert abs(skew[-1]) < 1e-4
    # The torque opposes the spin and goes with its square.
    drag = plate_drag(plate_surface(0.6, 1.4, 16, 16))
    forward, backward, double = (drag.wrenches(twist(w=(w, 0, 0)))[0, 0, 3] for w in (9.0, -9.0, 18.0))
    assert forward < 0 and backward == -forward and double == pytest.approx(4 * forward, rel=1e-12)


# --- 5. NumpyDrag against the slow world-frame reference --------------------------------


def random_body_states(rng, count, body_count):
    """`count` creatures' bodies anywhere, turned any way, moving and spinning: rotations,
    positions, linear velocities at the centres of mass and angular velocities (world), and
    the twists (n, bodies, 6) the velocimeter and gyro at each centre of mass report (body axes)."""
    rotations = random_rotations(rng, count * body_count).reshape(count, body_count, 3, 3)
    positions = rng.normal(0.0, 5.0, (count, body_count, 3))
    linear = rng.normal(0.0, 8.0, (count, body_count, 3))
    angular = rng.normal(0.0, 15.0, (count, body_count, 3))
    to_body = np.swapaxes(rotations, -1, -2)
    twists = np.concatenate([np.einsum("nbij,nbj->nbi", to_body, linear),
                             np.einsum("nbij,nbj->nbi", to_body, angular)], axis=2)
    return rotations, positions, linear, angular, twists


def assert_matches_the_reference(drag, bodies, rng, count, aero="drag"):
    """NumpyDrag's wrenches of random states, turned into world axes, against reference_wrenches'."""
    rotations, positions, linear, angular, twists = random_body_states(rng, count, len(bodies))
    local = drag.wrenches(twists).copy()
    world = np.concatenate([np.einsum("nbij,nbj->nbi", rotations, local[..., :3]),
                            np.einsum("nbij,nbj->nbi", rotations, local[..., 3:])], axis=2)
    for row in range(count):
        expected = reference_wrenches(bodies, RHO, CD, positions[row], rotations[row], linear[row], angular[row],
                                      aero=aero)
        assert_close_per_body(world[row], expected, 1e-12)
    return twists, local


def test_numpy_drag_matches_the_reference_on_random_states(paper):
    count = 12
    assert_matches_the_reference(NumpyDrag(DragSurfaces.from_bodies(paper.bodies, RHO, CD), count), paper.bodies,
                                 np.random.default_rng(5), count)


def random_creature_states(rng, model, count):
    """qpos, qvel of `count` creatures: anywhere, any attitude, joints anywhere in range."""
    qpos = np.tile(model.qpos0, (count, 1))
    qvel = np.zeros((count, model.nv))
    root = model.joint(ROOT_JOINT)
    adr = root.qposadr[0]
    qpos[:, adr:adr + 3] = rng.normal(0.0, 10.0, (count, 3))
    quaternion = rng.normal(size=(count, 4))
    qpos[:, adr + 3:adr + 7] = quaternion / np.linalg.norm(quaternion, axis=1, keepdims=True)
    qvel[:, :3] = rng.normal(0.0, 8.0, (count, 3))
    qvel[:, 3:6] = rng.normal(0.0, 10.0, (count, 3))
    for joint in range(model.njnt):
        if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_HINGE:
            low, high = model.jnt_range[joint]
            qpos[:, model.jnt_qposadr[joint]] = rng.uniform(low, high, count)
            qvel[:, model.jnt_dofadr[joint]] = rng.normal(0.0, 20.0, count)
    return qpos, qvel


@pytest.mark.parametrize("rule", ["substep", "held"])
def test_aero_batch_applies_the_reference_drag_in_world_axes(paper, rule):
    """End to end: MuJoCo's state -> sensors -> NumpyDrag -> xfrc_applied equals the slow
    reference computed from MuJoCo's own xpos/xmat and mj_objectVelocity (world axes)."""
    rng = np.random.default_rng(6 if rule == "substep" else 7)
    count = 11  # not a multiple of the block size
    air = AeroBatch(paper, FlightSettings(drag=rule), count, threads=1)
    model = air.model
    rows = np.arange(count)
    air.reset(rows)
    qpos, qvel = random_creature_states(rng, model, count)
    air.qpos[rows], air.qvel[rows] = qpos, qvel
    air.batch.forward(rows, stage=mujoco.mjtStage.mjSTAGE_VEL)
    air.apply_drag(rows)
    applied = air.xfrc[rows].copy()
    data = mujoco.MjData(model)
    ids = [model.body(b.name).id for b in paper.bodies]
    assert not np.any(applied[:, 0])  # nothing on the world body
    for row in range(count):
        data.qpos[:], data.qvel[:] = qpos[row], qvel[row]
        mujoco.mj_forward(model, data)
        velocity = np.zeros((len(ids), 6))
        for k, body in enumerate(ids):
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, velocity[k], 0)
        np.testing.assert_allclose(air.xipos[row, ids], data.xipos[ids], rtol=0, atol=1e-12)
        expected = reference_wrenches(paper.bodies, RHO, CD, data.xpos[ids], data.xmat[ids].reshape(-1, 3, 3),
                                      velocity[:, 3:], velocity[:, :3])
        assert_close_per_body(applied[row, ids], expected, 1e-12)


# --- 6. a creature's drag does not depend on the others in the batch --------------------


def test_drag_is_bit_for_bit_independent_of_the_batch(paper):
    rng = np.random.default_rng(8)
    surfaces = DragSurfaces.from_bodies(paper.bodies, RHO, CD)
    twists = np.concatenate([rng.normal(0.0, 8.0, (40, len(paper.bodies), 3)),
                             rng.normal(0.0, 15.0, (40, len(paper.bodies), 3))], axis=2)
    forty = NumpyDrag(surfaces, 40)
    whole = forty.wrenches(twists).copy()
    small = NumpyDrag(surfaces, 1)  # buffers of its own, for one creature
    for row in range(40):
        assert np.array_equal(small.wrenches(twists[row:row + 1]), whole[row:row + 1])
    for size in range(1, 41):
        for offset in sorted({0, 40 - size, int(rng.integers(0, 41 - size)), (7 * size) % (41 - size)}):
            part = forty.wrenches(twists[offset:offset + size])
            assert np.array_equal(part, whole[offset:offset + size]), (size, offset)


def test_a_drag_implementation_slots_into_the_batch():
    """AeroBatch takes the drag implementation as a parameter: one that records its calls
    and defers to the reference is used for every substep's wrenches."""
    calls = []

    class Recording(NumpyDrag):
        def wrenches(self, twists):
            calls.append(len(twists))
            return super().wrenches(twists)

    spec = build_creature(paper_rig())
    air = AeroBatch(spec, FlightSettings(drag="substep"), 3, drag_model=Recording)
    rows = np.arange(3)
    air.reset(rows)
    air.advance(rows)
    assert isinstance(air.drag, Recording) and calls == [3, 3, 3, 3]
