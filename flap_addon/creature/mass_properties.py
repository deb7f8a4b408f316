"""Mass properties of rigid bodies made from triangles of an artist's mesh.

The creature's bodies are cut out of one skinned mesh, so a body is often an
open piece of a closed surface (a torso whose neck triangles belong to the
head). Solids are therefore capped before they are integrated; wing membranes
are single sheets and are treated as thin shells instead. Which is which does not
depend on holes (solid_triangles): a game mesh's trunk open at the neck is a solid
with its hole capped, as long as the caps are small against it.

Everything is vectorised over triangles: creature meshes can have 200k of them.
Never imports bpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .portable_linalg import dot, norm, sum_of_outer_products, weighted_sum

# A solid whose volume is within this many machine epsilons of what the
# round-off of its vertex positions and of the sum could produce is flat
# (e.g. a capped open sheet): dividing by that volume would give a
# meaningless centre of mass.
_FLAT_SOLID_ROUND_OFF_FACTOR = 16.0
# A piece of mesh whose boundary loops' caps are under this fraction of its area is a solid
# with holes, else a one-layer sheet (see solid_triangles). Measured: the pieces of the seven
# Quaternius game rigs (trunks open at the neck, wings and horns open at the root) have caps
# of 0.3% to 23%; one face off a cube is 20%, a cup as deep as its radius 33%; sheets have
# 50% (a hemispherical bowl), 64% (a half cylinder) to 100% (a flat plate) and more.
SOLID_LARGEST_CAP_FRACTION = 0.4


@dataclass(frozen=True)
class MassProperties:
    """Mass, centre of mass and inertia of one rigid body, in the mesh's frame."""

    mass: float  # kg
    com: NDArray[np.float64]  # (3,) centre of mass, in the input frame
    inertia: NDArray[np.float64]  # (3,3) inertia tensor about com, axes of the input frame (kg·m²)
    volume: float  # m³ of material represented (a shell: area * thickness)

    def __post_init__(self) -> None:
        # Frozen means frozen: callers share these, so the arrays are read-only copies.
        com = np.array(self.com, dtype=float).reshape(3)
        inertia = np.array(self.inertia, dtype=float).reshape(3, 3)
        com.flags.writeable = False
        inertia.flags.writeable = False
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "volume", float(self.volume))
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)

    @staticmethod
    def zero() -> "MassProperties":
        """No material: the neutral element of combine()."""
        return MassProperties(mass=0.0, com=np.zeros(3), inertia=np.zeros((3, 3)), volume=0.0)


def closed_triangles(triangles: ArrayLike) -> NDArray[np.bool_]:
    """(M,) bool: True where the triangle's connected component (triangles connected through shared edges, vertex indices) is closed: every undirected edge of the component is used by exactly two triangles of it.

    Tells a solid part of a mesh from an open sheet (a wing membrane), so each
    can get the right mass model. An edge shared by two triangles puts both in
    one component, so per-edge use counts decide each component alone.
    """
    triangles = _as_triangles(triangles)
    triangle_count = len(triangles)
    if triangle_count == 0:
        return np.zeros(0, dtype=bool)

    edge_keys = _undirected_edge_keys(triangles)  # (M, 3)
    flat_keys = edge_keys.ravel()
    edge_owner = np.repeat(np.arange(triangle_count), 3)

    order = np.argsort(flat_keys, kind="stable")
    sorted_keys = flat_keys[order]
    sorted_owner = edge_owner[order]
    same_edge_as_next = sorted_keys[1:] == sorted_keys[:-1]

    # Chain the triangles that use one edge: enough to connect all of them.
    component = _connected_component_labels(
        triangle_count, sorted_owner[:-1][same_edge_as_next], sorted_owner[1:][same_edge_as_next]
    )

    _, edge_index, edge_use_count = np.unique(sorted_keys, return_inverse=True, return_counts=True)
    uses_open_edge = np.zeros(triangle_count, dtype=bool)
    uses_open_edge[sorted_owner[edge_use_count[edge_index] != 2]] = True

    component_is_open = np.zeros(triangle_count, dtype=bool)
    component_is_open[component[uses_open_edge]] = True
    closed: NDArray[np.bool_] = ~component_is_open[component]
    return closed


