"""Mass properties from triangles, checked against analytic values and independent references.

The meshes are built here from scratch (boxes with a grid on each face, voxel
solids, spheres, plates), so the expected values never come from the code
under test.
"""

import numpy as np
import pytest

from flap_addon.creature.mass_properties import (
    MassProperties,
    closed_triangles,
    combine,
    shell_properties,
    solid_properties,
)
from tests.line_count import LineCount

DENSITY = 100.0  # kg/m³, the paper's balsa


# --- helpers: frames and comparisons -------------------------------------------------------


def rotation(axis, angle):
    """Rotation matrix about axis by angle (Rodrigues)."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    cross = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


ARBITRARY_ROTATION = rotation([0.3, -0.8, 0.5], 1.1)
ARBITRARY_OFFSET = np.array([1.2, -0.7, 2.5])


def placed(local_vertices, rotation_matrix=ARBITRARY_ROTATION, offset=ARBITRARY_OFFSET):
    return local_vertices @ rotation_matrix.T + offset


def assert_close(actual, expected, rel=1e-9):
    """Relative to the largest expected entry, so zero entries of a tensor get a sane tolerance."""
    expected = np.asarray(expected, dtype=float)
    actual = np.asarray(actual, dtype=float)
    assert np.all(np.isfinite(actual))
    scale = np.max(np.abs(expected)) if expected.size else 0.0
    np.testing.assert_allclose(actual, expected, rtol=rel, atol=rel * scale)


def box_inertia(mass, a, b, c):
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def welded(vertex_lists, triangle_lists, decimals=9):
    """One mesh from several, merging vertices at the same position (as a closed mesh shares them)."""
    vertices = np.concatenate(vertex_lists)
    offsets = np.cumsum([0] + [len(v) for v in vertex_lists[:-1]])
    triangles = np.concatenate([t + o for t, o in zip(triangle_lists, offsets)])
    unique_vertices, index = np.unique(np.round(vertices, decimals), axis=0, return_inverse=True)
    return unique_vertices, index.reshape(-1)[triangles]


# --- helpers: meshes ------------------------------------------------------------------------


def grid_quad_triangles(columns, rows):
    """Triangles of a (columns x rows) quad grid over a (columns+1) x (rows+1) vertex grid, CCW in (u, v)."""
    i, j = np.meshgrid(np.arange(columns), np.arange(rows), indexing="ij")
    corner = (i * (rows + 1) + j).ravel()
    right, up, diagonal = corner + (rows + 1), corner + 1, corner + (rows + 1) + 1
    return np.concatenate(
        [np.stack([corner, right, diagonal], 1), np.stack([corner, diagonal, up], 1)]
    )


def box_mesh(a, b, c, divisions=1):
    """Closed box [-a/2,a/2]x[-b/2,b/2]x[-c/2,c/2], each face a divisions x divisions grid, outward CCW."""
    half = np.array([a, b, c]) / 2.0
    vertex_lists, triangle_lists = [], []
    for axis in range(3):
        for side in (1.0, -1.0):
            u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3
            if side < 0:  # keep u x v pointing outwards
                u_axis, v_axis = v_axis, u_axis
            u, v = np.meshgrid(
                np.linspace(-1, 1, divisions + 1), np.linspace(-1, 1, divisions + 1), indexing="ij"
            )
            face_vertices = np.zeros((u.size, 3))
            face_vertices[:, axis] = side * half[axis]
            face_vertices[:, u_axis] = u.ravel() * half[u_axis]
            face_vertices[:, v_axis] = v.ravel() * half[v_axis]
            vertex_lists.append(face_vertices)
            triangle_lists.append(grid_quad_triangles(divisions, divisions))
    return welded(vertex_lists, triangle_lists)


def plate_mesh(width, height, columns, rows):
    """Rectangle [-w/2,w/2]x[-h/2,h/2] in the xy plane, normal +z."""
    x, y = np.meshgrid(
        np.linspace(-width / 2, width / 2, columns + 1),
        np.linspace(-height / 2, height / 2, rows + 1),
        indexing="ij",
    )
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    return vertices, grid_quad_triangles(columns, rows)


def voxel_mesh(occupied, size):
    """Surface of a union of cubes (occupied[i,j,k] -> cube [i,i+1]x[j,j+1]x[k,k+1] * size), outward CCW."""
    padded = np.pad(occupied, 1)
    quads = []
    for axis in range(3):
        for side in (1, -1):
            neighbour = np.roll(padded, -side, axis=axis)
            cells = np.argwhere(padded & ~neighbour) - 1  # faces towards empty space
            u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3
            if side < 0:
                u_axis, v_axis = v_axis, u_axis
            base = cells.copy()
            base[:, axis] += side > 0
            u_step, v_step = np.eye(3, dtype=int)[u_axis], np.eye(3, dtype=int)[v_axis]
            quads.append(np.stack([base, base + u_step, base + u_step + v_step, base + v_step], 1))
    quads = np.concatenate(quads)  # (Q, 4 corners, 3 lattice coordinates)
    lattice_points, index = np.unique(quads.reshape(-1, 3), axis=0, return_inverse=True)
    index = index.reshape(-1, 4)
    triangles = np.concatenate([index[:, [0, 1, 2]], index[:, [0, 2, 3]]])
    return lattice_points * float(size), triangles


def voxel_reference(occupied, size, density):
    """Mass, COM, inertia of a union of cubes, by the cube formula and the parallel-axis theorem."""
    centres = (np.argwhere(occupied) + 0.5) * size
    cube_mass = density * size**3
    mass = cube_mass * len(centres)
    com = centres.mean(axis=0)
    offsets = centres - com
    inertia = len(centres) * box_inertia(cube_mass, size, size, size)
    inertia += cube_mass * (np.sum(offsets**2) * np.eye(3) - offsets.T @ offsets)
    return mass, com, inertia


def outward(vertices, triangles, centre=np.zeros(3)):
    """Flip triangles whose normal points towards the centre (for star-shaped test meshes)."""
    p = vertices[triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    inward = np.einsum("ij,ij->i", normal, p.mean(axis=1) - centre) < 0
    triangles = triangles.copy()
    triangles[inward] = triangles[inward][:, ::-1]
    return triangles


def icosphere(radius, subdivisions):
    golden = (1 + 5**0.5) / 2
    vertices = np.array(
        [[-1, golden, 0], [1, golden, 0], [-1, -golden, 0], [1, -golden, 0],
         [0, -1, golden], [0, 1, golden], [0, -1, -golden], [0, 1, -golden],
         [golden, 0, -1], [golden, 0, 1], [-golden, 0, -1], [-golden, 0, 1]], dtype=float
    )
    triangles = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    )
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    for _ in range(subdivisions):
        edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
        edges.sort(axis=1)
        unique_edges, edge_index = np.unique(edges, axis=0, return_inverse=True)
        midpoints = vertices[unique_edges].mean(axis=1)
        midpoints /= np.linalg.norm(midpoints, axis=1, keepdims=True)
        mid = (edge_index.reshape(-1) + len(vertices)).reshape(3, -1).T  # ab, bc, ca
        a, b, c = triangles.T
        ab, bc, ca = mid.T
        triangles = np.concatenate(
            [np.stack(t, 1) for t in ([a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca])]
        )
        vertices = np.concatenate([vertices, midpoints])
    return vertices * radius, outward(vertices, triangles)


def uv_sphere(radius, segments, rings):
    """2 * segments * (rings - 1) triangles."""
    polar = np.linspace(0, np.pi, rings + 1)[1:-1]
    azimuth = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    p, a = np.meshgrid(polar, azimuth, indexing="ij")
    ring_vertices = np.stack([np.sin(p) * np.cos(a), np.sin(p) * np.sin(a), np.cos(p)], -1).reshape(-1, 3)
    vertices = np.concatenate([[[0, 0, 1]], ring_vertices, [[0, 0, -1]]]) * radius
    south = len(vertices) - 1
    seg = np.arange(segments)
    nxt = (seg + 1) % segments
    top = np.stack([np.zeros(segments, int), 1 + seg, 1 + nxt], 1)
    bottom = np.stack([np.full(segments, south), 1 + (rings - 2) * segments + nxt, 1 + (rings - 2) * segments + seg], 1)
    ring = np.arange(rings - 2)[:, None]
    upper = 1 + ring * segments + seg
    upper_next = 1 + ring * segments + nxt
    lower, lower_next = upper + segments, upper_next + segments
    quads_a = np.stack([upper, lower, lower_next], -1).reshape(-1, 3)
    quads_b = np.stack([upper, lower_next, upper_next], -1).reshape(-1, 3)
    triangles = np.concatenate([top, quads_a, quads_b, bottom])
    return vertices, outward(vertices, triangles)


def triangle_centroids(vertices, triangles):
    return vertices[triangles].mean(axis=1)


# --- MassProperties -------------------------------------------------------------------------


def test_zero_is_empty_material():
    zero = MassProperties.zero()
    assert zero.mass == 0.0 and zero.volume == 0.0
    assert zero.com.shape == (3,) and zero.inertia.shape == (3, 3)
    assert not zero.com.any() and not zero.inertia.any()


def test_mass_properties_arrays_are_read_only():
    props = solid_properties(*box_mesh(1, 2, 3), DENSITY)
    with pytest.raises(ValueError):
        props.com[0] = 5.0
    with pytest.raises(ValueError):
        props.inertia[0, 0] = 5.0


# --- the formulas themselves, against Monte-Carlo and a subdivided reference ----------------------


def test_tetrahedron_matches_monte_carlo():
    rng = np.random.default_rng(7)
    corners = rng.normal(size=(4, 3)) + [3.0, -1.0, 2.0]
    triangles = outward(corners, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]), corners.mean(0))
    props = solid_properties(corners, triangles, DENSITY)

    volume = abs(np.linalg.det(corners[1:] - corners[0])) / 6.0
    barycentric = rng.dirichlet(np.ones(4), size=2_000_000)  # uniform in the tetrahedron
    samples = barycentric @ corners
    sample_com = samples.mean(axis=0)
    offsets = samples - sample_com
    sample_second_moment = offsets.T @ offsets / len(samples) * DENSITY * volume
    sample_inertia = np.trace(sample_second_moment) * np.eye(3) - sample_second_moment

    assert props.volume == pytest.approx(volume, rel=1e-12)
    assert props.mass == pytest.approx(DENSITY * volume, rel=1e-12)
    assert_close(props.com, corners.mean(axis=0), rel=1e-12)  # exact: the vertex mean
    assert_close(props.inertia, sample_inertia, rel=5e-3)  # Monte-Carlo noise ~ 1e-3


def test_triangle_second_moment_matches_subdivided_reference():
    rng = np.random.default_rng(3)
    corners = rng.normal(size=(3, 3)) + [0.5, 2.0, -1.0]
    props = shell_properties(corners, np.array([[0, 1, 2]]), DENSITY, thickness=0.002)

    # Centroid rule on n² congruent sub-triangles: error O(1/n²).
    n = 400
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    keep = i + j < n
    i, j = i[keep], j[keep]
    upright = np.stack([i + 1 / 3, j + 1 / 3], 1)
    upside_down = np.stack([i + 2 / 3, j + 2 / 3], 1)[i + j < n - 1]
    uv = np.concatenate([upright, upside_down]) / n
    points = corners[0] + uv[:, :1] * (corners[1] - corners[0]) + uv[:, 1:] * (corners[2] - corners[0])
    area = 0.5 * np.linalg.norm(np.cross(corners[1] - corners[0], corners[2] - corners[0]))
    mass = DENSITY * 0.002 * area
    offsets = points - points.mean(axis=0)
    second_moment = offsets.T @ offsets * (mass / len(points))
    reference_inertia = np.trace(second_moment) * np.eye(3) - second_moment

    assert len(points) == n * n
    assert props.mass == pytest.approx(mass, rel=1e-12)
    assert props.volume == pytest.approx(area * 0.002, rel=1e-12)
    assert_close(props.com, corners.mean(axis=0), rel=1e-12)
    assert_close(props.inertia, reference_inertia, rel=1e-5)


# --- solids -------------------------------------------------------------------------------


A, B, C = 0.3, 0.17, 0.11


def expected_box(a=A, b=B, c=C, centre_local=np.zeros(3)):
    mass = DENSITY * a * b * c
    return mass, placed(centre_local), ARBITRARY_ROTATION @ box_inertia(mass, a, b, c) @ ARBITRARY_ROTATION.T


@pytest.mark.parametrize("divisions", [1, 4])
def test_closed_box_offset_and_rotated(divisions):
    local_vertices, triangles = box_mesh(A, B, C, divisions)
    assert len(triangles) == 12 * divisions**2
    props = solid_properties(placed(local_vertices), triangles, DENSITY)
    mass, com, inertia = expected_box()
    assert props.volume == pytest.approx(A * B * C, rel=1e-9)
    assert props.mass == pytest.approx(mass, rel=1e-9)
    assert_close(props.com, com)
    assert_close(props.inertia, inertia)


def test_inward_winding_gives_the_same_positive_result():
    local_vertices, triangles = box_mesh(A, B, C, 2)
    vertices = placed(local_vertices)
    outward_props = solid_properties(vertices, triangles, DENSITY)
    inward_props = solid_properties(vertices, triangles[:, ::-1], DENSITY)
    assert inward_props.volume > 0 and inward_props.mass > 0
    assert inward_props.mass == pytest.approx(outward_props.mass, rel=1e-12)
    assert_close(inward_props.com, outward_props.com, rel=1e-12)
    assert_close(inward_props.inertia, outward_props.inertia, rel=1e-12)
    assert np.all(np.linalg.eigvalsh(inward_props.inertia) > 0)


def test_non_convex_voxel_solid_with_a_hole_matches_cube_sum():
    occupied = np.zeros((4, 3, 2), dtype=bool)
    occupied[:, :, 0] = True  # a 4x3 slab ...
    occupied[1:3, 1, 0] = False  # ... with a hole through it (genus 1) ...
    occupied[0, :, 1] = True  # ... and a wall on one side (non-convex, asymmetric)
    occupied[3, 2, 1] = True
    size = 0.07
    local_vertices, triangles = voxel_mesh(occupied, size)
    assert closed_triangles(triangles).all()
    props = solid_properties(placed(local_vertices), triangles, DENSITY)
    mass, com, inertia = voxel_reference(occupied, size, DENSITY)
    assert props.mass == pytest.approx(mass, rel=1e-9)
    assert_close(props.com, placed(com))
    assert_close(props.inertia, ARBITRARY_ROTATION @ inertia @ ARBITRARY_ROTATION.T)


def test_icosphere_converges_to_the_ball():
    radius = 0.25
    centre = np.array([0.4, -2.0, 1.0])
    relative_errors = []
    for subdivisions in range(2, 6):
        vertices, triangles = icosphere(radius, subdivisions)
        props = solid_properties(vertices + centre, triangles, DENSITY)
        ball_volume = 4 / 3 * np.pi * radius**3
        relative_errors.append(abs(props.volume - ball_volume) / ball_volume)
        assert props.volume < ball_volume  # inscribed polyhedron
        assert_close(props.com, centre, rel=1e-12)  # point-symmetric mesh
        moment = 2 / 5 * props.mass * radius**2
        assert_close(props.inertia, moment * np.eye(3), rel=3 * relative_errors[-1])
    # Error ~ h², h halves per subdivision.
    ratios = np.array(relative_errors[:-1]) / np.array(relative_errors[1:])
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios
    assert relative_errors[-1] < 1e-3  # 20480 triangles


def test_uv_sphere_volume_and_inertia():
    radius = 0.6
    vertices, triangles = uv_sphere(radius, segments=128, rings=64)
    props = solid_properties(vertices, triangles, DENSITY)
    ball_volume = 4 / 3 * np.pi * radius**3
    assert props.volume == pytest.approx(ball_volume, rel=2e-3)
    assert props.mass == pytest.approx(DENSITY * ball_volume, rel=2e-3)
    assert_close(props.inertia, 2 / 5 * DENSITY * ball_volume * radius**2 * np.eye(3), rel=5e-3)
    assert np.linalg.norm(props.com) < 1e-12


# --- cut pieces ---------------------------------------------------------------------------


def assert_is_the_whole_box(props):
    mass, com, inertia = expected_box()
    assert props.mass == pytest.approx(mass, rel=1e-9)
    assert props.volume == pytest.approx(A * B * C, rel=1e-9)
    assert_close(props.com, com)
    assert_close(props.inertia, inertia)


@pytest.mark.parametrize("divisions", [2, 6])
def test_box_cut_in_two_halves_are_capped(divisions):
    local_vertices, triangles = box_mesh(A, B, C, divisions)
    left = triangle_centroids(local_vertices, triangles)[:, 0] < 0
    vertices = placed(local_vertices)
    assert not closed_triangles(triangles[left]).any()  # really open pieces

    halves = []
    for piece, side in ((triangles[left], -1), (triangles[~left], 1)):
        props = solid_properties(vertices, piece, DENSITY)
        mass, com, inertia = expected_box(a=A / 2, centre_local=np.array([side * A / 4, 0, 0]))
        assert props.volume == pytest.approx(A * B * C / 2, rel=1e-9)
        assert props.mass == pytest.approx(mass, rel=1e-9)
        assert_close(props.com, com)
        assert_close(props.inertia, inertia)
        halves.append(props)

    whole = combine(halves)
    assert_is_the_whole_box(whole)


def test_inward_winding_of_a_cut_piece():
    local_vertices, triangles = box_mesh(A, B, C, 4)
    piece = triangles[triangle_centroids(local_vertices, triangles)[:, 0] < 0]
    vertices = placed(local_vertices)
    outward_props = solid_properties(vertices, piece, DENSITY)
    inward_props = solid_properties(vertices, piece[:, ::-1], DENSITY)
    assert inward_props.mass == pytest.approx(outward_props.mass, rel=1e-12)
    assert_close(inward_props.com, outward_props.com, rel=1e-12)
    assert_close(inward_props.inertia, outward_props.inertia, rel=1e-12)


def test_sphere_cut_into_three_recombines_exactly():
    """Ragged, non-planar cuts; the middle band has two separate boundary loops.

    Adjacent pieces share each boundary loop (reversed), hence the same cap
    centroid: the caps cancel and the pieces must sum to the whole exactly.
    Capping the band's two loops from one common centroid would not.
    """
    vertices, triangles = icosphere(0.3, 3)
    vertices = placed(vertices)
    axis = ARBITRARY_ROTATION @ np.array([0.2, 0.9, -0.4])
    height = (triangle_centroids(vertices, triangles) - ARBITRARY_OFFSET) @ axis / np.linalg.norm(axis)
    pieces = [triangles[height < -0.13], triangles[(height >= -0.13) & (height < 0.07)], triangles[height >= 0.07]]
    assert sum(len(p) for p in pieces) == len(triangles) and all(len(p) for p in pieces)

    whole = solid_properties(vertices, triangles, DENSITY)
    parts = [solid_properties(vertices, piece, DENSITY) for piece in pieces]
    recombined = combine(parts)
    assert recombined.mass == pytest.approx(whole.mass, rel=1e-9)
    assert recombined.volume == pytest.approx(whole.volume, rel=1e-9)
    assert_close(recombined.com, whole.com)
    assert_close(recombined.inertia, whole.inertia)
    # The band holds the most volume: a sanity check that the pieces are plausible.
    band_fraction = parts[1].volume / whole.volume
    assert 0.4 < band_fraction < 0.7


# --- shells -------------------------------------------------------------------------------


def test_rectangular_plate_shell():
    """A plate of thickness t: the in-plane axes carry the slab's m·t²/12 too."""
    width, height, thickness = 0.8, 0.35, 0.003
    vertices, triangles = plate_mesh(width, height, columns=7, rows=3)
    props = shell_properties(vertices, triangles, DENSITY, thickness)
    mass = DENSITY * thickness * width * height
    assert props.mass == pytest.approx(mass, rel=1e-12)
    assert props.volume == pytest.approx(width * height * thickness, rel=1e-12)
    assert np.linalg.norm(props.com) < 1e-14
    expected = mass / 12 * np.diag([height**2 + thickness**2, width**2 + thickness**2, width**2 + height**2])
    assert_close(props.inertia, expected)
    moments = np.linalg.eigvalsh(props.inertia)
    assert moments[0] + moments[1] > moments[2] * (1 + 1e-6)  # MuJoCo's triangle inequality, strictly


