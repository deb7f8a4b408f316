"""The study's creature as an ordinary rigged asset: five boxes, one skinned mesh.

Torso, head, tail and two thin wings spreading 2.4 m tip to tip, about 2.1 kg
at balsa density. Modelled the Blender way (facing -Y, Z up, left wing on +X),
so `flap.add_creature` builds exactly this mesh and the engine's built-in
creature is read from the same numbers.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..rig import Bone, Rig, SkinnedMesh

NAME = "FlapCreature"
RIG_NAME = NAME + "Rig"  # the armature's, and so the built-in creature's (champion.json's "creature")
SPAN = 2.4
_HALF_SPAN = SPAN / 2
_TORSO_HALF = np.array([0.065, 0.30, 0.055])
_PARTS = (
    # bone, box corner min, box corner max, quads along x, y, z
    ("body", -_TORSO_HALF, _TORSO_HALF, (1, 4, 1)),
    ("head", (-0.05, -0.46, -0.05), (0.05, -0.30, 0.05), (1, 1, 1)),
    ("tail", (-0.12, 0.30, -0.01), (0.12, 0.60, 0.01), (2, 2, 1)),
    ("wing.L", (0.065, -0.20, -0.005), (_HALF_SPAN, 0.20, 0.005), (12, 3, 1)),
    ("wing.R", (-_HALF_SPAN, -0.20, -0.005), (-0.065, 0.20, 0.005), (12, 3, 1)),
)
Point = tuple[float, float, float]
_BONES: tuple[tuple[str, str | None, Point, Point], ...] = (
    # name, parent, head, tail
    ("body", None, (0.0, 0.30, 0.0), (0.0, -0.30, 0.0)),
    ("head", "body", (0.0, -0.30, 0.0), (0.0, -0.46, 0.0)),
    ("tail", "body", (0.0, 0.30, 0.0), (0.0, 0.60, 0.0)),
    ("wing.L", "body", (0.065, 0.0, 0.0), (_HALF_SPAN, 0.0, 0.0)),
    ("wing.R", "body", (-0.065, 0.0, 0.0), (-_HALF_SPAN, 0.0, 0.0)),
)


@dataclass(frozen=True)
class CreatureAsset:
    """Mesh (quads), bones and vertex groups, ready for Blender or the engine."""

    vertices: NDArray[np.float64]  # (N, 3)
    quads: NDArray[np.int64]  # (F, 4), counter-clockwise seen from outside
    bones: tuple[tuple[str, str | None, Point, Point], ...]  # name, parent, head, tail
    vertex_groups: dict[str, NDArray[np.int64]]  # bone name -> vertex indices, weight 1
    name: str = NAME  # the mesh's; the armature's is name + "Rig"

    def triangles(self) -> NDArray[np.int64]:
        """Each quad split along its 0-2 diagonal, as Blender's loop triangles do."""
        q = self.quads
        triangles: NDArray[np.int64] = (
            np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]).reshape(2, -1, 3).transpose(1, 0, 2).reshape(-1, 3))
        return triangles


def paper_asset() -> CreatureAsset:
    vertices: list[NDArray[np.float64]] = []
    quads: list[NDArray[np.int64]] = []
    groups: dict[str, NDArray[np.int64]] = {}
    for bone, lo, hi, divisions in _PARTS:
        box_vertices, box_quads = _box(np.asarray(lo, float), np.asarray(hi, float), divisions)
        start = sum(len(v) for v in vertices)
        vertices.append(box_vertices)
        quads.append(box_quads + start)
        groups[bone] = np.arange(start, start + len(box_vertices))
    return CreatureAsset(np.concatenate(vertices), np.concatenate(quads), _BONES, groups)


def paper_rig(origin: ArrayLike = (0.0, 0.0, 0.0)) -> Rig:
    """The paper creature as the engine sees a scene: rest pose, world space."""
    asset = paper_asset()
    offset = np.asarray(origin, float)
    names = [bone[0] for bone in asset.bones]
    bones = tuple(Bone(name, parent, np.asarray(head, float) + offset, np.asarray(tail, float) + offset)
                  for name, parent, head, tail in asset.bones)
    weight_vertex = np.concatenate(list(asset.vertex_groups.values()))
    weight_bone = np.concatenate([np.full(len(v), names.index(b)) for b, v in asset.vertex_groups.items()])
    mesh = SkinnedMesh(NAME, asset.vertices + offset, asset.triangles(), weight_vertex, weight_bone,
                       np.ones(len(weight_vertex)))
    return Rig(RIG_NAME, bones, (mesh,))


def _box(lo: NDArray[np.float64], hi: NDArray[np.float64],
         divisions: tuple[int, int, int]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A closed box surface, each face a grid of quads, shared vertices welded."""
    vertices: list[NDArray[np.float64]] = []
    faces: list[NDArray[np.int64]] = []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for side, value in ((-1, lo[axis]), (1, hi[axis])):
            nu, nv = divisions[u], divisions[v]
            su, sv = np.linspace(lo[u], hi[u], nu + 1), np.linspace(lo[v], hi[v], nv + 1)
            grid = np.zeros((nu + 1, nv + 1, 3))
            grid[..., axis] = value
            grid[..., u], grid[..., v] = np.meshgrid(su, sv, indexing="ij")
            start = sum(len(g) for g in vertices)
            vertices.append(grid.reshape(-1, 3))
            index = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1) + start
            a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
            face = np.stack([a, b, c, d], axis=-1).reshape(-1, 4)
            faces.append(face if side > 0 else face[:, ::-1])
    points, quads = np.concatenate(vertices), np.concatenate(faces)
    welded, inverse = np.unique(np.round(points, 9), axis=0, return_inverse=True)
    return welded, inverse.reshape(-1)[quads]
