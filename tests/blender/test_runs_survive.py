"""Runs are never lost: not to a rename during the run, not to a run file Blender cannot
read, not to a linked or library-overridden armature once the file is saved and opened again.

The child process's run is followed by calling the timer's body (`live_run.tick`) directly:
timers never fire in background mode.
"""

import importlib
import json
import os
import signal

import bpy
import pytest

from tests.blender.following import follow, small_settings, wait_for_generations

@pytest.fixture(autouse=True)
def modules(extension_module):
    global live_run, summary
    live_run = importlib.import_module(f"{extension_module}.blender.live_run")
    summary = importlib.import_module(f"{extension_module}.panels.run_summary").summary
    yield
    if live_run.current() is not None:  # a failed test must not leave a child running
        live_run.cancel()


@pytest.fixture
def creature():
    bpy.ops.flap.add_creature()
    return bpy.context.scene.flap.armature


def _stored(armature):
    text = armature.flap_run
    assert text is not None, f"no run stored on '{armature.name}'"
    return json.loads(text.as_string())


def _flap_texts():
    return sorted(text.name for text in bpy.data.texts)


# Renames during a run


def test_a_run_survives_renaming_its_armature_before_the_first_generation(creature):
    small_settings(2)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    creature.name = "Renamed at once"
    assert summary(bpy.context).state == "running"  # the panel follows the rename
    follow(live_run)
    armature = bpy.data.objects["Renamed at once"]
    assert _stored(armature)["generation"] == 2 and _stored(armature)["ended"] == "finished"
    assert _flap_texts() == ["Flap Run: Renamed at once"]
    assert summary(bpy.context).state == "finished"


def test_a_run_survives_renaming_its_armature_and_its_text_during_the_run(creature):
    small_settings(4)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    wait_for_generations(live_run, 1)
    creature.flap_run.name = "My run"
    creature.name = "Renamed later"
    follow(live_run)
    armature = bpy.data.objects["Renamed later"]
    assert armature.flap_run.name == "My run" and _stored(armature)["generation"] == 4
    assert _flap_texts() == ["My run"]  # written on, not replaced by a new Text


# A run Blender cannot follow


def _tamper_history(directory):
    """An edited history row: a number that is not one."""
    path = directory / "history.csv"
    header, *rows = path.read_text(encoding="utf-8").splitlines()
    rows[-1] = "x" + rows[-1][rows[-1].index(","):]
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")


def _tamper_champion(directory):
    path = directory / "champion.json"
    path.write_text(path.read_text(encoding="utf-8")[:20], encoding="utf-8")


@pytest.mark.parametrize("tamper", [_tamper_history, _tamper_champion], ids=["history row", "champion"])
def test_a_run_file_blender_cannot_read_ends_the_run_with_a_message_and_keeps_what_was_stored(
        creature, tamper, capfd):
    small_settings(2)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    wait_for_generations(live_run, 1)
    live = live_run.current()
    stored = _stored(creature)
    live.child.process.wait()  # ended by itself: nothing rewrites its files now
    tamper(live.child.directory)
    assert live_run.tick() is None  # the timer's body returns, it does not raise
    assert live_run.current() is None
    kept = _stored(creature)
    assert kept["history"] == stored["history"] and kept["champion"] == stored["champion"]
    assert kept["ended"].startswith("stopped: Flap could not follow the run (")
    shown = summary(bpy.context)
    assert shown.state == "failed" and shown.error == kept["ended"]
    assert f"its files are in {live.child.directory}" in capfd.readouterr().out  # printed, files kept to look at
    assert bpy.ops.flap.evolve.poll()  # Evolve is enabled again


def test_a_run_file_blender_cannot_read_during_the_run_stops_the_child(creature):
    small_settings(1000)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    wait_for_generations(live_run, 1)
    live = live_run.current()
    os.kill(live.child.process.pid, signal.SIGSTOP)  # holds it still: it rewrites history.csv every generation
    _tamper_history(live.child.directory)
    assert live_run.tick() is None and live_run.current() is None
    assert live.child.returncode is not None  # stopped and reaped, not left running unseen
    assert _stored(creature)["ended"].startswith("stopped: Flap could not follow the run (")
    assert _stored(creature)["champion"] is not None