def test_rectangular_plate_shell_offset_and_rotated():
    width, height, thickness = 0.8, 0.35, 0.003
    local_vertices, triangles = plate_mesh(width, height, columns=5, rows=9)
    props = shell_properties(placed(local_vertices), triangles, DENSITY, thickness)
    mass = DENSITY * thickness * width * height
    local_inertia = mass / 12 * np.diag([height**2 + thickness**2, width**2 + thickness**2, width**2 + height**2])
    assert props.mass == pytest.approx(mass, rel=1e-12)
    assert_close(props.com, ARBITRARY_OFFSET)
    assert_close(props.inertia, ARBITRARY_ROTATION @ local_inertia @ ARBITRARY_ROTATION.T)


def test_shell_does_not_depend_on_winding():
    vertices, triangles = plate_mesh(0.5, 0.2, 3, 2)
    vertices = placed(vertices)
    up = shell_properties(vertices, triangles, DENSITY, 0.001)
    down = shell_properties(vertices, triangles[:, ::-1], DENSITY, 0.001)
    assert down.mass == pytest.approx(up.mass, rel=1e-12)
    assert_close(down.inertia, up.inertia, rel=1e-12)


# --- combine ------------------------------------------------------------------------------


def test_two_boxes_combine_into_one():
    a_left, a_right = 0.12, A - 0.12
    vertices_left, triangles_left = box_mesh(a_left, B, C)
    vertices_right, triangles_right = box_mesh(a_right, B, C)
    left_centre = np.array([-A / 2 + a_left / 2, 0, 0])
    right_centre = np.array([A / 2 - a_right / 2, 0, 0])
    left = solid_properties(placed(vertices_left + left_centre), triangles_left, DENSITY)
    right = solid_properties(placed(vertices_right + right_centre), triangles_right, DENSITY)

    whole = combine([left, right])
    assert_is_the_whole_box(whole)


