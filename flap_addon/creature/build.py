"""From a rig (bones + skinned meshes) to a creature spec.

Each role becomes one rigid body made of the triangles its bones dominate (a head or tail
triangle behind its joint's plane is trunk). Closed surfaces, and those with small holes
capped, are solids and open sheets are shells of a set thickness (a wing membrane modelled
as one sheet has no volume, so a solid treatment would give it no mass); the mass model then
sets the creature's weight. The flight frame is read off the rig: left from the wings,
forward from the torso's long axis (or the head), up from those two, or the rig's own up
where that frame is pitched off it (a standing character). docs/creature.md has it all.
"""

import math
from dataclasses import asdict, dataclass, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..errors import MeshError, RigError, SettingError
from ..rig import ROLE_LABELS, ROLES, Rig, SkinnedMesh
from ..schema import NON_NEGATIVE, POSITIVE, Kind, Number, Text, check_settings
from . import mass_model, mass_properties, wing_sweep
from .mass_model import MASS_MODELS
from .portable_linalg import dot, matmul, norm, quadratic_form, symmetric_eigen
from .roles import RoleAssignment, detect_roles
from .spec import BodySpec, CreatureSpec, DragSurface, JointSpec, ServoSpec

# The creature's size (the largest side of the box around the vertices its triangles use)
# that MuJoCo simulates sensibly: a body's inertia shrinks with the fifth power of its size
# and MuJoCo takes values under MUJOCO_SMALLEST for zero (mjMINVAL: the paper creature's
# head fails at 1.2 cm across), and MuJoCo declares a simulation diverged when a position,
# speed or acceleration passes 1e10 (mjMAXVAL), which a flapping creature's grow towards with size.
SMALLEST_SIZE = 1e-3  # m
LARGEST_SIZE = 1e3  # m
# How far from the world origin a creature may lie, in its own sizes: a double keeps about 16
# digits, so at 1e8 sizes away its shape keeps 8 (measured: the paper creature's mass moves
# in the 4th digit at 1e12 m, its body finds no triangles at 1e15 m).
FARTHEST_IN_SIZES = 1e8
LEVEL_TOLERANCE = 5.0  # degrees between the torso's up and the rig's: more, and the rig's up is the creature's
# Of the creature's size: a triangle nearer a joint's plane than this lies on it (the coordinates'
# round-off, far from the origin, is up to 1e-8 sizes: FARTHEST_IN_SIZES).
PLANE_TOLERANCE = 1e-6
LIGHTEST_SHARE = 0.01  # of the creature's mass: a head or tail lighter than this stays part of the body
MUJOCO_SMALLEST = 1e-15  # mjMINVAL: MuJoCo refuses a body whose mass or principal inertia is below it
# A triangle whose height is below this fraction of its longest edge is a line or a point:
# its normal is round-off. Judged by the triangle's own size, so no other vertex changes it.
_DEGENERATE_HEIGHT = 1e-14


FORWARD_AXES = ("auto", "+x", "-x", "+y", "-y", "+z", "-z")
WING_SWEEPS = ("rest", "balance")


@dataclass(frozen=True)
class CreatureSettings:
    """How a rig becomes bodies, joints and servos. Defaults follow the study."""

    density: float = 100.0  # kg/m³, balsa
    shell_thickness: float = 0.01  # m, thickness given to open sheets
    motor_force_limit: float = 0.0  # N·m per wing servo; 0 = unlimited
    servo_frequency: float = 20.0  # Hz; kp = I·ω², kv = 2·ζ·I·ω from the wing's own inertia
    # Half of critical: at 0.25 (kv ≈ 12, DESIGN.md) 6 of 80 random controllers went
    # numerically unstable under held drag, at 0.5 none (lag at 6 Hz: ~18° instead of ~9°).
    servo_damping_ratio: float = 0.5
    # Rotor inertia on the wing joints, as a fraction of the wing's own moment. The
    # torso's roll inertia is ~1% of a wing's, so without it the servo's relative mode
    # rings far above 1/timestep and the explicit step blows up: of 160 random
    # controllers flown 20 s at 1/240 s, 87 (unlimited) and 158 (100 N·m limit) did
    # without armature, 3 and 0 with 0.3, which puts that mode near 1/timestep.
    servo_armature: float = 0.3
    elastic_frequency: float = 10.0  # Hz, head and tail joints: stiff ("very slightly elastic")
    elastic_damping_ratio: float = 0.5
    elastic_range: float = math.radians(30.0)
    flap_range: float = math.pi / 2
    feather_range: float = math.pi / 4
    dense_mesh_triangles: int = 50_000  # above this, warn that drag gets slow
    # "density" (the study's), "total" (total_mass kg), "animal" (a bird's mass for the wings)
    # or "auto" (the density's, but no heavier than a pigeon's wing loading): creature/mass_model.py.
    # Flap's default preset takes "auto"; here, and so in a run stored before the setting
    # existed, the density decides.
    mass_model: str = "density"
    total_mass: float = 0.0  # kg, for mass_model "total"
    # Which way the creature faces: "auto" (read off the rig: build._flight_frame) or an axis of
    # the armature object, "+x" … "-z", for a rig auto reads wrong.
    forward_axis: str = "auto"
    # m tip to tip to fly the creature at (0: the rig's own): a 4 m game rig flown as a pigeon
    # flaps like one. The scene is then its scale model, and the flight is baked back to it.
    physical_span: float = 0.0
    # "rest": the wings as modelled; "balance": held as a flier holds them (creature/wing_sweep.py):
    # each pitched up more than 25° turned about its span to 20° nose up, then both turned forward at
    # the shoulders until square to the flight and over the centre of mass or ahead of it. Game rigs
    # model their wings pitched up and swept back, at rest: flown so, a wing drags more than it lifts.
    wing_sweep: str = "rest"

    FIELDS: ClassVar[dict[str, Kind]] = {
        **dict.fromkeys(("density", "shell_thickness", "servo_frequency", "elastic_frequency", "elastic_range",
                         "flap_range", "feather_range"), POSITIVE),
        **dict.fromkeys(("motor_force_limit", "servo_damping_ratio", "servo_armature", "elastic_damping_ratio"),
                        NON_NEGATIVE),
        "dense_mesh_triangles": Number(0, whole=True),
        "mass_model": Text(MASS_MODELS), "total_mass": NON_NEGATIVE, "forward_axis": Text(FORWARD_AXES),
        "physical_span": NON_NEGATIVE, "wing_sweep": Text(WING_SWEEPS),
    }

    def validate(self) -> None:
        check_settings(self, self.FIELDS)


