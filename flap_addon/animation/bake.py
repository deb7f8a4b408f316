"""A champion's flight as a rig's motion, frame by frame: what `flap.bake` keys.

The flight is flown again with every body's pose recorded after every physics
substep (`FlightSimulator.evaluate(..., poses=True)`), then sampled at the scene's
frame rate: frame k is at k/fps s. A frame on the substep grid (24, 30, 48, 60, 120
fps at 240 Hz) takes the recorded pose as it is; one between two substeps lerps
their positions and slerps their rotations.

The rig moves as the bodies do:
- the armature object rigidly with the torso: M(t) = T_torso(t) · A, where
  A = creature_to_world⁻¹ · M_rest maps armature space to the creature frame (M_rest,
  the armature's world matrix when the creature was read, may carry a uniform scale;
  if the armature has moved since, A is fitted to the root bones' heads instead);
- the root bone of every other body (its joint is that bone's head) by the body's
  rotation relative to the torso, written in armature space and then in the bone's own
  rest frame: a pose-bone rotation, the bone's location staying zero. The other bones
  of each body stay at rest and follow their root.

Nothing here imports bpy; anything not finite is refused (`BakeError`), so a NaN never
reaches Blender, and so is a flight that failed or exploded (a body faster than the
flight's `speed_limit`): a failure is never keyed. A flight that ends at once (the
creature fell in its first control step) still bakes, as few frames as it flew. A bake's
size is bounded and checked before anything is flown (`check_bake_size`): the frames
times the bodies keyed, and the last frame, which Blender must be able to have (the
flight's duration is bounded by the settings, limits.py).
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..creature import wing_sweep
from ..creature.spec import CreatureSpec
from ..errors import FlapError
from ..flight.simulator import Evaluation, FlightSimulator, Poses
from ..presets import RunSettings
from .quaternions import conjugate, continuous, matrix_quaternion, multiply, normalized, quaternion_matrix, slerp

TORSO = "body"
_ON_GRID = 1e-6  # substeps: a frame time this close to a substep is that substep

# The limits of a bake, each with its reason (README, "Limits").
MAX_FRAME = 1_048_574  # Blender's last frame (MAXFRAME): no key, scene or timeline goes past it
# A body-frame is about five keyframes (some 400 bytes in Blender and in the .blend):
# 300,000 of them is 120 MB, the longest flight (limits.py, 600 s) of the paper's five
# bodies at 100 fps. The flight's duration is bounded by the settings themselves.
MAX_BODY_FRAMES = 300_000


class BakeError(FlapError):
    """The flight cannot become keys (a failed simulation, a value that is not finite)."""


@dataclass(frozen=True)
class BakedMotion:
    """Per scene frame: the armature object's world matrix and the root bones' rotations."""

    fps: float
    times: NDArray[np.float64]  # (frames,) s, k/fps
    armature: NDArray[np.float64]  # (frames, 4, 4) the armature object's world matrix
    bones: dict[str, NDArray[np.float64]]  # root bone -> (frames, 4) pose rotation w x y z, sign-continuous
    rest_bones: tuple[str, ...]  # the creature's other bones: keyed at rest
    evaluation: Evaluation  # the flight flown again (fitness, airborne, steps); without its poses
    flown: float  # s flown above the floor (the whole duration when airborne)

    @property
    def frames(self) -> int:
        return len(self.times)


def bake_motion(spec: CreatureSpec, settings: RunSettings, genome: ArrayLike, fps: float, armature_world: ArrayLike,
                bone_rest: Mapping[str, ArrayLike], threads: int = 1, first_frame: int = 0) -> BakedMotion:
    """Fly `genome` once under `settings` and sample the rig's motion at `fps`, the first
    sample keyed at `first_frame` (checked with `check_bake_size` before flying).

    `armature_world` is the armature's world matrix at rest (as when the creature was
    read), `bone_rest` each root bone's rest `matrix_local` (armature space), 4x4 each.
    """
    check_bake_size(spec, settings, fps, first_frame)
    genome = np.asarray(genome, float)
    if not np.isfinite(genome).all():
        raise BakeError("The champion's genome is not finite")
    simulator = FlightSimulator(spec, settings.flight, capacity=1, threads=threads)
    evaluation = simulator.evaluate(genome, poses=True)
    if evaluation.exploded[0]:
        raise BakeError(f"The champion's flight exploded in the simulation: after {int(evaluation.steps[0])} "
                        f"control steps a body moved faster than {settings.flight.speed_limit:g} m/s (the "
                        "flight's speed_limit), which no flight does; the creature is numerically unstable: "
                        "nothing to bake")
    if evaluation.failed[0]:
        raise BakeError(f"The champion's flight failed in the simulation (its state or controls stopped "
                        f"being finite after {int(evaluation.steps[0])} control steps): nothing to bake")
    poses = evaluation.poses
    assert poses is not None  # flown with poses=True
    positions, orientations = sample_poses(poses, 0, fps)
    armature, bones = rig_motion(spec, positions, orientations, armature_world, bone_rest)
    rest = tuple(bone for body in spec.bodies for bone in body.bones if bone not in bones)
    flown = (int(poses.samples[0]) - 1) * poses.timestep
    return BakedMotion(float(fps), np.arange(len(positions)) / fps, armature, bones, rest,
                       replace(evaluation, poses=None), flown)


def check_bake_size(spec: CreatureSpec, settings: RunSettings, fps: float, first_frame: int = 0) -> None:
    """Refuse a bake past the limits above, before anything is flown: a whole flight's
    frames (one that falls early has fewer) from `first_frame` at `fps`."""
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise BakeError(f"The frame rate must be a positive number, not {fps}")
    duration = settings.flight.duration  # at most limits.py's: RunSettings refuses longer flights
    frames = frame_count(duration, fps)
    bodies = len(spec.bodies)
    if frames * bodies > MAX_BODY_FRAMES:
        raise BakeError(f"A {duration:g} s flight at the scene's {fps:g} fps is {frames} frames of {bodies} bodies; "
                        f"at most {MAX_BODY_FRAMES} body-frames are baked (each is about five keyframes, some "
                        f"400 bytes in Blender and in the .blend): lower the scene's frame rate to at most "
                        f"{_fps_for(MAX_BODY_FRAMES // bodies, duration):g} fps")
    last = first_frame + frames - 1
    if last > MAX_FRAME:
        raise BakeError(f"A {duration:g} s flight at {fps:g} fps from frame {first_frame} would end at frame "
                        f"{last}, past Blender's last frame {MAX_FRAME}: set the scene's start frame to at most "
                        f"{MAX_FRAME - frames + 1}")


def _fps_for(frames: int, duration: float) -> float:
    """The highest whole frame rate giving at most `frames` frames over `duration`."""
    return float(max(math.floor((frames - 1) / duration), 1))


def frame_count(duration: float, fps: float) -> int:
    """Frames at k/fps that fit in [0, duration]."""
    return int(math.floor(duration * fps + _ON_GRID)) + 1


def sample_poses(poses: Poses, creature: int, fps: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One creature's body poses at k/fps over the samples it flew: (frames, bodies, 3), (…, 4)."""
    flown = int(poses.samples[creature])
    position = poses.position[:flown, creature]
    orientation = poses.orientation[:flown, creature]
    _require_finite("The simulated body poses", position, orientation)
    frames = frame_count((flown - 1) * poses.timestep, fps)
    at = np.arange(frames) * (1.0 / poses.timestep) / fps  # in substeps
    nearest = np.rint(at)
    at = np.where(np.abs(at - nearest) < _ON_GRID, nearest, at)
    lower = np.minimum(np.floor(at).astype(int), flown - 1)
    fraction = at - lower
    upper = np.minimum(lower + 1, flown - 1)
    between = fraction > 0
    sampled_position = position[lower].copy()
    sampled_orientation = orientation[lower].copy()
    if between.any():
        f = fraction[between][:, None, None]
        a, b = lower[between], upper[between]
        sampled_position[between] = position[a] + f * (position[b] - position[a])
        sampled_orientation[between] = slerp(orientation[a], orientation[b], f)
    return sampled_position, sampled_orientation


