"""flap.evolve and flap.cancel: in this process and in a child, stored in the .blend, resumed.

The interactive path is the child process plus the timer's body (`live_run.tick`),
called here directly: timers never fire in background mode.
"""

import importlib
import json
import os
import signal

import bpy
import pytest

from flap_addon import presets as engine_presets
from flap_addon.evolution.gaits import grid_gaits
from tests.blender.following import follow, small_settings, wait_for_generations

@pytest.fixture(autouse=True)
def modules(extension_module):
    global session, summary, sidebar
    session = importlib.import_module(f"{extension_module}.blender.live_run")
    sidebar = importlib.import_module(f"{extension_module}.panels.sidebar")
    summary = importlib.import_module(f"{extension_module}.panels.run_summary").summary


@pytest.fixture
def creature():
    bpy.ops.flap.add_creature()
    small_settings()
    return bpy.context.scene.flap.armature


def _stored(armature):
    """The run stored on the armature, as its Text holds it (the JSON saved in the .blend)."""
    text = armature.flap_run
    assert text is not None, "no run stored on the armature"
    return json.loads(text.as_string())


def _without_seconds(history):
    return [{key: value for key, value in row.items() if key != "seconds"} for row in history]


@pytest.fixture
def no_live_run():
    yield
    if session.current() is not None:  # a failed test must not leave a child running
        session.cancel()


def test_background_evolve_runs_to_the_end_and_prints_a_line_per_generation(creature, capfd):
    bpy.context.scene.flap.generations = 3
    assert bpy.ops.flap.evolve() == {"FINISHED"}
    out = capfd.readouterr().out
    assert [line.split()[1] for line in out.splitlines() if line.startswith("generation")] == ["0", "1", "2"]
    record = _stored(creature)
    assert record["generation"] == 3 and [row["generation"] for row in record["history"]] == [0, 1, 2]
    assert record["champion"]["fitness"] == max(row["best"] for row in record["history"])
    assert len(record["champion"]["genome"]) == 418
    assert record["champion"]["settings"]["evolution"]["population"] == 6
    assert creature.flap_run.name == "Flap Run: FlapCreatureRig"
    assert bpy.context.scene.flap.flight_quality_of == summary(bpy.context).champion  # its flight measured


def test_the_child_process_run_followed_tick_by_tick_equals_the_run_in_this_process(creature, no_live_run):
    bpy.context.scene.flap.generations = 3
    bpy.ops.flap.evolve(mode="WAIT")
    here = _stored(creature)
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    live = session.current()
    assert live is not None and live.child.running
    follow(session)
    there = _stored(creature)
    assert _without_seconds(there["history"]) == _without_seconds(here["history"])
    assert there["champion"]["genome"] == here["champion"]["genome"]
    assert creature.flap_run.name != "Flap Run: FlapCreatureRig"  # a new run: the first one's Text stays
    assert json.loads(bpy.data.texts["Flap Run: FlapCreatureRig"].as_string())["generation"] == 3
    assert not live.child.directory.exists()  # everything is in the .blend now
    shown = summary(bpy.context)
    assert (shown.state, shown.error, shown.generation, shown.running) == ("finished", None, 3, False)
    assert shown.champion.startswith(creature.flap_run.name + ": generation ")
    assert bpy.context.scene.flap.flight_quality_of == shown.champion  # measured when the run ended


def test_a_run_flying_fixed_wingbeats_first_says_so_until_its_first_generation(creature, no_live_run, capfd):
    flap = bpy.context.scene.flap
    flap.preset = "natural"  # gait_seeds 10: a grid of fixed wingbeats is flown before generation 1
    flap.population, flap.duration, flap.generations = 6, 0.5, 1
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    live = session.current()
    grid = len(grid_gaits(engine_presets.settings("natural").evolution.gait_wingbeats))
    assert sidebar.progress(summary(bpy.context)) == (0.0, f"Generation 0 / 1: flying {grid:,} fixed wingbeats to "
                                                           "start around the 10 best")
    follow(session)
    assert live.generation == 1 and live.preparing is None  # said only until a generation is in
    bpy.ops.flap.evolve(mode="WAIT")
    assert f"'FlapCreatureRig', before generation 1: flying {grid:,} fixed wingbeats" in capfd.readouterr().out
    small_settings(3)  # the quick preset: no gaits, nothing to say
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    assert session.current().preparing is None and sidebar.progress(summary(bpy.context))[1] == "Generation 0 / 3"


