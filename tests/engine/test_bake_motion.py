"""Pose recording and the baked rig motion (flap_addon.animation.bake), on real MuJoCo, no bpy.

The recorded poses must not change a flight by a bit; frames on the 240 Hz substep grid
must be the recorded poses themselves; and the rig motion must put every body where the
simulation had it: armature world matrix × bone rest × pose rotation × bone rest⁻¹,
applied to a point of the body at rest, is the simulated body pose applied to it.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.animation import bake as bm
from flap_addon.animation import quaternions
from flap_addon.errors import FlapError
from flap_addon.evolution.run import builtin_creature
from flap_addon.flight import controller
from flap_addon.flight.simulator import FlightSimulator, Poses
from flap_addon.limits import LIMITS
from flap_addon.run_record import RunRecord

SETTINGS = presets.settings("quick").replace("flight", duration=1.5)
GRID_RATES = (24, 30, 48, 60, 120)


@pytest.fixture(scope="module")
def spec():
    return builtin_creature(SETTINGS)


def genomes(count, seed=7):
    return np.random.default_rng(seed).uniform(-3, 3, (count, controller.genome_length(SETTINGS.flight.hidden_units)))


@pytest.fixture(scope="module")
def flown(spec):
    simulator = FlightSimulator(spec, SETTINGS.flight, capacity=2, threads=1)
    return simulator.evaluate(genomes(2), poses=True)


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def transform(rotation_matrix=np.eye(3), translation=(0, 0, 0), scale=1.0):
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = scale * rotation_matrix, translation
    return m


@pytest.mark.parametrize("drag, kernel", [("held", "numpy"), ("substep", "numpy"), ("substep", "compiled")])
def test_recording_poses_changes_no_flight(spec, drag, kernel):
    flight = SETTINGS.replace("flight", drag=drag, kernel=kernel).flight
    simulator = FlightSimulator(spec, flight, capacity=3, threads=1)
    plain = simulator.evaluate(genomes(3), trace=True)
    recorded = simulator.evaluate(genomes(3), trace=True, poses=True)
    assert plain.poses is None
    assert recorded.fitness.tobytes() == plain.fitness.tobytes()
    assert recorded.steps.tolist() == plain.steps.tolist()
    for name, values in plain.trace.items():
        assert recorded.trace[name].tobytes() == values.tobytes(), name
    poses = recorded.poses
    # a sample at the start and one after every substep of every control step flown
    flown_steps = np.minimum(plain.steps + 1, plain.duration_steps)
    assert poses.samples.tolist() == (1 + flight.substeps * flown_steps).tolist()
    assert len(poses.position) == poses.samples.max()
    # every control step's torso orientation is the trace's
    traced = poses.orientation[flight.substeps::flight.substeps, :, 0]
    assert np.array_equal(traced, recorded.trace["orientation"][:len(traced)])
    start = np.asarray(flight.start) - spec.in_creature_frame(spec.body("head"), spec.body("head").com)
    assert np.array_equal(poses.position[0, :, 0], np.tile(start, (3, 1)))
    assert np.array_equal(poses.orientation[0], np.tile([1.0, 0, 0, 0], (3, len(spec.bodies), 1)))
    assert poses.bodies == tuple(b.name for b in spec.bodies)
    assert np.ptp(poses.position[:, 0, 0, 2]) > 0.1  # the torso really moved


@pytest.mark.parametrize("fps", GRID_RATES)
def test_frames_on_the_substep_grid_are_the_recorded_poses(flown, fps):
    poses = flown.poses
    positions, orientations = bm.sample_poses(poses, 0, fps)
    every = 240 // fps
    recorded = slice(0, int(poses.samples[0]), every)
    assert len(positions) == len(poses.position[recorded])
    assert positions.tobytes() == poses.position[recorded, 0].tobytes()
    assert orientations.tobytes() == poses.orientation[recorded, 0].tobytes()


def test_frames_between_substeps_lerp_positions_and_slerp_rotations(flown):
    poses, fps = flown.poses, 25.0
    positions, orientations = bm.sample_poses(poses, 1, fps)
    assert len(positions) == bm.frame_count((poses.samples[1] - 1) / 240, fps)
    for frame in (1, 7, 13, len(positions) - 1):
        at = frame * 240 / fps
        lower = int(math.floor(at + 1e-9))
        f = at - lower
        a, b = poses.position[lower, 1], poses.position[min(lower + 1, poses.samples[1] - 1), 1]
        np.testing.assert_allclose(positions[frame], a + f * (b - a), rtol=0, atol=1e-12)
        qa, qb = poses.orientation[lower, 1], poses.orientation[min(lower + 1, poses.samples[1] - 1), 1]
        q = orientations[frame]
        np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
        # on the great circle from qa to qb, a fraction f of the way
        angle = lambda u, v: 2 * np.arccos(np.clip(np.abs((u * v).sum(-1)), 0, 1))  # noqa: E731
        np.testing.assert_allclose(angle(qa, q), f * angle(qa, qb), atol=1e-7)
        np.testing.assert_allclose(angle(q, qb), (1 - f) * angle(qa, qb), atol=1e-7)
    assert not np.array_equal(positions[1], poses.position[10, 1])  # 0.04 s is 9.6 substeps


def rig_for(spec, armature_world, seed=3):
    """Rest matrices of the root bones, heads at their joints, in random orientations."""
    to_armature = np.linalg.inv(armature_world) @ spec.creature_to_world
    rng = np.random.default_rng(seed)
    rest = {}
    for body, bone in spec.root_bones().items():
        head = to_armature @ np.append(spec.body_origin(spec.body(body)), 1.0)
        rest[bone] = transform(rotation(rng.normal(size=3), rng.uniform(0, math.pi)), head[:3])
    return rest


def rig_points(spec, motion_armature, bones, rest, armature_world, frame, body, points):
    """Where Blender puts a body's points (creature frame at rest, relative to the joint)."""
    to_armature = np.linalg.inv(armature_world) @ spec.creature_to_world
    at_rest = points + spec.body_origin(spec.body(body))
    y = (to_armature @ np.c_[at_rest, np.ones(len(points))].T)
    if body != "body":
        bone = spec.root_bones()[body]
        basis = np.eye(4)
        basis[:3, :3] = quaternions.quaternion_matrix(bones[bone][frame])
        y = rest[bone] @ basis @ np.linalg.inv(rest[bone]) @ y
    return (motion_armature[frame] @ y)[:3].T


