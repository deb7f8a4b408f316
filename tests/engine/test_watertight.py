"""Mass that does not depend on holes: mass_properties.solid_triangles.

A game mesh's trunk is often not watertight (open at the neck, a face missing): it must
weigh what it weighs closed. A one-layer sheet (a wing membrane, a plate) stays a shell.
The meshes and expected values are built here from scratch (tests/engine/test_mass.py's
helpers), never from the code under test.
"""

import dataclasses

import numpy as np
import pytest

from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.mass_properties import (
    SOLID_LARGEST_CAP_FRACTION,
    combine,
    shell_properties,
    solid_properties,
    solid_triangles,
)
from flap_addon.creature.paper_creature import paper_rig
from tests.engine.test_mass import (
    DENSITY,
    assert_close,
    box_inertia,
    box_mesh,
    icosphere,
    placed,
    plate_mesh,
    triangle_centroids,
    uv_sphere,
    voxel_mesh,
)
from tests.line_count import LineCount

A, B, C = 0.4, 0.7, 1.1  # m, a box with three different sides


def mass_as_built(vertices, triangles, thickness=0.01):
    """What build.py makes of one mesh: solids (holes capped) plus shells."""
    solid = solid_triangles(vertices, triangles)
    parts = []
    if solid.any():
        parts.append(solid_properties(vertices, triangles[solid], DENSITY))
    if not solid.all():
        parts.append(shell_properties(vertices, triangles[~solid], DENSITY, thickness))
    return combine(parts)


def assert_same_body(found, wanted, rel):
    assert found.mass == pytest.approx(wanted.mass, rel=rel)
    scale = np.cbrt(wanted.volume)  # the COM moves by a fraction of the body's size
    assert np.linalg.norm(found.com - wanted.com) <= rel * scale
    assert_close(found.inertia, wanted.inertia, rel=rel)


def box_reference():
    return DENSITY * A * B * C, box_inertia(DENSITY * A * B * C, A, B, C)


def sphere_reference(radius):
    mass = DENSITY * 4 / 3 * np.pi * radius**3
    return mass, 0.4 * mass * radius**2 * np.eye(3)


# --- trunks with holes weigh what they weigh closed ---------------------------------------


def box_without(divisions, removed):
    """The box (placed off the origin, turned) without the triangles removed(centroids) picks."""
    local_vertices, triangles = box_mesh(A, B, C, divisions)
    picked = removed(triangle_centroids(local_vertices, triangles))
    assert picked.any()
    return placed(local_vertices), triangles[~picked]


@pytest.mark.parametrize("hole", ["one face off", "two triangles punched", "two holes", "holes sharing a corner"])
def test_box_with_holes_weighs_the_closed_box(hole):
    """A hole in a flat face is capped flat: the same solid exactly, at 20% of its area capped too."""
    removed = {
        "one face off": lambda c: np.isclose(c[:, 2], C / 2),
        "two triangles punched": lambda c: np.isclose(c[:, 2], C / 2) & (np.abs(c[:, 0]) < A / 8) & (np.abs(c[:, 1]) < B / 8),
        "two holes": lambda c: (np.isclose(c[:, 2], C / 2) & (np.abs(c[:, 0]) < A / 8) & (np.abs(c[:, 1]) < B / 8))
        | (np.isclose(c[:, 0], -A / 2) & (np.abs(c[:, 1]) < B / 8) & (np.abs(c[:, 2]) < C / 8)),
        # Two quads of one face meeting at one vertex: one loop of 8 edges through it twice.
        "holes sharing a corner": lambda c: np.isclose(c[:, 2], C / 2) & (c[:, 0] * c[:, 1] > 0)
        & (np.abs(c[:, 0]) < A / 4) & (np.abs(c[:, 1]) < B / 4),
    }[hole]
    vertices, triangles = box_without(4, removed)
    closed_vertices, closed_triangles = placed(box_mesh(A, B, C, 4)[0]), box_mesh(A, B, C, 4)[1]
    assert solid_triangles(vertices, triangles).all()
    mass, inertia = box_reference()
    found = mass_as_built(vertices, triangles)
    assert found.mass == pytest.approx(mass, rel=1e-9)
    rotation = placed(np.eye(3), offset=np.zeros(3)).T  # the turn placed() applies
    assert_close(found.inertia, rotation @ inertia @ rotation.T, rel=1e-9)
    assert_same_body(found, mass_as_built(closed_vertices, closed_triangles), rel=1e-9)
    assert_close(found.com, placed(np.zeros((1, 3)))[0], rel=1e-9)