# Linked and overridden armatures


@pytest.fixture
def library(tmp_path):
    """A .blend holding the creature in a collection 'Creature', with a one-generation run on it."""
    bpy.ops.flap.add_creature()
    collection = bpy.data.collections.new("Creature")
    bpy.context.scene.collection.children.link(collection)
    for obj in list(bpy.context.scene.collection.objects):
        collection.objects.link(obj)
        bpy.context.scene.collection.objects.unlink(obj)
    small_settings(1)
    bpy.ops.flap.evolve()
    path = tmp_path / "library.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True)
    return path


def _link_creature(path):
    with bpy.data.libraries.load(str(path), link=True) as (_source, linked):
        linked.collections = ["Creature"]
    return linked.collections[0]


def test_a_linked_armature_is_refused_up_front_and_nothing_is_written(library):
    collection = _link_creature(library)
    bpy.context.scene.collection.children.link(collection)
    armature = bpy.data.objects["FlapCreatureRig"]
    assert armature.library is not None
    bpy.context.scene.flap.armature = armature
    small_settings(2)
    for evolve in ({}, {"mode": "CHILD_PROCESS"}, {"resume": True}):
        with pytest.raises(RuntimeError, match=r"Armature 'FlapCreatureRig' is linked from '.*library.blend': "
                           r"a run or keys on it would not be saved in this file. Make it a library override"):
            bpy.ops.flap.evolve(**evolve)
    with pytest.raises(RuntimeError, match="is linked from"):
        bpy.ops.flap.bake()
    assert live_run.current() is None
    assert [text.library for text in bpy.data.texts] == [armature.library]  # the library's run only
    assert armature.animation_data is None


def _override_creature(path):
    """The library's creature linked into the scene and made a library override there, as a user does
    (Blender 5.3 overrides only linked data in use: a collection that nothing uses is refused)."""
    collection = _link_creature(path)
    scene = bpy.context.scene
    scene.collection.children.link(collection)
    assert collection.override_hierarchy_create(scene, bpy.context.view_layer) is not None
    scene.collection.children.unlink(collection)  # replaced by its override, as Make Library Override does
    (armature,) = [o for o in bpy.data.objects if o.type == "ARMATURE" and o.override_library is not None]
    bpy.context.scene.flap.armature = armature
    return armature


def _reopen(path):
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    (armature,) = [o for o in bpy.data.objects if o.type == "ARMATURE" and o.override_library is not None]
    bpy.context.scene.flap.armature = armature
    return armature


def test_an_overridden_armature_keeps_its_run_and_keys_across_save_and_reopen(library, tmp_path):
    armature = _override_creature(library)
    small_settings(2)
    bpy.ops.flap.evolve()
    stored = _stored(armature)
    assert bpy.ops.flap.bake() == {"FINISHED"}
    armature = _reopen(tmp_path / "shot.blend")
    assert armature.flap_run is not None and armature.flap_run.library is None
    assert _stored(armature) == stored
    assert armature.animation_data.action.name == "Flap Flight (FlapCreatureRig)"
    assert bpy.ops.flap.bake() == {"FINISHED"}  # baked again from the run in this file
    small_settings(3)
    assert bpy.ops.flap.evolve(resume=True) == {"FINISHED"}
    assert _stored(_reopen(tmp_path / "shot.blend"))["generation"] == 3


def test_resuming_the_librarys_run_on_an_override_writes_a_run_of_this_file(library, tmp_path):
    armature = _override_creature(library)
    linked_text = armature.flap_run
    assert linked_text.library is not None  # the run evolved in the library's own file
    library_run = linked_text.as_string()
    small_settings(2)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS", resume=True)
    follow(live_run)
    assert armature.flap_run.library is None and _stored(armature)["generation"] == 2
    assert linked_text.as_string() == library_run
    assert _stored(_reopen(tmp_path / "shot.blend"))["generation"] == 2