@dataclass
class _Piece:
    """The triangles of one role taken from one mesh (world space)."""

    vertices: NDArray[np.float64]
    triangles: NDArray[np.int64]
    closed: NDArray[np.bool_]  # a solid's triangles (closed, or with small holes to cap); else a shell's


def build_creature(rig: Rig, settings: CreatureSettings = CreatureSettings(),
                   overrides: dict[str, str] | None = None) -> CreatureSpec:
    """The creature, at the rig's own size or, with settings.physical_span, scaled to that span:
    its spec then holds `scene_scale`, the simulated length per scene length."""
    settings.validate()
    if not settings.physical_span:
        return _build(rig, settings, overrides)
    own = _build(rig, replace(settings, physical_span=0.0), overrides)
    scale = settings.physical_span / own.span
    spec = _build(_scaled_rig(rig, scale), settings, overrides)
    decision = (f"Flown at a span of {settings.physical_span:.3g} m, the rig's {own.span:.3g} m × {scale:.3g}: the "
                "scene is its scale model (start, target and floor too), and the flight is baked back at the rig's size")
    return replace(spec, source={**spec.source, "scene_scale": scale,
                                 "decisions": [*spec.source.get("decisions", ()), decision]})


def _scaled_rig(rig: Rig, scale: float) -> Rig:
    """The rig scaled about the world origin: bones, meshes (not the axes)."""
    bones = tuple(replace(b, head=np.asarray(b.head, float) * scale, tail=np.asarray(b.tail, float) * scale)
                  for b in rig.bones)
    meshes = tuple(replace(m, vertices=np.asarray(m.vertices, float) * scale) for m in rig.meshes)
    return replace(rig, bones=bones, meshes=meshes)


