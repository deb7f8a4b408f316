"""Every file Flap reads is checked field by field in one place per format (flap_addon.schema):
a wrong type, shape or size is refused before any work, naming the field and what would be
valid; every file Flap ships or has written reads exactly as before. Tiny runs on real MuJoCo."""

import glob
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from flap_addon import cli, presets
from flap_addon.creature.spec import CreatureSpec
from flap_addon.errors import SettingError, SpecError
from flap_addon.evolution.champion import Champion, example_path
from flap_addon.evolution.run import Checkpoint, EvolutionRun, builtin_creature
from flap_addon.limits import LIMITS
from flap_addon.presets import CreatureSettings, EvolutionSettings, FlightSettings, RunSettings
from flap_addon.run_record import RunRecord

ROOT = Path(__file__).resolve().parents[2]
RECORDED_CHAMPIONS = sorted(glob.glob(str(ROOT / "docs/runs/**/champion.json"), recursive=True))
RECORDED_CREATURES = sorted(glob.glob(str(ROOT / "docs/runs/**/creature.npz"), recursive=True))
SMALL = presets.settings("quick").replace("evolution", population=4).replace("flight", duration=0.5)


@pytest.fixture(scope="module")
def run_directory(tmp_path_factory):
    """A one-generation run (creature, checkpoint, champion, history)."""
    directory = tmp_path_factory.mktemp("run")
    EvolutionRun.start(directory, builtin_creature(SMALL), SMALL, seed=1, threads=1).step()
    return directory


@pytest.mark.parametrize("section, values, refusal", [
    ("evolution", {"reevaluate_elites": "no"}, "Setting 'reevaluate_elites' must be true or false, not 'no'"),
    ("evolution", {"reevaluate_elites": 0}, "Setting 'reevaluate_elites' must be true or false, not 0"),
    ("flight", {"roll_input": "yes"}, "Setting 'roll_input' must be true or false"),
    ("flight", {"duration": "5"}, "Setting 'duration' must be a positive number of at most 600, not '5'$"),
    ("flight", {"duration": None}, "Setting 'duration' must be .*, not null"),
    ("flight", {"duration": [5]}, "Setting 'duration' must be .*, not \\[5\\]"),
    ("flight", {"duration": True}, "Setting 'duration' must be .*, not true"),
    ("flight", {"duration": 1e308}, "Setting 'duration' must be a positive number of at most 600, not 1e\\+308 "
     "\\(the limit: ten minutes of flight"),
    ("flight", {"start": [0, 0]}, "Setting 'start' must be three finite numbers \\(x, y, z\\), not \\[0, 0\\]"),
    ("flight", {"target": "north"}, "Setting 'target' must be three finite numbers"),
    ("flight", {"hidden_units": 1e9}, "Setting 'hidden_units' must be a whole number of at least 1 and at most "
     "1,000, not 1000000000.0$"),
    ("flight", {"hidden_units": 10**9}, "Setting 'hidden_units' must be .*, not 1000000000 \\(the limit: 50 times "
     "the study's 20"),
    ("flight", {"hidden_units": 20.0}, "Setting 'hidden_units' must be a whole number"),
    ("flight", {"control_step": 1e-300}, "physics steps; at most 1,000,000"),
    ("flight", {"duration": 0.001}, "Setting 'duration' must be at least one control step"),
    ("flight", {"controller": ["paper"]}, "Setting 'controller' must be one of paper, modulated"),
    ("evolution", {"population": 1e12}, "Setting 'population' must be a whole number of at least 2"),
    ("evolution", {"population": 10**12}, "1,000,000,000,000 flights a generation; at most 2,000 "
     "\\(the limit: 50 times"),
    ("evolution", {"population": 10_000}, "10,000 flights a generation; at most 2,000"),
    ("evolution", {"population": 1000, "start_trials": 3}, "3,000 flights a generation; at most 2,000"),
    ("evolution", {"trial_drags": "held"}, "Setting 'trial_drags' must be a list of drag rules"),
    ("evolution", {"trial_drags": ["held", "held"]}, "Setting 'trial_drags' must be .*each once"),
    ("evolution", {"initial_range": 1e308}, "Setting 'initial_range' must be .* at most 1,000"),
    ("evolution", {"blx_alpha": 1e308}, "Setting 'blx_alpha' must be .* at most 10"),
    ("creature", {"density": "balsa"}, "Setting 'density' must be a positive number, not 'balsa'"),
    ("creature", {"dense_mesh_triangles": None}, "Setting 'dense_mesh_triangles' must be a whole number"),
])
def test_a_preset_value_of_the_wrong_type_or_size_is_refused_by_name(tmp_path, section, values, refusal):
    with pytest.raises(SettingError, match=refusal):
        RunSettings.from_dict({section: values})
    preset = tmp_path / "mine.json"
    preset.write_text(json.dumps({section: values}))
    with pytest.raises(SettingError, match=f"Preset '{preset}' \\({preset}\\): .*{refusal}"):
        presets.settings(str(preset))


