"""Which bones make which of the creature's five bodies.

Real rigs vary: wings are chains of several bones, sides are named `.L/.R`,
`_L/_R`, `Left/Right` or not at all, arm and finger chains sit beside the wings.
Bone names decide first; where they are silent, position and skinned area decide;
the user's overrides decide last. A neck goes with the body when a head bone
follows it: game rigs skin most of the trunk to the neck, which as part of the head
made a 140 kg head on a 21 g torso.
"""

import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import RigError
from ..rig import ROLE_LABELS, ROLES, Rig, SkinnedMesh
from .mass_properties import area_vectors
from .portable_linalg import dot, norm

# Checked in this order: a "wing_root" bone is a wing, a "head_root" a head.
_ROLE_WORDS = (
    ("wing", ("wing", "patagium", "membrane")),
    ("head", ("head", "neck", "skull", "jaw", "beak", "bill", "snout", "mandible", "antenna")),
    ("tail", ("tail", "caudal", "pygostyle")),
    ("body", ("spine", "torso", "chest", "hip", "pelvis", "root", "body", "thorax",
              "abdomen", "ribcage", "trunk", "cog")),
)
_LEFT_WORDS = {"l", "left", "lft"}
_RIGHT_WORDS = {"r", "right", "rgt"}
_CONTROL_PREFIXES = ("def", "org", "mch", "ctrl", "ctl")


@dataclass(frozen=True)
class RoleAssignment:
    """Bones per role, the root bone of each role (where its joint sits) and how it was found."""

    bones: dict[str, tuple[str, ...]]
    roots: dict[str, str]
    found_by: dict[str, str]
    decisions: tuple[str, ...] = ()  # what was decided beyond the names, and why, for the inspection

    def role_of_bone(self) -> dict[str, str]:
        return {bone: role for role, names in self.bones.items() for bone in names}


def name_tokens(name: str) -> list[str]:
    """Lower-case words of a bone name: 'DEF-wingUpper.L.001' -> ['wing', 'upper', 'l', '001']."""
    base = name.rsplit(":", 1)[-1]
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", base)
    spaced = re.sub(r"([A-Z])([A-Z][a-z])", r"\1 \2", spaced)
    spaced = re.sub(r"([A-Za-z])([0-9])", r"\1 \2", spaced)
    spaced = re.sub(r"([0-9])([A-Za-z])", r"\1 \2", spaced)
    tokens = [t.lower() for t in re.split(r"[^A-Za-z0-9]+", spaced) if t]
    while len(tokens) > 1 and tokens[0] in _CONTROL_PREFIXES:
        tokens = tokens[1:]
    return tokens


def _matches(token: str, word: str) -> bool:
    return token.startswith(word) or (len(word) >= 4 and token.endswith(word))


def role_word(name: str) -> str | None:
    """The role a bone's own name asks for ('wing', 'head', 'tail', 'body') or None."""
    tokens = name_tokens(name)
    for role, words in _ROLE_WORDS:
        if any(_matches(token, word) for token in tokens for word in words):
            return role
    return None


def is_neck(name: str) -> bool:
    return any(token.startswith("neck") for token in name_tokens(name))


def side_word(name: str) -> str | None:
    """'left', 'right' or None, from the side tokens of a bone name."""
    tokens = set(name_tokens(name))
    left, right = bool(tokens & _LEFT_WORDS), bool(tokens & _RIGHT_WORDS)
    if left == right:
        return None
    return "left" if left else "right"


class _Tree:
    """The deform bones as a tree: non-deform bones (controls, IK targets) are skipped."""

    def __init__(self, rig: Rig):
        bones = {bone.name: bone for bone in rig.bones}
        self.names = [bone.name for bone in rig.bones if bone.deform]
        if not self.names:
            raise RigError(f"Armature '{rig.name}' has no deform bones")
        self.parent: dict[str, str | None] = {}
        for name in self.names:
            parent = bones[name].parent
            while parent is not None and not bones[parent].deform:
                parent = bones[parent].parent
            self.parent[name] = parent
        self.children: dict[str, list[str]] = {name: [] for name in self.names}
        for name, parent in self.parent.items():
            if parent is not None:
                self.children[parent].append(name)
        self.midpoint = {name: (bones[name].head + bones[name].tail) / 2 for name in self.names}
        self.depth: dict[str, int] = {}
        for name in self.names:
            depth, parent = 0, self.parent[name]
            while parent is not None:
                depth, parent = depth + 1, self.parent[parent]
            self.depth[name] = depth
        self.top_down = sorted(self.names, key=self.depth.__getitem__)

    def subtree(self, root: str) -> list[str]:
        found, stack = [], [root]
        while stack:
            name = stack.pop()
            found.append(name)
            stack.extend(self.children[name])
        return found