def _build(rig: Rig, settings: CreatureSettings, overrides: dict[str, str] | None) -> CreatureSpec:
    if not rig.meshes:
        raise MeshError(f"Armature '{rig.name}' has no skinned mesh: give a mesh an Armature modifier "
                        "pointing at it, with vertex groups named after its bones")
    mesh_box = _check_geometry(rig)
    roles = detect_roles(rig, overrides)
    warnings: list[str] = []
    boundaries = _joint_boundaries(rig, roles)
    pieces, degenerate = _split_meshes(rig, roles, boundaries, PLANE_TOLERANCE * float(np.max(mesh_box[1] - mesh_box[0])),
                                       warnings)
    properties = {role: _mass(pieces[role], settings) for role in ROLES}
    for role in ROLES:
        if properties[role].mass > 0 or role not in roles.bones:
            continue
        bones = ", ".join(roles.bones[role])
        if role == "tail":
            warnings.append(f"Tail bones ({bones}) dominate no triangles: no tail body")
            continue
        raise MeshError(f"{ROLE_LABELS[role]} bones ({bones}) dominate no triangles of "
                        f"{_mesh_names(rig)}: weight its vertices to them or change the role overrides")
    if settings.forward_axis == "auto":
        rotation, forward_from = _flight_frame(properties, rig.up_hint)
    else:
        rotation, forward_from = _chosen_frame(rig, properties, settings.forward_axis)
    roles = _merge_light_parts(roles, pieces, properties, settings)
    properties, weighed = _weighed(properties, settings, _wing_area(pieces, rotation[:, 2]))
    if weighed:
        roles = replace(roles, decisions=roles.decisions + (weighed,))
    _check_simulable(rig, properties)
    _check_masses(rig, roles, properties)
    present = [role for role in ROLES if properties[role].mass > 0]
    if any("side by position" not in roles.found_by.get(w, "") for w in ("wing_left", "wing_right")):
        if dot(rotation[:, 2], rig.up_hint) < 0:
            warnings.append("The wings named left and right are mirrored for the rig's up axis "
                            "(the creature would fly upside down): check the side names")
    origin = properties["body"].com
    anchors = {role: _bone_head(rig, roles.roots[role]) for role in present if role != "body"}
    _check_joints(rig, roles, anchors, mesh_box)
    anchors["body"] = origin

    bodies = tuple(_body(role, roles, pieces[role], properties[role], anchors, origin, rotation)
                   for role in present)
    sweep: float | None = None
    wing_turns: dict[str, NDArray[np.float64]] = {}
    if settings.wing_sweep == "balance":
        bodies, sweep, wing_turns, balanced = _balanced(bodies)
        roles = replace(roles, decisions=roles.decisions + balanced)
    joints, servos = _joints(bodies, settings, sweep or 0.0)
    loading_warning = mass_model.wing_loading_warning(mass_model.wing_loading(bodies)[0])
    if loading_warning:
        warnings.append(loading_warning)
    triangles = sum(b.surface.count for b in bodies)
    if triangles > settings.dense_mesh_triangles:
        warnings.append(f"{triangles} drag triangles: drag will be slow; decimate the mesh or lower "
                        "the drag resolution")
    to_world = np.eye(4)
    to_world[:3, :3], to_world[:3, 3] = rotation, origin
    source: dict[str, Any] = {"armature": rig.name, "meshes": [m.name for m in rig.meshes],
                              "roles": {r: list(b) for r, b in roles.bones.items()}, "roots": roles.roots,
                              "found_by": roles.found_by, "forward_from": forward_from}
    if sweep is not None:
        source["wing_sweep"] = sweep
        source["wing_rest_turns"] = {name: [float(v) for v in turn.ravel()] for name, turn in wing_turns.items()}
    if roles.decisions:
        source["decisions"] = list(roles.decisions)
    return CreatureSpec(name=rig.name, bodies=bodies, joints=joints, servos=servos,
                        creature_to_world=to_world, settings=asdict(settings), source=source,
                        dropped={"degenerate triangles": degenerate}, warnings=tuple(warnings))


def _balanced(bodies: tuple[BodySpec, ...]) -> tuple[tuple[BodySpec, ...], float, dict[str, NDArray[np.float64]],
                                                         tuple[str, ...]]:
    """The bodies with the wings levelled and swept to trim (wing_sweep), the sweep (radians
    forward), each wing's whole turn from its modelled rest pose, and what was decided."""
    pitches = [math.degrees(wing_sweep.plate_pitch(body)) for body in bodies if body.name in wing_sweep.WINGS]
    shadow = mass_model.wing_loading(bodies)[1]
    bodies, levels = wing_sweep.levelled(bodies)
    modelled_pitch = "pitched " + " and ".join(f"{pitch:.1f}°" for pitch in pitches) + " nose up"
    if any(not np.array_equal(turn, np.eye(3)) for turn in levels.values()):
        level = (f"Wings levelled: each turned about its span from {modelled_pitch} as modelled to "
                 f"{math.degrees(wing_sweep.INCIDENCE):g}°, as a flier holds them (a wing pitched more than "
                 f"{math.degrees(wing_sweep.FLYING_PITCH):g}° is held as at rest, and lifts less than it drags); "
                 f"their planform {shadow:.3g} → {mass_model.wing_loading(bodies)[1]:.3g} m², the mass weighed on "
                 "the first")
    else:
        level = f"Wings left as modelled, {modelled_pitch}"
    ahead, above = wing_sweep.centre_offset(bodies)
    modelled = (f"their centre of area {abs(ahead):.2f} m {'ahead of' if ahead >= 0 else 'behind'} the centre "
                f"of mass and {abs(above):.2f} m {'above' if above >= 0 else 'below'} it")
    sweep, squared = wing_sweep.balancing_sweep(bodies)
    bodies = wing_sweep.swept(bodies, sweep)
    turns = {name: matmul(wing_sweep.rest_turn(name, sweep), level_turn) for name, level_turn in levels.items()}
    turned = f"{math.degrees(abs(sweep)):.1f}° {'forward' if sweep > 0 else 'back'}"
    now, _ = wing_sweep.centre_offset(bodies)
    if sweep == 0.0:
        sweeping = f"Wings left unswept, {modelled}: square to the flight, and not behind the weight"
    elif sweep == wing_sweep.SWEEP_LIMIT:
        sweeping = (f"Wings swept {turned} at the shoulders, as far as Flap sweeps them: their centre of area is "
                    f"now {abs(now):.2f} m {'ahead of' if now >= 0 else 'behind'} the centre of mass (before, "
                    f"{modelled})" + (", and the creature will pitch" if now < 0 else ", and still swept back"))
    elif squared:
        sweeping = (f"Wings swept {turned} at the shoulders, square to the flight (modelled swept back), their "
                    f"centre of area now {now:.2f} m ahead of the centre of mass (before, {modelled})")
    else:
        sweeping = (f"Wings swept {turned} at the shoulders, so that their centre of area is over the centre of "
                    f"mass (before, {modelled})")
    return bodies, sweep, turns, (level, sweeping)


