"""The spec file round-trips, and the MuJoCo model built from it is the creature."""

import math

import mujoco
import numpy as np
import pytest

from flap_addon.creature.build import build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.creature.spec import CreatureSpec
from flap_addon.errors import SpecError
from flap_addon.flight.mujoco_model import build_mjspec, compile_model, export_model


@pytest.fixture(scope="module")
def paper():
    return build_creature(paper_rig())


def assert_same_spec(a, b):
    assert (a.name, a.settings, a.source, a.dropped, a.warnings) == (b.name, b.settings, b.source, b.dropped,
                                                                      b.warnings)
    np.testing.assert_array_equal(a.creature_to_world, b.creature_to_world)
    for x, y in zip(a.bodies, b.bodies, strict=True):
        assert (x.name, x.bones, x.parent, x.mass, x.mass_model) == (y.name, y.bones, y.parent, y.mass, y.mass_model)
        for key in ("pos", "com", "inertia", "vertices", "faces"):
            np.testing.assert_array_equal(getattr(x, key), getattr(y, key))
        for key in ("centroids", "normals", "areas", "closed"):
            np.testing.assert_array_equal(getattr(x.surface, key), getattr(y.surface, key))
    for x, y in zip(a.joints, b.joints, strict=True):
        assert (x.name, x.range, x.stiffness, x.damping) == (y.name, y.range, y.stiffness, y.damping)
        np.testing.assert_array_equal(x.axis, y.axis)
    assert a.servos == b.servos


def test_spec_round_trip(tmp_path, paper):
    path = paper.save(tmp_path / "paper.creature.npz")
    assert_same_spec(CreatureSpec.load(path), paper)
    assert [p.name for p in tmp_path.iterdir()] == ["paper.creature.npz"]  # no partial file left behind


def test_spec_version_and_format_are_checked(tmp_path, paper):
    future = paper.__class__(**{**paper.__dict__, "version": 99})
    with pytest.raises(SpecError, match="has version 99; this Flap reads version 1"):
        CreatureSpec.load(future.save(tmp_path / "future.npz"))
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(SpecError, match="not a Flap creature spec"):
        CreatureSpec.load(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(SpecError, match="Cannot read creature spec"):
        CreatureSpec.load(tmp_path / "junk.npz")


def test_model_carries_the_spec(paper):
    model = compile_model(paper)
    assert model.nbody == 6 and model.nu == 4 and model.ngeom == 5
    for body in paper.bodies:
        index = model.body(body.name).id
        assert model.body_mass[index] == pytest.approx(body.mass, rel=1e-12)
        np.testing.assert_allclose(model.body_ipos[index], body.com, atol=1e-12)
        np.testing.assert_allclose(np.sort(model.body_inertia[index]), np.linalg.eigvalsh(body.inertia), rtol=1e-9)
    for joint in paper.joints:
        compiled = model.joint(joint.name)
        np.testing.assert_allclose(compiled.axis, joint.axis, atol=1e-12)
        np.testing.assert_allclose(compiled.range, joint.range)
        assert compiled.limited
    assert not np.any(model.geom_contype) and not np.any(model.geom_conaffinity)  # nothing collides


def test_exported_xml_loads_as_the_same_model(tmp_path, paper):
    written = export_model(paper, tmp_path / "paper.xml")
    assert {p.name for p in written.values()} == {"paper.xml", "paper.drag.npz", "paper.creature.npz"}
    loaded, built = mujoco.MjModel.from_xml_path(str(written["model"])), compile_model(paper)
    for field in ("body_mass", "body_pos", "body_ipos", "body_inertia", "jnt_axis", "jnt_range",
                  "jnt_stiffness", "dof_damping", "actuator_gainprm", "actuator_biasprm", "actuator_ctrlrange"):
        np.testing.assert_allclose(getattr(loaded, field), getattr(built, field), rtol=1e-5, atol=1e-9,
                                   err_msg=field)
    drag = np.load(written["drag"])
    for body in paper.bodies:
        for key in ("centroids", "normals", "areas", "closed"):
            np.testing.assert_array_equal(drag[f"{body.name}/{key}"], getattr(body.surface, key))


def in_torso_frame(model, data, body, local_point):
    """A point fixed in `body`, seen from the torso (which the servo's reaction turns too)."""
    wing, torso = model.body(body).id, model.body("body").id
    world = data.xpos[wing] + data.xmat[wing].reshape(3, 3) @ local_point
    return data.xmat[torso].reshape(3, 3).T @ (world - data.xpos[torso])


@pytest.mark.parametrize("side", ["left", "right"])
def test_servo_signs_lift_the_wing_and_the_leading_edge(paper, side):
    """+flap raises each wing, +feather raises its leading edge (nose up), via the real servos."""
    spec = build_mjspec(paper, gravity=0.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    body = f"wing_{side}"
    data.ctrl[model.actuator(f"{body}_flap").id] = 0.5
    data.ctrl[model.actuator(f"{body}_feather").id] = 0.3
    mujoco.mj_step(model, data, 240)
    mujoco.mj_kinematics(model, data)
    assert data.qpos[model.joint(f"{body}_flap").qposadr[0]] == pytest.approx(0.5, abs=0.02)
    tip = np.array([0, 1.1 if side == "left" else -1.1, 0])
    tip_height = in_torso_frame(model, data, body, tip)[2]
    assert tip_height == pytest.approx(1.1 * math.sin(0.5), rel=0.05)
    leading_edge = in_torso_frame(model, data, body, np.array([0.2, 0, 0]))[2]
    assert leading_edge == pytest.approx(0.2 * math.sin(0.3) * math.cos(0.5), rel=0.05)  # axis tilted by the flap
