"""The stored run (flap_addon.run_record), the seam into the .blend: a run directory packed
into one JSON record comes back as the same files, resumes and bakes, and a damaged record
is refused by name. On real MuJoCo, tiny runs."""

import base64
import json

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.errors import SettingError
from flap_addon.evolution.champion import Champion
from flap_addon.evolution.run import builtin_creature
from flap_addon.run_record import EvolutionHere, NewRun, RunRecord

SMALL = presets.settings("quick").replace("evolution", population=4).replace("flight", duration=0.5)
RUN_FILES = ("creature.npz", "checkpoint.npz", "champion.json", "history.csv")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A two-generation run evolved here, and its record after each generation."""
    directory = tmp_path_factory.mktemp("run")
    evolution = EvolutionHere(directory, 2, NewRun(builtin_creature(SMALL), SMALL, seed=4), threads=1)
    records = [record for _line, record in evolution]
    return directory, records


def test_each_generation_gives_a_record_and_the_last_says_it_finished(run):
    directory, records = run
    assert [r.generation for r in records] == [1, 2] and [r.ended for r in records] == [None, "finished"]
    assert records[-1] == RunRecord.pack(directory, 2, "finished")
    assert records[-1].state == "finished" and records[0].state == "stored" and records[0].resumable


def test_a_record_round_trips_through_its_text_to_the_same_files(run, tmp_path):
    directory, records = run
    record = RunRecord.loads(records[-1].dumps())
    assert record == records[-1]
    record.unpack(tmp_path)
    for name in RUN_FILES:
        assert (tmp_path / name).read_bytes() == (directory / name).read_bytes(), name


def test_the_text_keeps_the_stored_form(run):
    """.blend files saved before hold this JSON: the same keys, in the same order."""
    document = json.loads(run[1][-1].dumps())
    assert list(document) == ["format", "version", "generation", "generations", "champion", "history", "files",
                              "ended"]
    assert document["format"] == "flap-run" and document["version"] == 1
    assert "ended" not in json.loads(run[1][0].dumps())


def test_the_champion_and_creature_come_back_as_evolved(run):
    directory, records = run
    champion = records[-1].champion()
    assert champion.document == Champion.of_run(directory).document
    stored = json.loads((directory / "champion.json").read_text())["genome"]
    assert champion.genome.tobytes() == np.array(stored).tobytes()
    assert records[-1].creature().name == builtin_creature(SMALL).name


def test_a_record_resumes_where_it_stopped(run, tmp_path):
    directory, records = run
    records[0].unpack(tmp_path)
    resumed = [record for _line, record in EvolutionHere(tmp_path, 2, threads=1)]
    assert len(resumed) == 1 and resumed[0].history[:1] == records[0].history
    assert resumed[0].champion_document == records[-1].champion_document  # the unbroken run's champion


def test_a_run_directory_is_read_as_the_record_of_its_files(run, tmp_path):
    directory, records = run
    read = RunRecord.read(directory)
    assert read == RunRecord.pack(directory, 2) and read.resumable and read.where == f"the run in '{directory}'"
    for name in ("creature.npz", "champion.json", "history.csv"):  # as docs/runs keep a run
        (tmp_path / name).write_bytes((directory / name).read_bytes())
    kept = RunRecord.read(tmp_path)
    assert not kept.resumable and kept.champion_document == records[-1].champion_document
    (tmp_path / "history.csv").unlink()
    with pytest.raises(SettingError, match=rf"'{tmp_path}' is not a Flap run: it has no history.csv"):
        RunRecord.read(tmp_path)


def test_a_champion_only_record_bakes_but_does_not_resume(tmp_path):
    record = RunRecord.example()
    assert record.state == "champion" and not record.resumable and record.generations is None
    with pytest.raises(SettingError, match="can be baked, not resumed"):
        record.unpack(tmp_path)
    assert RunRecord.loads(record.dumps()) == record


@pytest.mark.parametrize("damage, refusal", [
    (lambda text: text[:-20], "is not valid JSON"),
    (lambda text: json.dumps({"format": "something else"}), "is not a Flap run record"),
    (lambda text: text.replace('"version": 1', '"version": 7', 1), "has record version 7"),
    (lambda text: json.dumps({**json.loads(text), "files": {}}), "lacks its creature"),
])
def test_a_damaged_text_is_refused_by_name(run, damage, refusal):
    with pytest.raises(SettingError, match=f"Text 'Flap Run: X' {refusal}"):
        RunRecord.loads(damage(run[1][-1].dumps()), where="Text 'Flap Run: X'")


def test_damaged_parts_are_refused_when_used(run):
    document = json.loads(run[1][-1].dumps())
    creature = document["files"]["creature.npz"]
    document["files"]["creature.npz"] = ["not base64!"]
    with pytest.raises(SettingError, match="Text 'Flap Run: X': its creature.npz cannot be read"):
        RunRecord.loads(json.dumps(document), where="Text 'Flap Run: X'")  # whole files, checked when read
    document["files"]["creature.npz"] = creature
    document["champion"]["genome"] = document["champion"]["genome"][:-1]
    record = RunRecord.loads(json.dumps(document), where="Text 'Flap Run: X'")
    document["files"]["creature.npz"] = _base64_lines(b"PK\x05\x06" + bytes(18))  # an empty zip: no header
    with pytest.raises(SettingError, match="its creature.npz cannot be read"):
        RunRecord.loads(json.dumps(document)).creature()
    with pytest.raises(SettingError, match="has 417 genes, not the 418 its settings need"):
        record.champion()
    with pytest.raises(SettingError, match="no champion yet"):
        RunRecord(0, 1, None, [], document["files"]).champion()


def _base64_lines(data):
    return [base64.b64encode(data).decode("ascii")]
