"""The flat plate's lift (aero "lift") against analytic values and the slow reference.

Its normal force is ½·ρ·Cd·A·|v|²·sin α = ½·ρ·Cd·A·|v|·v_n where the study's drag has
½·ρ·Cd·A·v_n², so: the same face on (α = 90°) and edge on (0), a lift slope of Cd per
radian at small angles where the drag's is 0, and a plate that glides.
"""

import dataclasses
import math

import numpy as np
import pytest

from flap_addon.creature.build import build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.creature.spec import DragSurface
from flap_addon.flight.aero_batch import AeroBatch
from flap_addon.flight.drag import DragSurfaces, NumpyDrag, bluff_triangles
from flap_addon.flight.task import FlightSettings
from tests.engine.test_drag import (CD, HALF_RHO_CD, RHO, assert_matches_the_reference, plate_creature,
                                    plate_surface, twist)
from tests.engine.test_mass import icosphere

PLATE = dict(width=0.8, length=1.3, columns=4, rows=6)  # normal +z, area 1.04 m²
AREA = PLATE["width"] * PLATE["length"]


def plate_aero(aero, surface=None):
    surface = plate_surface(**PLATE) if surface is None else surface
    bodies = plate_creature(surface, 1.0, (1, 1, 1)).bodies
    return NumpyDrag(DragSurfaces.from_bodies(bodies, RHO, CD, aero=aero), 1)


def lift_coefficient(aero, alpha, speed=7.0):
    """C_L of the plate moving at `speed` with angle of attack `alpha` (nose up, moving along +x):
    the force across the motion, over ½·ρ·A·speed²."""
    velocity = speed * np.array([math.cos(alpha), 0.0, -math.sin(alpha)])  # the air meets its underside
    force = plate_aero(aero).wrenches(twist(v=velocity))[0, 0, :3]
    across = np.array([math.sin(alpha), 0.0, math.cos(alpha)])  # up, square to the motion
    return float(force @ across) / (0.5 * RHO * AREA * speed**2)


def test_face_on_the_plate_pushes_as_the_study_drag_does():
    for v in (3.0, -11.0):
        lift, drag = (plate_aero(aero).wrenches(twist(v=(0.0, 0.0, v))).copy() for aero in ("lift", "drag"))
        assert np.array_equal(lift, drag)
        assert lift[0, 0, 2] == pytest.approx(-HALF_RHO_CD * AREA * v * abs(v), rel=1e-12)


def test_the_small_angle_lift_slope_is_the_drag_coefficient_per_radian():
    """C_L = Cd·sin α·cos α: slope Cd at α → 0 (the drag's C_L = Cd·sin²α·cos α has none)."""
    for alpha in (1e-4, 1e-3, math.radians(2)):
        assert lift_coefficient("lift", alpha) / alpha == pytest.approx(CD * math.sin(alpha) * math.cos(alpha) / alpha,
                                                                        rel=1e-9)
    assert lift_coefficient("lift", 1e-3) / 1e-3 == pytest.approx(CD, rel=1e-5)
    assert lift_coefficient("drag", 1e-3) / 1e-3 == pytest.approx(CD * 1e-3, rel=1e-5)
    # The most lift is at 45°, half the face-on force; the drag's is at 55°, and less.
    angles = np.radians(np.arange(1, 90))
    lifts = [lift_coefficient("lift", a) for a in angles]
    assert int(np.argmax(lifts)) + 1 == 45 and max(lifts) == pytest.approx(CD / 2, rel=1e-12)
    assert max(lift_coefficient("drag", a) for a in angles) < 0.4 * CD


def test_edge_on_or_spinning_about_its_normal_the_plate_feels_nothing():
    rng = np.random.default_rng(12)
    drag = plate_aero("lift")
    for v, w in zip(rng.normal(0.0, 10.0, (20, 2)), rng.normal(0.0, 20.0, 20)):
        assert np.array_equal(drag.wrenches(twist(v=(v[0], v[1], 0.0), w=(0.0, 0.0, w))), np.zeros((1, 1, 6)))


def test_spinning_about_an_edge_the_plate_is_damped_as_by_the_study_drag():
    """Every point of a plate spinning about an in-plane axis moves along the normal: |v| = |v_n|."""
    lift, drag = (plate_aero(aero, plate_surface(0.6, 1.4, 16, 16)).wrenches(twist(w=(9.0, 0.0, 0.0))).copy()
                  for aero in ("lift", "drag"))
    np.testing.assert_allclose(lift, drag, rtol=1e-12, atol=1e-12)
    assert lift[0, 0, 3] < 0  # against the spin


GLIDE_MASS, GLIDE_SPEED = 0.5, 10.0  # kg, m/s forward


def glide(aero, seconds=6.0):
    """A level plate launched forward at GLIDE_SPEED: its forward and sink speeds at the end."""
    surface = plate_surface(**PLATE)
    width, length = PLATE["width"], PLATE["length"]
    inertia = GLIDE_MASS / 12 * np.array([length**2, width**2, width**2 + length**2])
    air = AeroBatch(plate_creature(surface, GLIDE_MASS, inertia), FlightSettings(aero=aero), 1,
                    position=(0.0, 0.0, 1000.0), threads=1)
    rows = np.arange(1)
    air.reset(rows, np.array([[0.0, 0.0, 0.0, GLIDE_SPEED, 0.0, 0.0]]))
    for _ in range(int(seconds * 60)):
        air.advance(rows)
    assert air.warnings(rows)[0] == 0
    np.testing.assert_allclose(air.qvel[0, 3:], 0.0, atol=1e-12)  # the force acts at the centre: no turn
    return float(air.qvel[0, 0]), float(-air.qvel[0, 2])