@pytest.mark.parametrize("holes", [1, 2])
def test_sphere_with_holes_weighs_the_closed_sphere(holes):
    """Holes in a curved surface: each cap is a flat fan, so the holed sphere loses the thin
    lens under it (0.2% of the mass here), and its COM moves by 0.1% of its size."""
    radius = 0.8
    local_vertices, triangles = icosphere(radius, 4)
    height = triangle_centroids(local_vertices, triangles)[:, 2] / radius
    picked = height > 0.95 if holes == 1 else np.abs(height) > 0.95
    assert 20 < picked.sum() < 0.05 * len(triangles)
    vertices = placed(local_vertices)
    assert solid_triangles(vertices, triangles[~picked]).all()
    found = mass_as_built(vertices, triangles[~picked])
    closed = mass_as_built(vertices, triangles)
    assert_same_body(found, closed, rel=0.01)
    mass, inertia = sphere_reference(radius)
    assert found.mass == pytest.approx(mass, rel=0.02)
    assert_close(found.inertia, inertia, rel=0.03)  # a ball's is the same along any axis


def test_shuffled_mesh_gives_the_same_answer():
    """Triangle order and vertex numbering do not change which pieces are solid."""
    rng = np.random.default_rng(5)
    sphere_vertices, sphere_triangles = uv_sphere(0.5, 40, 20)
    holed = sphere_triangles[triangle_centroids(sphere_vertices, sphere_triangles)[:, 2] < 0.45]
    plate_vertices, plate_triangles = plate_mesh(1, 1, 10, 10)
    vertices = np.concatenate([sphere_vertices, plate_vertices + [3, 0, 0]])
    triangles = np.concatenate([holed, plate_triangles + len(sphere_vertices)])
    expected = np.arange(len(triangles)) < len(holed)
    renumber = rng.permutation(len(vertices))
    order = rng.permutation(len(triangles))
    shuffled_vertices = np.empty_like(vertices)
    shuffled_vertices[renumber] = vertices
    found = solid_triangles(shuffled_vertices, renumber[triangles][order])
    np.testing.assert_array_equal(found, expected[order])


# --- one-layer sheets stay shells ----------------------------------------------------------


def cambered_sheet(chord, span, camber, columns=12, rows=8):
    """A one-sheet wing: a circular-arc section of the given camber, extruded along y."""
    vertices, triangles = plate_mesh(chord, span, columns, rows)
    x = vertices[:, 0] / (chord / 2)
    vertices[:, 2] = camber * chord * (1 - x**2)
    return vertices, triangles


def half_cylinder(radius, length, segments=16, rows=4):
    angle = np.linspace(0, np.pi, segments + 1)
    along = np.linspace(0, length, rows + 1)
    a, y = np.meshgrid(angle, along, indexing="ij")
    vertices = np.stack([radius * np.cos(a).ravel(), y.ravel(), radius * np.sin(a).ravel()], 1)
    _, triangles = plate_mesh(1, 1, segments, rows)
    return vertices, triangles


@pytest.mark.parametrize("sheet", ["plate", "cambered wing", "half cylinder", "hemisphere"])
def test_one_layer_sheets_stay_shells(sheet):
    if sheet == "plate":
        vertices, triangles = plate_mesh(1.2, 0.5, 6, 3)
        area = 1.2 * 0.5
    elif sheet == "cambered wing":
        vertices, triangles = cambered_sheet(0.4, 1.1, camber=0.1)
        area = None
    elif sheet == "half cylinder":
        vertices, triangles = half_cylinder(0.3, 1.0)
        area = None
    else:
        sphere_vertices, sphere_triangles = icosphere(0.5, 3)
        vertices, triangles = sphere_vertices, sphere_triangles[triangle_centroids(sphere_vertices, sphere_triangles)[:, 2] > 0]
        area = None
    vertices = placed(vertices)
    assert not solid_triangles(vertices, triangles).any()
    found = mass_as_built(vertices, triangles, thickness=0.003)
    shell = shell_properties(vertices, triangles, DENSITY, 0.003)
    assert found.mass == shell.mass
    if area is not None:
        assert found.mass == pytest.approx(DENSITY * 0.003 * area, rel=1e-12)