@pytest.mark.parametrize("armature_world", [
    None,  # the creature frame itself: identity A
    transform(rotation((0.3, -1, 0.5), 2.1), (4.0, -2.0, 7.0), scale=2.5),
    transform(rotation((0, 0, 1), math.pi / 2), (0.0, 0.0, 0.0), scale=0.01),
])
def test_the_rig_motion_puts_every_body_where_the_simulation_had_it(spec, flown, armature_world):
    if armature_world is None:
        armature_world = spec.creature_to_world
    rest = rig_for(spec, armature_world)
    positions, orientations = bm.sample_poses(flown.poses, 0, 60)
    armature, bones = bm.rig_motion(spec, positions, orientations, armature_world, rest)
    points = np.random.default_rng(5).normal(scale=0.6, size=(8, 3))
    names = [b.name for b in spec.bodies]
    for frame in range(0, len(positions), 7):
        for body in names:
            i = names.index(body)
            expected = points @ quaternions.quaternion_matrix(orientations[frame, i]).T + positions[frame, i]
            got = rig_points(spec, armature, bones, rest, armature_world, frame, body, points)
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    for q in bones.values():
        assert (np.einsum("ij,ij->i", q[1:], q[:-1]) >= 0).all()  # sign continuity
    assert np.ptp(armature[:, 2, 3]) > 0.1 * np.cbrt(np.linalg.det(armature_world[:3, :3]))


