"""CreatureSettings.wing_sweep "balance": wings modelled pitched up and swept back, levelled about
their span and turned at the shoulder until their centre of area is over the centre of mass, flown
so, and baked back onto the rig's bones."""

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
from flap_addon.flight.drag import DragSurfaces, NumpyDrag
from flap_addon.flight.simulator import FlightSimulator
from tests.engine.test_spec_and_model import assert_same_spec
from tests.engine.test_bake_motion import genomes, rig_for, rig_points, rotation

BACK = math.radians(40.0)
FLIGHT = presets.settings("quick").replace("flight", duration=1.0).flight
BALANCE = CreatureSettings(wing_sweep="balance")
PITCH = math.radians(55.0)  # Quaternius' winged rigs: 53-54°


def swept_back_rig(angle=BACK, raised=0.0, pitch=0.0, back=0.0):
    """The paper creature (facing -Y, left wing on +X) with each wing pitched `pitch` nose up about
    its span, then turned `angle` back (+Y) about its bone's head, as game rigs model them, and
    moved `back` m further back and `raised` m higher (bones too)."""
    rig = paper_rig()
    names = [bone.name for bone in rig.bones]
    nose_up = rotation((1, 0, 0), -pitch)  # the leading edge (-Y) up (+Z), on either wing
    turns = {"wing.L": rotation((0, 0, 1), angle) @ nose_up, "wing.R": rotation((0, 0, 1), -angle) @ nose_up}
    shoulders = {name: rig.bones[names.index(name)].head for name in turns}
    shift = np.array([0.0, back, raised])
    bones = tuple(dataclasses.replace(bone, head=bone.head + shift,
                                      tail=shoulders[bone.name] + shift + turns[bone.name] @ (bone.tail - bone.head))
                  if bone.name in turns else bone for bone in rig.bones)
    mesh = rig.meshes[0]
    vertices = mesh.vertices.copy()
    for name, turn in turns.items():
        moved = mesh.weight_vertex[mesh.weight_bone == names.index(name)]
        vertices[moved] = (vertices[moved] - shoulders[name]) @ turn.T + shoulders[name] + shift
    return dataclasses.replace(rig, bones=bones, meshes=(dataclasses.replace(mesh, vertices=vertices),))


@pytest.fixture(scope="module")
def modelled():
    return build_creature(swept_back_rig())


@pytest.fixture(scope="module")
def balanced():
    return build_creature(swept_back_rig(), BALANCE)


def ahead(spec):
    return wing_sweep.centre_offset(spec.bodies)[0]


@pytest.fixture(scope="module")
def pitched_modelled():
    return build_creature(swept_back_rig(pitch=PITCH))


@pytest.fixture(scope="module")
def pitched_balanced():
    return build_creature(swept_back_rig(pitch=PITCH), BALANCE)


def test_wings_modelled_back_lift_behind_the_weight(modelled):
    # 40° of a 1.1 m wing puts its centre of area 0.4 m back; its mass takes the centre of mass half as far
    assert ahead(modelled) < -0.15


def test_balance_turns_wings_modelled_swept_back_square_to_the_flight(modelled, balanced):
    sweep = balanced.wing_sweep
    assert sweep == balanced.source["wing_sweep"] == wing_sweep.straightening_sweep(modelled.bodies)
    assert math.degrees(sweep) == pytest.approx(40.0, abs=1e-9)  # undone
    for name in wing_sweep.WINGS:
        assert balanced.body(name).com[0] == pytest.approx(0.0, abs=1e-12)  # level with the shoulder fore and aft
    study = build_creature(paper_rig())
    for name in wing_sweep.WINGS:  # (their triangles are cut where the torso's end, elsewhere)
        np.testing.assert_allclose(balanced.body(name).com, study.body(name).com, atol=0.005)
        np.testing.assert_allclose(balanced.body(name).inertia, study.body(name).inertia, atol=0.002)
    # The study's creature is balanced as modelled (0.002 m ahead): square, its wings are over its weight too.
    assert ahead(balanced) == pytest.approx(0.0, abs=0.005)
    assert balanced.source["decisions"][-2:] == [
        "Wings left as modelled, pitched 0.0° and 0.0° nose up",
        f"Wings swept 40.0° forward at the shoulders, square to the flight (modelled swept back), their centre of "
        f"area now {ahead(balanced):.2f} m ahead of the centre of mass (before, their centre of area "
        f"{-ahead(modelled):.2f} m behind the centre of mass and 0.00 m below it)"]


