"""Rigs built with bpy for the Blender tests: armatures, skinned meshes, whole creatures.

Geometry is given in the armature's own space (a creature faces -Y, Z is up, its left
is +X); each mesh object may have its own transform and parent, and its vertices are
placed so that, in world space, the skin sits on the bones whatever those transforms are.
Every builder returns what it made together with what a test should expect of it: the
bones each role must get, and the parts (areas, volumes) each body is made of.
"""

import math
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Euler, Matrix, Vector

DENSITY = 100.0  # kg/m³, Flap's default
SHEET_THICKNESS = 0.01  # m, Flap's default


# --- geometry -----------------------------------------------------------------------


@dataclass
class Part:
    """A piece of mesh in armature space: vertices, faces (quads) and per-vertex weights."""

    name: str
    vertices: np.ndarray  # (N, 3)
    faces: list  # tuples of vertex indices, counter-clockwise seen from outside
    closed: bool
    volume: float = 0.0  # exact, for closed boxes
    weights: list = field(default_factory=list)  # per vertex: {bone: weight}

    @property
    def area(self) -> float:
        total = 0.0
        for face in self.faces:
            corners = self.vertices[list(face)]
            for i in range(1, len(face) - 1):
                total += 0.5 * np.linalg.norm(np.cross(corners[i] - corners[0], corners[i + 1] - corners[0]))
        return total

    @property
    def triangle_count(self) -> int:
        return sum(len(face) - 2 for face in self.faces)

    @property
    def solid_mass(self) -> float:
        return DENSITY * self.volume

    @property
    def shell_mass(self) -> float:
        return DENSITY * SHEET_THICKNESS * self.area

    @property
    def mass(self) -> float:
        return self.solid_mass if self.closed else self.shell_mass

    def weigh(self, bone: str) -> "Part":
        """Every vertex fully weighted to one bone."""
        self.weights = [{bone: 1.0} for _ in self.vertices]
        return self

    def weigh_bands(self, axis: int, edges, bones, by_magnitude=False) -> "Part":
        """Vertices split into bands along an axis: coordinate < edges[0] -> bones[0], and so on."""
        assert len(bones) == len(edges) + 1
        self.weights = []
        for vertex in self.vertices:
            value = abs(vertex[axis]) if by_magnitude else vertex[axis]
            self.weights.append({bones[int(np.searchsorted(edges, value))]: 1.0})
        return self


def box(name, center, size, divisions=(1, 1, 1)) -> Part:
    """A closed box (its six sides subdivided into quads that share vertices), outward winding."""
    center, size = np.asarray(center, float), np.asarray(size, float)
    counts = tuple(int(n) for n in divisions)
    index = {}
    vertices = []

    def vertex(lattice):
        if lattice not in index:
            index[lattice] = len(vertices)
            fraction = np.array(lattice, float) / counts
            vertices.append(center + (fraction - 0.5) * size)
        return index[lattice]

    faces = []
    for axis in range(3):
        u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3  # u × v = +axis
        for side in (0, counts[axis]):
            for u in range(counts[u_axis]):
                for v in range(counts[v_axis]):
                    quad = []
                    for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        lattice = [0, 0, 0]
                        lattice[axis], lattice[u_axis], lattice[v_axis] = side, u + du, v + dv
                        quad.append(vertex(tuple(lattice)))
                    faces.append(tuple(quad) if side else tuple(reversed(quad)))
    return Part(name, np.array(vertices), faces, closed=True, volume=float(np.prod(size)))


def sheet(name, x_range, y_range, z, divisions) -> Part:
    """An open single-layer grid in the plane z = const (a membrane), normals +Z."""
    xs = np.linspace(*x_range, divisions[0] + 1)
    ys = np.linspace(*y_range, divisions[1] + 1)
    vertices = np.array([(x, y, z) for y in ys for x in xs])
    row = len(xs)
    faces = [(j * row + i, j * row + i + 1, (j + 1) * row + i + 1, (j + 1) * row + i)
             for j in range(divisions[1]) for i in range(divisions[0])]
    return Part(name, vertices, faces, closed=False)


