"""Wings swept at the shoulder until their force passes through the weight: the trim a game rig lacks.

A game rig's wings are modelled swept back, often far behind the creature's centre of mass
(Quaternius' Glub, Demon, Goleling and Squidle: 0.76–0.82 m behind it, on 4.3–5.5 m of span).
Their lift then pitches the creature nose down faster than any wingbeat can trim, and none of
the gait grid's 1,296 fixed wingbeats keeps it up; a bird holds its wings forward at the
shoulder instead. Where the wings must be depends on their height: a flat plate's force is
normal to it, and a wing beating at the angles of attack a flat plate lifts best at (45°,
C_N = 3.4·sin α) gets as much drag as lift, so the wings' mean force leans back about LEAN from
the vertical. Wings above the centre of mass are trimmed behind it, by their height; wings at
its height, over it. Measured with the gait grid at 1.45× the natural wingbeat (fixed
wingbeats up the whole flight, of 432; docs/natural-flight.md): Armabee (wings 0.60 m above)
43 as modelled, 0.70 m behind, 0 swept over its centre of mass, 80 swept onto the leaning line;
Demon and Squidle (0.49 and 0.40 m above) 0 as modelled, 0 over it, 14 and 22 on the line;
Glub and Goleling (at its height) 0 as modelled, 16 and 13 on the line (for them, over it).

`CreatureSettings.wing_sweep` "balance" turns each wing about the creature's up axis through
its shoulder joint, forward or back, until the wings' centre of area lies on the line through
the whole creature's centre of mass that leans back LEAN (the wing's mass moves with it), at
most SWEEP_LIMIT, and leaves alone a creature already within BALANCED of it. The swept wing is
then the creature's wing at rest: its hinges turn with it (as if the sweep were a joint at the
shoulder before them), its servos are set from it, and the bake turns the wing's bones by the
sweep (`rest_turn`), so that the animation shows the wings where they flew.

In the body frame, like the rest of the build, with portable arithmetic: the same bits on
every CPU (portable_linalg).
"""

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..flight import portable_math
from .portable_linalg import matmul, weighted_sum
from .spec import BodySpec, CreatureSpec

WINGS = ("wing_left", "wing_right")
SWEEP_LIMIT = math.radians(60.0)  # past this the wing folds against the head or the tail
LEAN = 1.0  # tan 45°: the wings' mean force has as much drag as lift
BALANCED = 0.02  # of the span: the study's creature is 0.08% of it off the line, Alpaking 0.01%, Hywirl 0.6%
_BISECTIONS = 50  # the angle to below 1e-15 rad


def centre_offset(bodies: tuple[BodySpec, ...]) -> tuple[float, float]:
    """m: the wings' centre of area from the creature's centre of mass, at rest: (ahead of it along
    the forward axis, above it along the up axis; negative: behind, below)."""
    creature = _creature(bodies)
    com = sum(body.mass * creature.in_creature_frame(body, body.com) for body in bodies) / creature.total_mass
    wings = [body for body in bodies if body.name in WINGS]
    areas = [float(np.add.reduce(body.surface.areas)) for body in wings]
    moment = sum(weighted_sum(body.surface.areas, body.surface.centroids) + creature.body_origin(body) * area
                 for body, area in zip(wings, areas))
    offset: NDArray[np.float64] = np.asarray(moment / sum(areas) - com)
    return float(offset[0]), float(offset[2])


def trim_offset(bodies: tuple[BodySpec, ...]) -> float:
    """m: how far ahead the wings' centre of area lies of the line through the centre of mass that
    leans back LEAN (negative: behind it); 0 when the wings' leaning force passes through the weight."""
    ahead, above = centre_offset(bodies)
    return ahead + above * LEAN


def balancing_sweep(bodies: tuple[BodySpec, ...]) -> float:
    """Radians forward (negative: back) that bring the wings' centre of area onto the leaning line
    through the centre of mass (trim_offset 0), within ±SWEEP_LIMIT; 0 for a creature within
    BALANCED × its span of it, or without two wings."""
    if sum(body.name in WINGS for body in bodies) < 2 or abs(trim_offset(bodies)) <= BALANCED * _creature(bodies).span:
        return 0.0
    low, high = -SWEEP_LIMIT, SWEEP_LIMIT
    if trim_offset(swept(bodies, high)) <= 0:
        return high
    if trim_offset(swept(bodies, low)) >= 0:
        return low
    for _ in range(_BISECTIONS):  # forward sweep moves the wings forward over this range
        middle = 0.5 * (low + high)
        low, high = (middle, high) if trim_offset(swept(bodies, middle)) < 0 else (low, middle)
    return 0.5 * (low + high)


def rest_turn(body: str, sweep: float) -> NDArray[np.float64]:
    """The 3×3 rotation that takes a wing's modelled rest pose to its swept one (the creature frame:
    about +z, so that a forward sweep turns the left wing, on +y, toward +x); identity off the wings."""
    if body not in WINGS or sweep == 0.0:
        return np.eye(3)
    angle = -sweep if body == "wing_left" else sweep
    sine = float(portable_math.sin(angle))
    cosine = float(portable_math.sin(angle + 0.5 * math.pi))
    return np.array([[cosine, -sine, 0.0], [sine, cosine, 0.0], [0.0, 0.0, 1.0]])


def swept(bodies: tuple[BodySpec, ...], sweep: float) -> tuple[BodySpec, ...]:
    """The bodies with both wings turned `sweep` radians forward about their shoulder joints."""
    return tuple(_turned(body, rest_turn(body.name, sweep)) if body.name in WINGS else body for body in bodies)


def _turned(body: BodySpec, rotation: NDArray[np.float64]) -> BodySpec:
    """A body turned about its origin: its mass, drag and view geometry (points as rows, × Rᵀ)."""
    surface = replace(body.surface, centroids=matmul(body.surface.centroids, rotation.T),
                      normals=matmul(body.surface.normals, rotation.T))
    return replace(body, com=matmul(rotation, body.com), inertia=matmul(matmul(rotation, body.inertia), rotation.T),
                   vertices=matmul(body.vertices, rotation.T), surface=surface)


def _creature(bodies: tuple[BodySpec, ...]) -> CreatureSpec:
    """The bodies alone as a creature, for CreatureSpec's measures of them at rest (origins, span)."""
    return CreatureSpec(name="", bodies=bodies, joints=(), servos=(), creature_to_world=np.eye(4))
