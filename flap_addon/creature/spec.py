"""The creature spec: the seam between Blender and the engine.

Plain arrays and numbers (bodies, joints, servos, drag triangles in body
frames), saved as a versioned .npz with a JSON header and no pickle, so the
same creature runs inside Blender, in a child process, from the command line
or on a farm.

Frames: the creature frame has x forward (toward the head), y left, z up, its
origin at the torso's centre of mass; every body's axes are parallel to it at
rest. `creature_to_world` maps it to the Blender scene the rig came from.
"""

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from ..archive import read_arrays
from ..atomic import write_atomically
from ..errors import SpecError
from ..schema import COUNT, FINITE, NON_NEGATIVE, OBJECT, POINT, POSITIVE, TEXT, TEXTS, Listing, Nullable, Record, check
from .mass_properties import area_vectors
from .portable_linalg import norm, sum_of_outer_products, symmetric_eigen

SPEC_VERSION = 1
SPEC_FORMAT = "flap-creature"
MAX_WING_SWEEP = 1.5708  # radians, a quarter turn: past it a wing would point along the torso


@dataclass(frozen=True)
class DragSurface:
    """Per-triangle drag data in the body frame.

    `closed` marks triangles of a closed surface (a solid), whose far side is
    part of the same body; open sheets are single-sided membranes.
    """

    centroids: NDArray[np.float64]  # (T, 3)
    normals: NDArray[np.float64]  # (T, 3), unit, outward
    areas: NDArray[np.float64]  # (T,)
    closed: NDArray[np.bool_]  # (T,)

    @classmethod
    def of_triangles(cls, corners: NDArray[np.float64], closed: NDArray[np.bool_]) -> "DragSurface":
        """Centroids, unit normals and areas of triangles (T, 3, 3), counter-clockwise seen from
        outside; the length without BLAS, so that a creature builds to the same bits on any CPU."""
        doubled = area_vectors(corners)
        areas = 0.5 * norm(doubled)
        return cls(centroids=corners.mean(axis=1), normals=doubled / (2 * areas[:, None]), areas=areas,
                   closed=closed)

    @property
    def count(self) -> int:
        return len(self.areas)

    def plate_normal(self) -> NDArray[np.float64]:
        """The axis most of the area faces (unit, either way): the top eigenvector of Σ A·n·nᵀ,
        a wing's plate normal however its triangles are folded or closed."""
        _, axes = symmetric_eigen(sum_of_outer_products(self.normals * self.areas[:, None], self.normals))
        normal: NDArray[np.float64] = axes[:, 2]
        return normal


@dataclass(frozen=True)
class BodySpec:
    name: str  # one of roles.ROLES
    bones: tuple[str, ...]
    parent: str | None
    pos: NDArray[np.float64]  # (3,) origin in the parent's frame (creature frame for the torso)
    mass: float
    com: NDArray[np.float64]  # (3,) in this body's frame
    inertia: NDArray[np.float64]  # (3, 3) about com, this body's axes
    mass_model: str  # "solid", "shell" or "solid + shell"
    vertices: NDArray[np.float64]  # (V, 3) in this body's frame, for viewing
    faces: NDArray[np.int64]  # (F, 3) into vertices; the kept triangles
    surface: DragSurface


@dataclass(frozen=True)
class JointSpec:
    name: str
    body: str
    kind: str  # "flap", "feather", "pitch" or "yaw"
    axis: NDArray[np.float64]  # (3,) unit, in the body's frame at rest
    range: tuple[float, float]  # radians
    stiffness: float = 0.0  # N·m/rad
    damping: float = 0.0  # N·m·s/rad
    armature: float = 0.0  # kg·m²


@dataclass(frozen=True)
class ServoSpec:
    """A position servo on a joint; force_limit 0 means unlimited."""

    name: str
    joint: str
    kp: float
    kv: float
    force_limit: float