def _wing_area(pieces: dict[str, list[_Piece]], up: NDArray[np.float64]) -> float:
    """m²: the wings' planform, their shadow on the creature's horizontal plane."""
    return sum(mass_model.planform_area(mass_properties.area_vectors(piece.vertices[piece.triangles]), piece.closed, up)
               for role in ("wing_left", "wing_right") for piece in pieces[role])


def _weighed(properties: dict[str, mass_properties.MassProperties], settings: CreatureSettings,
             wing_area: float) -> tuple[dict[str, mass_properties.MassProperties], str | None]:
    """The bodies at the mass the mass model gives the whole creature (the density's shares),
    and what was decided, for the inspection."""
    density_mass = sum(p.mass for p in properties.values())
    target = mass_model.target_mass(settings.mass_model, settings.total_mass, wing_area, density_mass)
    if target is None:
        return properties, None
    at_density = (f"at {settings.density:g} kg/m³ it would weigh {density_mass:.3g} kg "
                  f"({mass_model.STANDARD_GRAVITY * density_mass / wing_area:.3g} N/m² on its wings)")
    if settings.mass_model == "total":
        why = f"Mass: {target:.3g} kg as set ({at_density})"
    elif settings.mass_model == "animal":
        why = f"Mass: {target:.3g} kg, a bird's with {wing_area:.3g} m² of wings ({at_density})"
    else:
        why = (f"Mass: {target:.3g} kg, a pigeon's {mass_model.AUTO_WING_LOADING:g} N/m² on {wing_area:.3g} m² of "
               f"wings, what flapping here carries ({at_density})")
    factors = mass_model.factors({role: p.mass for role, p in properties.items()}, target)
    return {role: mass_model.scaled(p, factors[role]) for role, p in properties.items()}, why


def _merge_light_parts(roles: RoleAssignment, pieces: dict[str, list[_Piece]],
                       properties: dict[str, mass_properties.MassProperties],
                       settings: CreatureSettings) -> RoleAssignment:
    """A head or tail under LIGHTEST_SHARE of the creature stays part of the body (its bones
    follow the torso): a body of a few grams on a joint is no part a flight could use.
    `pieces` and `properties` are changed in place; the roles are returned."""
    total = sum(p.mass for p in properties.values())
    bones, decisions = dict(roles.bones), list(roles.decisions)
    for role in ("head", "tail"):
        share = properties[role].mass / total
        if not 0 < share < LIGHTEST_SHARE:
            continue
        decisions.append(f"The {ROLE_LABELS[role].lower()} ({', '.join(bones[role])}) would weigh {share:.1%} of "
                         f"the creature, under {LIGHTEST_SHARE:.0%}: it stays part of the body")
        bones["body"] = bones["body"] + bones.pop(role)
        pieces["body"] = pieces["body"] + pieces[role]
        pieces[role] = []
        properties["body"] = _mass(pieces["body"], settings)
        properties[role] = mass_properties.combine([])
    if len(decisions) == len(roles.decisions):
        return roles
    return replace(roles, bones=bones, roots={r: b for r, b in roles.roots.items() if r in bones},
                   found_by={r: m for r, m in roles.found_by.items() if r in bones}, decisions=tuple(decisions))


def _check_masses(rig: Rig, roles: RoleAssignment, properties: dict[str, mass_properties.MassProperties]) -> None:
    """Each wing at least LIGHTEST_SHARE of the creature, and the torso the heaviest: it carries
    the others, and a head or wing heavier than it moves it like a rag."""
    torso, total = properties["body"].mass, sum(p.mass for p in properties.values())
    for role in ("wing_left", "wing_right"):
        if properties[role].mass < LIGHTEST_SHARE * total:
            raise RigError(f"In armature '{rig.name}' the {ROLE_LABELS[role].lower()} ({', '.join(roles.bones[role])}) "
                           f"weighs {properties[role].mass / total:.2%} of the creature, under {LIGHTEST_SHARE:.0%}: "
                           "too light for its area to fly stably. Choose the mass model Auto (each wing 5%), or a "
                           "larger Sheet Thickness")
    for role in ROLES[1:]:
        if properties[role].mass > torso:
            raise RigError(f"In armature '{rig.name}' the {ROLE_LABELS[role].lower()} "
                           f"({', '.join(roles.bones[role])}) weighs {properties[role].mass:.3g} kg, more than the "
                           f"body ({', '.join(roles.bones['body'])}: {torso:.3g} kg): the torso must be the heaviest "
                           f"part. Set Flap ▸ Roles ▸ {ROLE_LABELS[role]} to a bone further out, or weight the "
                           "trunk's vertices to the torso bones")


