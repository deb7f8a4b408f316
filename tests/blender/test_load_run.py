"""Load Run: a run the command line evolved onto the creature, baked at once, resumable from
Blender as if evolved here; what is not a run, or a run of other bones, refused with
nothing changed."""

import json
import subprocess
import sys
from pathlib import Path

import bpy
import pytest

from flap_addon import presets
from flap_addon.evolution.child_run import child_environment
from tests.blender.rig_factory import bird

ROOT = Path(__file__).resolve().parents[2]
# 6 creatures flying half a second: a sweep's generation in a moment.
SMALL = presets.settings("quick").replace("evolution", population=6).replace("flight", duration=0.5)


def flap_command(*arguments: str) -> None:
    """The command line, in this Python with its packages (Blender's: MuJoCo is the extension's)."""
    subprocess.run([sys.executable, "-m", "flap_addon", *arguments, "--threads", "1"], cwd=ROOT, check=True,
                   capture_output=True, timeout=300, env=child_environment())


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A sweep of two seeds of SMALL on the built-in creature, two generations each, and the
    same settings as a preset file."""
    folder = tmp_path_factory.mktemp("sweep")
    preset = folder / "small.json"
    preset.write_text(json.dumps({"description": "6 creatures, 0.5 s", **SMALL.to_dict()}))
    flap_command("sweep", "--seeds", "1-2", "--generations", "2", "--preset", str(preset), "--out",
                 str(folder / "out"))
    return folder


def _state():
    return set(bpy.data.texts), set(bpy.data.actions)


def _record(armature):
    return json.loads(armature.flap_run.as_string())


def test_a_sweeps_best_is_baked_and_resumes_as_the_run_would_have_gone_on(sweep):
    bpy.ops.flap.add_creature()
    armature = bpy.context.scene.flap.armature
    assert bpy.ops.flap.load_run(directory=str(sweep / "out" / "best")) == {"FINISHED"}
    loaded = _record(armature)
    best = json.loads((sweep / "out" / "best" / "champion.json").read_text())
    assert loaded["champion"] == best and loaded["generation"] == 2
    action = armature.animation_data.action
    assert action is not None and action.name == f"Flap Flight ({armature.name})"
    assert bpy.context.scene.flap.flight_quality_of.startswith(armature.flap_run.name)  # measured

    bpy.context.scene.flap.generations = 3
    bpy.ops.flap.evolve(resume=True)
    flap_command("evolve", "--seed", str(best["seed"]), "--generations", "3", "--preset", str(sweep / "small.json"),
                 "--out", str(sweep / "unbroken"))
    unbroken = json.loads((sweep / "unbroken" / "champion.json").read_text())
    assert _record(armature)["champion"]["genome"] == unbroken["genome"]


def test_a_run_without_its_checkpoint_bakes_but_does_not_resume():
    bpy.ops.flap.add_creature()
    armature = bpy.context.scene.flap.armature
    bpy.ops.flap.load_run(directory=str(ROOT / "docs" / "runs" / "paper-s1"))
    assert armature.flap_run is not None and armature.animation_data.action is not None
    assert "checkpoint.npz" not in _record(armature)["files"]
    bpy.context.scene.flap.generations = 2000
    with pytest.raises(RuntimeError, match="holds a champion only"):
        bpy.ops.flap.evolve(resume=True)


def test_what_is_not_a_run_or_fits_other_bones_is_refused_and_changes_nothing(sweep, tmp_path):
    bpy.ops.flap.add_creature()
    armature = bpy.context.scene.flap.armature
    bpy.ops.flap.load_run(directory=str(sweep / "out" / "seed-1"))
    before, kept = _state(), armature.flap_run
    with pytest.raises(RuntimeError, match=rf"'{tmp_path}' is not a Flap run: it has no champion.json"):
        bpy.ops.flap.load_run(directory=str(tmp_path))
    (tmp_path / "champion.json").write_text("{not json")
    for name in ("creature.npz", "history.csv"):
        (tmp_path / name).write_bytes((sweep / "out" / "seed-1" / name).read_bytes())
    with pytest.raises(RuntimeError, match=r"cannot be read \(JSONDecodeError"):
        bpy.ops.flap.load_run(directory=str(tmp_path))
    assert _state() == before and armature.flap_run == kept

    other = bird("Other").armature  # its bones are not the paper creature's
    bpy.context.scene.flap.armature = other
    with pytest.raises(RuntimeError, match=r"Armature 'Other' has no bone 'body', .* of the evolved creature: the "
                       r"run in '.*best' was evolved on another rig"):
        bpy.ops.flap.load_run(directory=str(sweep / "out" / "best"))
    assert _state() == before and other.flap_run is None