def test_combine_of_disjoint_parts_equals_one_solid_of_all_triangles():
    vertices_box, triangles_box = box_mesh(A, B, C, 2)
    vertices_ball, triangles_ball = icosphere(0.1, 2)
    vertices_ball = vertices_ball + [0.5, 0.2, -0.1]
    vertices = placed(np.concatenate([vertices_box, vertices_ball]))
    triangles = np.concatenate([triangles_box, triangles_ball + len(vertices_box)])
    together = solid_properties(vertices, triangles, DENSITY)
    combined = combine(
        [
            solid_properties(vertices, triangles_box, DENSITY),
            solid_properties(vertices, triangles_ball + len(vertices_box), DENSITY),
        ]
    )
    assert combined.mass == pytest.approx(together.mass, rel=1e-12)
    assert_close(combined.com, together.com, rel=1e-12)
    assert_close(combined.inertia, together.inertia, rel=1e-10)


def test_combine_with_a_shell_part_by_hand():
    box = solid_properties(placed(box_mesh(A, B, C)[0]), box_mesh(A, B, C)[1], DENSITY)
    plate_vertices, plate_triangles = plate_mesh(0.6, 0.4, 2, 2)
    plate = shell_properties(plate_vertices + [2.0, 0.0, 0.5], plate_triangles, DENSITY, 0.01)
    combined = combine([box, plate])
    total = box.mass + plate.mass
    com = (box.mass * box.com + plate.mass * plate.com) / total
    expected = box.inertia + plate.inertia
    for part in (box, plate):
        d = part.com - com
        expected = expected + part.mass * (d @ d * np.eye(3) - np.outer(d, d))
    assert combined.mass == pytest.approx(total, rel=1e-12)
    assert combined.volume == pytest.approx(box.volume + plate.volume, rel=1e-12)
    assert_close(combined.com, com, rel=1e-12)
    assert_close(combined.inertia, expected, rel=1e-12)