def _mesh_names(rig: Rig) -> str:
    return ", ".join(f"mesh '{m.name}'" for m in rig.meshes)


def _used_vertices(mesh: SkinnedMesh) -> NDArray[np.float64]:
    """The vertices its triangles use: a loose vertex is no part of the creature."""
    used: NDArray[np.float64] = np.asarray(mesh.vertices, float)[np.unique(np.asarray(mesh.triangles, np.int64))]
    return used


_SIZE_BOUNDS = (f"outside {SMALLEST_SIZE * 1e3:g} mm to {LARGEST_SIZE * 1e-3:g} km: smaller, its bodies' inertias "
                f"fall under MuJoCo's smallest value ({MUJOCO_SMALLEST:g}, taken for zero); larger, its speeds and "
                "accelerations head for MuJoCo's largest (1e10, where it declares the flight diverged)")


def _check_geometry(rig: Rig) -> NDArray[np.float64]:
    """Refuse, before any work, a mesh with no finite triangle and a creature MuJoCo cannot size;
    the box (lowest, highest corner) around the finite vertices the meshes' faces use."""
    lowest, highest = np.full(3, np.inf), np.full(3, -np.inf)
    for mesh in rig.meshes:
        if len(mesh.triangles) == 0:
            continue
        used = _used_vertices(mesh)
        finite = np.isfinite(used).all(axis=1)
        corners_finite = np.isfinite(np.asarray(mesh.vertices, float)[mesh.triangles]).all(axis=(1, 2))
        if not corners_finite.any():
            raise MeshError(f"Mesh '{mesh.name}': {np.count_nonzero(~finite)} of the {len(used)} vertices its faces "
                            "use have non-finite coordinates (NaN or infinite), so it has no triangle to build "
                            "from: fix or re-create the mesh")
        if finite.any():
            lowest = np.minimum(lowest, used[finite].min(axis=0))
            highest = np.maximum(highest, used[finite].max(axis=0))
    size = float(np.max(highest - lowest, initial=0.0))
    if np.isfinite(size) and size > 0 and not SMALLEST_SIZE <= size <= LARGEST_SIZE:
        raise RigError(f"Armature '{rig.name}' makes a creature {size:.3g} m across ({_mesh_names(rig)}), "
                       f"{_SIZE_BOUNDS}. Check the armature's and the meshes' scale (Object ▸ Apply ▸ Scale) "
                       "and that no vertex strays far from the mesh")
    distance = float(np.max(np.abs(np.concatenate([lowest, highest])), initial=0.0))
    if np.isfinite(size) and size > 0 and distance > FARTHEST_IN_SIZES * size:
        raise RigError(f"Armature '{rig.name}' makes a creature {size:.3g} m across {distance:.3g} m from the "
                       f"world origin ({_mesh_names(rig)}), over {FARTHEST_IN_SIZES:.0e} times its size away: "
                       "there a coordinate keeps too few digits for its shape (its masses would change). "
                       "Move the creature nearer the origin")
    return np.array([lowest, highest])


def _check_joints(rig: Rig, roles: RoleAssignment, anchors: dict[str, NDArray[np.float64]],
                  mesh_box: NDArray[np.float64]) -> None:
    """Each joint (its role's root bone's head) a point of the creature: finite, and near enough its
    mesh that the two together stay within MuJoCo's sizes."""
    for role, anchor in anchors.items():
        bone = f"Bone '{roles.roots[role]}' of armature '{rig.name}', the {ROLE_LABELS[role].lower()}'s joint,"
        if not np.isfinite(anchor).all():
            raise RigError(f"{bone} has a non-finite head (NaN or infinite): fix or re-create the bone")
        size = float(np.max(np.maximum(mesh_box[1], anchor) - np.minimum(mesh_box[0], anchor)))
        if size > LARGEST_SIZE:
            raise RigError(f"{bone} lies so far from the mesh that the creature would be {size:.3g} m across, "
                           f"{_SIZE_BOUNDS}. Move the bone to the mesh")


