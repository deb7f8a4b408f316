"""CreatureSettings.physical_span: a rig flown at another size, and baked back at its own."""

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.animation import bake as bm
from flap_addon.animation import quaternions
from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.flight.simulator import FlightSimulator
from tests.engine.test_bake_motion import genomes, rig_for

FLIGHT = presets.settings("quick").replace("flight", duration=1.0).flight


@pytest.fixture(scope="module")
def own():
    return build_creature(paper_rig())


@pytest.fixture(scope="module")
def half():
    return build_creature(paper_rig(), CreatureSettings(physical_span=1.2))  # the paper creature spans 2.4 m


def test_the_creature_is_built_at_the_span_asked_for(own, half):
    assert own.scene_scale == 1.0 and "scene_scale" not in own.source
    assert half.span == pytest.approx(1.2, rel=1e-12) and half.scene_scale == pytest.approx(0.5, rel=1e-12)
    for big, small in zip(own.bodies, half.bodies):  # solids at one density: an eighth of the mass
        assert small.mass == pytest.approx(big.mass / 8, rel=1e-9)
        np.testing.assert_allclose(small.inertia, big.inertia / 32, rtol=1e-9, atol=1e-15)
    assert half.source["decisions"][-1].startswith("Flown at a span of 1.2 m, the rig's 2.4 m × 0.5")


def test_the_task_is_scaled_with_it(own, half):
    """The scene is the creature's scale model: start, target and floor shrink with it."""
    poses_own = FlightSimulator(own, FLIGHT, 1, threads=1).evaluate(genomes(1), poses=True).poses
    poses_half = FlightSimulator(half, FLIGHT, 1, threads=1).evaluate(genomes(1), poses=True).poses
    np.testing.assert_allclose(poses_half.position[0], poses_own.position[0] * 0.5, atol=1e-9)


def test_the_flight_is_baked_back_at_the_rigs_own_size(own, half):
    """Every body of the rig, baked, is where the simulation had it, scaled back to the scene."""
    flown = FlightSimulator(half, FLIGHT, 1, threads=1).evaluate(genomes(1), poses=True)
    positions, orientations = bm.sample_poses(flown.poses, 0, 30)
    scene_armature = own.creature_to_world  # the armature as the scene has it: the rig's own size
    rest = rig_for(own, scene_armature)
    armature, bones = bm.rig_motion(half, positions, orientations, scene_armature, rest)
    np.testing.assert_allclose(np.linalg.det(armature[:, :3, :3]), 1.0, rtol=1e-9)  # the rig keeps its size
    names = [b.name for b in half.bodies]
    points = np.random.default_rng(5).normal(scale=0.3, size=(6, 3))  # in the rig's (scene) lengths
    for frame in (0, len(positions) // 2, len(positions) - 1):
        for body in names:
            at_rest = points + own.body_origin(own.body(body))
            y = np.linalg.inv(scene_armature) @ own.creature_to_world @ np.c_[at_rest, np.ones(len(points))].T
            if body != "body":
                bone = own.root_bones()[body]
                basis = np.eye(4)
                basis[:3, :3] = quaternions.quaternion_matrix(bones[bone][frame])
                y = rest[bone] @ basis @ np.linalg.inv(rest[bone]) @ y
            got = (armature[frame] @ y)[:3].T
            i = names.index(body)
            simulated = (points * 0.5) @ quaternions.quaternion_matrix(orientations[frame, i]).T + positions[frame, i]
            np.testing.assert_allclose(got, simulated / 0.5, rtol=0, atol=1e-9)