def mirrored(part: Part, name: str, rename) -> Part:
    """The part mirrored through x = 0 (winding kept outward) with its bones renamed."""
    vertices = part.vertices * np.array([-1.0, 1.0, 1.0])
    faces = [tuple(reversed(face)) for face in part.faces]
    weights = [{rename(bone): w for bone, w in weight.items()} for weight in part.weights]
    return Part(name, vertices, faces, part.closed, part.volume, weights)


# --- objects ------------------------------------------------------------------------


@dataclass(frozen=True)
class BoneDef:
    name: str
    head: tuple
    tail: tuple
    parent: str | None = None
    deform: bool = True


def object_matrix(location=(0, 0, 0), rotation=(0, 0, 0), scale=1.0) -> Matrix:
    scale = (scale,) * 3 if np.isscalar(scale) else scale
    return Matrix.LocRotScale(Vector(location), Euler(rotation), Vector(scale))


def make_armature(name, bones, location=(0, 0, 0), rotation=(0, 0, 0), scale=1.0):
    """An armature object with the given bones (armature space), left active and selected."""
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    obj.matrix_world = object_matrix(location, rotation, scale)
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    edit_bones = {}
    for bone in bones:
        edit = data.edit_bones.new(bone.name)
        edit.head, edit.tail = bone.head, bone.tail
        edit.use_deform = bone.deform
        if bone.parent is not None:
            edit.parent = edit_bones[bone.parent]
        edit_bones[bone.name] = edit
    bpy.ops.object.mode_set(mode="OBJECT")
    assert [b.name for b in sorted(data.bones, key=lambda b: b.name)] == sorted(b.name for b in bones)
    return obj


def make_mesh(name, parts, armature=None, location=(0, 0, 0), rotation=(0, 0, 0), scale=1.0,
              parent=False):
    """One mesh object of the parts, skinned to `armature` (if given) by an Armature modifier.

    The parts are in the armature's space; the object gets its own transform (relative to the
    armature if `parent`) and its vertices are placed so the skin lands on the bones in world.
    """
    arm_world = armature.matrix_world.copy() if armature is not None else Matrix.Identity(4)
    obj_world = object_matrix(location, rotation, scale)
    if parent:
        obj_world = arm_world @ obj_world
    to_local = np.array(obj_world.inverted() @ arm_world)
    vertices = np.concatenate([p.vertices for p in parts])
    vertices = vertices @ to_local[:3, :3].T + to_local[:3, 3]
    faces, offset = [], 0
    for part in parts:
        faces.extend(tuple(i + offset for i in face) for face in part.faces)
        offset += len(part.vertices)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(v) for v in vertices], [], faces)
    mesh.update()
    assert mesh.validate() is False, "the generated mesh is valid as built"
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    if parent:
        obj.parent = armature
        obj.matrix_parent_inverse = Matrix.Identity(4)
    obj.matrix_world = obj_world
    groups = {}
    offset = 0
    for part in parts:
        for i, weight in enumerate(part.weights):
            for bone, value in weight.items():
                groups.setdefault((bone, value), []).append(offset + i)
        offset += len(part.vertices)
    for (bone, value), indices in sorted(groups.items()):
        group = obj.vertex_groups.get(bone) or obj.vertex_groups.new(name=bone)
        group.add(indices, value, "REPLACE")
    if armature is not None:
        modifier = obj.modifiers.new("Armature", "ARMATURE")
        modifier.object = armature
    bpy.context.view_layer.update()
    return obj


# --- creatures ----------------------------------------------------------------------


def side_suffix(base, side, index=None, detail=None):
    """Sides as suffixes: ('wing', 'L', 1, 'upper') -> 'wing_upper_L', ('finger', 'L', 1) -> 'finger_01_L'."""
    middle = f"_{detail}" if detail else (f"_{index:02d}" if index is not None else "")
    return f"{base}{middle}_{side}"