def _check_simulable(rig: Rig, properties: dict[str, mass_properties.MassProperties]) -> None:
    """Every body heavy enough for MuJoCo (a tiny creature, or a tiny density)."""
    for role, body in properties.items():
        if body.mass <= 0:
            continue
        smallest_moment = float(symmetric_eigen(body.inertia)[0][0])
        if not (body.mass >= MUJOCO_SMALLEST and smallest_moment >= MUJOCO_SMALLEST):
            raise MeshError(f"{ROLE_LABELS[role]} of armature '{rig.name}' weighs {body.mass:.3g} kg with a smallest "
                            f"moment of inertia of {smallest_moment:.3g} kg·m²: MuJoCo takes masses and inertias "
                            f"under {MUJOCO_SMALLEST:g} for zero and refuses the body; raise the density or make "
                            "the creature bigger")


def _joint_boundaries(rig: Rig, roles: RoleAssignment) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """For the head and the tail, the plane their joint lies in: (point, normal pointing away from the body).

    The normal runs along the role's root bone, from its head (the joint) to its tail. What the
    skin weights give the head but lies behind that plane is trunk.
    """
    bones = {bone.name: bone for bone in rig.bones}
    planes = {}
    for role in ("head", "tail"):
        if role in roles.roots:
            root = bones[roles.roots[role]]
            direction = np.asarray(root.tail, float) - np.asarray(root.head, float)
            if norm(direction) > 1e-9:
                planes[role] = (np.asarray(root.head, float), _unit(direction))
    return planes


def _split_meshes(rig: Rig, roles: RoleAssignment,
                  boundaries: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]], tolerance: float,
                  warnings: list[str]) -> tuple[dict[str, list[_Piece]], int]:
    """Each mesh's valid triangles, grouped by the role whose bones dominate their corners (a head or
    tail triangle behind its joint's plane goes with the body)."""
    role_of_bone = roles.role_of_bone()
    role_index = np.array([ROLES.index(role_of_bone[b.name]) if b.name in role_of_bone else -1
                           for b in rig.bones] or [-1])
    pieces: dict[str, list[_Piece]] = {role: [] for role in ROLES}
    degenerate = 0
    faceless = []
    for mesh in rig.meshes:
        if len(mesh.triangles) == 0:
            faceless.append(mesh.name)
            continue
        vertices = np.asarray(mesh.vertices, float)
        triangles = np.asarray(mesh.triangles, np.int64)
        corners = vertices[triangles]
        finite = np.isfinite(corners).all(axis=(1, 2))
        non_finite = np.count_nonzero(~np.isfinite(_used_vertices(mesh)).all(axis=1))
        if non_finite:
            warnings.append(f"Mesh '{mesh.name}': {non_finite} vertices have non-finite coordinates (NaN or "
                            f"infinite): their {np.count_nonzero(~finite)} triangles are left out")
        with np.errstate(invalid="ignore", over="ignore"):
            doubled = norm(mass_properties.area_vectors(corners))
            longest = norm(corners - np.roll(corners, 1, axis=1)).max(axis=1)
            valid = finite & (doubled > _DEGENERATE_HEIGHT * longest**2)
        degenerate += int(np.count_nonzero(~valid))
        triangles = triangles[valid]
        if len(triangles) == 0:
            continue

        weights = np.zeros((len(vertices), len(ROLES)))
        roles_of_weights = role_index[mesh.weight_bone] if len(mesh.weight_bone) else np.zeros(0, int)
        counted = (roles_of_weights >= 0) & (mesh.weight_value > 0)
        np.add.at(weights, (mesh.weight_vertex[counted], roles_of_weights[counted]), mesh.weight_value[counted])
        unweighted = weights.sum(axis=1) == 0
        used = np.zeros(len(vertices), bool)
        used[triangles] = True
        if np.all(unweighted[used]):
            raise MeshError(f"Mesh '{mesh.name}': none of its vertices is weighted to a deform bone of "
                            f"armature '{rig.name}' (vertex groups must be named after the bones)")
        stray = int(np.count_nonzero(unweighted & used))
        if stray:
            warnings.append(f"Mesh '{mesh.name}': {stray} vertices weighted to no bone go with the body "
                            "(they stay with the armature object, as in Blender)")
        weights[unweighted, ROLES.index("body")] = 1.0
        role_of_triangle = np.argmax(weights[triangles].sum(axis=1), axis=1)
        centroids = vertices[triangles].mean(axis=1)
        for role, (point, normal) in boundaries.items():  # on the plane (a box's face at the joint) is not behind
            behind = (role_of_triangle == ROLES.index(role)) & (((centroids - point) * normal).sum(axis=1) < -tolerance)
            role_of_triangle[behind] = ROLES.index("body")
        # Copies of one corner (flat shading, Edge Split, glTF) are one point: a box split
        # per face is still a closed solid.
        kept = np.unique(triangles)
        points, welded = np.unique(vertices[kept], axis=0, return_inverse=True)
        renumbered = np.zeros(len(vertices), np.int64)
        renumbered[kept] = welded.reshape(-1)
        triangles = renumbered[triangles]
        closed = mass_properties.solid_triangles(points, triangles)  # holes capped, sheets open
        for index, role in enumerate(ROLES):
            mine = role_of_triangle == index
            if np.any(mine):
                pieces[role].append(_Piece(points, triangles[mine], closed[mine]))
    if faceless:
        warnings.append("No faces, skipped: " + ", ".join(f"mesh '{n}'" for n in faceless))
    if not any(pieces.values()):
        if faceless and len(faceless) == len(rig.meshes):
            raise MeshError(f"{_mesh_names(rig)} has no faces: the creature needs a surface")
        raise MeshError(f"{_mesh_names(rig)} has no valid triangles ({degenerate} degenerate dropped)")
    return pieces, degenerate


