"""flap.load_example_champion: the shipped champion on the study's creature, baked at once."""

import importlib

import bpy
import pytest


@pytest.fixture(autouse=True)
def modules(extension_module):
    global run_record, example_champion
    run_record = importlib.import_module(f"{extension_module}.flap_addon.run_record")
    example_champion = importlib.import_module(f"{extension_module}.operators.example_champion")


def test_the_example_champion_is_added_stored_and_baked():
    assert bpy.ops.flap.load_example_champion() == {"FINISHED"}
    armature = bpy.context.scene.flap.armature
    assert armature.name == "FlapCreatureRig"
    record = run_record.loads(armature.flap_run.as_string())
    shipped = example_champion.load_example()
    assert record["champion"]["genome"] == shipped["genome"] and record["history"] == []
    action = armature.animation_data.action
    assert action.name == "Flap Flight (FlapCreatureRig)"
    duration = shipped["settings"]["flight"]["duration"]
    scene = bpy.context.scene
    assert scene.frame_end - scene.frame_start >= duration * scene.render.fps - 1  # the whole flight keyed


def test_an_example_run_bakes_but_does_not_resume():
    bpy.ops.flap.load_example_champion()
    bpy.context.scene.flap.generations = 5
    with pytest.raises(RuntimeError, match="can be baked, not resumed"):
        bpy.ops.flap.evolve(resume=True)


def test_a_missing_example_is_refused_and_changes_nothing(monkeypatch, tmp_path):
    monkeypatch.setattr(example_champion, "example_path", lambda name="example": tmp_path / "none.json")
    with pytest.raises(RuntimeError, match="Cannot read the example champion"):
        bpy.ops.flap.load_example_champion()
    assert list(bpy.data.objects) == [] and list(bpy.data.texts) == []


def test_the_results_panel_says_the_example_is_a_champion_without_its_run(extension_module):
    session = importlib.import_module(f"{extension_module}.operators.evolve_session")
    bpy.ops.flap.load_example_champion()
    summary = session.summary(bpy.context)
    assert (summary["state"], summary["generation"], summary["generations"]) == ("champion", 0, 0)
