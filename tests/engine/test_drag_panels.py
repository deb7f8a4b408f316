"""Drag panels: exact in translation, never across a crease, close to per-triangle drag."""

import dataclasses
import math

import numpy as np
import pytest

from flap_addon.creature.build import build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.creature.spec import BodySpec, DragSurface
from flap_addon.errors import SettingError
from flap_addon.flight.aero_batch import AeroBatch
from flap_addon.flight.drag import DragSurfaces, NumpyDrag
from flap_addon.flight.drag_merge import merge_panels, merged_surfaces, panel_labels
from flap_addon.flight.task import FlightSettings
from flap_addon.study.bench import subdivide, subdivide_body, wrench_errors

# Worst body's RMS error vs exact per-triangle drag (paper creature, 16× subdivided, 5°);
# measured 0.4% and 1.9%. The 488-triangle creature itself is 0.5% and up to 66% off it.
FORCE_BOUND, TORQUE_BOUND = 0.01, 0.04


@pytest.fixture(scope="module")
def paper():
    return build_creature(paper_rig())


def sheet(vertices, faces, name="wing_left") -> BodySpec:
    """An open sheet as a body (mass properties are not used by the drag)."""
    vertices, faces = np.asarray(vertices, float), np.asarray(faces)
    surface = DragSurface.of_triangles(vertices[faces], np.zeros(len(faces), bool))
    return BodySpec(name=name, bones=(), parent=None, pos=np.zeros(3), mass=1.0, com=np.array([0.1, 0.2, 0.0]),
                    inertia=np.eye(3), mass_model="shell", vertices=vertices, faces=faces, surface=surface)


def bent_plate(crease_degrees: float) -> BodySpec:
    """Two unit squares meeting along the y axis, the second one folded up by the angle."""
    fold = math.radians(crease_degrees)
    vertices = [(-1, 0, 0), (0, 0, 0), (0, 1, 0), (-1, 1, 0),
                (math.cos(fold), 0, math.sin(fold)), (math.cos(fold), 1, math.sin(fold))]
    return subdivide_body(sheet(vertices, [(0, 1, 2), (0, 2, 3), (1, 4, 5), (1, 5, 2)]), 8)


def wrenches(body, surface, twists):
    surfaces = DragSurfaces.from_bodies((body,), 1.28, 1.1, surfaces=(surface,))
    return NumpyDrag(surfaces, len(twists)).wrenches(twists).copy()


def test_angle_zero_keeps_the_triangles(paper):
    for body in paper.bodies:
        assert merge_panels(body, 0.0) is body.surface
        np.testing.assert_array_equal(panel_labels(body, 0.0), np.arange(body.surface.count))


def test_flat_plate_collapses_and_is_exact_in_translation():
    plate = subdivide_body(sheet([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [(0, 1, 2), (0, 2, 3)]), 32)
    assert plate.surface.count == 2048
    assert merge_panels(plate, 1.0, max_extent=2.0).count == 1
    panels = merge_panels(plate, 1.0)
    assert panels.count <= 128
    twists = np.zeros((16, 1, 6))
    twists[:, 0, :3] = np.random.default_rng(3).normal(0.0, 5.0, (16, 3))
    exact, merged = wrenches(plate, plate.surface, twists), wrenches(plate, panels, twists)
    np.testing.assert_allclose(merged, exact, rtol=1e-12, atol=1e-12 * np.abs(exact).max())


@pytest.mark.parametrize("crease, merges", [(10.0, False), (3.0, True)])
def test_panels_do_not_cross_a_crease_sharper_than_the_angle(crease, merges):
    plate = bent_plate(crease)
    labels = panel_labels(plate, 5.0, max_extent=10.0)
    folded = plate.surface.centroids[:, 0] > 0
    crosses = bool(set(labels[folded]) & set(labels[~folded]))
    assert crosses == merges
    assert len(set(labels)) == (1 if merges else 2)


def test_panels_on_a_curved_sheet_stay_within_the_angle():
    # A 60° arc of a unit cylinder in 1° strips: merged, but no panel bends more than 5°.
    angles, heights = np.radians(np.arange(61.0)), np.linspace(0.0, 1.0, 11)
    grid = np.array([(math.cos(a), h, math.sin(a)) for a in angles for h in heights])
    index = np.arange(len(grid)).reshape(len(angles), len(heights))
    a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    arc = sheet(grid, faces)
    labels = panel_labels(arc, 5.0, max_extent=10.0)
    seeds = np.unique(labels, return_index=True)[1]  # a panel's seed is its first triangle
    cosines = np.einsum("ij,ij->i", arc.surface.normals[seeds[labels]], arc.surface.normals)
    assert np.all(cosines >= math.cos(math.radians(5.0)))
    assert 10 <= len(seeds) <= 30


def test_total_area_and_closed_flags_are_kept(paper):
    dense = subdivide(paper, 4)
    for body, coarse in zip(dense.bodies, paper.bodies):
        panels = merge_panels(body, 5.0)
        assert body.surface.count == 16 * coarse.surface.count
        assert panels.areas.sum() == pytest.approx(coarse.surface.areas.sum(), rel=1e-12)
        assert panels.count < body.surface.count
        assert panels.closed.all()


def test_dense_paper_creature_is_close_to_exact_drag(paper):
    dense = subdivide(paper, 4)
    rng = np.random.default_rng(7)
    count = 256
    twists = np.concatenate([rng.normal(0.0, 5.0, (count, len(dense.bodies), 3)),
                             rng.normal(0.0, 10.0, (count, len(dense.bodies), 3))], axis=2)
    force, torque = wrench_errors(dense.bodies, merged_surfaces(dense.bodies, 5.0), twists)
    assert force < FORCE_BOUND and torque < TORQUE_BOUND


def test_aero_batch_uses_panels_when_asked(paper):
    dense = subdivide(paper, 2)
    exact = AeroBatch(dense, FlightSettings(), 1)
    merged = AeroBatch(dense, FlightSettings(drag_merge_angle=5.0), 1)
    assert exact.surfaces.count == dense.triangle_count
    assert merged.surfaces.count == sum(p.count for p in merged_surfaces(dense.bodies, 5.0))
    assert merged.surfaces.count < exact.surfaces.count
    with pytest.raises(SettingError):
        AeroBatch(dense, FlightSettings(drag_merge_angle=90.0), 1)


def test_faces_that_are_not_the_surface_stay_exact(paper):
    body = paper.body("wing_left")
    shuffled = dataclasses.replace(body, faces=body.faces[::-1])
    assert merge_panels(shuffled, 5.0).count == body.surface.count