def test_a_moved_armature_is_baked_from_where_the_run_found_it(spec, flown):
    """An earlier bake animates the armature: its world matrix now is no guide, its bones are."""
    found = transform(rotation((0.2, 1, -0.4), 0.9), (1.0, 2.0, -3.0), scale=1.5)
    rest = rig_for(spec, found)
    positions, orientations = bm.sample_poses(flown.poses, 0, 30)
    exact = bm.rig_motion(spec, positions, orientations, found, rest)
    moved = transform(rotation((1, 0, 0), 0.7), (30.0, -4.0, 22.0), scale=1.5)
    fitted = bm.rig_motion(spec, positions, orientations, moved, rest)
    np.testing.assert_allclose(fitted[0], exact[0], rtol=0, atol=1e-9)
    for bone, q in exact[1].items():
        np.testing.assert_allclose(fitted[1][bone], q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(bm.armature_to_creature(spec, moved, rest),
                               np.linalg.inv(spec.creature_to_world) @ found, atol=1e-12)
    bent = {**rest, "wing.L": rest["wing.L"] @ transform(translation=(0.0, 0.05, 0.0))}
    with pytest.raises(bm.BakeError, match="moved relative to each other since the run"):
        bm.rig_motion(spec, positions, orientations, found, bent)


def test_identity_rig_motion_is_the_simulated_poses(spec, flown):
    """Armature at the creature frame and bones along its axes: the keys are the poses themselves."""
    rest = {bone: transform(translation=spec.body_origin(spec.body(body)))
            for body, bone in spec.root_bones().items()}
    positions, orientations = bm.sample_poses(flown.poses, 0, 24)
    armature, bones = bm.rig_motion(spec, positions, orientations, spec.creature_to_world, rest)
    np.testing.assert_allclose(armature[:, :3, 3], positions[:, 0], atol=1e-12)  # the torso's pose
    np.testing.assert_allclose(armature[:, :3, :3], quaternions.quaternion_matrix(orientations[:, 0]), atol=1e-12)
    names = [b.name for b in spec.bodies]
    wing = bones[spec.root_bones()["wing_left"]]
    relative = quaternions.multiply(quaternions.conjugate(orientations[:, 0]), orientations[:, names.index("wing_left")])
    np.testing.assert_allclose(np.abs((wing * relative).sum(-1)), 1.0, atol=1e-12)
    assert np.degrees(2 * np.arccos(np.clip(np.abs(wing[:, 0]), 0, 1))).max() > 10  # the wing flapped


def test_bake_ends_when_the_creature_falls(spec):
    settings = SETTINGS.replace("flight", duration=4.0)
    genome = genomes(1, seed=11)[0]
    armature_world = spec.creature_to_world
    motion = bm.bake_motion(spec, settings, genome, 24, armature_world, rig_for(spec, armature_world))
    evaluation = motion.evaluation
    assert not evaluation.airborne[0], "this genome was chosen because it falls"
    flown_seconds = motion.flown
    assert flown_seconds < settings.flight.duration
    assert motion.frames == bm.frame_count(flown_seconds, 24) < 4.0 * 24 + 1
    assert motion.times[-1] <= flown_seconds + 1e-12
    np.testing.assert_array_equal(motion.times, np.arange(motion.frames) / 24)
    assert set(motion.bones) == {"head", "tail", "wing.L", "wing.R"}
    assert motion.rest_bones == ("body",)
    assert motion.evaluation.fitness[0] == FlightSimulator(spec, settings.flight, 1).evaluate(genome).fitness[0]


def test_anything_not_finite_is_refused(spec, flown):
    armature_world = spec.creature_to_world.copy()
    rest = rig_for(spec, armature_world)
    positions, orientations = bm.sample_poses(flown.poses, 0, 24)
    broken = armature_world.copy()
    broken[0, 3] = np.nan
    with pytest.raises(bm.BakeError, match="armature's world matrix is not finite"):
        bm.rig_motion(spec, positions, orientations, broken, rest)
    with pytest.raises(bm.BakeError, match="singular or mirrored"):
        bm.rig_motion(spec, positions, orientations, armature_world @ np.diag([-1.0, 1, 1, 1]), rest)
    bad_rest = {**rest, "wing.L": np.full((4, 4), np.inf)}
    with pytest.raises(bm.BakeError, match="Bone 'wing.L''s rest matrix is not finite"):
        bm.rig_motion(spec, positions, orientations, armature_world, bad_rest)
    poses = flown.poses
    position = poses.position.copy()
    position[5, 0, 3, 1] = np.nan
    with pytest.raises(bm.BakeError, match="simulated body poses is not finite"):
        bm.sample_poses(Poses(poses.timestep, poses.bodies, position, poses.orientation, poses.samples), 0, 24)
    with pytest.raises(bm.BakeError, match="genome is not finite"):
        bm.bake_motion(spec, SETTINGS, np.full(genomes(1).shape[1], np.nan), 24, armature_world, rest)
    with pytest.raises(bm.BakeError, match="frame rate"):
        bm.bake_motion(spec, SETTINGS, genomes(1)[0], 0.0, armature_world, rest)
    with pytest.raises(bm.BakeError, match="No rest matrix for bone 'tail'"):
        bm.rig_motion(spec, positions, orientations, armature_world, {k: v for k, v in rest.items() if k != "tail"})


def test_quaternion_helpers_against_plain_references():
    rng = np.random.default_rng(0)
    q = quaternions.normalized(rng.normal(size=(200, 4)))
    q = np.concatenate([q, [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0]]])  # half turns too
    matrices = quaternions.quaternion_matrix(q)
    for quaternion, matrix in zip(q, matrices):
        axis_angle = 2 * math.atan2(np.linalg.norm(quaternion[1:]), quaternion[0])
        axis = quaternion[1:] / max(np.linalg.norm(quaternion[1:]), 1e-300)
        np.testing.assert_allclose(matrix, rotation(axis, axis_angle) if axis_angle else np.eye(3), atol=1e-12)
        back = quaternions.matrix_quaternion(matrix)
        np.testing.assert_allclose(back * np.sign(back @ quaternion), quaternion, atol=1e-12)
    np.testing.assert_allclose(quaternions.quaternion_matrix(quaternions.multiply(q[:-1], q[1:])), matrices[:-1] @ matrices[1:],
                               atol=1e-12)
    flipped = q[:10] * np.array([1, -1] * 5)[:, None]
    assert (np.einsum("ij,ij->i", quaternions.continuous(flipped)[1:], quaternions.continuous(flipped)[:-1]) >= 0).all()