@pytest.mark.parametrize("document, refusal", [
    ([], "The settings must be sections of settings \\(an object of fields description, creature, flight"),
    ({"flight": [1]}, "The settings field 'flight' must be an object of settings, not \\[1\\]"),
    ({"flight": None}, "field 'flight' must be an object of settings, not null"),
    ({"description": 3}, "field 'description' must be text, not 3"),
    ({"wind": {}}, "Unknown preset section\\(s\\): wind; the sections are creature, flight, evolution"),
])
def test_a_preset_of_the_wrong_shape_is_refused_by_name(document, refusal):
    with pytest.raises(SettingError, match=refusal):
        RunSettings.from_dict(document)


def test_a_population_too_small_is_refused_in_the_words_of_the_panel():
    """The panel shows the population, not elites or tournament sizes: the refusal says what
    the population must be, and why."""
    with pytest.raises(SettingError, match="Setting 'population' must be at least 3, not 2: every generation "
                       "keeps its 2 best creatures unchanged \\(setting 'elites'\\)"):
        presets.settings("quick").replace("evolution", population=2)
    with pytest.raises(SettingError, match="Setting 'population' must be at least 4, not 3: .*tournaments of 4"):
        presets.settings("tuned").replace("evolution", population=3)
    assert presets.settings("tuned").replace("evolution", population=4).evolution.population == 4


def test_every_setting_has_a_kind_and_every_limit_is_far_above_what_flap_ships_or_recorded():
    for kind in (CreatureSettings, FlightSettings, EvolutionSettings):
        kind().validate()  # every field has a kind (check_settings asserts it)
    recorded = [presets.settings(name) for name in presets.available()]
    recorded += [Champion.read(path).settings for path in RECORDED_CHAMPIONS + [str(example_path())]]
    assert len(recorded) > 50
    most = {
        "duration": max(s.flight.duration for s in recorded),
        "physics_steps": max(s.flight.duration / s.flight.timestep for s in recorded),
        "hidden_units": max(s.flight.hidden_units for s in recorded),
        "flights_per_generation": max(s.evolution.population * s.evolution.flights_per_genome for s in recorded),
        "initial_range": max(s.evolution.initial_range for s in recorded),
        "blx_alpha": max(s.evolution.blx_alpha for s in recorded),
    }
    assert set(most) == set(LIMITS)
    for name, largest in most.items():
        assert largest * 8 <= LIMITS[name].value, name


def test_every_file_flap_ships_or_recorded_reads_as_before():
    """Each setting a file holds is the setting read (older files lack newer settings: defaults)."""
    for name in presets.available():
        _assert_read_as_written(presets.load(name), presets.settings(name), name)
    for path in RECORDED_CHAMPIONS + [str(example_path())]:
        document = json.loads(Path(path).read_text())
        champion = Champion.read(path)
        _assert_read_as_written(document["settings"], champion.settings, path)
        assert champion.genome.tolist() == document["genome"] and champion.fitness == document["fitness"]
    for path in RECORDED_CREATURES:
        assert CreatureSpec.load(path).bodies
    record = RunRecord.example()
    assert RunRecord.loads(record.dumps()) == record


def _assert_read_as_written(document, settings, where):
    read = json.loads(json.dumps(settings.to_dict()))
    for section, values in document.items():
        if section != "description":
            assert {key: read[section][key] for key in values} == values, (where, section)


@pytest.mark.parametrize("damage, refusal", [
    (lambda r: {**r, "generation": "2"}, "field 'generation' must be a whole number of at least 0, not '2'"),
    (lambda r: {**r, "generation": 5}, "is at generation 5 with 1 history rows"),
    (lambda r: {k: v for k, v in r.items() if k != "history"}, "lacks part of a run record: field\\(s\\) history"),
    (lambda r: {**r, "history": [{**r["history"][0], "best": "high"}]},
     "field 'history' item 0 field 'best' must be a number, not 'high'"),
    (lambda r: {**r, "history": [{"generation": 0}]}, "field 'history' item 0 lacks part of a history row"),
    (lambda r: {**r, "champion": [1]}, "field 'champion' must be an object"),
    (lambda r: {**r, "files": {**r["files"], "checkpoint.npz": "abc"}},
     "field 'files' field 'checkpoint.npz' must be a list of text"),
    (lambda r: {**r, "files": {**r["files"], "creature.npz": r["files"]["creature.npz"][:-3]}},
     "its creature.npz cannot be read \\((Error|BadZipFile)"),
    (lambda r: {**r, "files": {**r["files"], "checkpoint.npz": r["files"]["checkpoint.npz"][:40]}},
     "its checkpoint.npz cannot be read \\(BadZipFile"),
    (lambda r: {**r, "files": {**r["files"], "checkpoint.npz": ["#!"]}}, "its checkpoint.npz cannot be read"),
    (lambda r: {**r, "ended": 3}, "field 'ended' must be text, not 3 \\(or null\\)"),
])
def test_a_stored_run_of_the_wrong_types_or_with_a_truncated_file_is_refused_by_name(run_directory, damage,
                                                                                    refusal):
    record = json.loads(RunRecord.pack(run_directory, 2).dumps())
    with pytest.raises(SettingError, match=f"Text 'Flap Run: X'.*{refusal}"):
        RunRecord.loads(json.dumps(damage(record)), where="Text 'Flap Run: X'")


