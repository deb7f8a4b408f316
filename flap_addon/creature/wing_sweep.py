"""Wings held as a bird holds them, level, square and over the weight: the trim a game rig's rest pose lacks.

Game rigs model their wings at rest, not in flight. Quaternius' winged rigs hold each wing's plate
pitched 53–54° nose up about its span (as an insect folds its wings up at rest) and swept back 33°,
the wings' centre of area up to 0.82 m behind the creature's centre of mass on 4.3–5.5 m of span.
Flown so, a wing is a paddle: a flat plate at 54° has less lift than drag, the creature needs the
top of its wingbeat band to stay up, and the drag, above the centre of mass, pitches it.
`CreatureSettings.wing_sweep` "balance" sets each wing as a flier would hold it, in two turns
about its shoulder:

- **level**: a wing whose plate is pitched more than FLYING_PITCH from the torso's horizontal is
  turned about its span (the line from its shoulder to its centre of mass, which stays put) until
  its plate is pitched INCIDENCE nose up; the feather servo turns it from there. A wing within
  FLYING_PITCH is left as modelled: the study's creature's is level.
- **sweep**: then both wings are turned forward about the creature's up axis, at most SWEEP_LIMIT,
  until they are square to the flight (their centres of mass level with their shoulders fore and
  aft) and their centre of area is over the whole creature's centre of mass or ahead of it, the
  wing's mass moving with it: the larger of the two turns. Wings are never swept back; within
  BALANCED of the span a wing counts as square, a centre of area as over the weight.

Measured with the gait grid (fixed wingbeats up the whole 20 s, of 432 at each of 0.95, 1.2 and
1.45× the natural wingbeat; docs/natural-flight.md):

- Armabee: 0, 8, 43 as modelled; 0, 23, 80 swept onto a line leaning back 45° (this module's rule
  before it levelled: a 54° plate's force leans back so). Levelled to 0°, 10°, 20° and 30° of
  incidence and over the centre of mass (45.2°): 0, 8, 7; 0, 16, 36; 5, 54, 102; 2, 33, 57.
  Levelled, onto lines leaning back 14° and 27° (35.8°, 26.5°): fewer (0, 0, 0 at 0°; 0, 0, 5 at
  10°); past it, at 60° (0.22 m ahead), 0, 9, 42.
- Glub: 0, 0, 0 as modelled; 0, 0, 16 leaning; levelled to 20° and over the centre of mass
  (49.3°): 1, 13, 21.
- Alpaking, its wings over its weight as modelled: 0, 3, 19 as modelled; levelled and unswept, at
  any incidence of 0–30°, at most 0, 0, 2; levelled to 20° and swept 10°, 20°, 30° and 45°
  forward (0.11–0.66 m ahead of the centre of mass): 0, 0, 3; 0, 9, 24; 44, 111, 155; 25, 111,
  184; square (32.8°, 0.47 m ahead), as built: 51, 128, 179. Why a wing swept back flies worse
  is likely its centre of area behind the feather hinge, whose soft servo its load twists nose
  down; not measured.

The turned wing is then the creature's wing at rest: its flap and feather hinges are set from it
(the sweep's turn them with it, as if it were a joint at the shoulder before them), its servos
too, and the bake turns the wing's bones by the whole turn (`flown_turn`), so
that the animation shows the wings where they flew.

In the body frame, like the rest of the build, with portable arithmetic: the same bits on every
CPU (portable_linalg; the level's turn is built from its cosine and sine, found without a
trigonometric function but portable_math.sin).
"""

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..flight import portable_math
from .portable_linalg import dot, matmul, norm, weighted_sum
from .spec import BodySpec, CreatureSpec

WINGS = ("wing_left", "wing_right")
SWEEP_LIMIT = math.radians(60.0)  # past this the wing folds against the head or the tail
# Of the span: the study's creature's centre of area is 0.08% of it ahead, Alpaking's 0.75% behind,
# Hywirl's 1.4% ahead; the study's creature's wings are square, Hywirl's 0.84% forward, Alpaking's 13% back.
BALANCED = 0.02
INCIDENCE = math.radians(20.0)  # a levelled wing's plate, nose up: the best of 0°, 10°, 20°, 30° (above)
FLYING_PITCH = math.radians(25.0)  # a wing pitched less than this from level is held as it flies
_BISECTIONS = 50  # the angle to below 1e-15 rad
_FORWARD = np.array([1.0, 0.0, 0.0])
_DEFINED = 1e-9  # m of a centre of mass from its shoulder, or sine of a span's angle to the plate's normal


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