def edited_example(genome=None, **flight):
    """The shipped example champion's run with its flight settings (or genome) edited, as a
    user could edit the stored Text."""
    record = RunRecord.example()
    document = json.loads(json.dumps(record.champion_document))
    document["settings"]["flight"].update(flight)
    if genome is not None:
        document["genome"] = genome
    return dataclasses.replace(record, champion_document=document)


def example_rig(record):
    spec = record.creature()
    return spec.creature_to_world, rig_for(spec, spec.creature_to_world)


def test_a_bake_flown_in_a_child_process_is_the_bake_flown_here_bit_for_bit():
    record = edited_example(duration=1.5)
    world, rest = example_rig(record)
    here = record.bake(25.0, world, rest, first_frame=7)
    child = record.bake_in_child(25.0, world, rest, first_frame=7).wait()
    assert child.fps == here.fps and child.flown == here.flown and child.rest_bones == here.rest_bones
    for name in ("times", "armature"):
        assert getattr(child, name).tobytes() == getattr(here, name).tobytes()
    assert list(child.bones) == list(here.bones)
    assert all(child.bones[bone].tobytes() == here.bones[bone].tobytes() for bone in here.bones)
    for name in ("fitness", "failed", "steps", "closest"):
        assert getattr(child.evaluation, name).tobytes() == getattr(here.evaluation, name).tobytes()
    assert child.evaluation.duration_steps == here.evaluation.duration_steps
    assert here.evaluation.poses is None  # the poses of every substep are not kept with the motion


