"""Per-triangle quasi-steady drag (PAPER.md), as linear algebra in body frames.

Each triangle with centroid r (relative to its body's centre of mass) and unit
normal n has normal velocity v_n = [n, r×n] · [v, ω]. Stacking those rows gives a
fixed matrix J, so for a whole batch of creatures

    t = J · twist,   f = -½·ρ·Cd·A ⊙ t|t|,   wrench = Jᵀ · f

with the force along each normal, against its motion, and the torque about the
body's centre of mass: the study's drag (aero "drag"). Its force is ½·ρ·Cd·A·|v|²·sin²α
for a triangle meeting the air at angle of attack α, so a wing at a small angle gets
almost nothing. A flat plate's normal force instead follows sin α (aero "lift"),
½·ρ·Cd·A·|v|²·sin α = ½·ρ·Cd·A·|v|·v_n: the quasi-steady law that Dickinson, Lehmann &
Sane (Science 1999) measured on a flapping plate and that Sane (J. Exp. Biol. 2003) sums
up, the force normal to the wing with C_N(α) = C_N,max·sin α; Hoerner's flat plates
(Fluid-Dynamic Lift, 1985) follow it past stall. C_N,max is the study's Cd, so at 90°
the two agree; at small α the plate lifts with a slope of Cd per radian, its glide ratio
cot α. It needs each centroid's speed |v| too: with r the lever and [v, ω] the twist,
|v + ω×r|² = |v|² + 2·r·(v×ω) + |ω|²·|r|² − (ω·r)², two more products per body.

`NumpyDrag` is the reference implementation behind the `wrenches(twists)` interface; a
compiled one can replace it and be checked against it and against `reference_wrenches`,
the slow world-frame loop.

A replay must reproduce its flight to the bit, alone or among forty and on any
CPU, so no product goes to BLAS: its kernels sum in orders that depend on the CPU
(OpenBLAS's Prescott and Haswell kernels gave the example champion two different
flights) and on a matrix's shape. Each body's products are `einsum`s of numpy's own,
which sum in one order: J's block-diagonal zeros are skipped, not multiplied.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..creature import portable_linalg
from ..creature.spec import BodySpec, DragSurface

# The flat-plate law is a thin lifting surface's. Summed over a closed body's triangles it
# gives a sphere 4/3 of its Cd (4.5 at Cd 3.4; Hoerner's real sphere: 0.47), and a wing's
# 1 cm edges, broadside to the air in forward flight, the drag of a plate that size: on the
# study's creature under "lift" at Cd 3.4, its torso, head and wing edges drag with 14 N at
# 8 m/s, against its weight of 20 N. FlightSettings.bluff_drag_coefficient gives those their own Cd.
LIFTING_BODIES = ("wing_left", "wing_right", "tail")
EDGE_ANGLE = math.radians(60.0)  # a lifting body's triangles further off its plate's normal are its edges


@dataclass(frozen=True)
class DragSurfaces:
    """The drag triangles (or panels) of one creature, every body's in one table."""

    jacobian: NDArray[np.float64]  # (T, 6): rows [n, (r - com) × n] in the body frame
    coefficient: NDArray[np.float64]  # (T,): ½·ρ·Cd·A
    body_index: NDArray[np.intp]  # (T,): which body (index into the creature's bodies)
    body_count: int
    lever: NDArray[np.float64]  # (T, 3): centroid - com, body frame
    aero: str = "drag"  # FlightSettings.aero: the force law

    @classmethod
    def from_bodies(cls, bodies: tuple[BodySpec, ...], air_density: float, drag_coefficient: float,
                    surfaces: Sequence[DragSurface] | None = None, aero: str = "drag",
                    bluff_coefficient: float | None = None) -> "DragSurfaces":
        """`surfaces` replaces each body's own triangles (e.g. merged panels); `bluff_coefficient`
        (None: `drag_coefficient`) is the Cd of what is not a lifting surface (bluff_triangles)."""
        rows, coefficients, owners, levers = [], [], [], []
        for index, body in enumerate(bodies):
            surface = body.surface if surfaces is None else surfaces[index]
            lever = surface.centroids - body.com
            rows.append(np.hstack([surface.normals, np.cross(lever, surface.normals)]))
            coefficient = drag_coefficient if bluff_coefficient is None else \
                np.where(bluff_triangles(body.name, surface), bluff_coefficient, drag_coefficient)
            coefficients.append(0.5 * air_density * coefficient * surface.areas)
            owners.append(np.full(surface.count, index))
            levers.append(lever)
        return cls(np.vstack(rows), np.concatenate(coefficients), np.concatenate(owners), len(bodies),
                   np.vstack(levers), aero)

    @property
    def count(self) -> int:
        return len(self.coefficient)


def bluff_triangles(body_name: str, surface: DragSurface) -> NDArray[np.bool_]:
    """Which of a body's triangles are bluff, not lifting: all of a body not in LIFTING_BODIES;
    of a wing or the tail, the edges, more than EDGE_ANGLE off its plate's normal
    (DragSurface.plate_normal)."""
    if body_name not in LIFTING_BODIES:
        return np.ones(surface.count, bool)
    facing = np.abs(portable_linalg.dot(surface.normals, surface.plate_normal()))
    edges: NDArray[np.bool_] = facing < math.cos(EDGE_ANGLE)
    return edges