def test_a_sheet_on_a_closed_box_is_a_shell_beside_a_solid():
    """A fin hung on the box along one of its edges (used three times): the box stays a
    solid, the fin is a shell of its own, and each weighs what it weighs alone."""
    box_vertices, box_triangles = box_mesh(A, B, C, 2)
    corners = box_vertices[box_triangles]
    edge = next((t[i], t[(i + 1) % 3]) for t, c in zip(box_triangles, corners) for i in range(3)
                if np.allclose(c[i, :2], [A / 2, B / 2]) and np.allclose(c[(i + 1) % 3, :2], [A / 2, B / 2]))
    fin_tip = (box_vertices[edge[0]] + box_vertices[edge[1]]) / 2 + [0.3, 0.3, 0.0]
    vertices = np.concatenate([box_vertices, [fin_tip]])
    triangles = np.concatenate([box_triangles, [[edge[0], edge[1], len(box_vertices)]]])
    solid = solid_triangles(vertices, triangles)
    assert solid[:-1].all() and not solid[-1]
    found = mass_as_built(vertices, triangles)
    wanted = combine([solid_properties(box_vertices, box_triangles, DENSITY),
                      shell_properties(vertices, triangles[-1:], DENSITY, 0.01)])
    assert_same_body(found, wanted, rel=1e-12)


# --- odd input: finite answers, no crash ----------------------------------------------------


def test_two_cubes_sharing_an_edge_are_two_solids():
    occupied = np.zeros((2, 2, 1), dtype=bool)
    occupied[0, 0, 0] = occupied[1, 1, 0] = True
    vertices, triangles = voxel_mesh(occupied, 0.5)
    assert solid_triangles(vertices, triangles).all()
    assert mass_as_built(vertices, triangles).mass == pytest.approx(2 * DENSITY * 0.5**3, rel=1e-12)


@pytest.mark.parametrize("case", ["three sheets on one edge", "flipped triangle", "flipped triangle beside a hole",
                                  "duplicate triangle", "single triangle"])
def test_non_manifold_and_inconsistent_meshes_give_finite_answers(case):
    vertices, triangles = box_mesh(A, B, C, 3)
    mass, _ = box_reference()
    near = None  # a box-like case: its mass within 5% of the box's
    if case == "three sheets on one edge":
        vertices = np.array([[0.0, 0, 0], [0, 0, 1], [1, 0, 0], [-1, 1, 0], [-1, -1, 0]])
        triangles = np.array([[0, 1, 2], [0, 1, 3], [1, 0, 4]])
    elif case == "flipped triangle":
        triangles = triangles.copy()
        triangles[7] = triangles[7, ::-1]
        near = mass
    elif case == "flipped triangle beside a hole":
        top = np.flatnonzero(np.isclose(triangle_centroids(vertices, triangles)[:, 2], C / 2))
        triangles = triangles.copy()
        triangles[top[1]] = triangles[top[1], ::-1]
        triangles = np.delete(triangles, top[0], axis=0)
        near = mass
    elif case == "duplicate triangle":
        triangles = np.concatenate([triangles, triangles[:1]])
        near = mass
    else:
        triangles = np.array([[0, 1, 2]])
    with np.errstate(all="raise"):
        solid = solid_triangles(vertices, triangles)
        found = mass_as_built(vertices, triangles)
    assert solid.shape == (len(triangles),) and solid.dtype == bool
    assert np.isfinite(found.mass) and np.all(np.isfinite(found.com)) and np.all(np.isfinite(found.inertia))
    if near is not None:
        assert found.mass == pytest.approx(near, rel=0.05)


def test_empty_and_degenerate():
    assert solid_triangles(np.zeros((0, 3)), np.zeros((0, 3), int)).shape == (0,)
    line = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    with np.errstate(all="raise"):
        solid = solid_triangles(line, np.array([[0, 1, 2], [0, 0, 1]]))
        assert solid.shape == (2,) and solid.dtype == bool
        assert mass_as_built(line, np.array([[0, 1, 2]])).mass == 0.0  # no area: nothing to weigh


