"""Named settings in `presets/*.json`, shared by the command line and the Blender panel."""

import json
from dataclasses import fields
from pathlib import Path

from .build import BuildSettings
from .errors import SettingError

PRESETS_DIR = Path(__file__).resolve().parent.parent / "presets"


def available() -> list[str]:
    return sorted(path.stem for path in PRESETS_DIR.glob("*.json"))


def load(name: str) -> dict:
    path = PRESETS_DIR / f"{name}.json"
    if not path.is_file():
        raise SettingError(f"No preset '{name}'; presets are: {', '.join(available())}")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise SettingError(f"Preset '{name}' ({path}) is not valid JSON: {error}") from error


def build_settings(preset: dict) -> BuildSettings:
    """The preset's "creature" section as BuildSettings; unknown keys are refused by name."""
    creature = preset.get("creature", {})
    known = {f.name for f in fields(BuildSettings)}
    unknown = sorted(set(creature) - known)
    if unknown:
        raise SettingError(f"Unknown creature setting(s) in preset: {', '.join(unknown)}")
    settings = BuildSettings(**creature)
    settings.validate()
    return settings
