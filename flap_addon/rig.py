"""The scene as plain arrays: an armature's bones and the meshes skinned to it.

This is what the Blender side reads (rest pose, world space) and what the
built-in paper creature produces, so that role detection and body building run
without Blender.
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Bone:
    """A bone in rest pose, world coordinates."""

    name: str
    parent: str | None
    head: np.ndarray
    tail: np.ndarray
    deform: bool = True


@dataclass(frozen=True)
class SkinnedMesh:
    """A mesh deformed by the armature, triangulated, in world coordinates.

    Weights are sparse (vertex, bone, weight) triples so a dense rig of many
    bones and a dense mesh of many vertices stay small.
    """

    name: str
    vertices: np.ndarray  # (N, 3) float
    triangles: np.ndarray  # (M, 3) int, counter-clockwise seen from outside
    weight_vertex: np.ndarray  # (K,) int, vertex index
    weight_bone: np.ndarray  # (K,) int, index into Rig.bones
    weight_value: np.ndarray  # (K,) float


@dataclass(frozen=True)
class Rig:
    """An armature and its skinned meshes.

    `up_hint` is the armature object's own +Z in world space: used only to tell
    left from right when no bone name says which side it is on.
    """

    name: str
    bones: tuple[Bone, ...]
    meshes: tuple[SkinnedMesh, ...]
    up_hint: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def bone_index(self) -> dict[str, int]:
        return {bone.name: i for i, bone in enumerate(self.bones)}
