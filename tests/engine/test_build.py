"""From rig arrays to bodies, frame, joints and servos: checked against hand values."""

import dataclasses
import math
import re

import numpy as np
import pytest

from flap_addon.creature.build import CreatureSettings, build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.errors import MeshError, RigError, SettingError, SpecError
from flap_addon.rig import SkinnedMesh

DENSITY = 100.0
# Box sizes of the paper creature (paper_creature._PARTS), in metres.
BOXES = {"body": (0.13, 0.60, 0.11), "head": (0.10, 0.16, 0.10), "tail": (0.24, 0.30, 0.02),
         "wing_left": (1.135, 0.40, 0.01), "wing_right": (1.135, 0.40, 0.01)}


def box_area(a, b, c):
    return 2 * (a * b + b * c + a * c)


@pytest.fixture(scope="module")
def paper():
    return build_creature(paper_rig())


def with_mesh(rig, **changes):
    return dataclasses.replace(rig, meshes=(dataclasses.replace(rig.meshes[0], **changes),))


def transformed(rig, rotation, offset, scale=1.0):
    def move(points):
        return scale * np.asarray(points) @ rotation.T + offset
    bones = tuple(dataclasses.replace(b, head=move(b.head), tail=move(b.tail)) for b in rig.bones)
    meshes = tuple(dataclasses.replace(m, vertices=move(m.vertices)) for m in rig.meshes)
    return dataclasses.replace(rig, bones=bones, meshes=meshes, up_hint=rotation @ rig.up_hint, axes=rotation @ rig.axes)