def solid_triangles(
    vertices: ArrayLike, triangles: ArrayLike, largest_cap_fraction: float = SOLID_LARGEST_CAP_FRACTION
) -> NDArray[np.bool_]:
    """(M,) bool: True where the triangle's piece is a solid, with its holes capped.

    A piece is the triangles connected through edges that exactly two of them use
    (a membrane hung on a closed trunk along one edge, used three times, is a piece
    of its own). Each boundary loop of a piece (directed edges whose reverse the
    piece lacks) is capped with a fan from the loop's centroid, as solid_properties
    caps it. If the caps' area (each loop's vector area: a flat loop's area, a bent
    one's projection) is under `largest_cap_fraction` of the piece's area,
    the piece is a solid whose holes are missing material: a trunk left open at the
    neck or a game mesh with a missing face. Otherwise the piece is mostly its own
    opening, a one-layer sheet (a flat plate's cap is all of it, a half cylinder's
    64%, a hemispherical bowl's 50%), and it is a shell. A closed piece has no caps
    and is a solid, as closed_triangles finds it.
    """
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    triangles = _as_triangles(triangles)
    triangle_count = len(triangles)
    if triangle_count == 0:
        return np.zeros(0, dtype=bool)

    starts = triangles.ravel()
    ends = np.roll(triangles, -1, axis=1).ravel()
    keys = _undirected_edge_keys(triangles).ravel()
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    first_of_edge = np.concatenate([[True], sorted_keys[1:] != sorted_keys[:-1]])
    edge = np.cumsum(first_of_edge) - 1  # per sorted half-edge: its undirected edge, 0..E-1
    uses = np.bincount(edge)[edge]
    owner = order // 3
    forward = starts[order] < ends[order]

    # Pieces: through edges used exactly twice (manifold), whichever their directions.
    pair = np.flatnonzero(first_of_edge[:-1] & (uses[:-1] == 2))
    piece = _connected_component_labels(triangle_count, owner[pair], owner[pair + 1])
    half_edge_piece = piece[owner]

    # A half-edge is on its piece's boundary unless the same piece runs that edge backwards.
    boundary = uses == 1
    unpaired = np.zeros(len(order), dtype=bool)
    unpaired[pair] = unpaired[pair + 1] = forward[pair] == forward[pair + 1]  # one of the two is flipped
    boundary |= unpaired
    shared = np.flatnonzero(uses > 2)  # non-manifold edges: few, looked up one by one in numpy
    if len(shared):
        directed = (half_edge_piece[shared] * (int(edge[-1]) + 1) + edge[shared]) * 2 + forward[shared]
        boundary[shared] = ~np.isin(directed ^ 1, directed)
    if not boundary.any():
        return np.ones(triangle_count, dtype=bool)

    cap_starts = starts[order][boundary]
    cap_ends = ends[order][boundary]
    cap_piece = half_edge_piece[boundary]
    # Loops: boundary edges joined at their vertices, within one piece.
    stride = len(vertices) + 1
    loop_nodes, local_index = np.unique(
        np.concatenate([cap_piece * stride + cap_starts, cap_piece * stride + cap_ends]), return_inverse=True
    )
    local_starts, local_ends = np.split(local_index.reshape(-1), 2)
    loop_of_node = _connected_component_labels(len(loop_nodes), local_starts, local_ends)
    positions = vertices[loop_nodes % stride]
    node_counts = np.bincount(loop_of_node, minlength=len(loop_nodes))
    sums = np.stack([np.bincount(loop_of_node, positions[:, axis], len(loop_nodes)) for axis in range(3)], 1)
    centroids = sums / np.maximum(node_counts, 1)[:, None]
    loop = loop_of_node[local_starts]
    apex = centroids[loop]
    fan = 0.5 * np.cross(vertices[cap_ends] - apex, vertices[cap_starts] - apex)
    # A loop's cap area is the length of its fan's vector area: the area of a flat loop, the
    # projected area of a bent one, and for holes that touch at a vertex (one loop through it
    # twice) at most the sum of theirs, whatever the apex.
    loop_area = norm(np.stack([np.bincount(loop, fan[:, axis], len(loop_nodes)) for axis in range(3)], 1))
    piece_of_loop = np.zeros(len(loop_nodes), dtype=np.int64)
    piece_of_loop[loop] = cap_piece

    areas = 0.5 * norm(area_vectors(vertices[triangles]))
    piece_area = np.bincount(piece, areas, triangle_count)
    cap_area = np.bincount(piece_of_loop, loop_area, triangle_count)
    solid: NDArray[np.bool_] = ((cap_area == 0.0) | (cap_area < largest_cap_fraction * piece_area))[piece]
    return solid


