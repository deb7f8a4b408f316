"""CreatureSettings.wing_sweep "balance": wings modelled swept back, turned at the shoulder until
their centre of area is over the centre of mass, flown so, and baked back onto the rig's bones."""

import dataclasses
import math
import re

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.animation import bake as bm
from flap_addon.animation.quaternions import quaternion_matrix
from flap_addon.creature import wing_sweep
from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.creature.spec import CreatureSpec
from flap_addon.errors import SettingError, SpecError
from flap_addon.flight.simulator import FlightSimulator
from tests.engine.test_spec_and_model import assert_same_spec
from tests.engine.test_bake_motion import genomes, rig_for, rig_points, rotation

BACK = math.radians(40.0)
FLIGHT = presets.settings("quick").replace("flight", duration=1.0).flight
BALANCE = CreatureSettings(wing_sweep="balance")


def swept_back_rig(angle=BACK, raised=0.0):
    """The paper creature (facing -Y, left wing on +X) with each wing turned `angle` back (+Y)
    about its bone's head, as game rigs model them, and `raised` m higher (bones too)."""
    rig = paper_rig()
    names = [bone.name for bone in rig.bones]
    turns = {"wing.L": rotation((0, 0, 1), angle), "wing.R": rotation((0, 0, 1), -angle)}
    shoulders = {name: rig.bones[names.index(name)].head for name in turns}
    up = np.array([0.0, 0.0, raised])
    bones = tuple(dataclasses.replace(bone, head=bone.head + up,
                                      tail=shoulders[bone.name] + up + turns[bone.name] @ (bone.tail - bone.head))
                  if bone.name in turns else bone for bone in rig.bones)
    mesh = rig.meshes[0]
    vertices = mesh.vertices.copy()
    for name, turn in turns.items():
        moved = mesh.weight_vertex[mesh.weight_bone == names.index(name)]
        vertices[moved] = (vertices[moved] - shoulders[name]) @ turn.T + shoulders[name] + up
    return dataclasses.replace(rig, bones=bones, meshes=(dataclasses.replace(mesh, vertices=vertices),))


@pytest.fixture(scope="module")
def modelled():
    return build_creature(swept_back_rig())


@pytest.fixture(scope="module")
def balanced():
    return build_creature(swept_back_rig(), BALANCE)


def test_wings_modelled_back_lift_behind_the_weight(modelled):
    # 40° of a 1.1 m wing puts its centre of area 0.4 m back; its mass takes the centre of mass half as far
    assert wing_sweep.trim_offset(modelled.bodies) < -0.15


def test_balance_turns_the_wings_forward_until_their_lift_is_over_the_weight(modelled, balanced):
    sweep = balanced.wing_sweep
    assert wing_sweep.trim_offset(balanced.bodies) == pytest.approx(0.0, abs=1e-9)
    assert sweep == balanced.source["wing_sweep"]
    # The study's creature is balanced as modelled (0.002 m ahead): undoing the 40° nearly gives it back.
    assert math.degrees(sweep) == pytest.approx(40.0, abs=0.5)
    study = build_creature(paper_rig())
    for name in wing_sweep.WINGS:  # (their triangles are cut where the torso's end, elsewhere)
        np.testing.assert_allclose(balanced.body(name).com, study.body(name).com, atol=0.005)
        np.testing.assert_allclose(balanced.body(name).inertia, study.body(name).inertia, atol=0.002)
    assert balanced.source["decisions"][-1].startswith(
        f"Wings swept {math.degrees(sweep):.1f}° forward at the shoulders, so that their force, leaning back 45°, "
        "passes through the centre of mass (as modelled their centre of area 0.")


def test_wings_above_the_weight_are_trimmed_behind_it_by_their_height():
    """Their force leans back 45° (as much drag as lift): it passes through the centre of mass
    when they are as far behind it as they are above it."""
    modelled, balanced = (build_creature(swept_back_rig(BACK, raised=0.25), settings)
                          for settings in (CreatureSettings(), BALANCE))
    ahead, above = wing_sweep.centre_offset(modelled.bodies)
    assert ahead < -0.15 and above > 0.1  # the wings take the centre of mass half as far
    ahead, above_now = wing_sweep.centre_offset(balanced.bodies)
    assert above_now == pytest.approx(above, abs=1e-12)  # turned about the up axis
    assert ahead == pytest.approx(-above * wing_sweep.LEAN, abs=1e-9)
    assert 0 < math.degrees(balanced.wing_sweep) < 30


def test_a_swept_wing_is_the_modelled_one_turned_about_its_shoulder(modelled, balanced):
    for name in wing_sweep.WINGS:
        turn = wing_sweep.rest_turn(name, balanced.wing_sweep)
        before, after = modelled.body(name), balanced.body(name)
        np.testing.assert_allclose(after.vertices, before.vertices @ turn.T, atol=1e-12)
        np.testing.assert_allclose(after.surface.centroids, before.surface.centroids @ turn.T, atol=1e-12)
        np.testing.assert_allclose(after.surface.normals, before.surface.normals @ turn.T, atol=1e-12)
        np.testing.assert_array_equal(after.surface.areas, before.surface.areas)
        np.testing.assert_allclose(after.com, turn @ before.com, atol=1e-12)
        np.testing.assert_allclose(after.inertia, turn @ before.inertia @ turn.T, atol=1e-12)
        np.testing.assert_array_equal(after.pos, before.pos)  # the shoulder stays where it was
        assert after.mass == before.mass
    torso = [dataclasses.replace(spec, bodies=spec.bodies[:1], joints=(), servos=(), settings={}, source={})
             for spec in (balanced, modelled)]
    assert_same_spec(*torso)