def side_camel(base, side, index=None, detail=None):
    """Sides as camelCase prefixes: ('wing', 'L', 2, 'fore') -> 'LeftWing2', ('arm', 'R') -> 'RightArm'."""
    word = {"L": "Left", "R": "Right"}[side]
    return f"{word}{base.capitalize()}{index if index is not None else ''}"


@dataclass
class Creature:
    armature: object
    meshes: list  # the skinned mesh objects
    roles: dict  # role -> sorted bone names the detection must find
    roots: dict  # role -> root bone
    parts: dict  # role -> the Parts its body is made of

    def mass(self, role) -> float:
        return sum(p.mass for p in self.parts[role])

    def area(self, role) -> float:
        return sum(p.area for p in self.parts[role])

    def triangles(self, role) -> int:
        return sum(p.triangle_count for p in self.parts[role])

    @property
    def total_mass(self) -> float:
        return sum(self.mass(role) for role in self.parts)


def bird(name="Bird", naming=side_suffix, rename=None, location=(0, 0, 0), rotation=(0, 0, 0),
         scale=1.0, mesh_transform=None, arms_transform=None, extra_mesh=True) -> Creature:
    """A bird: spine bones pointing straight up (+Z), neck + head, a tail of two bones, a
    three-bone wing chain per side (upper, fore, hand; `naming` puts the side into the name)
    skinned to a thin closed box split along the span, and an arm chain per side (arm, hand,
    finger) under the chest, skinned to a small box in a second mesh object. With
    `extra_mesh`, a big box not skinned to the armature sits in the scene too.

    `rename` maps the default names (hips, spine, chest, neck, head, tail_01, tail_02) to others.
    """
    rename = rename or {}
    n = lambda base: rename.get(base, base)  # noqa: E731
    wing = {side: [naming("wing", side, i + 1, segment) for i, segment in enumerate(("upper", "fore", "hand"))]
            for side in "LR"}
    arm = {side: [naming("arm", side), naming("hand", side), naming("finger", side, 1)] for side in "LR"}
    sign = {"L": 1.0, "R": -1.0}

    bones = [
        BoneDef(n("hips"), (0, 0.25, 0.9), (0, 0.25, 1.1)),
        BoneDef(n("spine"), (0, 0.0, 0.9), (0, 0.0, 1.1), n("hips")),
        BoneDef(n("chest"), (0, -0.25, 0.9), (0, -0.25, 1.1), n("spine")),
        BoneDef(n("neck"), (0, -0.4, 1.0), (0, -0.5, 1.05), n("chest")),
        BoneDef(n("head"), (0, -0.5, 1.05), (0, -0.7, 1.05), n("neck")),
        BoneDef(n("tail_01"), (0, 0.4, 1.0), (0, 0.6, 1.0), n("hips")),
        BoneDef(n("tail_02"), (0, 0.6, 1.0), (0, 0.8, 1.0), n("tail_01")),
    ]
    for side in "LR":
        s = sign[side]
        joints = [(s * x, -0.05, 1.05) for x in (0.15, 0.5, 0.9, 1.3)]
        parents = [n("chest")] + wing[side][:2]
        bones += [BoneDef(b, joints[i], joints[i + 1], parents[i]) for i, b in enumerate(wing[side])]
        joints = [(s * 0.15, -0.3, 0.95), (s * 0.25, -0.35, 0.9), (s * 0.32, -0.4, 0.9), (s * 0.36, -0.45, 0.9)]
        parents = [n("chest")] + arm[side][:2]
        bones += [BoneDef(b, joints[i], joints[i + 1], parents[i]) for i, b in enumerate(arm[side])]
    armature = make_armature(name, bones, location, rotation, scale)

    torso = box("torso", (0, 0, 1.0), (0.3, 0.8, 0.3), (1, 4, 1)).weigh_bands(
        1, [-0.1, 0.1], [n("chest"), n("spine"), n("hips")])
    head = box("head", (0, -0.6, 1.05), (0.15, 0.2, 0.15), (1, 2, 1)).weigh(n("head"))  # the neck: with the body
    tail = box("tail", (0, 0.6, 1.0), (0.2, 0.4, 0.04), (1, 2, 1)).weigh_bands(
        1, [0.61], [n("tail_01"), n("tail_02")])
    wing_parts = {"L": box("wing_L", (0.75, -0.05, 1.05), (1.2, 0.4, 0.02), (12, 1, 1)).weigh_bands(
        0, [0.5, 0.9], wing["L"])}
    arm_parts = {"L": box("arm_L", (0.28, -0.38, 0.9), (0.2, 0.12, 0.06), (3, 1, 1)).weigh_bands(
        0, [0.25, 0.32], arm["L"])}
    to_right = lambda bone: {a: b for a, b in zip(wing["L"] + arm["L"], wing["R"] + arm["R"])}[bone]  # noqa: E731
    wing_parts["R"] = mirrored(wing_parts["L"], "wing_R", to_right)
    arm_parts["R"] = mirrored(arm_parts["L"], "arm_R", to_right)

    body_mesh = make_mesh(f"{name}Mesh", [torso, head, tail, wing_parts["L"], wing_parts["R"]], armature,
                          **(mesh_transform or {}))
    arms_mesh = make_mesh(f"{name}Arms", [arm_parts["L"], arm_parts["R"]], armature, **(arms_transform or {}))
    if extra_mesh:
        prop = box("prop", (0, 0, 3.0), (2, 2, 2)).weigh(n("spine"))  # groups named like bones, no modifier
        make_mesh(f"{name}Prop", [prop], None)
    bpy.context.view_layer.objects.active = armature

    roles = {
        "body": sorted([n("hips"), n("spine"), n("chest"), n("neck")] + arm["L"] + arm["R"]),
        "head": [n("head")],
        "tail": sorted([n("tail_01"), n("tail_02")]),
        "wing_left": sorted(wing["L"]),
        "wing_right": sorted(wing["R"]),
    }
    roots = {"body": n("hips"), "head": n("head"), "tail": n("tail_01"),
             "wing_left": wing["L"][0], "wing_right": wing["R"][0]}
    parts = {"body": [torso, arm_parts["L"], arm_parts["R"]], "head": [head], "tail": [tail],
             "wing_left": [wing_parts["L"]], "wing_right": [wing_parts["R"]]}
    return Creature(armature, [body_mesh, arms_mesh], roles, roots, parts)


