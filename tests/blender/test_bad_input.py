"""Bad input gets a clear message naming what is at fault and changes nothing."""

import importlib
import math
from pathlib import Path

import bpy
import pytest

from tests.line_count import LineCount


def counts():
    data = bpy.data
    return {"objects": len(data.objects), "meshes": len(data.meshes), "actions": len(data.actions),
            "armatures": len(data.armatures), "inspection": len(bpy.context.scene.flap.inspection),
            "pose positions": [a.pose_position for a in data.armatures]}


def refused(match):
    """Run flap.inspect and flap.export_mjcf; both must fail with `match` and change nothing."""
    before = counts()
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.flap.inspect()
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.flap.export_mjcf(filepath=bpy.app.tempdir + "refused.xml")
    assert counts() == before


def creature():
    bpy.ops.flap.add_creature()
    armature = bpy.context.scene.flap.armature
    mesh = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    return armature, mesh


def inspected_mass():
    bpy.ops.flap.inspect()
    headline = bpy.context.scene.flap.inspection[0].text
    return float(headline.split(" bodies, ")[1].split(" kg")[0])


def test_no_armature():
    refused("No armature: select the creature's armature or set Flap ▸ Armature")


def test_a_mesh_that_is_not_skinned_is_no_creature():
    mesh = bpy.data.objects.new("Rock", bpy.data.meshes.new("Rock"))
    bpy.context.collection.objects.link(mesh)
    bpy.context.view_layer.objects.active = mesh
    refused("No armature")


def test_armature_without_skinned_mesh():
    armature, mesh = creature()
    mesh.modifiers.remove(mesh.modifiers[0])
    refused("Armature 'FlapCreatureRig' has no skinned mesh")


def test_only_one_wing():
    armature, _mesh = creature()
    armature.data.bones["wing.R"].name = "arm.R"  # Blender renames the vertex group with it
    refused(r"Only one wing found in armature 'FlapCreatureRig': left wing \(wing.L\), no right wing")


def test_vertices_weighted_to_no_bone_go_with_the_body():
    _armature, mesh = creature()
    mesh.vertex_groups.remove(mesh.vertex_groups["tail"])
    assert bpy.ops.flap.inspect() == {"FINISHED"}
    lines = [line.text for line in bpy.context.scene.flap.inspection]
    assert "Warning: Mesh 'FlapCreature': 18 vertices weighted to no bone go with the body (they stay with " \
           "the armature object, as in Blender)" in lines
    assert not any(line.startswith("Tail:") for line in lines)


def test_a_mesh_weighted_to_no_bone_at_all():
    _armature, mesh = creature()
    mesh.vertex_groups.clear()
    refused("Mesh 'FlapCreature': none of its vertices is weighted to a deform bone of armature 'FlapCreatureRig'")


def test_a_mesh_with_no_faces():
    _armature, mesh = creature()
    points = bpy.data.meshes.new("Points")
    points.from_pydata([tuple(v.co) for v in mesh.data.vertices], [], [])
    mesh.data = points
    refused("mesh 'FlapCreature' has no faces")


@pytest.mark.parametrize("scale, match", [
    ((-1.0, 1.0, 1.0), r"is mirrored \(a negative scale on it or a parent\): apply the scale first"),
    ((1.0, 1.0, 2.0), r"has a non-uniform scale \(1.0, 1.0, 2.0\): rotating its bones would shear the mesh"),
])
def test_armature_scale_that_would_break_the_bake(scale, match):
    armature, _mesh = creature()
    armature.scale = scale
    refused(f"Armature 'FlapCreatureRig' {match}")


def test_non_uniform_mesh_scale_is_applied_to_the_geometry():
    _armature, mesh = creature()
    mesh.scale = (1.0, 1.0, 2.0)
    assert inspected_mass() == pytest.approx(2 * 2.07, abs=1e-3)  # every box twice as tall


def test_negative_mesh_scale_keeps_solids_solid():
    _armature, mesh = creature()
    mesh.scale = (-1.0, 1.0, 1.0)  # a mirrored mesh: its triangles turn inside out unless flipped back
    assert inspected_mass() == pytest.approx(2.07, abs=1e-3)
    assert "Dropped: nothing" in [line.text for line in bpy.context.scene.flap.inspection]