def test_the_wings_hinges_turn_with_them(modelled, balanced):
    """As if the sweep were a joint at the shoulder before the flap and feather hinges: each axis is
    the modelled wing's turned, and each servo moves the same inertia about it."""
    for before, after in zip(modelled.joints, balanced.joints, strict=True):
        assert (after.name, after.range) == (before.name, before.range)
        turn = wing_sweep.rest_turn(before.body, balanced.wing_sweep)
        np.testing.assert_allclose(after.axis, turn @ before.axis, atol=1e-12)
        assert after.armature == pytest.approx(before.armature, rel=1e-9)
    for before, after in zip(modelled.servos, balanced.servos, strict=True):
        assert (after.kp, after.kv) == pytest.approx((before.kp, before.kv), rel=1e-9)


def test_a_balanced_creature_is_left_alone():
    """Within 2% of the span: the study's creature, as every preset but natural builds it."""
    study = build_creature(paper_rig())
    left = build_creature(paper_rig(), BALANCE)
    assert left.wing_sweep == 0.0 and left.source["wing_sweep"] == 0.0
    assert_same_spec(dataclasses.replace(left, settings=study.settings, source=study.source), study)
    assert re.fullmatch(r"Wings left as modelled, their centre of area 0\.00 m ahead of the centre of mass and "
                        r"0\.0\d m (above|below) it: their force passes near enough through the weight",
                        left.source["decisions"][-1])
    assert "wing_sweep" not in study.source


def test_a_sweep_past_the_limit_is_capped_and_said():
    spec = build_creature(swept_back_rig(math.radians(80.0)), BALANCE)
    assert spec.wing_sweep == wing_sweep.SWEEP_LIMIT
    assert wing_sweep.trim_offset(spec.bodies) < -0.05
    assert "as far as Flap sweeps them" in spec.source["decisions"][-1]


def test_the_bake_puts_the_rigs_modelled_wings_where_the_swept_ones_flew(modelled, balanced):
    flown = FlightSimulator(balanced, FLIGHT, 1, threads=1).evaluate(genomes(1), poses=True)
    positions, orientations = bm.sample_poses(flown.poses, 0, 30)
    armature_world = balanced.creature_to_world
    rest = rig_for(balanced, armature_world)
    armature, bones = bm.rig_motion(balanced, positions, orientations, armature_world, rest)
    names = [body.name for body in balanced.bodies]
    points = np.random.default_rng(5).normal(scale=0.3, size=(6, 3))  # on the wing as modelled, from its joint
    for frame in (0, len(positions) // 2, len(positions) - 1):
        for name in wing_sweep.WINGS:
            got = rig_points(balanced, armature, bones, rest, armature_world, frame, name, points)
            i = names.index(name)
            in_body = points @ wing_sweep.rest_turn(name, balanced.wing_sweep).T
            simulated = in_body @ quaternion_matrix(orientations[frame, i]).T + positions[frame, i]
            np.testing.assert_allclose(got, simulated, rtol=0, atol=1e-9)


def test_the_setting_is_checked():
    with pytest.raises(SettingError, match="wing_sweep"):
        CreatureSettings(wing_sweep="forward").validate()


@pytest.mark.parametrize("sweep", [float("nan"), 2.0, "far", True])
def test_a_stored_sweep_out_of_bounds_is_refused(balanced, sweep, tmp_path):
    spec = dataclasses.replace(balanced, source={**balanced.source, "wing_sweep": sweep})
    path = spec.save(tmp_path / "creature.npz")
    with pytest.raises(SpecError, match="wing sweep"):
        CreatureSpec.load(path)


def test_a_stored_creature_keeps_its_sweep(balanced, tmp_path):
    again = CreatureSpec.load(balanced.save(tmp_path / "creature.npz"))
    assert again.wing_sweep == balanced.wing_sweep
    for name in wing_sweep.WINGS:
        np.testing.assert_array_equal(again.body(name).vertices, balanced.body(name).vertices)


def test_a_creature_flown_at_another_span_is_swept_as_at_its_own(balanced):
    """The sweep is an angle: the scale model of a rig has the rig's."""
    small = build_creature(swept_back_rig(), CreatureSettings(wing_sweep="balance", physical_span=1.2))
    assert small.span == pytest.approx(1.2, rel=1e-12)
    assert small.wing_sweep == pytest.approx(balanced.wing_sweep, abs=1e-12)
    assert wing_sweep.trim_offset(small.bodies) == pytest.approx(0.0, abs=1e-9)
