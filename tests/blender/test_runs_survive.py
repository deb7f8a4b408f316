"""Runs are never lost: not to a rename during the run, not to a run file Blender cannot read.

The child process's run is followed by calling the timer's body (`live_run.tick`) directly:
timers never fire in background mode.
"""

import importlib
import json
import os
import signal
import time

import bpy
import pytest

SMALL = {"preset": "quick", "population": 6, "duration": 0.5, "seed": 3}


@pytest.fixture(autouse=True)
def modules(extension_module):
    global live_run, summary
    live_run = importlib.import_module(f"{extension_module}.blender.live_run")
    summary = importlib.import_module(f"{extension_module}.panels.run_summary").summary
    yield
    if live_run.current() is not None:  # a failed test must not leave a child running
        live_run.cancel()


def _small_settings(generations):
    flap = bpy.context.scene.flap
    for name, value in SMALL.items():
        setattr(flap, name, value)
    flap.generations = generations


@pytest.fixture
def creature():
    bpy.ops.flap.add_creature()
    return bpy.context.scene.flap.armature


def _stored(armature):
    text = armature.flap_run
    assert text is not None, f"no run stored on '{armature.name}'"
    return json.loads(text.as_string())


def _follow(timeout=120.0):
    began = time.monotonic()
    while live_run.current() is not None:
        assert time.monotonic() - began < timeout, "the run did not end"
        live_run.tick()
        time.sleep(0.02)


def _wait_for_generations(count, timeout=60.0):
    began = time.monotonic()
    while live_run.current().generation < count:
        assert time.monotonic() - began < timeout, "no generation came"
        live_run.tick()
        time.sleep(0.02)


def _flap_texts():
    return sorted(text.name for text in bpy.data.texts)


# Renames during a run


def test_a_run_survives_renaming_its_armature_before_the_first_generation(creature):
    _small_settings(2)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    creature.name = "Renamed at once"
    assert summary(bpy.context).state == "running"  # the panel follows the rename
    _follow()
    armature = bpy.data.objects["Renamed at once"]
    assert _stored(armature)["generation"] == 2 and _stored(armature)["ended"] == "finished"
    assert _flap_texts() == ["Flap Run: Renamed at once"]
    assert summary(bpy.context).state == "finished"


def test_a_run_survives_renaming_its_armature_and_its_text_during_the_run(creature):
    _small_settings(4)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    _wait_for_generations(1)
    creature.flap_run.name = "My run"
    creature.name = "Renamed later"
    _follow()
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
    _small_settings(2)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    _wait_for_generations(1)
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
    _small_settings(1000)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    _wait_for_generations(1)
    live = live_run.current()
    os.kill(live.child.process.pid, signal.SIGSTOP)  # holds it still: it rewrites history.csv every generation
    _tamper_history(live.child.directory)
    assert live_run.tick() is None and live_run.current() is None
    assert live.child.returncode is not None  # stopped and reaped, not left running unseen
    assert _stored(creature)["ended"].startswith("stopped: Flap could not follow the run (")
    assert _stored(creature)["champion"] is not None
