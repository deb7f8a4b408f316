"""Drag panels: neighbouring, nearly coplanar triangles of a body merged into one.

Drag costs time in proportion to the surface elements, so a dense artist mesh
would slow every generation. Each element is evaluated at its centroid, so a
panel of coplanar triangles (summed area, area-weighted centroid) gives exactly
their force and torque in pure translation. Rotation makes the speed vary across
a panel and drag grows with its square, so panels are also kept small against
their body: each lies in one cell of a grid of cubes whose edge is `max_extent`
times the body's bounding-box diagonal, which keeps a flapping wing resolved
along its span.

A panel grows over shared edges (the body's faces, which are its surface rows
in order) from a seed triangle, taking neighbours in the seed's cell whose
normal is within the angle of the seed's, so it never crosses a sharper crease.
"""

import math

import numpy as np
from numpy.typing import NDArray

from ..creature.spec import BodySpec, DragSurface
from ..errors import SettingError

# Grid cell edge as a fraction of the body's bounding-box diagonal: about ten panels
# along a wing's span. On the paper creature subdivided to 49k triangles, its 930 5°
# panels were within 0.4% of the exact force and 2.1% of the torque (RMS, random
# twists); its own 488 triangles are 0.6% and up to 67% (the head's torque) off it.
MAX_EXTENT = 0.1


def merged_surfaces(bodies: tuple[BodySpec, ...], max_angle: float,
                    max_extent: float = MAX_EXTENT) -> tuple[DragSurface, ...]:
    """Every body's drag panels, for `DragSurfaces.from_bodies(..., surfaces=)`."""
    return tuple(merge_panels(body, max_angle, max_extent) for body in bodies)


def merge_panels(body: BodySpec, max_angle: float, max_extent: float = MAX_EXTENT) -> DragSurface:
    """The body's drag panels; its own triangles when `max_angle` is 0."""
    if max_angle == 0:
        return body.surface
    return merge(body.surface, panel_labels(body, max_angle, max_extent))


def panel_labels(body: BodySpec, max_angle: float, max_extent: float = MAX_EXTENT) -> NDArray[np.intp]:
    """(T,) the panel of each drag triangle, panels numbered from 0 in seed order."""
    if not 0 <= max_angle < 90:
        raise SettingError(f"Setting 'drag_merge_angle' must be from 0 to below 90 degrees, not {max_angle}")
    surface = body.surface
    count = surface.count
    if max_angle == 0 or count == 0 or not _faces_are_surface(body):
        # Without faces matching the rows there is no adjacency to trust: stay exact.
        return np.arange(count)
    corners = body.vertices[body.faces]
    flat = corners.reshape(-1, 3)
    cell_size = max_extent * float(np.linalg.norm(np.ptp(flat, axis=0)))
    cells = np.floor((surface.centroids - flat.min(axis=0)) / cell_size).astype(np.int64)
    _, cell = np.unique(cells, axis=0, return_inverse=True)
    cell = cell.reshape(-1)
    starts, neighbours = _adjacency(body.faces)
    cos_limit = math.cos(math.radians(max_angle))
    labels = np.full(count, -1)
    panel = 0
    for seed in range(count):
        if labels[seed] >= 0:
            continue
        labels[seed] = panel
        normal = surface.normals[seed]
        frontier = np.array([seed])
        while len(frontier):
            candidates = np.concatenate([neighbours[starts[t]:starts[t + 1]] for t in frontier])
            candidates = np.unique(candidates[(labels[candidates] < 0) & (cell[candidates] == cell[seed])])
            frontier = candidates[surface.normals[candidates] @ normal >= cos_limit]
            labels[frontier] = panel
        panel += 1
    return labels


def merge(surface: DragSurface, labels: NDArray[np.intp]) -> DragSurface:
    """One element per label: summed area, area-weighted centroid and normal direction."""
    count = int(labels.max()) + 1 if len(labels) else 0
    # Weighted, so floats: numpy 1.26's stub types every bincount as int.
    areas: NDArray[np.float64] = np.bincount(labels, surface.areas, count)  # type: ignore[assignment]
    weighted = surface.areas[:, None]
    centroids = np.column_stack([np.bincount(labels, (weighted * surface.centroids)[:, k], count)
                                 for k in range(3)]) / areas[:, None]
    directions = np.column_stack([np.bincount(labels, (weighted * surface.normals)[:, k], count)
                                  for k in range(3)])
    normals = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    closed = np.bincount(labels, surface.closed, count) > 0
    return DragSurface(centroids=centroids, normals=normals, areas=areas, closed=closed)


def _faces_are_surface(body: BodySpec) -> bool:
    """Whether face i is drag triangle i (true of specs from build.py)."""
    surface = body.surface
    if len(body.faces) != surface.count:
        return False
    centroids = body.vertices[body.faces].mean(axis=1)
    scale = max(float(np.abs(centroids).max(initial=0.0)), 1e-12)
    return bool(np.allclose(centroids, surface.centroids, rtol=0.0, atol=1e-9 * scale))


def _adjacency(faces: NDArray[np.int64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Triangles sharing an edge, as CSR (starts, neighbours); the triangles around a
    non-manifold edge are chained in order, which keeps them connected."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(faces)), 3)
    _, edge = np.unique(edges, axis=0, return_inverse=True)
    order = np.argsort(edge.reshape(-1), kind="stable")
    edge, owner = edge.reshape(-1)[order], owner[order]
    same = edge[1:] == edge[:-1]
    a, b = owner[:-1][same], owner[1:][same]
    pairs = np.concatenate([np.column_stack([a, b]), np.column_stack([b, a])])
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    starts = np.searchsorted(pairs[:, 0], np.arange(len(faces) + 1))
    return starts, pairs[:, 1]
