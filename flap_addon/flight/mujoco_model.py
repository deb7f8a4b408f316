"""Creature spec -> MuJoCo model (via mujoco.MjSpec), and its export as MJCF.

The torso floats on a free joint; head and tail hang on stiff elastic hinges;
each wing has a flapping and a feathering hinge driven by position servos.
Bodies carry their inertia explicitly; their meshes are visual only (no
collisions: flat wing sheets would break MuJoCo's convex hulls). A site at each
body's centre of mass carries a velocimeter and a gyro: the twist the drag needs.
"""

from pathlib import Path
from typing import TypedDict, Unpack

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..creature.spec import CreatureSpec
from ..errors import SpecError
from .task import INTEGRATORS as FLIGHT_INTEGRATORS
from .task import FlightSettings

ROOT_JOINT = "root"
_DEFAULT = FlightSettings()
# FlightSettings.integrator's names (rk4 by default: with implicitfast at 1/240 s, 9 Hz
# flapping in vacuum pushed the creature's centre of mass to 7.1 m/s in 1 s, a time-step
# error that "flew" without air; RK4 gave 0.038 m/s, at 2-3x the cost per step).
INTEGRATORS = {name: getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}") for name in FLIGHT_INTEGRATORS}


class ModelOptions(TypedDict, total=False):
    """build_mjspec's options, for compile_model."""

    position: ArrayLike
    timestep: float
    gravity: float
    integrator: str


def build_mjspec(spec: CreatureSpec, position: ArrayLike = (0.0, 0.0, 0.0), timestep: float = _DEFAULT.timestep,
                 gravity: float = _DEFAULT.gravity, integrator: str = _DEFAULT.integrator) -> mujoco.MjSpec:
    model = mujoco.MjSpec()
    model.modelname = spec.name
    model.compiler.degree = False
    model.option.timestep = timestep
    model.option.gravity = [0.0, 0.0, -gravity]
    model.option.integrator = INTEGRATORS[integrator]
    parents: dict[str | None, mujoco.MjsBody] = {None: model.worldbody}
    for body in spec.bodies:  # the torso comes first; the others hang on it
        pos = np.asarray(position, float) + body.pos if body.parent is None else body.pos
        node = parents[body.parent].add_body(name=body.name, pos=pos)
        node.explicitinertial = True
        node.mass = body.mass
        node.ipos = body.com
        inertia = body.inertia
        node.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
                            inertia[1, 2]]
        if body.parent is None:
            node.add_freejoint(name=ROOT_JOINT)
        parents[body.name] = node
        # The drag needs each body's own twist at its centre of mass, in its own axes.
        node.add_site(name=f"{body.name}_com", pos=body.com)
        model.add_sensor(name=f"{body.name}_velocity", type=mujoco.mjtSensor.mjSENS_VELOCIMETER,
                         objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{body.name}_com")
        model.add_sensor(name=f"{body.name}_spin", type=mujoco.mjtSensor.mjSENS_GYRO,
                         objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{body.name}_com")
        if len(body.faces):
            mesh = model.add_mesh(name=f"{body.name}_surface", uservert=body.vertices.ravel(),
                                  userface=body.faces.ravel())
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
            node.add_geom(name=f"{body.name}_surface", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh.name,
                          contype=0, conaffinity=0, group=1, mass=0, density=0)
    for joint in spec.joints:
        parents[joint.body].add_joint(name=joint.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=joint.axis,
                                      range=list(joint.range), limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                                      stiffness=joint.stiffness, damping=joint.damping,
                                      armature=joint.armature)
    ranges = {joint.name: joint.range for joint in spec.joints}
    for servo in spec.servos:
        actuator = model.add_actuator(name=servo.name, target=servo.joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=servo.kp, kv=servo.kv)
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = list(ranges[servo.joint])
        if servo.force_limit > 0:
            actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            actuator.forcerange = [-servo.force_limit, servo.force_limit]
    return model


def compile_model(spec: CreatureSpec, **options: Unpack[ModelOptions]) -> mujoco.MjModel:
    return compiled(build_mjspec(spec, **options), spec)


def compiled(model: mujoco.MjSpec, spec: CreatureSpec) -> mujoco.MjModel:
    """The compiled model, or a SpecError naming the creature and what MuJoCo refused (a creature
    read from a file has not been through the build's checks)."""
    try:
        return model.compile()
    except ValueError as refusal:
        reason = " ".join(str(refusal).split())
        raise SpecError(f"Creature '{spec.name}' cannot be simulated: MuJoCo refuses it ({reason})") from refusal


def export_model(spec: CreatureSpec, xml_path: Path | str) -> dict[str, Path]:
    """Write `<name>.xml` (MJCF), `<name>.drag.npz` (drag surfaces per body) and
    `<name>.creature.npz` (the spec, for the command line's --creature)."""
    xml_path = Path(xml_path)
    stem = xml_path.with_suffix("")
    model = build_mjspec(spec)
    compiled(model, spec)
    xml_path.write_text(model.to_xml())
    drag_path = stem.with_name(stem.name + ".drag.npz")
    drag: dict[str, NDArray[np.float64] | NDArray[np.bool_]] = {}
    for body in spec.bodies:
        for key in ("centroids", "normals", "areas", "closed"):
            drag[f"{body.name}/{key}"] = getattr(body.surface, key)
    np.savez(drag_path, **drag)
    spec_path = spec.save(stem.with_name(stem.name + ".creature.npz"))
    return {"model": xml_path, "drag": drag_path, "spec": spec_path}