def unnamed_wings(name="Glider", left_chain=("wing", "wing.001"), right_chain=("wing_b", "wing_b.001"),
                  rotation=(0, 0, 0)) -> Creature:
    """A glider whose wing bones name no side: `left_chain` on +X (its left), `right_chain` on -X."""
    bones = [
        BoneDef("spine", (0, 0.3, 1.0), (0, -0.3, 1.0)),
        BoneDef("head", (0, -0.3, 1.0), (0, -0.5, 1.0), "spine"),
    ]
    for chain, s in ((left_chain, 1.0), (right_chain, -1.0)):
        joints = [(s * x, 0.0, 1.0) for x in (0.1, 0.5, 0.9)]
        bones += [BoneDef(b, joints[i], joints[i + 1], "spine" if i == 0 else chain[i - 1])
                  for i, b in enumerate(chain)]
    armature = make_armature(name, bones, rotation=rotation)
    torso = box("torso", (0, 0, 1.0), (0.2, 0.6, 0.2), (1, 1, 1)).weigh("spine")
    head = box("head", (0, -0.4, 1.0), (0.1, 0.2, 0.1)).weigh("head")
    left = box("wing_left", (0.5, 0, 1.0), (0.8, 0.3, 0.02), (8, 1, 1)).weigh_bands(0, [0.5], list(left_chain))
    right = mirrored(left, "wing_right", dict(zip(left_chain, right_chain)).__getitem__)
    mesh = make_mesh(f"{name}Mesh", [torso, head, left, right], armature)
    bpy.context.view_layer.objects.active = armature
    roles = {"body": ["spine"], "head": ["head"], "wing_left": sorted(left_chain),
             "wing_right": sorted(right_chain)}
    roots = {"body": "spine", "head": "head", "wing_left": left_chain[0], "wing_right": right_chain[0]}
    parts = {"body": [torso], "head": [head], "wing_left": [left], "wing_right": [right]}
    return Creature(armature, [mesh], roles, roots, parts)