def skinned_area_by_bone(rig: Rig) -> tuple[dict[str, float], dict[str, NDArray[np.float64]]]:
    """Mesh area each bone dominates, and its centroid (each triangle's area split over its corners)."""
    area: dict[str, float] = {}
    moment: dict[str, NDArray[np.float64]] = {}
    names = [bone.name for bone in rig.bones]
    for mesh in rig.meshes:
        if len(mesh.triangles) == 0 or len(mesh.weight_vertex) == 0:
            continue
        dominant = _dominant_bone(mesh)
        corners = mesh.vertices[mesh.triangles]
        tri_area = 0.5 * norm(area_vectors(corners))
        tri_area = np.where(np.isfinite(tri_area), tri_area, 0.0)
        centroid = np.nan_to_num(corners.mean(axis=1))
        for corner in range(3):
            bone = dominant[mesh.triangles[:, corner]]
            valid = bone >= 0
            per_bone = np.bincount(bone[valid], tri_area[valid] / 3, minlength=len(names))
            per_moment = np.stack(
                [np.bincount(bone[valid], tri_area[valid] / 3 * centroid[valid, k], minlength=len(names)) for k in range(3)],
                axis=1,
            )
            for index in np.flatnonzero(per_bone):
                area[names[index]] = area.get(names[index], 0.0) + per_bone[index]
                moment[names[index]] = moment.get(names[index], np.zeros(3)) + per_moment[index]
    centroid_by_bone = {name: moment[name] / area[name] for name in area}
    return area, centroid_by_bone


def _dominant_bone(mesh: SkinnedMesh) -> NDArray[np.int64]:
    """(N,) index of the bone with the largest weight on each vertex, -1 where none."""
    order = np.lexsort((mesh.weight_value, mesh.weight_vertex))
    vertex, bone, value = mesh.weight_vertex[order], mesh.weight_bone[order], mesh.weight_value[order]
    last_of_vertex = np.r_[vertex[1:] != vertex[:-1], True]
    dominant = np.full(len(mesh.vertices), -1)
    keep = last_of_vertex & (value > 0)
    dominant[vertex[keep]] = bone[keep]
    return dominant


def detect_roles(rig: Rig, overrides: dict[str, str] | None = None) -> RoleAssignment:
    """Assign every deform bone of the rig to one of ROLES.

    `overrides` maps a role to a bone name: that bone and its descendants take
    the role, whatever the names said (deeper overrides win over shallower).
    """
    tree = _Tree(rig)
    role: dict[str, str] = {}
    found_by: dict[str, str] = {}
    necks_with_body: list[str] = []
    for name in tree.top_down:
        own = role_word(name)
        parent = tree.parent[name]
        inherited = role[parent] if parent is not None else "body"
        if own == "head" and is_neck(name) and inherited != "head" and _head_follows(tree, name):
            own = None
            necks_with_body.append(name)
        role[name] = own or inherited
    if any(r == "head" for r in role.values()):
        found_by["head"] = "name"
    if any(r == "tail" for r in role.values()):
        found_by["tail"] = "name"

    if any(r == "wing" for r in role.values()):
        wing_method = "name"
    else:
        wing_method = "skinned area"
        for chain in _wings_by_area(tree, role, *skinned_area_by_bone(rig)):
            for name in chain:
                role[name] = "wing"

    sides, by_position = _wing_sides(tree, role, rig.up_hint)
    for name, side in sides.items():
        role[name] = f"wing_{side}"
        found_by[f"wing_{side}"] = wing_method + (", side by position" if by_position else "")

    for target, bone in sorted((overrides or {}).items(), key=lambda item: _override_depth(tree, rig, *item)):
        before = {name for name in tree.names if role[name] == target}
        chosen = set(tree.subtree(bone))
        if target != "body":  # the role starts at the bone: what lay above or beside it goes to the body
            for name in before - chosen:
                role[name] = "body"
        for name in chosen:
            role[name] = target
        if before == chosen:
            found_by[target] = f"override '{bone}', which changed nothing: detection gave the same bones"
        else:
            found_by[target] = f"override '{bone}'"
    found_by["body"] = found_by.get("body", "name and the rest")

    bones = {r: tuple(name for name in tree.names if role[name] == r) for r in ROLES}
    _require_roles(rig, bones)
    roots = {r: _root_bone(tree, bones[r]) for r in ROLES if bones[r]}
    decisions = tuple(f"Neck '{name}' goes with the body: the head starts at the head bone after it"
                      for name in necks_with_body if role[name] == "body")  # unless an override took it back
    return RoleAssignment(bones={r: b for r, b in bones.items() if b}, roots=roots,
                          found_by={r: m for r, m in found_by.items() if bones.get(r)}, decisions=decisions)


def _head_follows(tree: _Tree, neck: str) -> bool:
    """A bone named as a head (not another neck) lies below this neck in the tree."""
    return any(role_word(name) == "head" and not is_neck(name) for name in tree.subtree(neck)[1:])