def rig_motion(spec: CreatureSpec, positions: NDArray[np.float64], orientations: NDArray[np.float64],
               armature_world: ArrayLike,
               bone_rest: Mapping[str, ArrayLike]) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """(armature world matrices (frames, 4, 4), root bone -> pose rotations (frames, 4)).

    `positions`, `orientations`: world poses of the spec's bodies, (frames, bodies, 3|4).
    """
    to_creature = armature_to_creature(spec, armature_world, bone_rest)  # A
    scale = np.cbrt(np.linalg.det(to_creature[:3, :3]))
    names = [body.name for body in spec.bodies]
    torso = names.index(TORSO)
    torso_rotation = quaternion_matrix(orientations[:, torso])
    armature = np.zeros((len(positions), 4, 4))
    # simulated world -> scene: the creature flown at another size comes back at the rig's
    armature[:, :3, :3] = torso_rotation @ to_creature[:3, :3] / spec.scene_scale
    armature[:, :3, 3] = (positions[:, torso] + (torso_rotation @ to_creature[:3, 3])) / spec.scene_scale
    armature[:, 3, 3] = 1.0
    creature_in_armature = matrix_quaternion(to_creature[:3, :3].T / scale)  # creature axes -> armature
    relative_torso = conjugate(orientations[:, torso])
    bones = {}
    for body, bone in spec.root_bones().items():
        rest = np.asarray(bone_rest[bone], float)
        rest_rotation = rest[:3, :3] / np.linalg.norm(rest[:3, :3], axis=0)
        # armature -> bone rest frame, after creature -> armature
        to_bone = multiply(conjugate(matrix_quaternion(rest_rotation)), creature_in_armature)
        relative = multiply(relative_torso, orientations[:, names.index(body)])  # in the torso's frame
        turn = wing_sweep.flown_turn(spec, body) if body in wing_sweep.WINGS else None
        if turn is not None and not np.array_equal(turn, np.eye(3)):  # the bone as modelled, the body as turned
            relative = multiply(relative, matrix_quaternion(turn))
        bones[bone] = continuous(normalized(multiply(multiply(to_bone, relative), conjugate(to_bone))))
    _require_finite("The baked motion", armature, *bones.values())
    return armature, bones


