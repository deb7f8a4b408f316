"""flap.add_creature, flap.inspect and flap.export_mjcf on the real extension."""

import importlib
import json
from dataclasses import asdict

import bpy
import mujoco
import numpy as np
import pytest

from flap_addon import presets
from flap_addon.creature.build import build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.creature.spec import CreatureSpec
from flap_addon.evolution.run import builtin_creature
from flap_addon.run_record import RunRecord

# A preset whose creature section is not the panel's: slow servos, a small flap range, and a
# dense-mesh warning at 100 triangles (the creature has 488).
OWN_CREATURE = {"creature": {"servo_frequency": 5.0, "flap_range": 0.5, "dense_mesh_triangles": 100},
                "flight": {"duration": 0.5}, "evolution": {"population": 6}}


@pytest.fixture
def scene_rig(extension_module):
    """The extension's scene reader, `<extension module>.blender.scene_rig`."""
    return importlib.import_module(f"{extension_module}.blender.scene_rig")


def test_add_creature_builds_a_skinned_rig_at_the_cursor():
    bpy.context.scene.cursor.location = (1.0, 2.0, 3.0)
    assert bpy.ops.flap.add_creature() == {"FINISHED"}
    armature = bpy.context.active_object
    assert armature.type == "ARMATURE" and bpy.context.scene.flap.armature == armature
    assert tuple(armature.location) == (1.0, 2.0, 3.0)
    assert {b.name for b in armature.data.bones} == {"body", "head", "tail", "wing.L", "wing.R"}
    assert armature.data.bones["wing.L"].parent.name == "body"
    (mesh,) = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    assert mesh.parent == armature
    assert [(m.type, m.object) for m in mesh.modifiers] == [("ARMATURE", armature)]
    assert {g.name for g in mesh.vertex_groups} == {b.name for b in armature.data.bones}
    xs = [(mesh.matrix_world @ v.co).x for v in mesh.data.vertices]
    assert max(xs) - min(xs) == pytest.approx(2.4, abs=1e-6)


def test_the_scene_creature_is_the_engines_built_in_one(scene_rig):
    """add_creature and the command line's built-in creature are the same geometry."""
    bpy.ops.flap.add_creature()
    _armature, from_blender = scene_rig.creature_from_scene(bpy.context)
    built_in = build_creature(paper_rig())
    for a, b in zip(from_blender.bodies, built_in.bodies, strict=True):
        assert (a.name, a.bones, a.surface.count) == (b.name, b.bones, b.surface.count)
        assert a.mass == pytest.approx(b.mass, rel=1e-6)
        np.testing.assert_allclose(a.inertia, b.inertia, atol=1e-8)
        order_a, order_b = (np.lexsort(np.round(x.surface.centroids, 5).T) for x in (a, b))  # float32 in Blender
        np.testing.assert_allclose(a.surface.centroids[order_a], b.surface.centroids[order_b], atol=1e-6)
        np.testing.assert_allclose(a.surface.normals[order_a], b.surface.normals[order_b], atol=1e-6)
    np.testing.assert_allclose(from_blender.creature_to_world, built_in.creature_to_world, atol=1e-6)


def test_the_rig_is_read_in_rest_pose_and_the_pose_is_left_alone(scene_rig):
    bpy.ops.flap.add_creature()
    armature = bpy.context.active_object
    armature.pose.bones["wing.L"].rotation_quaternion = (0.7071068, 0.0, 0.7071068, 0.0)
    bpy.context.view_layer.update()
    _armature, spec = scene_rig.creature_from_scene(bpy.context)
    assert spec.span == pytest.approx(2.4, abs=1e-6)
    assert armature.data.pose_position == "POSE"
    assert tuple(armature.pose.bones["wing.L"].rotation_quaternion) == pytest.approx((0.7071068, 0, 0.7071068, 0))


def test_inspect_reports_what_it_found():
    bpy.ops.flap.add_creature()
    assert bpy.ops.flap.inspect() == {"FINISHED"}
    lines = [line.text for line in bpy.context.scene.flap.inspection]
    assert lines[0] == "'FlapCreatureRig': 5 bodies, 2.070 kg, span 2.40 m, 488 triangles"
    assert "Left wing: wing.L [name] — 204 triangles, 0.454 kg, 21.9% (solid)" in lines
    assert any(line.startswith("Flight frame: forward (+0.00, -1.00, +0.00), up (+0.00, +0.00, +1.00)")
               for line in lines)
    assert "Dropped: nothing" in lines
    assert bpy.context.scene.flap.inspected_armature == "FlapCreatureRig"


def test_export_writes_a_model_mujoco_loads(tmp_path):
    bpy.ops.flap.add_creature()
    path = tmp_path / "creature.xml"
    assert bpy.ops.flap.export_mjcf(filepath=str(path)) == {"FINISHED"}
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.body_mass.sum() == pytest.approx(2.07, rel=1e-6)
    assert [model.body(i).name for i in range(1, model.nbody)] == ["body", "head", "tail", "wing_left",
                                                                  "wing_right"]
    drag = np.load(tmp_path / "creature.drag.npz")
    assert drag["wing_left/areas"].sum() == pytest.approx(2 * (1.135 * 0.4 + 1.135 * 0.01 + 0.4 * 0.01), rel=1e-6)
    assert (tmp_path / "creature.creature.npz").exists()