def test_a_level_plate_glides_at_the_analytic_glide_ratio():
    """Level, the plate's force is vertical, so it keeps its forward speed U and sinks at the w
    where ½·ρ·Cd·A·√(U² + w²)·w = m·g: glide ratio U/w = cot α, α its angle of attack and
    glide angle both. Under the study's drag it sinks as if dropped, ½·ρ·Cd·A·w² = m·g."""
    weight = GLIDE_MASS * 9.8
    forward, sink = glide("lift")
    assert forward == pytest.approx(GLIDE_SPEED, rel=1e-12)  # the force is vertical: nothing slows it
    # the analytic sink speed: the root of w·√(U² + w²) = m·g/(½·ρ·Cd·A)
    k = weight / (HALF_RHO_CD * AREA)
    exact = math.sqrt((-GLIDE_SPEED**2 + math.sqrt(GLIDE_SPEED**4 + 4 * k * k)) / 2)
    assert sink == pytest.approx(exact, rel=1e-9)
    # glide ratio 15.0, glide angle 3.8°; the same plate released at rest only falls
    assert forward / sink == pytest.approx(14.97, abs=0.01)
    assert math.degrees(math.atan2(sink, forward)) == pytest.approx(3.82, abs=0.01)
    drag_forward, drag_sink = glide("drag")
    assert drag_forward == pytest.approx(GLIDE_SPEED, rel=1e-12) and drag_sink == pytest.approx(math.sqrt(k), rel=1e-9)
    assert drag_sink > 3 * sink


def test_numpy_lift_matches_the_reference_on_random_states():
    bodies = build_creature(paper_rig()).bodies
    count = 9
    lift = NumpyDrag(DragSurfaces.from_bodies(bodies, RHO, CD, aero="lift"), count)
    drag = NumpyDrag(DragSurfaces.from_bodies(bodies, RHO, CD), count)
    twists, local = assert_matches_the_reference(lift, bodies, np.random.default_rng(13), count, aero="lift")
    # Alone or among others, the same bits.
    single = NumpyDrag(DragSurfaces.from_bodies(bodies, RHO, CD, aero="lift"), 1)
    for row in range(count):
        assert np.array_equal(single.wrenches(twists[row:row + 1]), local[row:row + 1])
    assert not np.allclose(local, drag.wrenches(twists))  # not the study's drag


def sphere_surface(radius, subdivisions):
    vertices, triangles = icosphere(radius, subdivisions)
    return DragSurface.of_triangles(vertices[triangles], np.ones(len(triangles), bool))


def sphere_drag_coefficient(flight, radius=0.2, speed=6.0):
    """C_D of a sphere (a creature's torso, named "body") flown by AeroBatch with `flight`."""
    sphere = plate_creature(sphere_surface(radius, 4), 1.0, (1, 1, 1))
    air = AeroBatch(sphere, flight, 1, threads=1)
    force = air.drag.wrenches(twist(v=(speed, 0.0, 0.0)))[0, 0, :3]
    np.testing.assert_allclose(force[1:], 0.0, atol=1e-9 * abs(force[0]))
    return float(-force[0]) / (0.5 * RHO * math.pi * radius**2 * speed**2)


def test_a_bluff_drag_coefficient_gives_a_bluff_body_a_real_sphere_drag():
    """Under "lift" each triangle of a sphere pushes with C_N = Cd·cos θ, its drag Cd·cos²θ, front
    and back: C_D = 4/3·Cd over the frontal area (∫cos²θ over a hemisphere is 2/3 of it),
    4.5 at the natural preset's 3.4 where Hoerner's sphere has 0.47. A torso's (or a head's)
    bluff_drag_coefficient of 0.35 gives it that."""
    lifting = FlightSettings(aero="lift", drag_coefficient=3.4)
    assert sphere_drag_coefficient(lifting) == pytest.approx(4 / 3 * 3.4, rel=0.01)
    assert sphere_drag_coefficient(dataclasses.replace(lifting, bluff_drag_coefficient=0.35)) == \
        pytest.approx(0.47, rel=0.01)


def test_of_a_wing_only_its_edges_are_bluff():
    """The paper creature's wings are 1 cm thick boxes: their four thin sides (3.3% of the area)
    are edges, their top and bottom lift; the torso and head are bluff whole, the tail's
    sides are edges too."""
    bodies = build_creature(paper_rig()).bodies
    for body in bodies:
        bluff = bluff_triangles(body.name, body.surface)
        if body.name in ("body", "head"):
            assert bluff.all()
            continue
        plate_normal = np.abs(body.surface.normals[:, 2]) > 0.99  # the creature's plates lie level
        assert np.array_equal(bluff, ~plate_normal) and plate_normal.any() and bluff.any()
        if body.name.startswith("wing"):
            share = body.surface.areas[bluff].sum() / body.surface.areas.sum()
            assert share == pytest.approx(0.0327, abs=0.0005)
    # the coefficients that reach the air: the bluff value exactly where bluff, else Cd
    flight = FlightSettings(aero="lift", drag_coefficient=3.4, bluff_drag_coefficient=0.35)
    air = AeroBatch(build_creature(paper_rig()), flight, 1, threads=1)
    expected = np.concatenate([0.5 * flight.air_density * np.where(bluff_triangles(b.name, b.surface), 0.35, 3.4)
                               * b.surface.areas for b in bodies])
    assert np.array_equal(air.surfaces.coefficient, expected)