def _mass(pieces: list[_Piece], settings: CreatureSettings) -> mass_properties.MassProperties:
    parts = []
    for piece in pieces:
        if np.any(piece.closed):
            parts.append(mass_properties.solid_properties(piece.vertices, piece.triangles[piece.closed],
                                                          settings.density))
        if not np.all(piece.closed):
            parts.append(mass_properties.shell_properties(piece.vertices, piece.triangles[~piece.closed],
                                                          settings.density, settings.shell_thickness))
    return mass_properties.combine(parts)


def _unit(vector: NDArray[np.float64]) -> NDArray[np.float64]:
    unit: NDArray[np.float64] = vector / norm(vector)
    return unit


def _flight_frame(properties: dict[str, mass_properties.MassProperties],
                  rig_up: NDArray[np.float64]) -> tuple[NDArray[np.float64], str]:
    """Rotation whose columns are forward, left, up (world), and what forward came from.

    A lying creature faces along its torso (or its head). Where the frame so found is pitched
    more than LEVEL_TOLERANCE from the rig's up (a game character standing in its rest pose,
    a bird modelled nose-up), the creature keeps the rig's up and faces the horizontal way its
    left wing says (forward = left × up): it flies as it stands, not beak-down.
    """
    lateral = properties["wing_left"].com - properties["wing_right"].com
    if norm(lateral) < 1e-9:
        raise RigError("The left and right wings have the same centre of mass: cannot tell the "
                       "creature's left-right axis")
    left = _unit(lateral)
    toward_head = properties["head"].com - properties["body"].com
    toward_head = toward_head - left * dot(toward_head, left)
    if norm(toward_head) < 1e-9:
        raise RigError("The head lies on the line between the wings: cannot tell forward")
    forward, forward_from = _unit(toward_head), "head direction"
    moments, axes = symmetric_eigen(properties["body"].inertia)
    long_axis = axes[:, 0] - left * dot(axes[:, 0], left)
    if moments[0] < 0.5 * moments[1] and norm(long_axis) > 0.5:
        long_axis = _unit(long_axis) * np.sign(dot(long_axis, forward))
        if dot(long_axis, forward) > math.cos(math.radians(45)):
            forward, forward_from = long_axis, "torso long axis"
    up = np.cross(forward, left)
    upright = rig_up - left * dot(rig_up, left)
    if norm(upright) > 0.5:
        pitch = math.degrees(math.acos(min(1.0, float(dot(up, _unit(upright))))))
        if pitch > LEVEL_TOLERANCE:
            up = _unit(upright)
            return (np.column_stack([np.cross(left, up), left, up]),
                    f"the rig's up: its {forward_from} gave a frame pitched {pitch:.0f}° from it")
    return np.column_stack([forward, left, up]), forward_from


def _chosen_frame(rig: Rig, properties: dict[str, mass_properties.MassProperties],
                  axis: str) -> tuple[NDArray[np.float64], str]:
    """Forward along the armature's axis the user chose; left from the wings, made square to it."""
    forward = _unit(np.asarray(rig.axes, float)[:, "xyz".index(axis[1])] * (1.0 if axis[0] == "+" else -1.0))
    lateral = properties["wing_left"].com - properties["wing_right"].com
    left = lateral - forward * dot(lateral, forward)
    if not norm(left) > 1e-9 * max(float(norm(lateral)), 1e-300):
        raise SettingError(f"Forward axis {axis.upper()} of armature '{rig.name}' runs from one wing to the other: "
                           "it cannot be the way the creature faces; choose another axis, or Auto")
    left = _unit(left)
    return np.column_stack([forward, left, np.cross(forward, left)]), f"the armature's {axis.upper()} axis (chosen)"


def _bone_head(rig: Rig, name: str) -> NDArray[np.float64]:
    return np.asarray(next(b.head for b in rig.bones if b.name == name), float)