def test_a_truncated_or_garbled_creature_file_is_a_spec_error(run_directory, tmp_path):
    data = (run_directory / "creature.npz").read_bytes()
    for cut in (0, 30, len(data) // 2, len(data) - 30):
        (tmp_path / "creature.npz").write_bytes(data[:cut])
        with pytest.raises(SpecError, match="Cannot read creature spec"):
            CreatureSpec.load(tmp_path / "creature.npz")
    spec = CreatureSpec.load(run_directory / "creature.npz")
    arrays = dict(np.load(run_directory / "creature.npz"))
    arrays["body/body/faces"] = arrays["body/body/faces"] + 10**6
    np.savez(tmp_path / "creature.npz", **arrays)
    with pytest.raises(SpecError, match="the faces of body 'body' name vertices it does not have"):
        CreatureSpec.load(tmp_path / "creature.npz")
    header = json.loads(str(arrays["header"]))
    header["bodies"][0]["mass"] = "heavy"
    np.savez(tmp_path / "creature.npz", **{**arrays, "header": np.array(json.dumps(header))})
    with pytest.raises(SpecError, match="field 'bodies' item 0 field 'mass' must be a positive number, not 'heavy'"):
        CreatureSpec.load(tmp_path / "creature.npz")
    assert spec.total_mass > 0


def _damaged_checkpoint(run_directory, tmp_path, arrays=None, header=None):
    shutil.copytree(run_directory, tmp_path / "run")
    path = tmp_path / "run" / "checkpoint.npz"
    stored = dict(np.load(path))
    document = json.loads(str(stored["header"]))
    np.savez(path, **{**stored, **(arrays or {}), "header": np.array(json.dumps({**document, **(header or {})}))})
    return tmp_path / "run"


def test_a_checkpoint_that_does_not_match_its_settings_is_refused_before_resuming(run_directory, tmp_path):
    stored = dict(np.load(run_directory / "checkpoint.npz"))
    header = json.loads(str(stored["header"]))
    settings = {**header["settings"], "evolution": {**header["settings"]["evolution"], "population": 5}}
    directory = _damaged_checkpoint(run_directory, tmp_path / "a", header={"settings": settings})
    with pytest.raises(SettingError, match="its array 'population' must be numbers of shape \\(5, 418\\) "
                       "\\(population 5, 418 genes, as its settings say\\), not float64 of shape \\(4, 418\\)"):
        EvolutionRun.resume(directory)
    directory = _damaged_checkpoint(run_directory, tmp_path / "b", header={"history": []})
    with pytest.raises(SettingError, match="its history has 0 rows, not one a generation \\(1\\)"):
        EvolutionRun.resume(directory)
    directory = _damaged_checkpoint(run_directory, tmp_path / "c", header={"ga": {"generation": 1, "rng": {}}})
    with pytest.raises(SettingError, match="its random state cannot be restored"):
        EvolutionRun.resume(directory)
    directory = _damaged_checkpoint(run_directory, tmp_path / "d", header={"seed": -1})
    with pytest.raises(SettingError, match="field 'seed' must be a whole number of at least 0, not -1"):
        EvolutionRun.resume(directory)
    (directory / "checkpoint.npz").write_bytes((run_directory / "checkpoint.npz").read_bytes()[:500])
    with pytest.raises(SettingError, match="Cannot read the checkpoint .* \\(BadZipFile"):
        EvolutionRun.resume(directory)
    assert Checkpoint.read(run_directory / "checkpoint.npz").settings == SMALL


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs a folder no one can write in")
def test_a_run_directory_that_cannot_be_written_or_is_a_file_is_refused_before_a_generation(tmp_path, capsys):
    with pytest.raises(SettingError, match="Cannot write in the run directory '/proc/self'"):
        EvolutionRun.start("/proc/self", builtin_creature(SMALL), SMALL, seed=0)
    (tmp_path / "a file").write_text("")
    for resume in (False, True):
        with pytest.raises(SettingError, match="'.*a file' is a file, not a run directory: choose a folder"):
            (EvolutionRun.resume(tmp_path / "a file") if resume else
             EvolutionRun.start(tmp_path / "a file", builtin_creature(SMALL), SMALL, seed=0))
    assert cli.main(["evolve", "--generations", "1", "--out", str(tmp_path / "a file")]) == 2
    assert capsys.readouterr().err.startswith("flap: '")
    assert cli.main(["replay", str(ROOT / "docs/runs/paper-s1"), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith(f"flap: --out '{tmp_path}' is a folder: name the file to write")
    assert list(tmp_path.iterdir()) == [tmp_path / "a file"]