def test_a_cancelled_child_bake_is_stopped_and_leaves_nothing():
    record = edited_example(duration=300.0)
    child = record.bake_in_child(24.0, *example_rig(record))
    child.cancel()
    assert child.process.returncode is not None and not child.path.exists()


def test_a_refusal_in_the_child_process_comes_back_in_its_words():
    record = edited_example(duration=1.0)
    world, rest = example_rig(record)
    child = record.bake_in_child(24.0, world, {**rest, "tail": np.full((4, 4), np.nan)})
    with pytest.raises(bm.BakeError, match="^Bone 'tail''s rest matrix is not finite: nothing was keyed$"):
        child.wait()
    assert not child.path.exists()


@pytest.mark.parametrize("flight, fps, first_frame, refusal", [
    ({"duration": 1800.0}, 24.0, 1, r"'duration' must be a positive number of at most 600, not 1800.0 \(the "
                                    r"limit: ten minutes.*the longest flight a bake keys"),  # limits.py
    ({"duration": 1e308}, 24.0, 1, "'duration' must be a positive number"),
    ({"duration": float("nan")}, 24.0, 1, "'duration' must be a positive number"),
    ({}, 32767 / 0.001, 1, r"is 655340001 frames of 5 bodies; at most 300000 body-frames .* at most 2999 fps"),
    ({}, 240.0, 1_048_000, "would end at frame 1052800, past Blender's last frame 1048574: set the scene's start "
                           "frame to at most 1043774"),
    ({}, float("inf"), 1, "frame rate must be a positive number"),
    ({}, 0.0, 1, "frame rate must be a positive number"),
])
def test_a_bake_past_its_limits_is_refused_before_anything_is_flown(monkeypatch, flight, fps, first_frame, refusal):
    record = edited_example(**flight)
    world, rest = example_rig(record)

    def flown(*args, **kwargs):
        raise AssertionError("a refused bake was flown")

    monkeypatch.setattr(bm, "FlightSimulator", flown)
    with pytest.raises(FlapError, match=refusal):
        record.bake(fps, world, rest, first_frame=first_frame)
    with pytest.raises(FlapError, match=refusal):
        record.bake_in_child(fps, world, rest, first_frame=first_frame)


def test_a_bake_at_its_limits_is_not_refused():
    longest = LIMITS["duration"].value
    record = edited_example(duration=longest)
    spec = record.creature()
    frames = bm.MAX_BODY_FRAMES // len(spec.bodies)
    fps = (frames - 1) / longest  # the frames at the limit, exactly
    assert bm.frame_count(longest, fps) == frames
    bm.check_bake_size(spec, record.champion().settings, fps, bm.MAX_FRAME - frames + 1)
    example = RunRecord.example()
    bm.check_bake_size(example.creature(), example.champion().settings, 240.0, 1)  # 20 s at 240 fps


def test_continuous_signs_are_the_plain_loops_bit_for_bit():
    def plain(q):
        q = np.array(q, float)
        for i in range(1, len(q)):
            if np.dot(q[i], q[i - 1]) < 0:
                q[i] = -q[i]
        return q

    rng = np.random.default_rng(1)
    for trial in range(300):
        q = rng.normal(size=(int(rng.integers(0, 60)), 4))
        if len(q) > 3 and trial % 3 == 0:
            q[rng.integers(1, len(q))] = 0.0  # dot products of zero: nothing flipped there
        assert quaternions.continuous(q).tobytes() == plain(q).tobytes(), trial
    flight = np.cumsum(rng.normal(scale=0.05, size=(5000, 4)), axis=0) * rng.choice([-1, 1], size=(5000, 1))
    assert quaternions.continuous(flight).tobytes() == plain(flight).tobytes()