def armature_to_creature(spec: CreatureSpec, armature_world: ArrayLike,
                         bone_rest: Mapping[str, ArrayLike]) -> NDArray[np.float64]:
    """A, the map from armature space to the creature frame (4x4, may scale uniformly).

    creature_to_world⁻¹ · S · armature_world (S: the spec's scene_scale, from the scene into the
    simulated world) while the armature stands where it stood when
    the creature was read. If it has moved since (an earlier bake or preview animates it,
    or it was placed elsewhere), A is fitted instead to the root bones' heads, which the
    spec holds in the creature frame (each body's joint): the same A, whatever the
    armature's placement now. Bones moved relative to each other since are refused.
    """
    armature_world = np.asarray(armature_world, float)
    _require_finite("The armature's world matrix", armature_world)
    if not np.linalg.det(armature_world[:3, :3]) > 1e-18:
        raise BakeError("The armature's world matrix is singular or mirrored: apply its scale first")
    roots = spec.root_bones()
    for body, bone in roots.items():
        if bone not in bone_rest:
            raise BakeError(f"No rest matrix for bone '{bone}' (the root of the {body} body)")
        _require_finite(f"Bone '{bone}''s rest matrix", np.asarray(bone_rest[bone], float))
    heads = np.array([np.asarray(bone_rest[bone], float)[:3, 3] for bone in roots.values()])
    joints = np.array([spec.body_origin(spec.body(body)) for body in roots])
    size = max(float(np.ptp(joints, axis=0).max()), 1e-9)

    def misfit(a: NDArray[np.float64]) -> float:
        return float(np.abs(heads @ a[:3, :3].T + a[:3, 3] - joints).max())

    to_simulated = np.diag([spec.scene_scale] * 3 + [1.0])  # the scene -> the simulated world (it was built there)
    candidate: NDArray[np.float64] = np.linalg.inv(np.asarray(spec.creature_to_world, float)) @ to_simulated @ armature_world
    if misfit(candidate) <= 1e-6 * size:
        return candidate
    fitted = _similarity(heads, joints)
    if fitted is None:
        return candidate  # the joints lie on a line: nothing better to go by
    if misfit(fitted) > 1e-4 * size:
        raise BakeError(f"The bones' heads moved relative to each other since the run was evolved "
                        f"(by up to {misfit(fitted):.3g} m): evolve the creature again")
    return fitted


def _similarity(source: NDArray[np.float64], target: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The rotation, uniform scale and translation taking source points nearest to target
    points (Umeyama), as 4x4; None if the source points lie on a line."""
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    a, b = source - source_mean, target - target_mean
    u, spread, vt = np.linalg.svd(b.T @ a / len(a))
    if len(a) < 3 or spread[1] <= 1e-9 * max(spread[0], 1e-300):
        return None
    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0])
    rotation = u @ sign @ vt
    scale = float(np.trace(np.diag(spread) @ sign) / (a * a).sum(axis=1).mean())
    result = np.eye(4)
    result[:3, :3] = scale * rotation
    result[:3, 3] = target_mean - scale * rotation @ source_mean
    return result


def _require_finite(what: str, *arrays: ArrayLike) -> None:
    for array in arrays:
        if not np.isfinite(array).all():
            raise BakeError(f"{what} is not finite: nothing was keyed")