def test_combine_empty_single_and_with_zero():
    assert combine([]).mass == 0.0
    assert not combine([]).com.any() and not combine([]).inertia.any()
    box = solid_properties(placed(box_mesh(A, B, C)[0]), box_mesh(A, B, C)[1], DENSITY)
    for result in (combine([box]), combine(iter([MassProperties.zero(), box, MassProperties.zero()]))):
        assert result.mass == pytest.approx(box.mass, rel=1e-15)
        assert_close(result.com, box.com, rel=1e-15)
        assert_close(result.inertia, box.inertia, rel=1e-15)


# --- closed_triangles ---------------------------------------------------------------------


def test_closed_box_is_closed():
    assert closed_triangles(box_mesh(1, 2, 3)[1]).all()
    assert closed_triangles(box_mesh(1, 2, 3, 5)[1]).all()


def test_open_plane_is_open():
    assert not closed_triangles(plate_mesh(1, 1, 4, 4)[1]).any()
    assert not closed_triangles(np.array([[0, 1, 2]])).any()


def test_box_and_separate_sheet():
    box_vertices, box_triangles = box_mesh(1, 2, 3, 2)
    _, sheet_triangles = plate_mesh(1, 1, 3, 3)
    triangles = np.concatenate([sheet_triangles + len(box_vertices), box_triangles])
    closed = closed_triangles(triangles)
    assert not closed[: len(sheet_triangles)].any()
    assert closed[len(sheet_triangles):].all()