def cup(radius, depth, segments=48, rows=6):
    """A cylinder open at the top (z = depth), closed by a flat bottom at z = 0, outward."""
    angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    heights = np.linspace(0, depth, rows + 1)
    ring = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(segments)], 1)
    vertices = np.concatenate([ring + [0, 0, h] for h in heights] + [[[0.0, 0, 0]]])
    k, j = np.meshgrid(np.arange(rows), np.arange(segments), indexing="ij")
    here, step = k * segments + j, k * segments + (j + 1) % segments
    side = np.concatenate([np.stack([here, step, step + segments], -1).reshape(-1, 3),
                           np.stack([here, step + segments, here + segments], -1).reshape(-1, 3)])
    bottom = np.stack([np.full(segments, len(vertices) - 1), (np.arange(segments) + 1) % segments,
                       np.arange(segments)], 1)
    return vertices, np.concatenate([side, bottom])


def test_the_cap_fraction_separates_cups_from_bowls():
    """Measured bounds of the threshold: one face off a cube (20% capped) and a cup as deep
    as its radius (33%) are solids, and weigh what they weigh full; a hemispherical bowl
    (50%, test_one_layer_sheets_stay_shells) is a sheet."""
    assert 1 / 3 < SOLID_LARGEST_CAP_FRACTION < 1 / 2
    vertices, triangles = box_mesh(1, 1, 1, 2)
    top = np.isclose(triangle_centroids(vertices, triangles)[:, 2], 0.5)
    assert solid_triangles(vertices, triangles[~top]).all()
    assert not solid_triangles(vertices, triangles[~top], largest_cap_fraction=0.19).any()
    vertices, triangles = cup(0.5, 0.5)
    assert solid_properties(vertices, triangles, DENSITY).volume > 0  # outward, as built
    assert solid_triangles(vertices, triangles).all()
    assert not solid_triangles(vertices, triangles, largest_cap_fraction=0.32).any()
    prism = DENSITY * 0.5 * 48 * 0.5**2 * np.sin(2 * np.pi / 48) * 0.5  # the 48-gon's area x depth
    assert mass_as_built(vertices, triangles).mass == pytest.approx(prism, rel=1e-9)


# --- in the build: a punched trunk ------------------------------------------------------------


def test_a_punched_trunk_weighs_the_same_in_the_build():
    """The paper creature with two triangles of its torso's top face removed: every body
    weighs and balances as before, and the torso is still a solid."""
    rig = paper_rig()
    mesh = rig.meshes[0]
    torso = np.zeros(len(mesh.vertices), bool)
    torso[mesh.weight_vertex[(mesh.weight_bone == rig.bone_index()["body"]) & (mesh.weight_value > 0)]] = True
    heights = mesh.vertices[mesh.triangles, 2]
    on_top = torso[mesh.triangles].all(axis=1) & (heights == mesh.vertices[torso, 2].max()).all(axis=1)
    assert on_top.sum() >= 2
    punched = np.delete(mesh.triangles, np.flatnonzero(on_top)[:2], axis=0)
    spec = build_creature(rig)
    found_spec = build_creature(dataclasses.replace(rig, meshes=(dataclasses.replace(mesh, triangles=punched),)))
    for found, wanted in zip(found_spec.bodies, spec.bodies):
        assert found.mass_model == "solid"
        assert found.mass == pytest.approx(wanted.mass, rel=1e-9), found.name
        assert_close(found.com, wanted.com, rel=1e-9)
        assert_close(found.inertia, wanted.inertia, rel=1e-9)
    assert found_spec.body("body").surface.count == spec.body("body").surface.count - 2


# --- cost ------------------------------------------------------------------------------------


def test_200k_triangles_with_holes_run_the_python_of_2k():
    """No Python loop per triangle, edge or hole (lines counted, not timed): a sphere riddled
    with holes (2% of its triangles gone at random, some touching) at 2k and 200k triangles."""
    rng = np.random.default_rng(3)
    lines = {}
    for size, (vertices, triangles) in (("2k", uv_sphere(0.5, segments=50, rings=21)),
                                        ("200k", uv_sphere(0.5, segments=500, rings=201))):
        holed = np.delete(triangles, rng.choice(len(triangles), len(triangles) // 50, replace=False), axis=0)
        with LineCount() as count:
            solid = solid_triangles(vertices, holed)
        # A triangle whose three neighbours all went is a sheet of its own (2 at 200k).
        assert np.count_nonzero(~solid) <= 1e-4 * len(holed)
        assert solid_properties(vertices, holed, DENSITY).mass == pytest.approx(
            solid_properties(vertices, triangles, DENSITY).mass, rel=0.02)
        lines[size] = count.lines
    assert lines["200k"] < 2 * lines["2k"], lines