def bat(name="Bat") -> Creature:
    """A bat: no bone named wing; an arm chain per side (upperarm, forearm, finger) carries a big
    open membrane (one sheet of quads), and two small legs hang from the hips."""
    bones = [
        BoneDef("hips", (0, 0.3, 1.0), (0, 0.1, 1.0)),
        BoneDef("spine", (0, 0.1, 1.0), (0, -0.1, 1.0), "hips"),
        BoneDef("chest", (0, -0.1, 1.0), (0, -0.3, 1.0), "spine"),
        BoneDef("neck", (0, -0.3, 1.0), (0, -0.4, 1.0), "chest"),
        BoneDef("head", (0, -0.4, 1.0), (0, -0.55, 1.0), "neck"),
    ]
    arms = {side: [f"upperarm.{side}", f"forearm.{side}", f"finger.{side}"] for side in "LR"}
    legs = {side: [f"thigh.{side}", f"shin.{side}"] for side in "LR"}
    for side, s in (("L", 1.0), ("R", -1.0)):
        joints = [(s * 0.15, -0.2, 1.0), (s * 0.5, -0.1, 1.0), (s * 0.85, 0.0, 1.0), (s * 1.2, 0.1, 1.0)]
        parents = ["chest"] + arms[side][:2]
        bones += [BoneDef(b, joints[i], joints[i + 1], parents[i]) for i, b in enumerate(arms[side])]
        joints = [(s * 0.08, 0.3, 0.9), (s * 0.1, 0.35, 0.7), (s * 0.1, 0.4, 0.5)]
        parents = ["hips", legs[side][0]]
        bones += [BoneDef(b, joints[i], joints[i + 1], parents[i]) for i, b in enumerate(legs[side])]
    armature = make_armature(name, bones)
    torso = box("torso", (0, 0, 1.0), (0.3, 0.8, 0.25), (1, 4, 1)).weigh_bands(
        1, [-0.1, 0.1], ["chest", "spine", "hips"])
    head = box("head", (0, -0.5, 1.0), (0.12, 0.2, 0.12)).weigh("head")
    membrane = {"L": sheet("membrane_L", (0.15, 1.2), (-0.3, 0.4), 1.0, (21, 7)).weigh_bands(
        0, [0.5, 0.85], arms["L"])}
    leg = {"L": box("leg_L", (0.1, 0.38, 0.7), (0.05, 0.05, 0.4), (1, 1, 2)).weigh_bands(
        2, [0.7], legs["L"][::-1])}
    to_right = lambda bone: bone[:-1] + "R"  # noqa: E731
    membrane["R"] = mirrored(membrane["L"], "membrane_R", to_right)
    leg["R"] = mirrored(leg["L"], "leg_R", to_right)
    mesh = make_mesh(f"{name}Mesh", [torso, head, membrane["L"], membrane["R"], leg["L"], leg["R"]], armature)
    bpy.context.view_layer.objects.active = armature
    roles = {"body": sorted(["hips", "spine", "chest", "neck"] + legs["L"] + legs["R"]),
             "head": ["head"], "wing_left": sorted(arms["L"]), "wing_right": sorted(arms["R"])}
    roots = {"body": "hips", "head": "head", "wing_left": arms["L"][0], "wing_right": arms["R"][0]}
    parts = {"body": [torso, leg["L"], leg["R"]], "head": [head], "wing_left": [membrane["L"]],
             "wing_right": [membrane["R"]]}
    return Creature(armature, [mesh], roles, roots, parts)