def _override_depth(tree: _Tree, rig: Rig, target: str, bone: str) -> int:
    if target not in ROLES:
        raise RigError(f"Unknown role '{target}' in overrides; roles are {', '.join(ROLES)}")
    if bone not in tree.depth:
        known = {b.name for b in rig.bones}
        why = "is not a deform bone" if bone in known else "does not exist"
        raise RigError(f"{ROLE_LABELS[target]} override: bone '{bone}' {why} in armature '{rig.name}'")
    return tree.depth[bone]


def _wings_by_area(tree: _Tree, role: dict[str, str], area: dict[str, float],
                   centroid: dict[str, NDArray[np.float64]]) -> list[list[str]]:
    """With no bone named like a wing: the two largest skinned side chains, one each side of the body."""
    core = [n for n in tree.names if role[n] == "body" and (role_word(n) == "body" or tree.parent[n] is None)]
    core_center = np.mean([tree.midpoint[n] for n in core], axis=0)
    heads = [tree.midpoint[n] for n in tree.names if role[n] == "head"]
    forward = np.mean(heads, axis=0) - core_center if heads else np.zeros(3)
    forward = forward / norm(forward) if norm(forward) > 0 else forward
    candidates = []
    for parent in core:
        for child in tree.children[parent]:
            if role[child] != "body" or child in core:
                continue
            chain = [n for n in tree.subtree(child) if role[n] == "body" and n not in core]
            chain_area = sum(area.get(n, 0.0) for n in chain)
            if chain_area <= 0:
                continue
            center = sum(area.get(n, 0.0) * centroid.get(n, np.zeros(3)) for n in chain) / chain_area
            offset = center - core_center
            offset = offset - forward * dot(offset, forward)
            candidates.append((chain_area, offset, chain))
    if not candidates:
        return []
    candidates.sort(key=lambda c: -c[0])
    first = candidates[0]
    opposite = [c for c in candidates[1:] if dot(c[1], first[1]) < 0]
    return [first[2], opposite[0][2]] if opposite else [first[2]]


def _wing_sides(tree: _Tree, role: dict[str, str], up_hint: NDArray[np.float64]) -> tuple[dict[str, str], bool]:
    """'left'/'right' for each wing bone: its own name, else its chain's, else its position.

    By position, left is the side to the left looking forward (toward the head)
    with the rig's own up.
    """
    wing = [n for n in tree.top_down if role[n] == "wing"]
    sides: dict[str, str] = {}
    for name in wing:
        parent = tree.parent[name]
        inherited = sides.get(parent) if parent in sides else None
        side = side_word(name) or inherited
        if side:
            sides[name] = side
    unnamed = [n for n in wing if n not in sides]
    if unnamed:
        body = [tree.midpoint[n] for n in tree.names if role[n] == "body"] or [tree.midpoint[n] for n in wing]
        center = np.mean(body, axis=0)
        heads = [tree.midpoint[n] for n in tree.names if role[n] == "head"]
        forward = (np.mean(heads, axis=0) - center) if heads else np.zeros(3)
        left_axis = np.cross(up_hint, forward)
        if norm(left_axis) < 1e-9:
            raise RigError("Cannot tell the left wing from the right: no bone names a side and no head "
                           "bone shows where forward is; name the sides (.L/.R) or set the wing overrides")
        for name in unnamed:
            sides[name] = "left" if dot(tree.midpoint[name] - center, left_axis) > 0 else "right"
    return sides, bool(unnamed)


def _require_roles(rig: Rig, bones: dict[str, tuple[str, ...]]) -> None:
    wings = {"wing_left": bones["wing_left"], "wing_right": bones["wing_right"]}
    missing = [r for r, b in wings.items() if not b]
    if len(missing) == 2:
        raise RigError(f"No wings found in armature '{rig.name}': name the wing bones (e.g. 'wing.L', "
                       "'wing.R') or set Flap ▸ Roles ▸ Left/Right wing")
    if missing:
        found = next(r for r in wings if r not in missing)
        raise RigError(f"Only one wing found in armature '{rig.name}': {ROLE_LABELS[found].lower()} "
                       f"({', '.join(wings[found])}), no {ROLE_LABELS[missing[0]].lower()}; name its bones "
                       f"(.L/.R) or set Flap ▸ Roles ▸ {ROLE_LABELS[missing[0]]}")
    if not bones["head"]:
        raise RigError(f"No head found in armature '{rig.name}': name a bone 'head' or 'neck', or set "
                       "Flap ▸ Roles ▸ Head")
    if not bones["body"]:
        raise RigError(f"No body bones left in armature '{rig.name}': every bone went to the head, tail "
                       "or wings; set Flap ▸ Roles ▸ Body")


def _root_bone(tree: _Tree, bones: tuple[str, ...]) -> str:
    """The role's topmost bone; of several, the shallowest, then the one carrying most bones."""
    members = set(bones)
    tops = [n for n in bones if tree.parent[n] not in members]
    return min(tops, key=lambda n: (tree.depth[n], -len(tree.subtree(n))))