def _body(role: str, roles: RoleAssignment, pieces: list[_Piece], world: mass_properties.MassProperties,
          anchors: dict[str, NDArray[np.float64]], origin: NDArray[np.float64], rotation: NDArray[np.float64]) -> BodySpec:
    """One body in its own frame: origin at its joint (the torso: its centre of mass)."""
    body_origin = anchors[role]
    to_local = rotation.T
    vertices, faces, closed = _local_mesh(pieces, body_origin, to_local)
    surface = DragSurface.of_triangles(vertices[faces], closed)
    kinds = {"solid" if c else "shell" for c in np.unique(closed)}  # one of each, not one per triangle
    return BodySpec(
        name=role, bones=roles.bones[role], parent=None if role == "body" else "body",
        pos=np.zeros(3) if role == "body" else matmul(to_local, body_origin - origin),
        mass=world.mass, com=matmul(to_local, world.com - body_origin),
        inertia=matmul(matmul(to_local, world.inertia), rotation),
        mass_model=" + ".join(sorted(kinds, reverse=True)), vertices=vertices, faces=faces, surface=surface)


def _local_mesh(pieces: list[_Piece], body_origin: NDArray[np.float64], to_local: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """The pieces' triangles as one indexed mesh in the body's frame (unused vertices dropped)."""
    vertices, faces, closed, offset = [], [], [], 0
    for piece in pieces:
        used, inverse = np.unique(piece.triangles, return_inverse=True)
        vertices.append(matmul(piece.vertices[used] - body_origin, to_local.T))
        faces.append(inverse.reshape(-1, 3) + offset)
        closed.append(piece.closed)
        offset += len(used)
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(closed)


def _moment_about_axis(body: BodySpec, axis: NDArray[np.float64]) -> float:
    """The body's moment of inertia about an axis through its origin (its joint)."""
    r = body.com
    about_origin = body.inertia + body.mass * (dot(r, r) * np.eye(3) - np.outer(r, r))
    return quadratic_form(about_origin, axis)


def _moved_moment(bodies: tuple[BodySpec, ...], body: BodySpec, axis: NDArray[np.float64]) -> float:
    """The moment a joint's spring or servo moves: the lighter of its two sides about the joint's
    axis (the body, or everything else taken as rigid). Set against the body alone, a 140 kg
    head on a 21 g torso rang at 3,000 times its frequency and blew up with zero controls."""
    own = _moment_about_axis(body, axis)
    rest = sum(_moment_about_point(other, other.pos - body.pos, axis) for other in bodies if other is not body)
    return min(own, rest)


def _moment_about_point(body: BodySpec, joint_to_origin: NDArray[np.float64], axis: NDArray[np.float64]) -> float:
    """A body's moment about an axis through a point (a joint), given the vector from that point
    to the body's origin (every body frame has the creature frame's axes)."""
    r = joint_to_origin + body.com
    about = body.inertia + body.mass * (dot(r, r) * np.eye(3) - np.outer(r, r))
    return quadratic_form(about, axis)


def _joints(bodies: tuple[BodySpec, ...], settings: CreatureSettings,
            sweep: float = 0.0) -> tuple[tuple[JointSpec, ...], tuple[ServoSpec, ...]]:
    """The joints and their servos; a swept wing's hinges are turned with it (wing_sweep.rest_turn),
    as if the sweep were a joint at the shoulder before them."""
    joints, servos = [], []
    right = np.array([0.0, -1.0, 0.0])
    for body in bodies:
        if body.name in ("head", "tail"):
            omega = 2 * math.pi * settings.elastic_frequency
            for kind, axis in (("pitch", right), ("yaw", np.array([0.0, 0.0, 1.0]))):
                moment = _moved_moment(bodies, body, axis)
                joints.append(JointSpec(f"{body.name}_{kind}", body.name, kind, axis,
                                        (-settings.elastic_range, settings.elastic_range),
                                        stiffness=moment * omega**2,
                                        damping=2 * settings.elastic_damping_ratio * moment * omega))
        elif body.name.startswith("wing"):
            forward: NDArray[np.float64] = np.array([1.0, 0.0, 0.0])
            flap_axis = forward * (1 if body.name == "wing_left" else -1)
            turn = wing_sweep.rest_turn(body.name, sweep)
            modelled_com = matmul(body.com, turn) if sweep else body.com  # turnᵀ · com: as the rig models it
            span = modelled_com - flap_axis * dot(modelled_com, flap_axis)
            feather_axis: NDArray[np.float64] = _unit(span) * np.sign(dot(span, right)) if norm(span) > 1e-9 else right
            if sweep:
                flap_axis, feather_axis = matmul(turn, flap_axis), matmul(turn, feather_axis)
            omega = 2 * math.pi * settings.servo_frequency
            for kind, axis, limit in (("flap", flap_axis, settings.flap_range),
                                      ("feather", feather_axis, settings.feather_range)):
                name = f"{body.name}_{kind}"
                moment = _moved_moment(bodies, body, axis)
                joints.append(JointSpec(name, body.name, kind, axis, (-limit, limit),
                                        armature=settings.servo_armature * moment))
                servos.append(ServoSpec(name, name, kp=moment * omega**2,
                                        kv=2 * settings.servo_damping_ratio * moment * omega,
                                        force_limit=settings.motor_force_limit))
    return tuple(joints), tuple(servos)
