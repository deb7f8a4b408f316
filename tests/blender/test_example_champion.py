"""flap.load_example_champion: the shipped champion on the study's creature, baked at once."""

import importlib

import bpy
import pytest


@pytest.fixture(autouse=True)
def modules(extension_module):
    global run_record, example_champion, run_summary
    run_record = importlib.import_module(f"{extension_module}.flap_addon.run_record")
    example_champion = importlib.import_module(f"{extension_module}.operators.example_champion")
    run_summary = importlib.import_module(f"{extension_module}.panels.run_summary")


def test_the_example_champion_is_added_stored_and_baked():
    assert bpy.ops.flap.load_example_champion() == {"FINISHED"}
    armature = bpy.context.scene.flap.armature
    assert armature.name == "FlapCreatureRig"
    record = run_record.RunRecord.loads(armature.flap_run.as_string())
    shipped = run_record.RunRecord.example()
    assert record.champion_document["genome"] == shipped.champion_document["genome"] and record.history == []
    action = armature.animation_data.action
    assert action.name == "Flap Flight (FlapCreatureRig)"
    duration = shipped.champion().settings.flight.duration
    scene = bpy.context.scene
    assert scene.frame_end - scene.frame_start >= duration * scene.render.fps - 1  # the whole flight keyed


def test_an_example_run_bakes_but_does_not_resume():
    bpy.ops.flap.load_example_champion()
    bpy.context.scene.flap.generations = 5
    with pytest.raises(RuntimeError, match="can be baked, not resumed"):
        bpy.ops.flap.evolve(resume=True)


def test_a_missing_example_is_refused_and_changes_nothing(monkeypatch):
    monkeypatch.setattr(example_champion, "EXAMPLE", "no-such-example")
    with pytest.raises(RuntimeError, match="Cannot read the example champion"):
        bpy.ops.flap.load_example_champion()
    assert list(bpy.data.objects) == [] and list(bpy.data.texts) == []


def test_the_results_panel_says_the_example_is_a_champion_without_its_run():
    bpy.ops.flap.load_example_champion()
    shown = run_summary.summary(bpy.context)
    assert (shown.state, shown.error, shown.generation, shown.generations) == ("champion", None, 0, 0)