def rotation_about(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@pytest.mark.parametrize("role", list(BOXES))
def test_mass_and_drag_area_match_the_boxes(paper, role):
    a, b, c = BOXES[role]
    body = paper.body(role)
    assert body.mass == pytest.approx(DENSITY * a * b * c, rel=1e-9)
    assert body.mass_model == "solid"
    assert body.surface.areas.sum() == pytest.approx(box_area(a, b, c), rel=1e-9)
    assert np.allclose(np.linalg.norm(body.surface.normals, axis=1), 1.0)
    outward = np.einsum("ij,ij->i", body.surface.centroids - body.com, body.surface.normals)
    assert np.all(outward > 0)


def test_totals_and_span(paper):
    assert paper.total_mass == pytest.approx(2.07, rel=1e-9)
    assert paper.span == pytest.approx(2.4, rel=1e-12)
    assert paper.triangle_count == 488
    assert paper.dropped == {"degenerate triangles": 0}
    assert paper.warnings == ()


def test_flight_frame_comes_from_the_rig(paper):
    rotation = paper.creature_to_world[:3, :3]
    np.testing.assert_allclose(rotation, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-12)  # fwd -Y, left +X
    np.testing.assert_allclose(paper.creature_to_world[:3, 3], paper.body("body").com + [0, 0, 0], atol=1e-12)
    assert paper.source["forward_from"] == "torso long axis"


def test_joints_axes_and_limits(paper):
    joints = {j.name: j for j in paper.joints}
    assert set(joints) == {"head_pitch", "head_yaw", "tail_pitch", "tail_yaw", "wing_left_flap",
                           "wing_left_feather", "wing_right_flap", "wing_right_feather"}
    np.testing.assert_allclose(joints["wing_left_flap"].axis, [1, 0, 0])  # +angle lifts the left wing
    np.testing.assert_allclose(joints["wing_right_flap"].axis, [-1, 0, 0])  # and the right one
    for side in ("left", "right"):
        np.testing.assert_allclose(joints[f"wing_{side}_feather"].axis, [0, -1, 0], atol=1e-12)  # nose-up
        assert joints[f"wing_{side}_flap"].range == (-math.pi / 2, math.pi / 2)
        assert joints[f"wing_{side}_feather"].range == (-math.pi / 4, math.pi / 4)
    for name in ("head_pitch", "head_yaw", "tail_pitch", "tail_yaw"):
        assert joints[name].stiffness > 0 and joints[name].damping > 0
    # the wing joints sit at the wing bones' heads: 0.065 m beside the torso's centre line
    np.testing.assert_allclose(paper.body("wing_left").pos, [0, 0.065, 0], atol=1e-12)
    np.testing.assert_allclose(paper.body("head").pos, [0.30, 0, 0], atol=1e-12)


def test_servo_gains_from_the_wing_inertia(paper):
    servos = {s.name: s for s in paper.servos}
    wing = paper.body("wing_left")
    r = wing.com
    about_joint = wing.inertia + wing.mass * (r @ r * np.eye(3) - np.outer(r, r))
    omega = 2 * math.pi * 20.0
    assert servos["wing_left_flap"].kp == pytest.approx(about_joint[0, 0] * omega**2, rel=1e-12)
    assert servos["wing_left_flap"].kv == pytest.approx(2 * 0.5 * about_joint[0, 0] * omega, rel=1e-12)
    # DESIGN.md: kp ≈ 3000 (flap) and 100 (feather) followed targets well; damping is
    # ours (0.5 of critical: see CreatureSettings.servo_damping_ratio)
    assert servos["wing_left_flap"].kp == pytest.approx(3000, rel=0.1)
    assert servos["wing_left_feather"].kp == pytest.approx(100, rel=0.1)
    assert all(s.force_limit == 0 for s in paper.servos)
    joints = {j.name: j for j in paper.joints}
    assert joints["wing_left_flap"].armature == pytest.approx(0.3 * about_joint[0, 0], rel=1e-12)
    limited = build_creature(paper_rig(), CreatureSettings(motor_force_limit=150.0))
    assert all(s.force_limit == 150.0 for s in limited.servos)


def test_moving_and_turning_the_rig_moves_only_the_frame(paper):
    rotation = rotation_about([1, 2, 3], 0.7)
    moved = build_creature(transformed(paper_rig(), rotation, np.array([3.0, -2.0, 5.0])))
    np.testing.assert_allclose(moved.creature_to_world[:3, :3], rotation @ paper.creature_to_world[:3, :3],
                               atol=1e-12)
    for original, body in zip(paper.bodies, moved.bodies):
        assert body.mass == pytest.approx(original.mass, rel=1e-9)
        np.testing.assert_allclose(body.com, original.com, atol=1e-12)
        np.testing.assert_allclose(body.inertia, original.inertia, atol=1e-12)
        np.testing.assert_allclose(body.surface.centroids, original.surface.centroids, atol=1e-12)


def test_scale_scales_mass_by_its_cube(paper):
    bigger = build_creature(transformed(paper_rig(), np.eye(3), np.zeros(3), scale=2.0))
    assert bigger.total_mass == pytest.approx(8 * paper.total_mass, rel=1e-9)
    assert bigger.span == pytest.approx(4.8, rel=1e-12)


def test_degenerate_triangles_are_dropped_and_counted(paper):
    rig = paper_rig()
    mesh = rig.meshes[0]
    vertices = np.vstack([mesh.vertices, [[np.nan, 0, 0]]])
    bad = np.array([[0, 0, 1], [0, 1, len(vertices) - 1]])  # zero area; a NaN corner
    rig = with_mesh(rig, vertices=vertices, triangles=np.vstack([mesh.triangles, bad]))
    spec = build_creature(rig)
    assert spec.dropped == {"degenerate triangles": 2}
    assert spec.triangle_count == paper.triangle_count
    assert spec.total_mass == pytest.approx(paper.total_mass, rel=1e-12)


def test_unweighted_vertices_go_with_the_body():
    rig = paper_rig()
    mesh = rig.meshes[0]
    tail = rig.bone_index()["tail"]
    keep = mesh.weight_bone != tail
    rig = with_mesh(rig, weight_vertex=mesh.weight_vertex[keep], weight_bone=mesh.weight_bone[keep],
                    weight_value=mesh.weight_value[keep])
    spec = build_creature(rig)
    assert [b.name for b in spec.bodies] == ["body", "head", "wing_left", "wing_right"]
    assert spec.body("body").mass == pytest.approx(DENSITY * (0.13 * 0.6 * 0.11 + 0.24 * 0.3 * 0.02), rel=1e-9)
    assert any("vertices weighted to no bone go with the body" in w for w in spec.warnings)
    assert any("Tail bones (tail) dominate no triangles" in w for w in spec.warnings)


def test_a_mesh_weighted_to_no_bone_is_named():
    rig = with_mesh(paper_rig(), weight_vertex=np.zeros(0, int), weight_bone=np.zeros(0, int),
                    weight_value=np.zeros(0))
    with pytest.raises(MeshError, match="Mesh 'FlapCreature': none of its vertices is weighted"):
        build_creature(rig)


def test_a_mesh_with_no_faces_is_named():
    rig = with_mesh(paper_rig(), triangles=np.zeros((0, 3), int))
    with pytest.raises(MeshError, match="mesh 'FlapCreature' has no faces"):
        build_creature(rig)
    extra = SkinnedMesh("Points", np.zeros((3, 3)), np.zeros((0, 3), int), np.zeros(0, int),
                        np.zeros(0, int), np.zeros(0))
    rig = paper_rig()
    spec = build_creature(dataclasses.replace(rig, meshes=rig.meshes + (extra,)))
    assert "No faces, skipped: mesh 'Points'" in spec.warnings


def test_no_skinned_mesh_is_named():
    with pytest.raises(MeshError, match="Armature 'FlapCreatureRig' has no skinned mesh"):
        build_creature(dataclasses.replace(paper_rig(), meshes=()))


def test_open_sheet_wings_are_shells():
    """A wing of one layer of faces (a membrane) weighs density x thickness x area."""
    rig = paper_rig()
    mesh = rig.meshes[0]
    wing_l = rig.bone_index()["wing.L"]
    wing_vertices = mesh.weight_vertex[mesh.weight_bone == wing_l]
    top = wing_vertices[mesh.vertices[wing_vertices, 2] > 0]
    upper_faces = np.all(np.isin(mesh.triangles, top), axis=1)
    others = ~np.any(np.isin(mesh.triangles, wing_vertices), axis=1)
    spec = build_creature(with_mesh(rig, triangles=mesh.triangles[others | upper_faces]),
                          CreatureSettings(shell_thickness=0.002))
    wing = spec.body("wing_left")
    assert wing.mass_model == "shell"
    assert wing.mass == pytest.approx(DENSITY * 0.002 * 1.135 * 0.40, rel=1e-9)
    assert wing.surface.areas.sum() == pytest.approx(1.135 * 0.40, rel=1e-9)
    assert not wing.surface.closed.any() and spec.body("body").surface.closed.all()


def test_dense_meshes_warn():
    spec = build_creature(paper_rig(), CreatureSettings(dense_mesh_triangles=100))
    assert any("488 drag triangles: drag will be slow" in w for w in spec.warnings)


@pytest.mark.parametrize("setting, value", [("density", 0.0), ("shell_thickness", -1.0),
                                            ("motor_force_limit", float("nan")), ("flap_range", float("inf"))])
def test_bad_settings_are_named(setting, value):
    with pytest.raises(SettingError, match=f"Setting '{setting}'"):
        build_creature(paper_rig(), CreatureSettings(**{setting: value}))


def test_corners_split_per_face_still_make_solids(paper):
    """Flat shading, Edge Split or a glTF import give every face its own copy of a corner."""
    rig = paper_rig()
    mesh = rig.meshes[0]
    corner_of = mesh.triangles.reshape(-1)
    weights_of_vertex = {v: [] for v in range(len(mesh.vertices))}
    for v, b, w in zip(mesh.weight_vertex, mesh.weight_bone, mesh.weight_value):
        weights_of_vertex[v].append((b, w))
    split = [(i, b, w) for i, v in enumerate(corner_of) for b, w in weights_of_vertex[v]]
    vertex, bone, weight = (np.array(column) for column in zip(*split))
    spec = build_creature(with_mesh(rig, vertices=mesh.vertices[corner_of],
                                    triangles=np.arange(len(corner_of)).reshape(-1, 3),
                                    weight_vertex=vertex, weight_bone=bone, weight_value=weight))
    for body, original in zip(spec.bodies, paper.bodies):
        assert body.mass_model == "solid"
        assert body.mass == pytest.approx(original.mass, rel=1e-9)


def with_loose_vertex(rig, position):
    """The rig with one more vertex, used by no triangle and weighted to no bone."""
    mesh = rig.meshes[0]
    return with_mesh(rig, vertices=np.vstack([mesh.vertices, [position]]))


def body_masses(spec):
    return {body.name: (body.mass, body.mass_model) for body in spec.bodies}


# Blender stores an infinite coordinate as the largest 32-bit float.
@pytest.mark.parametrize("x", [1e6, 1e7, np.finfo(np.float32).max, math.inf, math.nan])
def test_a_loose_vertex_far_away_changes_nothing(paper, x):
    spec = build_creature(with_loose_vertex(paper_rig(), [x, 0.0, 0.0]))
    assert spec.dropped == {"degenerate triangles": 0}
    assert spec.triangle_count == paper.triangle_count
    for body, original in zip(spec.bodies, paper.bodies):
        assert (body.name, body.mass_model) == (original.name, original.mass_model)
        assert body.mass == pytest.approx(original.mass, rel=1e-9)
        np.testing.assert_allclose(body.inertia, original.inertia, rtol=1e-9, atol=1e-15)


def test_a_small_triangle_is_judged_by_its_own_size(paper):
    """A real triangle a micrometre across, in a creature 2.4 m across, is kept."""
    rig = paper_rig()
    mesh = rig.meshes[0]
    corner = mesh.vertices[mesh.triangles[0, 0]]
    vertices = np.vstack([mesh.vertices, corner + [[1e-6, 0, 0], [0, 1e-6, 0]]])
    n = len(mesh.vertices)
    spec = build_creature(with_mesh(rig, vertices=vertices,
                                    triangles=np.vstack([mesh.triangles, [[mesh.triangles[0, 0], n, n + 1]]])))
    assert spec.dropped == {"degenerate triangles": 0}
    assert spec.triangle_count == paper.triangle_count + 1


def test_a_triangle_reaching_far_away_makes_the_creature_too_big():
    rig = paper_rig()
    mesh = rig.meshes[0]
    stretched = mesh.vertices.copy()
    stretched[mesh.triangles[0, 0]] = [1e7, 0.0, 0.0]
    with pytest.raises(RigError, match=r"Armature 'FlapCreatureRig' makes a creature 1e\+07 m across "
                                       r"\(mesh 'FlapCreature'\), outside 1 mm to 1 km: .* no vertex strays far"):
        build_creature(with_mesh(rig, vertices=stretched))


def test_non_finite_vertices_are_named():
    rig = paper_rig()
    mesh = rig.meshes[0]
    with pytest.raises(MeshError, match=r"Mesh 'FlapCreature': 254 of the 254 vertices its faces use have "
                                        r"non-finite coordinates \(NaN or infinite\)"):
        build_creature(with_mesh(rig, vertices=np.full_like(mesh.vertices, np.nan)))
    some = mesh.vertices.copy()
    some[mesh.triangles[0]] = math.inf
    spec = build_creature(with_mesh(rig, vertices=some))
    assert spec.dropped["degenerate triangles"] > 0
    assert any(w.startswith("Mesh 'FlapCreature': 3 vertices have non-finite coordinates (NaN or infinite): "
                            "their ") for w in spec.warnings)


@pytest.mark.parametrize("scale, size", [(1e-6, "2.4e-06"), (1e-4, "0.00024"), (1e4, "2.4e+04"), (1e38, "2.4e+38")])
def test_a_creature_too_small_or_too_big_for_mujoco_is_refused(scale, size):
    rig = transformed(paper_rig(), np.eye(3), np.zeros(3), scale=scale)
    with pytest.raises(RigError, match=rf"Armature 'FlapCreatureRig' makes a creature {re.escape(size)} m across "
                                       r"\(mesh 'FlapCreature'\), outside 1 mm to 1 km: smaller, its bodies' "
                                       r"inertias fall under MuJoCo's smallest value"):
        build_creature(rig)


def test_a_body_too_light_for_mujoco_is_refused():
    """In the size bounds, but a centimetre creature of balsa has a head MuJoCo takes for massless."""
    rig = transformed(paper_rig(), np.eye(3), np.zeros(3), scale=0.005)
    with pytest.raises(MeshError, match=r"Head of armature 'FlapCreatureRig' weighs 2e-08 kg with a smallest "
                                        r"moment of inertia of 8.33e-16 kg·m²: MuJoCo takes masses and inertias "
                                        r"under 1e-15 for zero"):
        build_creature(rig)
    with pytest.raises(MeshError, match=r"weighs .* raise the density or make the creature bigger"):
        build_creature(paper_rig(), CreatureSettings(density=1e-12))


def test_a_creature_mujoco_refuses_is_named(paper):
    """A spec read from a file has not been through the build's checks: MuJoCo's refusal is a SpecError."""
    from flap_addon.flight.aero_batch import AeroBatch
    from flap_addon.flight.mujoco_model import compile_model
    from flap_addon.flight.task import FlightSettings

    broken = dataclasses.replace(paper, bodies=(dataclasses.replace(paper.bodies[0], inertia=np.zeros((3, 3))),)
                                 + paper.bodies[1:])
    refusal = (r"Creature 'FlapCreatureRig' cannot be simulated: MuJoCo refuses it "
               r"\(Error: .*inertia.*Element name 'body'")
    with pytest.raises(SpecError, match=refusal):
        compile_model(broken)
    with pytest.raises(SpecError, match=refusal):  # what a run flies
        AeroBatch(broken, FlightSettings(), capacity=1)


@pytest.mark.parametrize("head, match", [
    ([math.nan, 0.0, 0.0], r"has a non-finite head \(NaN or infinite\): fix or re-create the bone"),
    ([1e6, 0.0, 0.0], r"lies so far from the mesh that the creature would be 1e\+06 m across, outside 1 mm to 1 km"),
])
def test_a_joint_that_is_no_point_of_the_creature_is_refused(head, match):
    """The left wing hinges at its root bone's head: a NaN or far-away head is no joint MuJoCo can fly."""
    rig = paper_rig()
    bones = tuple(dataclasses.replace(b, head=np.array(head)) if b.name == "wing.L" else b for b in rig.bones)
    with pytest.raises(RigError, match=r"Bone 'wing.L' of armature 'FlapCreatureRig', the left wing's joint, " + match):
        build_creature(dataclasses.replace(rig, bones=bones))


@pytest.mark.parametrize("offset", [1e9, 1e30])
def test_a_creature_too_far_from_the_origin_for_its_digits_is_refused_by_name(offset):
    with pytest.raises(RigError, match="from the world origin .* Move the creature nearer the origin"):
        build_creature(paper_rig((offset, 0.0, 0.0)))


def test_a_creature_far_but_not_too_far_from_the_origin_is_the_same_creature():
    near, far = build_creature(paper_rig()), build_creature(paper_rig((1e6, -1e6, 1e6)))
    assert far.total_mass == pytest.approx(near.total_mass, rel=1e-9)
