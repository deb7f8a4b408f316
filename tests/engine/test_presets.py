"""Presets are files the command line and the panel share."""

import json
from dataclasses import asdict

import pytest

from flap_addon import presets
from flap_addon.creature.build import CreatureSettings
from flap_addon.errors import SettingError


def test_the_paper_preset_is_the_studys_build():
    paper = presets.build_settings(presets.load("paper"))
    assert paper == CreatureSettings()  # the defaults are the study's values
    assert (paper.density, paper.motor_force_limit) == (100.0, 0.0)
    assert "paper" in presets.available()


def test_unknown_presets_and_settings_are_named(tmp_path, monkeypatch):
    with pytest.raises(SettingError, match="No preset 'nope'; presets are: .*paper"):
        presets.load("nope")
    with pytest.raises(SettingError, match="Unknown creature setting\\(s\\) in preset: densty"):
        presets.build_settings({"creature": {"densty": 3}})
    with pytest.raises(SettingError, match="Setting 'density' must be a positive number"):
        presets.build_settings({"creature": {"density": -1}})
    monkeypatch.setattr(presets, "PRESETS_DIR", tmp_path)
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(SettingError, match="Preset 'broken' .* is not valid JSON"):
        presets.load("broken")


def test_every_shipped_preset_loads():
    for name in presets.available():
        preset = presets.load(name)
        assert preset["description"]
        presets.build_settings(preset)
        json.dumps(asdict(presets.build_settings(preset)))


def test_a_preset_that_is_not_text_or_whose_name_is_too_long_is_refused_by_name(tmp_path):
    (tmp_path / "binary.json").write_bytes(b"\x00\xff\xfe")
    with pytest.raises(SettingError, match="is not text \\(UTF-8\\)"):
        presets.PresetLibrary(tmp_path).load("binary")
    with pytest.raises(SettingError, match="No preset 'xxx"):
        presets.PresetLibrary(tmp_path).find("x" * 5000)  # past the system's longest file name
    with pytest.raises(SettingError, match="No preset file"):
        presets.PresetLibrary(tmp_path).find("x" * 5000 + ".json")