def solid_properties(vertices: ArrayLike, triangles: ArrayLike, density: float) -> MassProperties:
    """Solid of the region bounded by the given triangles (vertex indices into vertices (N,3), outward winding counter-clockwise).

    The triangles may be a *piece cut out of a closed mesh* (e.g. the torso part
    of a single skinned mesh whose neck triangles belong to another body): every
    boundary loop of the piece (directed edges whose reverse edge is not in the
    piece) is capped with a fan of triangles from the centroid of that loop's
    vertices, so the piece is closed before integrating. Connected boundary
    edges (sharing vertices) form one loop (union-find on boundary vertices).

    Volume, COM and inertia come from signed tetrahedra spanned by each
    triangle and the mean vertex position (a nearby reference limits
    round-off). Inward winding gives a negative total volume; then every
    contribution's sign is flipped, so the result is the same as outward.
    A flat result (zero volume, e.g. a capped open sheet) has zero mass and
    its COM at the reference point.
    """
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    triangles = _as_triangles(triangles)
    if len(triangles) == 0:
        return MassProperties.zero()

    reference = vertices[np.unique(triangles)].mean(axis=0)
    relative_vertices = vertices - reference
    corners = np.concatenate(
        [relative_vertices[triangles], _boundary_caps(relative_vertices, triangles)], axis=0
    )  # (K, 3 corners, 3 coordinates), closed surface

    first, second, third = corners[:, 0], corners[:, 1], corners[:, 2]
    tetra_volumes = dot(first, np.cross(second, third)) / 6.0
    total_volume = tetra_volumes.sum()
    if _is_flat(total_volume, tetra_volumes, corners, np.abs(vertices[triangles]).max()):
        return MassProperties(mass=0.0, com=reference, inertia=np.zeros((3, 3)), volume=0.0)

    orientation = np.sign(total_volume)  # -1 for inward winding
    weights = orientation * tetra_volumes
    volume = orientation * total_volume
    # The fourth tetrahedron corner is the reference (origin): it adds nothing.
    corner_sums = corners.sum(axis=1)
    first_moment = weighted_sum(weights, corner_sums) / 4.0
    second_moment = _weighted_second_moment(weights / 20.0, corners, corner_sums)
    return _properties_from_moments(volume, first_moment, second_moment, density, reference)