@dataclass(frozen=True)
class CreatureSpec:
    name: str
    bodies: tuple[BodySpec, ...]
    joints: tuple[JointSpec, ...]
    servos: tuple[ServoSpec, ...]
    creature_to_world: NDArray[np.float64]  # (4, 4)
    settings: dict[str, Any] = field(default_factory=dict)  # the CreatureSettings it was built with
    source: dict[str, Any] = field(default_factory=dict)  # armature, meshes, role -> bones, how found
    dropped: dict[str, int] = field(default_factory=dict)  # reason -> count
    warnings: tuple[str, ...] = ()
    version: int = SPEC_VERSION

    def body(self, name: str) -> BodySpec:
        return next(b for b in self.bodies if b.name == name)

    @property
    def total_mass(self) -> float:
        return float(sum(b.mass for b in self.bodies))

    @property
    def triangle_count(self) -> int:
        return sum(b.surface.count for b in self.bodies)

    @property
    def scene_scale(self) -> float:
        """Simulated metres per scene metre (CreatureSettings.physical_span; 1: the rig's own size)."""
        return float(self.source.get("scene_scale", 1.0))

    @property
    def span(self) -> float:
        """Tip to tip along the creature's left-right axis, in the rest pose."""
        lateral = [self.in_creature_frame(b, b.vertices)[:, 1] for b in self.bodies if len(b.vertices)]
        lateral = np.concatenate(lateral)
        return float(lateral.max() - lateral.min())

    @property
    def wing_sweep(self) -> float:
        """Radians the wings were turned forward at their shoulders when built (CreatureSettings.wing_sweep
        "balance", creature/wing_sweep.py; negative: back): the bake turns their bones by it. 0: as modelled."""
        return float(self.source.get("wing_sweep", 0.0))

    def root_bones(self) -> dict[str, str]:
        """Body -> the root bone of its chain (its joint is that bone's head), the torso aside."""
        roots = self.source.get("roots", {})
        return {body.name: roots.get(body.name, body.bones[0]) for body in self.bodies if body.name != "body"}

    def body_origin(self, body: BodySpec) -> NDArray[np.float64]:
        """A body's origin in the creature frame (at rest)."""
        origin = np.zeros(3)
        chain: BodySpec | None = body
        while chain is not None:
            origin = origin + chain.pos
            chain = self.body(chain.parent) if chain.parent else None
        return origin

    def in_creature_frame(self, body: BodySpec, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Points given in a body's frame, in the creature frame (at rest)."""
        return points + self.body_origin(body)

    def save(self, path: Path | str) -> Path:
        """Write the spec atomically (a half-written file never replaces a good one)."""
        return write_atomically(Path(path), self.write)

    def to_bytes(self) -> bytes:
        """The spec's .npz as bytes, to store in a record or send to another process."""
        buffer = io.BytesIO()
        self.write(buffer)
        return buffer.getvalue()

    def write(self, stream: BinaryIO) -> None:
        """The spec's .npz into an open binary stream."""
        arrays = {"creature_to_world": self.creature_to_world}
        bodies = []
        for body in self.bodies:
            prefix = f"body/{body.name}/"
            for key in ("pos", "com", "inertia", "vertices", "faces"):
                arrays[prefix + key] = getattr(body, key)
            for key in ("centroids", "normals", "areas", "closed"):
                arrays[prefix + key] = getattr(body.surface, key)
            bodies.append({"name": body.name, "bones": list(body.bones), "parent": body.parent,
                           "mass": body.mass, "mass_model": body.mass_model})
        joints = [{**j.__dict__, "axis": [float(x) for x in j.axis], "range": list(j.range)} for j in self.joints]
        header = {"format": SPEC_FORMAT, "version": self.version, "name": self.name, "bodies": bodies,
                  "joints": joints, "servos": [s.__dict__ for s in self.servos], "settings": self.settings,
                  "source": self.source, "dropped": self.dropped, "warnings": list(self.warnings)}
        arrays["header"] = np.array(json.dumps(header))
        np.savez(stream, **arrays)

    @classmethod
    def load(cls, path: Path | str | BinaryIO) -> "CreatureSpec":
        """A spec file, checked whole (its header field by field, every array's type, shape and
        finiteness), or a SpecError saying what is wrong with it."""
        named = f"'{path}'" if isinstance(path, (str, Path)) else "(the stored one)"
        arrays = read_arrays(path, lambda why: SpecError(f"Cannot read creature spec {named} ({why}): export it "
                                                         "again"))
        if "header" not in arrays:
            raise SpecError(f"{named} is not a Flap creature spec (no header)")
        try:
            header = json.loads(str(arrays["header"]))
        except ValueError as error:
            raise SpecError(f"Cannot read creature spec {named}: its header is not JSON ({error})") from error
        if not isinstance(header, dict) or header.get("format") != SPEC_FORMAT:
            raise SpecError(f"{named} is not a Flap creature spec")
        if header.get("version") != SPEC_VERSION:
            raise SpecError(f"Creature spec {named} has version {header.get('version')}; this Flap "
                            f"reads version {SPEC_VERSION}: export it again from Blender")
        where = f"Creature spec {named}"
        check(header, _HEADER, f"{where}:", SpecError)
        found = _Arrays(arrays, where)
        bodies = []
        for body in header["bodies"]:
            prefix = f"body/{body['name']}/"
            triangles = len(found.get(prefix + "areas", (None,), "f"))
            surface = DragSurface(found.get(prefix + "centroids", (triangles, 3), "f"),
                                  found.get(prefix + "normals", (triangles, 3), "f"),
                                  found.get(prefix + "areas", (triangles,), "f"),
                                  found.get(prefix + "closed", (triangles,), "b"))
            vertices = found.get(prefix + "vertices", (None, 3), "f")
            faces = found.get(prefix + "faces", (None, 3), "i")
            if faces.size and not (0 <= faces.min() and faces.max() < len(vertices)):
                raise SpecError(f"{where}: the faces of body '{body['name']}' name vertices it "
                                "does not have")
            bodies.append(BodySpec(name=body["name"], bones=tuple(body["bones"]), parent=body["parent"],
                                   pos=found.get(prefix + "pos", (3,), "f"), mass=body["mass"],
                                   com=found.get(prefix + "com", (3,), "f"),
                                   inertia=found.get(prefix + "inertia", (3, 3), "f"), mass_model=body["mass_model"],
                                   vertices=vertices, faces=faces, surface=surface))
        joints = tuple(JointSpec(**{**j, "axis": np.array(j["axis"], dtype=float), "range": tuple(j["range"])})
                       for j in header["joints"])
        spec = cls(name=header["name"], bodies=tuple(bodies), joints=joints,
                   servos=tuple(ServoSpec(**s) for s in header["servos"]),
                   creature_to_world=found.get("creature_to_world", (4, 4), "f"), settings=header["settings"],
                   source=header["source"], dropped=header["dropped"], warnings=tuple(header["warnings"]),
                   version=header["version"])
        _check_links(spec, where)
        return spec


class _Arrays:
    """A spec file's arrays, each taken only with the dtype kind and shape it must have, finite."""

    def __init__(self, arrays: dict[str, NDArray[Any]], where: str):
        self.arrays, self.where = arrays, where

    def get(self, key: str, shape: tuple[int | None, ...], kind: str) -> NDArray[Any]:
        array = self.arrays.get(key)
        if array is None:
            raise SpecError(f"{self.where} lacks its array '{key}'")
        fits = array.ndim == len(shape) and all(want is None or have == want for have, want in zip(array.shape, shape))
        if array.dtype.kind != kind and not (kind == "f" and array.dtype.kind == "i"):
            fits = False
        if not fits:
            wanted = " × ".join("any" if want is None else str(want) for want in shape)
            raise SpecError(f"{self.where}: array '{key}' must be {wanted} of {_KINDS[kind]}, not {array.shape} "
                            f"of {array.dtype}")
        if kind == "f" and not np.isfinite(array).all():
            raise SpecError(f"{self.where}: array '{key}' is not finite")
        return array


def _check_links(spec: CreatureSpec, where: str) -> None:
    """Every parent, joint body and servo joint names one the spec has, the torso first."""
    bodies = [body.name for body in spec.bodies]
    joints = {joint.name for joint in spec.joints}
    if not bodies or spec.bodies[0].parent is not None or len(set(bodies)) != len(bodies):
        raise SpecError(f"{where}: its bodies must be distinct, the first (the torso) without a parent")
    for at, body in enumerate(spec.bodies[1:], 1):
        if body.parent not in bodies[:at]:
            raise SpecError(f"{where}: body '{body.name}' has parent '{body.parent}', which is not a body before it")
    for joint in spec.joints:
        if joint.body not in bodies:
            raise SpecError(f"{where}: joint '{joint.name}' moves body '{joint.body}', which it does not have")
    sweep = spec.source.get("wing_sweep", 0.0)
    if isinstance(sweep, bool) or not isinstance(sweep, (int, float)) or not abs(sweep) <= MAX_WING_SWEEP:
        raise SpecError(f"{where}: its wing sweep ({sweep!r}) must be a number of radians within ±{MAX_WING_SWEEP:.3g}")
    _check_wing_turns(spec.source.get("wing_rest_turns", {}), where)
    for servo in spec.servos:
        if servo.joint not in joints:
            raise SpecError(f"{where}: servo '{servo.name}' drives joint '{servo.joint}', which it does not have")


def _check_wing_turns(turns: object, where: str) -> None:
    """A stored wing's rest turn is a rotation (9 numbers, orthonormal, not a mirror), or a SpecError."""
    if not isinstance(turns, dict):
        raise SpecError(f"{where}: its wing rest turns ({turns!r}) must map wings to rotations")
    for name, turn in turns.items():
        wrong = f"{where}: the rest turn of '{name}' ({turn!r}) must be a rotation: 9 numbers, row by row"
        if _NINE.problem(turn) is not None:
            raise SpecError(wrong)
        matrix = np.asarray(turn, dtype=float).reshape(3, 3)
        if not np.allclose(matrix @ matrix.T, np.eye(3), atol=1e-9) or not np.linalg.det(matrix) > 0:
            raise SpecError(wrong)


_NINE = Listing(FINITE, length=9)


_KINDS = {"f": "numbers", "i": "whole numbers", "b": "booleans"}
_HEADER = Record({
    "format": TEXT, "version": COUNT, "name": TEXT,
    "bodies": Listing(Record({"name": TEXT, "bones": TEXTS, "parent": Nullable(TEXT), "mass": POSITIVE,
                              "mass_model": TEXT}, name="a body"), wanted="a list of bodies"),
    "joints": Listing(Record({"name": TEXT, "body": TEXT, "kind": TEXT, "axis": POINT,
                              "range": Listing(FINITE, length=2, wanted="two finite numbers (low, high)"),
                              "stiffness": NON_NEGATIVE, "damping": NON_NEGATIVE, "armature": NON_NEGATIVE},
                             name="a joint"), wanted="a list of joints"),
    "servos": Listing(Record({"name": TEXT, "joint": TEXT, "kp": NON_NEGATIVE, "kv": NON_NEGATIVE,
                              "force_limit": NON_NEGATIVE}, name="a servo"), wanted="a list of servos"),
    "settings": OBJECT, "source": OBJECT, "dropped": OBJECT, "warnings": TEXTS,
}, name="a creature spec header")