def test_sheet_touching_box_at_a_vertex_only_stays_separate():
    """Components connect through shared edges, not through a shared vertex."""
    box_vertices, box_triangles = box_mesh(1, 2, 3)
    corner = box_triangles[0, 0]
    sheet = np.array([[corner, len(box_vertices), len(box_vertices) + 1]])
    closed = closed_triangles(np.concatenate([box_triangles, sheet]))
    assert closed[:-1].all() and not closed[-1]


def test_box_sharing_an_edge_with_a_sheet_is_open():
    _, box_triangles = box_mesh(1, 2, 3)
    a, b = box_triangles[0, 0], box_triangles[0, 1]
    closed = closed_triangles(np.concatenate([box_triangles, [[a, b, 100]]]))
    assert not closed.any()


def test_edge_used_by_four_triangles_is_not_closed():
    """Two cubes touching along one edge: each edge count is even, but one is 4, not 2."""
    occupied = np.zeros((2, 2, 1), dtype=bool)
    occupied[0, 0, 0] = occupied[1, 1, 0] = True
    _, triangles = voxel_mesh(occupied, 1.0)
    assert len(triangles) == 24
    assert not closed_triangles(triangles).any()


def test_box_with_a_face_removed_is_open():
    vertices, triangles = box_mesh(1, 2, 3, 3)
    top = np.isclose(triangle_centroids(vertices, triangles)[:, 2], 1.5)
    assert top.sum() == 18
    assert not closed_triangles(triangles[~top]).any()