def plate_pitch(body: BodySpec) -> float:
    """Radians a wing's plate is pitched nose up about its span (negative: down): the angle above
    the horizontal of its chord, the direction in the plate across the span, pointing forward.
    The plate's normal is DragSurface.plate_normal (drag.bluff_triangles' too). 0 for a wing with
    no span or chord to measure (its centre of mass at its shoulder, or on its normal)."""
    axes = _span_and_chord(body)
    return _rise(axes[1]) if axes else 0.0


def levelling_turn(body: BodySpec) -> NDArray[np.float64]:
    """The 3×3 rotation about a wing's span, through its shoulder, that pitches its plate to
    INCIDENCE nose up; the identity for a wing within FLYING_PITCH of level, or off the wings.
    Of the two turns that give the chord that rise, the smaller."""
    axes = _span_and_chord(body) if body.name in WINGS else ()
    if not axes or abs(_rise(axes[1])) <= FLYING_PITCH:
        return np.eye(3)
    span, chord = axes
    across = np.cross(span, chord)  # where the chord goes as the turn begins: c(φ) = c·cos φ + across·sin φ
    rise = float(portable_math.sin(INCIDENCE))
    # cos φ·c_z + sin φ·across_z = rise, with cos² + sin² = 1: a circle met by a line
    reach = float(chord[2] * chord[2] + across[2] * across[2])  # 1 − span_z²
    if reach <= rise * rise:  # a span within INCIDENCE of vertical: no turn about it pitches the chord so
        return np.eye(3)
    root = math.sqrt(reach - rise * rise)
    cosine, sine = max(((rise * chord[2] + sign * across[2] * root) / reach,
                        (rise * across[2] - sign * chord[2] * root) / reach) for sign in (1.0, -1.0))
    cross = np.array([[0.0, -span[2], span[1]], [span[2], 0.0, -span[0]], [-span[1], span[0], 0.0]])
    outer = span[:, None] * span[None, :]
    turn: NDArray[np.float64] = cosine * np.eye(3) + sine * cross + (1.0 - cosine) * outer  # Rodrigues
    return turn


def levelled(bodies: tuple[BodySpec, ...]) -> tuple[tuple[BodySpec, ...], dict[str, NDArray[np.float64]]]:
    """The bodies with each wing's plate pitched to INCIDENCE (levelling_turn), and each wing's turn."""
    turns = {body.name: levelling_turn(body) for body in bodies if body.name in WINGS}
    return tuple(_turned(body, turns[body.name]) if body.name in turns else body for body in bodies), turns


def balancing_sweep(bodies: tuple[BodySpec, ...]) -> tuple[float, bool]:
    """Radians forward that bring the wings square to the flight (straightening_sweep) and their centre
    of area over the centre of mass or ahead of it (centring_sweep): the larger of the two, and never
    back (wings ahead of the weight stay there), within SWEEP_LIMIT; and whether squaring decided it."""
    straight = straightening_sweep(bodies)
    sweep = max(straight, centring_sweep(bodies), 0.0)
    return sweep, sweep == straight


def straightening_sweep(bodies: tuple[BodySpec, ...]) -> float:
    """Radians forward (negative: back) that turn the wings square to the forward axis, their centres
    of mass level with their shoulders fore and aft, within ±SWEEP_LIMIT; 0 for wings within
    BALANCED × the span of it, or without two wings."""
    return _bisected(bodies, _span_ahead)


def centring_sweep(bodies: tuple[BodySpec, ...]) -> float:
    """Radians forward (negative: back) that bring the wings' centre of area over the centre of mass,
    within ±SWEEP_LIMIT; 0 for a creature within BALANCED × its span of it, or without two wings."""
    return _bisected(bodies, _ahead)


