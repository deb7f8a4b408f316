"""A champion is read and checked once (flap_addon.evolution.champion): what is wrong with a
champion file is named, and a good one comes back exactly as written."""

import json
import math

import numpy as np
import pytest

from flap_addon.errors import SettingError
from flap_addon.evolution.champion import Champion
from flap_addon.flight.controller import genes


@pytest.fixture
def document():
    return json.loads(json.dumps(Champion.example().document))  # a copy to damage


def test_the_example_reads_with_its_settings_and_every_key(document):
    champion = Champion.from_document(document, "the example")
    assert champion.genome.shape == (genes(champion.settings.flight),) and champion.genome.tolist() == document["genome"]
    assert champion.fitness == document["fitness"] and champion.settings.flight.drag == "substep"
    assert champion.document["note"] == document["note"]  # kept, though no field reads it
    assert champion.airborne is document["airborne"] and champion.closest == document["closest"]


def test_a_new_champion_round_trips_through_its_file(tmp_path, document):
    example = Champion.from_document(document, "the example")
    new = Champion.new(example.genome, example.fitness, 3, example.settings, 9, creature="c", airborne=False,
                       closest=math.inf, versions={"flap": "x"})
    new.write(tmp_path / "champion.json")
    again = Champion.of_run(tmp_path)
    assert again.document == new.document and again.genome.tobytes() == example.genome.tobytes()
    assert (again.seed, again.generation, again.closest) == (9, 3, math.inf)


@pytest.mark.parametrize("damage, refusal", [
    (lambda d: {**d, "format": "flap-run"}, "is not a Flap champion"),
    (lambda d: {**d, "version": 2}, "has champion version 2"),
    (lambda d: {k: v for k, v in d.items() if k != "genome"}, "lacks part of a champion"),
    (lambda d: {**d, "genome": d["genome"][:-1]}, r"has \d+ genes, not the \d+ its settings need"),
    (lambda d: {**d, "genome": [math.nan] + d["genome"][1:]}, "genome in 'x.json' is not finite"),
    (lambda d: {**d, "settings": {"flight": {"drag": "sometimes"}}}, "Setting 'drag' must be one of"),
])
def test_what_is_wrong_is_named(document, damage, refusal):
    with pytest.raises(SettingError, match=refusal):
        Champion.from_document(damage(document), "'x.json'")


def test_missing_and_unreadable_files_are_named(tmp_path):
    with pytest.raises(SettingError, match="No champion in .* run evolve first"):
        Champion.of_run(tmp_path)
    (tmp_path / "champion.json").write_text("{")
    with pytest.raises(SettingError, match="Cannot read the champion file"):
        Champion.of_run(tmp_path)
    with pytest.raises(SettingError, match="Cannot read the example champion"):
        Champion.example("none")
    assert np.isfinite(Champion.example().genome).all()