@pytest.mark.parametrize("raised", [0.0, 0.25])
def test_square_wings_behind_the_weight_are_swept_forward_over_it_at_any_height(raised):
    """Levelled, a wing's force is mostly lift: over the centre of mass, whatever their height
    (leaning the line back with the height, as for a 55° plate's drag, kept fewer of Armabee's
    wingbeats up)."""
    modelled, balanced = (build_creature(swept_back_rig(0.0, raised, back=0.15), settings)
                          for settings in (CreatureSettings(), BALANCE))
    behind, above = wing_sweep.centre_offset(modelled.bodies)
    assert behind < -0.05 and above == pytest.approx(raised, abs=0.15)
    assert wing_sweep.straightening_sweep(modelled.bodies) == 0.0
    over, above_now = wing_sweep.centre_offset(balanced.bodies)
    assert above_now == pytest.approx(above, abs=1e-12)  # turned about the up axis
    assert over == pytest.approx(0.0, abs=1e-9)
    assert 0 < math.degrees(balanced.wing_sweep) < 30
    assert balanced.source["decisions"][-1].startswith(
        f"Wings swept {math.degrees(balanced.wing_sweep):.1f}° forward at the shoulders, so that their centre of area "
        "is over the centre of mass (before, their centre of area 0.")


def test_wings_ahead_of_the_weight_are_never_swept_back():
    """Square wings ahead of the centre of mass stay there (Quaternius' Alpaking flies best so)."""
    spec = build_creature(swept_back_rig(0.0, back=-0.15), BALANCE)
    assert wing_sweep.centring_sweep(spec.bodies) < 0
    assert spec.wing_sweep == 0.0 and ahead(spec) > 0.05


def test_a_swept_wing_is_the_modelled_one_turned_about_its_shoulder(modelled, balanced):
    for name in wing_sweep.WINGS:
        turn = wing_sweep.flown_turn(balanced, name)
        np.testing.assert_array_equal(turn, wing_sweep.rest_turn(name, balanced.wing_sweep))  # level: not levelled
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


