"""The rig: the seam from the scene into the engine.

The scene as plain arrays, an armature's bones and the meshes skinned to it: what
the Blender side reads (rest pose, world space) and what the built-in paper
creature produces, so that role detection and body building run without Blender.
Beside them, what the engine makes of a rig for the Blender side: the creature
(`creature`), the inspection's lines, the MuJoCo export, and the paper creature's
asset for `flap.add_creature`. With `flap_addon.run_record` (the engine into the
.blend), this is all of the engine the glue uses; see docs/architecture.md.
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # the engine behind the seam, imported when used
    from .creature.build import CreatureSettings
    from .creature.paper_creature import CreatureAsset
    from .creature.spec import CreatureSpec

# The creature's five bodies, each made of the bones given that role.
ROLES = ("body", "head", "tail", "wing_left", "wing_right")
ROLE_LABELS = {
    "body": "Body",
    "head": "Head",
    "tail": "Tail",
    "wing_left": "Left wing",
    "wing_right": "Right wing",
}


@dataclass(frozen=True)
class Bone:
    """A bone in rest pose, world coordinates."""

    name: str
    parent: str | None
    head: NDArray[np.float64]
    tail: NDArray[np.float64]
    deform: bool = True


@dataclass(frozen=True)
class SkinnedMesh:
    """A mesh deformed by the armature, triangulated, in world coordinates.

    Weights are sparse (vertex, bone, weight) triples so a dense rig of many
    bones and a dense mesh of many vertices stay small.
    """

    name: str
    vertices: NDArray[np.float64]  # (N, 3)
    triangles: NDArray[np.int64]  # (M, 3), counter-clockwise seen from outside
    weight_vertex: NDArray[np.int64]  # (K,), vertex index
    weight_bone: NDArray[np.int64]  # (K,), index into Rig.bones
    weight_value: NDArray[np.float64]  # (K,)


@dataclass(frozen=True)
class Rig:
    """An armature and its skinned meshes.

    `up_hint` is the armature object's own +Z in world space: the up of a creature
    standing in its rest pose, and what tells left from right when no bone name says
    which side it is on. `axes` are its X, Y and Z in world space (columns), for a
    forward the user chooses along one of them (CreatureSettings.forward_axis).
    """

    name: str
    bones: tuple[Bone, ...]
    meshes: tuple[SkinnedMesh, ...]
    up_hint: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    axes: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))

    def bone_index(self) -> dict[str, int]:
        return {bone.name: i for i, bone in enumerate(self.bones)}


def creature(rig: Rig, settings: "CreatureSettings", overrides: dict[str, str] | None = None) -> "CreatureSpec":
    """The creature a rig makes: bodies, joints, servos and drag triangles (`overrides`: role ->
    the bone whose chain makes it, beside detection), checked stable (flight/stability.py); a
    RigError or MeshError names what is at fault, a SpecError the joint that would blow up."""
    from .creature.build import build_creature
    from .flight.stability import check_stable

    spec = build_creature(rig, settings, overrides)
    check_stable(spec)
    return spec


def inspection(spec: "CreatureSpec") -> list[str]:
    """What was found in the rig, as lines a person reads: a headline, then the details."""
    from .creature.inspection import summary_lines

    return summary_lines(spec)


def export_mjcf(spec: "CreatureSpec", xml_path: Path) -> dict[str, Path]:
    """`<name>.xml` (MJCF), `<name>.drag.npz` and `<name>.creature.npz`, for MuJoCo's own viewer
    and the command line (needs the mujoco module)."""
    from .flight.mujoco_model import export_model

    return export_model(spec, xml_path)


def paper_asset() -> "CreatureAsset":
    """The study's creature as mesh, bones and vertex groups, for `flap.add_creature`."""
    from .creature.paper_creature import paper_asset as asset

    return asset()