def test_a_dense_mesh_is_handled_with_a_warning(extension_module):
    """About 500k triangles (simple subdivision, level 5), inspected with a drag-cost warning. The
    engine runs the Python lines of 7.8k triangles (level 2) on them: no loop per triangle (counted,
    not timed; `make bench` times it). The glue reads the weights vertex by vertex: bpy has no bulk read."""
    _armature, mesh = creature()
    dense = mesh.modifiers.new("Dense", "SUBSURF")
    dense.subdivision_type, dense.levels = "SIMPLE", 2
    mesh.modifiers.move(1, 0)  # before the Armature modifier, as an artist's stack would be
    engine = Path(importlib.import_module(f"{extension_module}.flap_addon").__file__).parent
    inspected_mass()  # what inspecting imports, imported before the lines are counted
    engine_lines = {}
    for levels in (2, 5):
        dense.levels = levels
        with LineCount(under=engine) as count:
            assert inspected_mass() == pytest.approx(2.07, abs=1e-3)
        engine_lines[levels] = count.lines
    assert engine_lines[5] < 2 * engine_lines[2], engine_lines  # a loop per triangle: 64 times
    lines = [line.text for line in bpy.context.scene.flap.inspection]
    assert "Warning: 499712 drag triangles: drag will be slow; decimate the mesh or lower the drag resolution" in lines


def test_the_rig_is_not_read_in_edit_mode():
    armature, _mesh = creature()
    bpy.ops.object.mode_set(mode="EDIT")
    before = counts()
    with pytest.raises(RuntimeError, match="Leave the armature's Edit Mode first"):
        bpy.ops.flap.inspect()
    bpy.ops.object.mode_set(mode="OBJECT")
    assert counts() == before


def test_a_mesh_in_an_excluded_collection_is_not_read():
    _armature, mesh = creature()
    hidden = bpy.data.collections.new("Hidden")
    bpy.context.scene.collection.children.link(hidden)
    for collection in list(mesh.users_collection):
        collection.objects.unlink(mesh)
    hidden.objects.link(mesh)
    bpy.context.view_layer.layer_collection.children["Hidden"].exclude = True
    refused("Armature 'FlapCreatureRig' has no skinned mesh")


def built(extension_module):
    """The creature the scene makes, as the operators build it."""
    scene_rig = importlib.import_module(f"{extension_module}.blender.scene_rig")
    return scene_rig.creature_from_scene(bpy.context)[1]


@pytest.mark.parametrize("x", [1e6, 1e7, math.inf])  # Blender stores inf as the largest 32-bit float
def test_a_loose_vertex_far_away_changes_nothing(extension_module, x):
    _armature, mesh = creature()
    before = built(extension_module)
    mesh.data.vertices.add(1)
    mesh.data.vertices[-1].co = (x, 0.0, 0.0)
    mesh.data.update()
    after = built(extension_module)
    assert after.dropped == {"degenerate triangles": 0}
    assert [(b.name, b.mass_model, len(b.faces)) for b in after.bodies] == \
        [(b.name, b.mass_model, len(b.faces)) for b in before.bodies]
    for body, original in zip(after.bodies, before.bodies):
        assert body.mass == pytest.approx(original.mass, rel=1e-9)


def test_a_face_reaching_far_away_is_refused_by_name():
    _armature, mesh = creature()
    mesh.data.vertices[0].co = (1e6, 0.0, 0.0)
    mesh.data.update()
    refused(r"Armature 'FlapCreatureRig' makes a creature 1e\+06 m across \(mesh 'FlapCreature'\), outside 1 mm to "
            r"1 km: .* and that no vertex strays far from the mesh")


def test_an_all_nan_mesh_is_refused_by_name():
    _armature, mesh = creature()
    mesh.data.vertices.foreach_set("co", [math.nan] * 3 * len(mesh.data.vertices))
    mesh.data.update()
    refused(r"Mesh 'FlapCreature': (\d+) of the \1 vertices its faces use have non-finite coordinates "
            r"\(NaN or infinite\)")


@pytest.mark.parametrize("scale, size", [(1e-6, r"2\.4e-06"), (1e4, r"2\.4e\+04")])
def test_an_armature_scaled_out_of_mujocos_bounds_is_refused_by_name(scale, size):
    armature, _mesh = creature()
    armature.scale = (scale,) * 3
    refused(rf"Armature 'FlapCreatureRig' makes a creature {size} m across \(mesh 'FlapCreature'\), outside 1 mm "
            r"to 1 km: smaller, its bodies' inertias fall under MuJoCo's smallest value")


def test_an_armature_scaled_to_nothing_is_refused_by_name():
    armature, _mesh = creature()
    armature.scale = (0.0, 0.0, 0.0)
    refused(r"Armature 'FlapCreatureRig' has a scale of \(0.0, 0.0, 0.0\) \(on it or a parent\): its bones have "
            "no size or direction")