def test_a_wing_modelled_pitched_up_is_levelled_about_its_span_then_swept(pitched_modelled, pitched_balanced):
    """Pitched 55° nose up, as Quaternius' rigs hold their wings, it is turned about the line from its
    shoulder to its centre of mass until its plate is at INCIDENCE; then swept as a level wing is."""
    levelled, levels = wing_sweep.levelled(pitched_modelled.bodies)
    for name in wing_sweep.WINGS:
        before, level = pitched_modelled.body(name), next(body for body in levelled if body.name == name)
        assert math.degrees(wing_sweep.plate_pitch(before)) == pytest.approx(55.0, abs=0.01)
        assert wing_sweep.plate_pitch(level) == pytest.approx(wing_sweep.INCIDENCE, abs=1e-9)
        np.testing.assert_allclose(levels[name] @ levels[name].T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(level.com, before.com, atol=1e-12)  # turned about it
        turn = wing_sweep.flown_turn(pitched_balanced, name)
        np.testing.assert_allclose(turn, wing_sweep.rest_turn(name, pitched_balanced.wing_sweep) @ levels[name],
                                   atol=1e-15)
        np.testing.assert_allclose(pitched_balanced.body(name).vertices, before.vertices @ turn.T, atol=1e-12)
        assert wing_sweep.plate_pitch(pitched_balanced.body(name)) == pytest.approx(wing_sweep.INCIDENCE, abs=1e-9)
        assert pitched_balanced.body(name).com[0] == pytest.approx(0.0, abs=1e-12)  # square to the flight
    assert pitched_balanced.source["decisions"][-2] == (
        "Wings levelled: each turned about its span from pitched 55.0° and 55.0° nose up as modelled to 20°, as a "
        "flier holds them (a wing pitched more than 25° is held as at rest, and lifts less than it drags); their "
        "planform 0.539 → 0.861 m², the mass weighed on the first")


def test_a_wing_pitched_as_a_flier_holds_it_is_left_so():
    spec = build_creature(swept_back_rig(pitch=math.radians(24.0)), BALANCE)
    for name in wing_sweep.WINGS:
        assert math.degrees(wing_sweep.plate_pitch(spec.body(name))) == pytest.approx(24.0, abs=0.01)
        np.testing.assert_array_equal(wing_sweep.flown_turn(spec, name), wing_sweep.rest_turn(name, spec.wing_sweep))
    assert spec.source["decisions"][-2] == "Wings left as modelled, pitched 24.0° and 24.0° nose up"


def test_a_levelled_wing_lifts_more_than_it_drags(pitched_modelled, pitched_balanced):
    """In the air of forward flight at 8 m/s, each wing's force under the lift model: modelled at 55°
    a paddle (less lift than drag), levelled to 20° a wing."""
    def lift_and_drag(spec):
        flight = presets.settings("natural").flight
        surfaces = DragSurfaces.from_bodies(spec.bodies, flight.air_density, flight.drag_coefficient, aero="lift")
        twists = np.zeros((1, len(spec.bodies), 6))
        twists[0, :, 0] = 8.0  # every body moving forward (+x), none turning
        wrenches = NumpyDrag(surfaces, 1).wrenches(twists)[0]
        names = [body.name for body in spec.bodies]
        force = sum(wrenches[names.index(name), :3] for name in wing_sweep.WINGS)
        return force[2], -force[0]
    lift, drag = lift_and_drag(pitched_modelled)
    assert lift < drag
    lift, drag = lift_and_drag(pitched_balanced)
    assert lift > 2 * drag > 0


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
    assert left.source["decisions"][-2] == "Wings left as modelled, pitched 0.0° and 0.0° nose up"
    assert re.fullmatch(r"Wings left unswept, their centre of area 0\.00 m ahead of the centre of mass and "
                        r"0\.0\d m (above|below) it: square to the flight, and not behind the weight",
                        left.source["decisions"][-1])
    for name in wing_sweep.WINGS:
        np.testing.assert_array_equal(wing_sweep.flown_turn(left, name), np.eye(3))
    assert "wing_sweep" not in study.source


def test_a_sweep_past_the_limit_is_capped_and_said():
    spec = build_creature(swept_back_rig(math.radians(80.0)), BALANCE)
    assert spec.wing_sweep == wing_sweep.SWEEP_LIMIT
    assert ahead(spec) < -0.05
    assert "as far as Flap sweeps them" in spec.source["decisions"][-1]


@pytest.mark.parametrize("creature", ["balanced", "pitched_balanced"])
def test_the_bake_puts_the_rigs_modelled_wings_where_the_turned_ones_flew(creature, request):
    balanced = request.getfixturevalue(creature)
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
            in_body = points @ wing_sweep.flown_turn(balanced, name).T
            simulated = in_body @ quaternion_matrix(orientations[frame, i]).T + positions[frame, i]
            np.testing.assert_allclose(got, simulated, rtol=0, atol=1e-9)


def test_the_setting_is_checked():
    with pytest.raises(SettingError, match="wing_sweep"):
        CreatureSettings(wing_sweep="forward").validate()


def test_a_levelled_wings_hinges_are_a_level_wings(pitched_modelled, pitched_balanced):
    """Flap about the forward axis, feather about the span: levelling turns about the centre of mass,
    so the modelled wing's hinges stand, turned by the sweep alone."""
    for before, after in zip(pitched_modelled.joints, pitched_balanced.joints, strict=True):
        turn = wing_sweep.rest_turn(before.body, pitched_balanced.wing_sweep)
        np.testing.assert_allclose(after.axis, turn @ before.axis, atol=1e-12)


@pytest.mark.parametrize("turn", [None, [1.0] * 8, [1, 0, 0, 0, 1, 0, 0, 0, -1], [float("nan")] * 9,
                                  [2, 0, 0, 0, 1, 0, 0, 0, 1], [True] * 9])
def test_a_stored_rest_turn_that_is_no_rotation_is_refused(balanced, turn, tmp_path):
    turns = {**balanced.source["wing_rest_turns"], "wing_left": turn}
    spec = dataclasses.replace(balanced, source={**balanced.source, "wing_rest_turns": turns})
    path = spec.save(tmp_path / "creature.npz")
    with pytest.raises(SpecError, match="rest turn of 'wing_left'"):
        CreatureSpec.load(path)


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
    for name in wing_sweep.WINGS:
        assert small.body(name).com[0] == pytest.approx(0.0, abs=1e-12)


def test_a_wing_with_no_span_to_turn_about_is_left_as_modelled(pitched_modelled):
    """Its centre of mass at its shoulder: no axis to level it about, and no NaN in its place."""
    wing = dataclasses.replace(pitched_modelled.body("wing_left"), com=np.zeros(3))
    assert wing_sweep.plate_pitch(wing) == 0.0
    np.testing.assert_array_equal(wing_sweep.levelling_turn(wing), np.eye(3))