def test_cancel_ends_the_child_at_once_and_keeps_the_champion(creature, no_live_run):
    """What cancel promises, without timing it (`make bench` times ChildRun.cancel): when it
    returns the child has ended, not after its generation, and what it finished is stored."""
    bpy.context.scene.flap.generations = 1000
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    with pytest.raises(RuntimeError, match="already evolving"):
        bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    wait_for_generations(session, 2)
    child = session.current().child
    assert bpy.ops.flap.cancel() == {"FINISHED"}
    assert session.current() is None and child.returncode in (-signal.SIGTERM, -signal.SIGKILL)  # stopped, reaped
    record = _stored(creature)
    assert record["generation"] >= 2 and record["champion"] is not None
    assert [row["generation"] for row in record["history"]] == list(range(record["generation"]))
    assert session.tick() is None and not child.directory.exists()  # nothing runs on to write more
    assert _stored(creature) == record
    assert summary(bpy.context).state == "cancelled"
    with pytest.raises(RuntimeError, match="not evolving"):
        bpy.ops.flap.cancel()


def test_a_killed_worker_is_reported_and_blender_keeps_what_it_had(creature, no_live_run):
    bpy.context.scene.flap.generations = 1000
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    wait_for_generations(session, 1)
    os.kill(session.current().child.process.pid, signal.SIGKILL)
    follow(session)
    shown = summary(bpy.context)
    assert shown.state == "failed" and "killed (signal 9)" in shown.error
    assert "killed (signal 9)" in _stored(creature)["ended"]  # saved with the file, in words
    assert _stored(creature)["champion"] is not None


def test_opening_another_file_during_a_run_stops_it_and_writes_nothing_there(creature, no_live_run):
    bpy.context.scene.flap.generations = 1000
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    child = session.current().child
    bpy.ops.wm.read_homefile(use_empty=True)
    assert session.current() is None and child.returncode is not None
    assert session.tick() is None
    assert list(bpy.data.texts) == [] and not child.directory.exists()


def test_the_run_survives_save_and_reload(creature, tmp_path):
    bpy.context.scene.flap.generations = 2
    bpy.ops.flap.evolve()
    before = _stored(creature)
    path = tmp_path / "flight.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    armature = bpy.data.objects["FlapCreatureRig"]
    assert _stored(armature) == before
    bpy.context.scene.flap.armature = armature
    assert summary(bpy.context).state == "finished"  # how it ended is in the file too


def test_resume_continues_exactly_where_the_run_stopped(creature):
    flap = bpy.context.scene.flap
    flap.generations = 4
    bpy.ops.flap.evolve()
    unbroken = _stored(creature)
    bpy.data.texts.remove(creature.flap_run)
    flap.generations = 2
    bpy.ops.flap.evolve()
    flap.generations = 4
    flap.population = 30  # ignored: a resumed run keeps its own settings
    bpy.ops.flap.evolve(resume=True)
    resumed = _stored(creature)
    assert _without_seconds(resumed["history"]) == _without_seconds(unbroken["history"])
    assert resumed["champion"]["genome"] == unbroken["champion"]["genome"]
    with pytest.raises(RuntimeError, match="has 4 generations already"):
        bpy.ops.flap.evolve(resume=True)


def test_bad_input_is_refused_and_changes_nothing(creature):
    with pytest.raises(RuntimeError, match="no stored run to resume"):
        bpy.ops.flap.evolve(resume=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    with pytest.raises(RuntimeError, match="No armature"):
        bpy.ops.flap.evolve()
    assert list(bpy.data.texts) == [] and list(bpy.data.objects) == []


def test_undoing_an_edit_after_the_run_keeps_the_stored_run(creature, no_live_run):
    bpy.context.scene.flap.generations = 2
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    follow(session)
    stored = _stored(creature)
    bpy.context.scene.frame_current = 7
    bpy.ops.ed.undo_push(message="an edit after the run")
    bpy.ops.ed.undo()
    armature = bpy.data.objects["FlapCreatureRig"]
    assert _stored(armature) == stored


def test_an_undo_during_the_run_is_repaired_at_once(creature, no_live_run):
    bpy.context.scene.flap.generations = 1000
    bpy.ops.ed.undo_push(message="before the run")
    bpy.ops.ed.undo_push(message="before the run, again")  # background mode's undo wants two
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    wait_for_generations(session, 2)
    live = session.current()
    bpy.ops.ed.undo()  # back to before the run: the run's Text is gone with it
    text = live.text()
    assert text is not None and json.loads(text.as_string())["generation"] >= live.generation >= 2
    assert bpy.data.objects["FlapCreatureRig"].flap_run == text


def test_preview_champion_during_a_run_keys_the_best_so_far(creature, no_live_run):
    bpy.context.scene.flap.generations = 1000
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    wait_for_generations(session, 1)
    assert bpy.ops.flap.bake(preview=True) == {"FINISHED"}
    assert creature.animation_data.action.name == "Flap Preview (FlapCreatureRig)"
    assert session.current() is not None  # the run goes on