class DragModel(Protocol):
    """A drag implementation, as AeroBatch uses one (NumpyDrag is the reference)."""

    def wrenches(self, twists: NDArray[np.float64]) -> NDArray[np.float64]: ...


class NumpyDrag:
    """Body-frame drag wrenches of a batch of creatures from their body twists."""

    def __init__(self, surfaces: DragSurfaces, capacity: int):
        order = np.argsort(surfaces.body_index, kind="stable")
        bounds = np.searchsorted(surfaces.body_index[order], np.arange(surfaces.body_count + 1))
        self._triangles = [slice(int(start), int(end)) for start, end in zip(bounds[:-1], bounds[1:])]
        jacobian = surfaces.jacobian[order]
        self._rows = [np.ascontiguousarray(jacobian[triangles]) for triangles in self._triangles]  # (T_b, 6)
        self._columns = [np.ascontiguousarray(rows.T) for rows in self._rows]  # (6, T_b)
        self._negative_coefficient = -surfaces.coefficient[order]
        self._lift = surfaces.aero == "lift"
        lever = surfaces.lever[order]
        self._levers = [np.ascontiguousarray(lever[triangles].T) for triangles in self._triangles]  # (3, T_b)
        self._lever_squared = (lever * lever).sum(axis=1)
        self._speed = np.empty((capacity, surfaces.count))
        self._normal_speed = np.empty((capacity, surfaces.count))
        self._force = np.empty_like(self._normal_speed)
        self._wrenches = np.empty((capacity, surfaces.body_count, 6))
        self.capacity = capacity
        self.body_count = surfaces.body_count

    def wrenches(self, twists: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, bodies, 6) twists [v, ω] at each body's centre of mass, body frame ->
        (n, bodies, 6) wrenches [force, torque about the centre of mass], body frame.

        The result is a view into a buffer that the next call overwrites.
        """
        count = len(twists)
        speed, force, wrench = self._normal_speed[:count], self._force[:count], self._wrenches[:count]
        for body, triangles in enumerate(self._triangles):
            np.einsum("nk,kt->nt", twists[:, body], self._columns[body], out=speed[:, triangles])
        if self._lift:
            self._centroid_speeds(twists, speed, force)
        else:
            np.abs(speed, out=force)
        np.multiply(force, speed, out=force)
        np.multiply(force, self._negative_coefficient, out=force)
        for body, triangles in enumerate(self._triangles):
            np.einsum("nt,tk->nk", force[:, triangles], self._rows[body], out=wrench[:, body])
        return wrench

    def _centroid_speeds(self, twists: NDArray[np.float64], normal: NDArray[np.float64],
                         out: NDArray[np.float64]) -> None:
        """Each centroid's speed |v + ω×r| into `out` (n, T), never under its normal speed's size."""
        count = len(twists)
        squared = self._speed[:count]
        linear, spin = twists[..., :3], twists[..., 3:]
        for body, triangles in enumerate(self._triangles):
            v, w = linear[:, body], spin[:, body]
            cross = np.cross(v, w)
            np.einsum("nk,kt->nt", cross, self._levers[body], out=squared[:, triangles])
            squared[:, triangles] *= 2.0
            along = np.einsum("nk,kt->nt", w, self._levers[body])
            squared[:, triangles] -= along * along
            squared[:, triangles] += (w * w).sum(axis=1)[:, None] * self._lever_squared[triangles]
            squared[:, triangles] += (v * v).sum(axis=1)[:, None]
        np.multiply(normal, normal, out=out)
        np.maximum(squared, out, out=squared)  # rounding must not make it less
        np.sqrt(squared, out=out)


def reference_wrenches(bodies: tuple[BodySpec, ...], air_density: float, drag_coefficient: float,
                       positions: NDArray[np.float64], rotations: NDArray[np.float64], linear: NDArray[np.float64],
                       angular: NDArray[np.float64], aero: str = "drag") -> NDArray[np.float64]:
    """The slow, obvious world-frame version, one triangle at a time, for tests.

    positions: each body's origin (world), rotations its axes (world, 3×3), linear the
    velocity of its centre of mass and angular its angular velocity (world).
    Returns (bodies, 6) world wrenches [force, torque about the centre of mass].
    """
    result = np.zeros((len(bodies), 6))
    for index, body in enumerate(bodies):
        rotation = np.asarray(rotations[index])
        com = positions[index] + rotation @ body.com
        for centroid, normal, area in zip(body.surface.centroids, body.surface.normals, body.surface.areas):
            point = positions[index] + rotation @ centroid
            world_normal = rotation @ normal
            velocity = linear[index] + np.cross(angular[index], point - com)
            normal_speed = float(world_normal @ velocity)
            size = float(np.linalg.norm(velocity)) if aero == "lift" else abs(normal_speed)
            force = -0.5 * air_density * drag_coefficient * area * normal_speed * size * world_normal
            result[index, :3] += force
            result[index, 3:] += np.cross(point - com, force)
    return result