def rotation_z(degrees) -> np.ndarray:
    angle = math.radians(degrees)
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


RIGIFY_BIRD = """
import bpy  # first: it puts Blender's modules (addon_utils) on the path
import addon_utils
import os
import sys
import traceback
from mathutils import Vector
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.preferences.use_preferences_save = False

def failed(error):  # at once: the 4.5 bpy module hangs at exit after an add-on's register() fails
    traceback.print_exception(error)
    sys.stderr.flush()
    os._exit(1)

# Rigify's register() reads its own preferences (4.5 and newer), which need its preferences
# entry: default_set=True (this Blender's own preferences, never saved)
addon_utils.enable("rigify", default_set=True, handle_error=failed)
bpy.ops.object.armature_bird_metarig_add()
armature = bpy.context.active_object

def primitive(add, location, scale, **options):
    add(location=location, **options)
    obj = bpy.context.active_object
    obj.scale = scale
    bpy.ops.object.transform_apply(scale=True)
    return obj

trunk = primitive(bpy.ops.mesh.primitive_uv_sphere_add, (0, 0.045, 0.095), (0.03, 0.075, 0.03), segments=16,
                  ring_count=8)
primitive(bpy.ops.mesh.primitive_uv_sphere_add, (0, -0.07, 0.163), (0.018, 0.024, 0.018), segments=12, ring_count=6)
primitive(bpy.ops.mesh.primitive_cylinder_add, (0, -0.04, 0.135), (0.011, 0.011, 0.03), vertices=10)
for side in (1.0, -1.0):  # the membranes: from the shoulder out along the hand, back over the feathers
    corners = [Vector((side * 0.01, -0.01, 0.12)), Vector((side * 0.25, -0.02, 0.12)),
               Vector((side * 0.2, 0.06, 0.115)), Vector((side * 0.03, 0.09, 0.115))]
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=6, size=1.0)
    grid = bpy.context.active_object
    for vertex in grid.data.vertices:  # the unit grid's (u, v) in [-0.5, 0.5]² onto the quad
        u, v = vertex.co.x + 0.5, vertex.co.y + 0.5
        vertex.co = corners[0].lerp(corners[1], u).lerp(corners[3].lerp(corners[2], u), v)
    if side < 0:
        grid.data.flip_normals()
bpy.ops.object.select_all(action="DESELECT")
for obj in bpy.context.scene.objects:
    obj.select_set(obj.type == "MESH")
bpy.context.view_layer.objects.active = trunk
bpy.ops.object.join()
armature.select_set(True)
bpy.context.view_layer.objects.active = armature
bpy.ops.object.parent_set(type="ARMATURE_AUTO")
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])
sys.stdout.flush()
sys.stderr.flush()
os._exit(0)  # saved: skip the exit, which with Rigify enabled crashes (4.2) or hangs (4.5) in the bpy module
"""


def rigify_bird(directory):
    """Rigify's bird metarig (Rigify ships with Blender), skinned as an artist would start:
    an ellipsoid trunk, a sphere head, a cylinder neck and a flat membrane under each wing,
    joined and parented with automatic weights (bone heat). Opened here; returns the armature.

    Made in a Blender of its own: Rigify, once enabled, leaves classes behind that
    tests/blender/test_registration.py would find in the state it compares."""
    import subprocess
    import sys
    from pathlib import Path

    from tools import blender_session

    path = Path(directory) / "rigify_bird.blend"
    if blender_session.in_bpy_module():  # the bpy module: this interpreter runs it
        command = [sys.executable, "-c", RIGIFY_BIRD, str(path)]
    else:  # the Blender program
        command = [bpy.app.binary_path, "-b", "--factory-startup", "--python-expr", RIGIFY_BIRD, "--", str(path)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"making Rigify's bird failed:\n{done.stderr[-3000:]}"
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return next(obj for obj in bpy.data.objects if obj.type == "ARMATURE")
