"""Named settings in `presets/*.json`, shared by the command line and the Blender panel.

A preset has three sections, each a settings class of its own: "creature"
(CreatureSettings: how the rig becomes bodies and servos), "flight" (FlightSettings:
physics and task) and "evolution" (EvolutionSettings: the genetic algorithm).
A missing key keeps its default; an unknown one is refused by name.
"""

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from .creature.build import CreatureSettings
from .errors import SettingError
from .evolution.ga import EvolutionSettings
from .flight.task import FlightSettings

PRESETS_DIR = Path(__file__).resolve().parent.parent / "presets"
_SECTIONS = {"creature": CreatureSettings, "flight": FlightSettings, "evolution": EvolutionSettings}


@dataclass(frozen=True)
class RunSettings:
    """Everything a run needs besides the creature and the seed."""

    creature: CreatureSettings = field(default_factory=CreatureSettings)
    flight: FlightSettings = field(default_factory=FlightSettings)
    evolution: EvolutionSettings = field(default_factory=EvolutionSettings)

    def to_dict(self) -> dict:
        return {name: asdict(getattr(self, name)) for name in _SECTIONS}

    @classmethod
    def from_dict(cls, values: dict) -> "RunSettings":
        unknown = sorted(set(values) - set(_SECTIONS) - {"description"})
        if unknown:
            raise SettingError(f"Unknown preset section(s): {', '.join(unknown)}")
        return cls(**{name: _section(name, kind, values.get(name, {})) for name, kind in _SECTIONS.items()})

    def replace(self, section: str, **changes) -> "RunSettings":
        """A copy with some settings of one section changed (validated)."""
        merged = {**asdict(getattr(self, section)), **changes}
        return RunSettings(**{**{name: getattr(self, name) for name in _SECTIONS},
                           section: _section(section, _SECTIONS[section], merged)})


def _section(name: str, kind, values: dict):
    known = {f.name for f in fields(kind)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise SettingError(f"Unknown {name} setting(s) in preset: {', '.join(unknown)}")
    values = {key: tuple(value) if isinstance(value, list) else value for key, value in values.items()}
    settings = kind(**values)
    settings.validate()
    return settings


def available() -> list[str]:
    return sorted(path.stem for path in PRESETS_DIR.glob("*.json"))


def load(name: str) -> dict:
    """A preset by name (one of presets/), or a settings file by its path (ending in .json)."""
    path = Path(name) if name.endswith(".json") else PRESETS_DIR / f"{name}.json"
    if not path.is_file():
        raise SettingError(f"No preset '{name}'; presets are: {', '.join(available())}, or a path to a "
                           ".json settings file")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise SettingError(f"Preset '{name}' ({path}) is not valid JSON: {error}") from error


def settings(name: str) -> RunSettings:
    return RunSettings.from_dict(load(name))


def build_settings(preset: dict) -> CreatureSettings:
    """The preset's "creature" section as CreatureSettings."""
    return _section("creature", CreatureSettings, preset.get("creature", {}))