def area_vectors(corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 3) per triangle: its normal times twice its area (corners (M, 3, 3), counter-clockwise)."""
    doubled: NDArray[np.float64] = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return doubled


def shell_properties(
    vertices: ArrayLike, triangles: ArrayLike, density: float, thickness: float
) -> MassProperties:
    """Thin open surface (a wing membrane that is a single sheet) as a slab of the given
    thickness centred on it: mass from triangle areas, second moments from the exact
    triangle formula plus the m·t²/12 of the slab's thickness.

    The thickness term is small but keeps a flat plate's inertia strictly inside the
    triangle inequality (A + B > C), which MuJoCo checks. Zero-area triangles weigh nothing.
    """
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    triangles = _as_triangles(triangles)
    if len(triangles) == 0:
        return MassProperties.zero()

    reference = vertices[np.unique(triangles)].mean(axis=0)
    corners = (vertices - reference)[triangles]
    doubled_normals = area_vectors(corners)
    areas = 0.5 * norm(doubled_normals)
    area = areas.sum()
    if area <= 0.0:
        return MassProperties(mass=0.0, com=reference, inertia=np.zeros((3, 3)), volume=0.0)

    corner_sums = corners.sum(axis=1)
    first_moment = weighted_sum(areas, corner_sums) / 3.0
    second_moment = _weighted_second_moment(areas / 12.0, corners, corner_sums)
    thickness = float(thickness)
    normals = doubled_normals / np.maximum(2.0 * areas, np.finfo(float).tiny)[:, None]
    through_thickness = sum_of_outer_products(normals * (areas * thickness**3 / 12.0)[:, None], normals)
    return _properties_from_moments(
        area * thickness,
        first_moment * thickness,
        second_moment * thickness + through_thickness,
        density,
        reference,
    )


def combine(parts: Iterable[MassProperties]) -> MassProperties:
    """Sum of parts (parallel-axis theorem); empty -> zero().

    One body can be made of a capped solid and a membrane; the simulator wants
    a single mass, COM and inertia for it. Parts without mass do not move the
    COM (if nothing has mass, the volume decides it).
    """
    parts = list(parts)
    if not parts:
        return MassProperties.zero()

    masses = np.array([part.mass for part in parts], dtype=float)
    volumes = np.array([part.volume for part in parts], dtype=float)
    coms = np.array([part.com for part in parts], dtype=float)
    inertias = np.array([part.inertia for part in parts], dtype=float)

    total_mass = masses.sum()
    total_volume = volumes.sum()
    if total_mass > 0.0:
        com = weighted_sum(masses, coms) / total_mass
    elif total_volume > 0.0:
        com = weighted_sum(volumes, coms) / total_volume
    else:
        com = coms.mean(axis=0)

    offsets = coms - com
    offset_second_moment = sum_of_outer_products(offsets * masses[:, None], offsets)
    inertia = inertias.sum(axis=0) + _inertia_from_second_moment(offset_second_moment)
    return MassProperties(mass=total_mass, com=com, inertia=_symmetric(inertia), volume=total_volume)


def _as_triangles(triangles: ArrayLike) -> NDArray[np.int64]:
    return np.asarray(triangles, dtype=np.int64).reshape(-1, 3)


def _undirected_edge_keys(triangles: NDArray[np.int64]) -> NDArray[np.int64]:
    """(M,3) int64 key per triangle edge, equal for (a,b) and (b,a)."""
    starts = triangles
    ends = np.roll(triangles, -1, axis=1)
    stride = int(triangles.max()) + 1
    keys: NDArray[np.int64] = np.minimum(starts, ends) * stride + np.maximum(starts, ends)
    return keys


def _boundary_caps(relative_vertices: NDArray[np.float64], triangles: NDArray[np.int64]) -> NDArray[np.float64]:
    """(B,3,3) fan triangles that close every boundary loop of a piece.

    A boundary edge a->b gets the cap triangle (loop centroid, b, a): it runs
    the edge backwards, as the missing neighbour triangle would, so the caps
    continue the piece's winding.
    """
    starts = triangles.ravel()
    ends = np.roll(triangles, -1, axis=1).ravel()
    stride = int(triangles.max()) + 1
    is_boundary = ~np.isin(ends * stride + starts, starts * stride + ends)
    if not is_boundary.any():
        return np.zeros((0, 3, 3))
    boundary_starts = starts[is_boundary]
    boundary_ends = ends[is_boundary]

    loop_vertices, local_index = np.unique(
        np.concatenate([boundary_starts, boundary_ends]), return_inverse=True
    )
    local_starts, local_ends = np.split(local_index, 2)
    loop_of_vertex = _connected_component_labels(len(loop_vertices), local_starts, local_ends)
    _, loop_of_vertex = np.unique(loop_of_vertex, return_inverse=True)  # 0..L-1

    loop_vertex_counts = np.bincount(loop_of_vertex)
    positions = relative_vertices[loop_vertices]
    centroids = np.stack(
        [np.bincount(loop_of_vertex, weights=positions[:, axis]) for axis in range(3)], axis=1
    ) / loop_vertex_counts[:, None]

    return np.stack(
        [
            centroids[loop_of_vertex[local_starts]],
            relative_vertices[boundary_ends],
            relative_vertices[boundary_starts],
        ],
        axis=1,
    )


def _connected_component_labels(
    node_count: int, edge_a: NDArray[np.int64], edge_b: NDArray[np.int64]
) -> NDArray[np.int64]:
    """(node_count,) label per node: the smallest node index of its component.

    Vectorised union-find: hook each root onto the smallest root it touches,
    then compress paths fully; repeats only a handful of times on meshes.
    """
    parent = np.arange(node_count)
    edge_a = np.asarray(edge_a, dtype=np.int64)
    edge_b = np.asarray(edge_b, dtype=np.int64)
    while True:
        root_a = parent[edge_a]
        root_b = parent[edge_b]
        differ = root_a != root_b
        if not differ.any():
            return parent
        edge_a, edge_b = edge_a[differ], edge_b[differ]  # settled edges stay settled
        root_a, root_b = root_a[differ], root_b[differ]
        np.minimum.at(parent, np.maximum(root_a, root_b), np.minimum(root_a, root_b))
        while True:
            grandparent = parent[parent]
            if np.array_equal(grandparent, parent):
                break
            parent = grandparent


def _is_flat(
    total_volume: float, tetra_volumes: NDArray[np.float64], corners: NDArray[np.float64], largest_coordinate: float
) -> bool:
    """Is the volume indistinguishable from round-off?

    Moving every vertex by its rounding error (eps·largest coordinate) changes
    the volume by at most that times the surface area; summing the
    tetrahedra adds eps·Σ|Vᵢ|.
    """
    surface_area = 0.5 * norm(area_vectors(corners)).sum()
    round_off: float = np.finfo(float).eps * (largest_coordinate * surface_area + np.abs(tetra_volumes).sum())
    return abs(total_volume) <= _FLAT_SOLID_ROUND_OFF_FACTOR * round_off


def _weighted_second_moment(
    weights: NDArray[np.float64], corners: NDArray[np.float64], corner_sums: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Σ wₖ (Σᵢ pᵢpᵢᵀ + (Σᵢpᵢ)(Σᵢpᵢ)ᵀ): the common shape of the triangle and tetrahedron formulas."""
    corner_count = corners.shape[1]
    flat_corners = corners.reshape(-1, 3)
    corner_weights = np.repeat(weights, corner_count)
    moment: NDArray[np.float64] = (sum_of_outer_products(flat_corners * corner_weights[:, None], flat_corners)
                                   + sum_of_outer_products(corner_sums * weights[:, None], corner_sums))
    return moment


def _properties_from_moments(
    volume: float,
    first_moment: NDArray[np.float64],
    second_moment: NDArray[np.float64],
    density: float,
    reference: NDArray[np.float64],
) -> MassProperties:
    """Moments of the material (∫1, ∫x, ∫xxᵀ about reference) -> MassProperties about the COM."""
    com_offset = first_moment / volume
    central_second_moment = second_moment - volume * np.outer(com_offset, com_offset)
    inertia = density * _inertia_from_second_moment(central_second_moment)
    return MassProperties(
        mass=density * volume,
        com=reference + com_offset,
        inertia=_symmetric(inertia),
        volume=volume,
    )


def _inertia_from_second_moment(second_moment: NDArray[np.float64]) -> NDArray[np.float64]:
    """I = tr(C)·1 − C for C = ∫ x xᵀ dm."""
    inertia: NDArray[np.float64] = np.trace(second_moment) * np.eye(3) - second_moment
    return inertia


def _symmetric(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    return 0.5 * (matrix + matrix.T)