def test_export_to_a_missing_folder_is_refused(tmp_path):
    bpy.ops.flap.add_creature()
    with pytest.raises(RuntimeError, match="folder '.*missing' does not exist"):
        bpy.ops.flap.export_mjcf(filepath=str(tmp_path / "missing" / "creature.xml"))
    assert list(tmp_path.iterdir()) == []


def test_panel_defaults_are_the_natural_presets_and_the_papers_but_for_the_mass_model():
    from flap_addon import presets

    settings = bpy.context.scene.flap
    default = presets.settings("natural").creature
    for key in ("mass_model", "total_mass", "density", "shell_thickness", "motor_force_limit", "forward_axis",
                "wing_sweep"):
        assert getattr(settings, key) == pytest.approx(getattr(default, key)), key
    paper = presets.load("paper")["creature"]
    assert {key: getattr(settings, key) for key in paper if key != "mass_model"} == pytest.approx(
        {key: value for key, value in paper.items() if key != "mass_model"})
    assert (paper["mass_model"], settings.mass_model) == ("density", "auto")


def test_one_undo_removes_the_added_creature():
    bpy.ops.ed.undo_push(message="before")  # background mode needs the first steps pushed by hand
    bpy.ops.ed.undo_push(message="before")
    bpy.ops.flap.add_creature()
    assert len(bpy.data.objects) == 2
    bpy.ops.ed.undo()
    assert (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.armatures)) == (0, 0, 0)
    assert bpy.context.scene.flap.armature is None


def _servos_and_joints(spec):
    return ([(s.name, s.kp, s.kv, s.force_limit) for s in spec.servos],
            [(j.name, j.range, j.stiffness, j.damping, j.armature) for j in spec.joints])


def _assert_same_creature(a, b):
    """The same creature up to Blender's float32 vertices."""
    assert a.settings == b.settings
    (servos_a, joints_a), (servos_b, joints_b) = _servos_and_joints(a), _servos_and_joints(b)
    assert [s[0] for s in servos_a] == [s[0] for s in servos_b] and [j[0] for j in joints_a] == [j[0] for j in joints_b]
    np.testing.assert_allclose([s[1:] for s in servos_a], [s[1:] for s in servos_b], rtol=1e-5)
    np.testing.assert_allclose([(*j[1], *j[2:]) for j in joints_a], [(*j[1], *j[2:]) for j in joints_b], rtol=1e-5)
    assert a.total_mass == pytest.approx(b.total_mass, rel=1e-6)


def test_blender_evolves_the_creature_the_command_line_builds_from_the_same_preset(tmp_path):
    """The preset's creature section is the run's: Evolve Flight builds the creature as
    `python -m flap_addon evolve --preset <file>` does (its built-in creature, the same geometry)."""
    preset = tmp_path / "own_creature.json"
    preset.write_text(json.dumps(OWN_CREATURE), encoding="utf-8")
    bpy.ops.flap.add_creature()
    flap = bpy.context.scene.flap
    flap.preset, flap.generations = str(preset), 1
    assert bpy.ops.flap.evolve() == {"FINISHED"}
    record = RunRecord.loads(flap.armature.flap_run.as_string())
    evolved, command_line = record.creature(), builtin_creature(presets.settings(str(preset)))
    _assert_same_creature(evolved, command_line)
    assert evolved.settings == asdict(record.champion().settings.creature)  # flown as recorded
    assert evolved.settings["servo_frequency"] == 5.0 and evolved.settings["flap_range"] == 0.5
    flap_joint = next(j for j in evolved.joints if j.kind == "flap")
    assert flap_joint.range == (-0.5, 0.5)
    default_servos = builtin_creature(presets.settings("default")).servos
    assert evolved.servos[0].kp == pytest.approx(default_servos[0].kp / 16, rel=1e-5)  # (5 Hz / 20 Hz)²


def test_inspect_and_export_build_the_creature_evolve_builds(tmp_path):
    preset = tmp_path / "own_creature.json"
    preset.write_text(json.dumps(OWN_CREATURE), encoding="utf-8")
    bpy.ops.flap.add_creature()
    flap = bpy.context.scene.flap
    flap.preset, flap.generations = str(preset), 1
    bpy.ops.flap.evolve()
    evolved = RunRecord.loads(flap.armature.flap_run.as_string()).creature()
    bpy.ops.flap.export_mjcf(filepath=str(tmp_path / "creature.xml"))
    exported = CreatureSpec.load(tmp_path / "creature.creature.npz")
    assert _servos_and_joints(exported) == _servos_and_joints(evolved) and exported.settings == evolved.settings
    bpy.ops.flap.inspect()
    assert "Warning: 488 drag triangles: drag will be slow; decimate the mesh or lower the drag resolution" in [
        line.text for line in flap.inspection]