def test_shuffled_large_meshes():
    """Random triangle order and vertex numbering: the components must still be found."""
    rng = np.random.default_rng(11)
    _, sphere_triangles = icosphere(1.0, 4)
    _, sheet_triangles = plate_mesh(1, 1, 40, 40)
    renumber = rng.permutation(sphere_triangles.max() + 1)
    sphere_triangles = renumber[sphere_triangles]
    open_sphere = sphere_triangles[1:] + sphere_triangles.max() + 1
    offset = 2 * (sphere_triangles.max() + 1)
    triangles = np.concatenate([sphere_triangles, open_sphere, sheet_triangles + offset])
    expected = np.concatenate(
        [np.ones(len(sphere_triangles), bool), np.zeros(len(open_sphere) + len(sheet_triangles), bool)]
    )
    order = rng.permutation(len(triangles))
    np.testing.assert_array_equal(closed_triangles(triangles[order]), expected[order])


def test_closed_triangles_empty():
    result = closed_triangles(np.zeros((0, 3), dtype=int))
    assert result.shape == (0,) and result.dtype == bool


# --- degenerate input ---------------------------------------------------------------------


def test_empty_input_gives_zero():
    vertices = np.zeros((0, 3))
    empty = np.zeros((0, 3), dtype=int)
    for props in (solid_properties(vertices, empty, DENSITY), shell_properties(vertices, empty, DENSITY, 0.01)):
        assert props.mass == 0.0 and props.volume == 0.0
        assert not props.com.any() and not props.inertia.any()