def _bisected(bodies: tuple[BodySpec, ...], ahead: Callable[[tuple[BodySpec, ...]], float]) -> float:
    """The sweep that makes `ahead` (m; it grows as the wings sweep forward) 0, by bisection."""
    if sum(body.name in WINGS for body in bodies) < 2 or abs(ahead(bodies)) <= BALANCED * _creature(bodies).span:
        return 0.0
    low, high = -SWEEP_LIMIT, SWEEP_LIMIT
    if ahead(swept(bodies, high)) <= 0:
        return high
    if ahead(swept(bodies, low)) >= 0:
        return low
    for _ in range(_BISECTIONS):  # forward sweep moves the wings forward over this range
        middle = 0.5 * (low + high)
        low, high = (middle, high) if ahead(swept(bodies, middle)) < 0 else (low, middle)
    return 0.5 * (low + high)


def rest_turn(body: str, sweep: float) -> NDArray[np.float64]:
    """The 3×3 rotation of a wing's sweep (the creature frame: about +z, so that a forward sweep
    turns the left wing, on +y, toward +x); identity off the wings."""
    if body not in WINGS or sweep == 0.0:
        return np.eye(3)
    angle = -sweep if body == "wing_left" else sweep
    sine = float(portable_math.sin(angle))
    cosine = float(portable_math.sin(angle + 0.5 * math.pi))
    return np.array([[cosine, -sine, 0.0], [sine, cosine, 0.0], [0.0, 0.0, 1.0]])


def flown_turn(spec: CreatureSpec, body: str) -> NDArray[np.float64]:
    """The 3×3 rotation that took a wing of `spec` from its modelled rest pose to the one it flies
    in (levelled, then swept), which the bake turns its bones by; the identity for a body built as
    modelled. A creature stored before wings were levelled was swept only."""
    turns = spec.source.get("wing_rest_turns", {})
    if body in turns:
        return np.asarray(turns[body], dtype=float).reshape(3, 3)
    return rest_turn(body, spec.wing_sweep)


def swept(bodies: tuple[BodySpec, ...], sweep: float) -> tuple[BodySpec, ...]:
    """The bodies with both wings turned `sweep` radians forward about their shoulder joints."""
    return tuple(_turned(body, rest_turn(body.name, sweep)) if body.name in WINGS else body for body in bodies)


def _ahead(bodies: tuple[BodySpec, ...]) -> float:
    """m the wings' centre of area lies ahead of the centre of mass (negative: behind)."""
    return centre_offset(bodies)[0]


def _span_ahead(bodies: tuple[BodySpec, ...]) -> float:
    """m the wings' centres of mass lie ahead of their shoulders, on the mean (negative: behind)."""
    wings = [body.com[0] for body in bodies if body.name in WINGS]
    return float(sum(wings) / len(wings))


def _span_and_chord(body: BodySpec) -> tuple[NDArray[np.float64], NDArray[np.float64]] | tuple[()]:
    """A wing's span (unit, shoulder to centre of mass) and chord (unit, in its plate across the
    span, forward), in the body frame; () where they are not defined (below _DEFINED)."""
    length = float(norm(body.com))
    if not length > _DEFINED:
        return ()
    span = body.com / length
    chord = np.cross(body.surface.plate_normal(), span)
    width = float(norm(chord))
    if not width > _DEFINED:
        return ()
    chord = chord / width
    return span, chord if dot(chord, _FORWARD) >= 0 else -chord


def _rise(direction: NDArray[np.float64]) -> float:
    """Radians a unit direction rises above the horizontal."""
    return math.asin(max(-1.0, min(1.0, float(direction[2]))))


def _turned(body: BodySpec, rotation: NDArray[np.float64]) -> BodySpec:
    """A body turned about its origin: its mass, drag and view geometry (points as rows, × Rᵀ)."""
    surface = replace(body.surface, centroids=matmul(body.surface.centroids, rotation.T),
                      normals=matmul(body.surface.normals, rotation.T))
    return replace(body, com=matmul(rotation, body.com), inertia=matmul(matmul(rotation, body.inertia), rotation.T),
                   vertices=matmul(body.vertices, rotation.T), surface=surface)


def _creature(bodies: tuple[BodySpec, ...]) -> CreatureSpec:
    """The bodies alone as a creature, for CreatureSpec's measures of them at rest (origins, span)."""
    return CreatureSpec(name="", bodies=bodies, joints=(), servos=(), creature_to_world=np.eye(4))
