"""flap.bake of a champion whose flight is over in under a second: keyed, and said so.

Before, such a flight was keyed silently (1–2 frames, "1 frames" in the summary); an
exploded one (a body thrown 80 m in a control step, scored as reaching the floor) was
keyed too. Now the short one bakes with a warning, in this process and in the child
process the UI flies bakes in, and an exploded one is refused.
"""

import dataclasses
import importlib
import json

import bpy
import pytest


@pytest.fixture(autouse=True)
def modules(extension_module):
    global bake, engine_bake, run_storage, run_record
    module = importlib.import_module
    bake = module(f"{extension_module}.operators.bake")
    engine_bake = module(f"{extension_module}.flap_addon.animation.bake")
    run_storage = module(f"{extension_module}.blender.run_storage")
    run_record = module(f"{extension_module}.flap_addon.run_record")


def short_champion(height, **flight):
    """The scene's creature with the example champion, started `height` m above its floor."""
    bpy.ops.flap.add_creature()
    armature = bpy.context.scene.flap.armature
    example = run_record.RunRecord.example()
    document = json.loads(json.dumps(example.champion_document))
    settings = document["settings"]["flight"]
    settings["start"] = [0.0, 0.0, settings["floor"] + height]
    settings.update(flight)
    run_storage.store_run(armature, dataclasses.replace(example, champion_document=document))
    return armature


@pytest.mark.parametrize("fps, frames", [(24, 1), (60, 2), (1, 1)])
def test_a_champion_that_falls_at_once_bakes_its_one_control_step_with_a_warning(fps, frames):
    armature = short_champion(0.001)
    bpy.context.scene.render.fps = fps
    baked = bake.bake(bpy.context)
    plural = "frame" if frames == 1 else "frames"
    assert f": {frames} {plural} (1–{frames}) at {fps} fps" in baked.summary
    assert "fell to the floor (10 m) after 0.02 s" in baked.summary
    assert baked.warnings == [f"The champion's flight lasted only 0.02 s (its head reached the floor, 10 m): "
                              f"{frames} {plural} baked. Evolve more generations, or Inspect the creature if every "
                              "flight of the run is this short"]
    assert armature.animation_data.action == baked.action
    assert int(baked.action.frame_range[0]) == 1


def test_the_operator_and_the_child_process_bake_a_short_flight_too():
    armature = short_champion(0.001, tilt_limit=60.0)
    bpy.context.scene.render.fps = 60
    job = bake.prepare(bpy.context, preview=False)
    child = job.record.bake_in_child(job.fps, job.armature_world, job.rest, job.first_frame)
    there = bake.key(bpy.context, job, child.wait())
    assert "2 frames" in there.summary
    assert there.warnings[0].startswith("The champion's flight lasted only 0.02 s (its head reached the floor, "
                                        "10 m or it tipped past 60°): 2 frames baked.")
    assert bpy.ops.flap.bake(preview=True) == {"FINISHED"}
    assert bpy.ops.flap.bake() == {"FINISHED"}
    assert armature.animation_data.action.name == "Flap Flight (FlapCreatureRig).001"


def test_a_long_enough_flight_bakes_without_the_warning():
    short_champion(10.0)  # the example champion's own start height: airborne the whole 20 s
    bpy.context.scene.render.fps = 24
    baked = bake.bake(bpy.context)
    assert "airborne the whole 20 s" in baked.summary and baked.warnings == []


def test_a_champion_that_failed_is_refused_and_nothing_is_keyed():
    """A run whose every creature so far failed (exploded, say) holds a champion scored
    −inf: the bake refuses it by name before flying anything, here and from the UI's child."""
    bpy.ops.flap.add_creature()
    armature = bpy.context.scene.flap.armature
    example = run_record.RunRecord.example()
    document = dict(example.champion_document, fitness=float("-inf"))
    run_storage.store_run(armature, dataclasses.replace(example, champion_document=document))
    actions = set(bpy.data.actions.keys())
    for preview in (False, True):
        with pytest.raises(RuntimeError, match="failed in the simulation, as every creature flown so far did"):
            bpy.ops.flap.bake(preview=preview)
    job = bake.prepare(bpy.context, preview=False)
    with pytest.raises(engine_bake.BakeError, match="as every creature flown so far did"):
        job.record.bake_in_child(job.fps, job.armature_world, job.rest, job.first_frame)
    assert set(bpy.data.actions.keys()) == actions and armature.animation_data is None