def test_degenerate_triangles_do_not_change_a_solid():
    local_vertices, triangles = box_mesh(A, B, C, 2)
    vertices = placed(local_vertices)
    line = placed(np.array([[0.0, 0, 0], [0.05, 0, 0], [0.1, 0, 0]]))
    vertices_with_line = np.concatenate([vertices, line])
    n = len(vertices)
    degenerate = np.array([[0, 0, 1], [2, 2, 2], [n, n + 1, n + 2]])
    reference = solid_properties(vertices, triangles, DENSITY)
    with np.errstate(all="raise"):
        props = solid_properties(vertices_with_line, np.concatenate([triangles, degenerate]), DENSITY)
    assert props.mass == pytest.approx(reference.mass, rel=1e-12)
    assert_close(props.inertia, reference.inertia, rel=1e-9)
    # The stray line moves the reference point, not the result.
    assert_close(props.com, reference.com, rel=1e-12)


def test_degenerate_shell_and_flat_solid_are_massless_not_nan():
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    with np.errstate(all="raise"):
        shell = shell_properties(vertices, np.array([[0, 1, 2], [0, 0, 1]]), DENSITY, 0.01)
        plate_vertices, plate_triangles = plate_mesh(1, 1, 3, 3)
        # An open sheet, capped, encloses nothing; tilted so that round-off is not exactly zero.
        flat = solid_properties(placed(plate_vertices), plate_triangles, DENSITY)
    for props in (shell, flat):
        assert props.mass == 0.0 and props.volume == 0.0
        assert np.all(np.isfinite(props.com)) and not props.inertia.any()


def test_degenerate_triangles_in_a_shell_weigh_nothing():
    vertices, triangles = plate_mesh(0.4, 0.3, 2, 2)
    reference = shell_properties(vertices, triangles, DENSITY, 0.002)
    with np.errstate(all="raise"):
        props = shell_properties(vertices, np.concatenate([triangles, [[0, 0, 1], [4, 4, 4]]]), DENSITY, 0.002)
    assert props.mass == pytest.approx(reference.mass, rel=1e-12)
    assert_close(props.com, reference.com, rel=1e-12)
    assert_close(props.inertia, reference.inertia, rel=1e-12)


# --- cost ---------------------------------------------------------------------------------


def test_200k_triangles_run_the_python_of_2k():
    """A guard against Python loops per triangle, vertex or edge: 100 times the triangles run
    about the same Python lines (counted, not timed: `make bench` times 200k triangles)."""
    lines = {}
    for size, (vertices, triangles) in (("2k", uv_sphere(0.5, segments=50, rings=21)),
                                        ("200k", uv_sphere(0.5, segments=500, rings=201))):
        piece = triangles[triangle_centroids(vertices, triangles)[:, 2] > 0.1]
        calls = {"closed_triangles": (closed_triangles, triangles),
                 "solid_properties": (solid_properties, vertices, triangles, DENSITY),
                 "solid_properties of a piece": (solid_properties, vertices, piece, DENSITY),
                 "shell_properties": (shell_properties, vertices, triangles, DENSITY, 0.002)}
        for name, (function, *arguments) in calls.items():
            with LineCount() as count:
                function(*arguments)
            lines.setdefault(name, {})[size] = count.lines
        assert len(triangles) == {"2k": 2_000, "200k": 200_000}[size]
        assert closed_triangles(triangles).all() and not closed_triangles(piece).any()
    for name, counts in lines.items():
        # A loop per triangle would run 100 times the lines; the union-find's rounds grow a little.
        assert counts["200k"] < 2 * counts["2k"], (name, counts)
