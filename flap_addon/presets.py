"""Named settings in `presets/*.json`, shared by the command line and the Blender panel.

A preset has three sections, each a settings class of its own: "creature"
(CreatureSettings: how the rig becomes bodies and servos), "flight" (FlightSettings:
physics and task) and "evolution" (EvolutionSettings: the genetic algorithm).
A missing key keeps its default; an unknown one is refused by name.
"""

import json
import re
from collections.abc import Mapping
from dataclasses import Field, asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol, TypeVar

from .atomic import write_atomically
from .creature.build import CreatureSettings
from .errors import SettingError
from .evolution.ga import EvolutionSettings
from .flight.task import FlightSettings
from .schema import TEXT, Anything, Kind, Record, check, sequence_fields

PRESETS_DIR = Path(__file__).resolve().parent.parent / "presets"


class _Section(Protocol):
    """A section's settings: a dataclass that checks its own values."""

    __dataclass_fields__: ClassVar[dict[str, Field[Any]]]
    FIELDS: ClassVar[dict[str, Kind]]

    def validate(self) -> None: ...


_SectionSettings = TypeVar("_SectionSettings", bound=_Section)
_SECTIONS: dict[str, type[_Section]] = {"creature": CreatureSettings, "flight": FlightSettings,
                                        "evolution": EvolutionSettings}


@dataclass(frozen=True)
class RunSettings:
    """Everything a run needs besides the creature and the seed."""

    creature: CreatureSettings = field(default_factory=CreatureSettings)
    flight: FlightSettings = field(default_factory=FlightSettings)
    evolution: EvolutionSettings = field(default_factory=EvolutionSettings)

    def __post_init__(self) -> None:
        if self.evolution.gait_seeds and self.flight.controller == "paper":
            raise SettingError("Setting 'gait_seeds' needs the controller 'modulated' or 'mirrored' (a gait "
                               "is a wingbeat those controllers beat steadily), not 'paper': set it to 0 "
                               "or choose another controller")
        low, high = self.flight.wingbeat_range  # (0, 0): the controller's own range, in Hz, not multiples
        outside = [multiple for multiple in self.evolution.gait_wingbeats if not low <= multiple <= high]
        if self.evolution.gait_seeds and high > 0 and outside:
            raise SettingError(f"Setting 'gait_wingbeats' asks for {', '.join(f'{m:g}' for m in outside)} times the "
                               f"natural wingbeat, outside 'wingbeat_range' ({low:g}-{high:g}), where the controller "
                               "cannot beat: choose wingbeats within it, or widen the range")

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {name: asdict(getattr(self, name)) for name in _SECTIONS}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "RunSettings":
        check(values, _DOCUMENT, "The settings")
        unknown = sorted(set(values) - set(_SECTIONS) - {"description"})
        if unknown:
            raise SettingError(f"Unknown preset section(s): {', '.join(unknown)}; the sections are "
                               f"{', '.join(_SECTIONS)} (and a description)")
        # Each section's settings are of its field's type (_SECTIONS), which mypy cannot follow through **.
        return cls(**{name: _section(name, kind, values.get(name, {}))  # type: ignore[arg-type]
                      for name, kind in _SECTIONS.items()})

    def replace(self, section: str, **changes: Any) -> "RunSettings":
        """A copy with some settings of one section changed (validated)."""
        merged = {**asdict(getattr(self, section)), **changes}
        return RunSettings(**{**{name: getattr(self, name) for name in _SECTIONS},
                           section: _section(section, _SECTIONS[section], merged)})


def _section(name: str, kind: type[_SectionSettings], values: Mapping[str, Any]) -> _SectionSettings:
    unknown = sorted(set(values) - set(kind.FIELDS))
    if unknown:
        raise SettingError(f"Unknown {name} setting(s) in preset: {', '.join(unknown)}")
    lists = sequence_fields(kind.FIELDS)  # a JSON list read into a tuple; any other value as it is, for validate
    settings = kind(**{key: tuple(value) if key in lists and isinstance(value, list) else value
                       for key, value in values.items()})
    settings.validate()
    return settings


# A preset file, or the settings in a champion or a checkpoint: sections of settings each
# section's class checks field by field (Kind), and a preset's description.
_DOCUMENT = Record({"description": TEXT, **dict.fromkeys(_SECTIONS, Anything(wanted="an object of settings"))},
                   optional=("description", *_SECTIONS), open=True, name="sections of settings")


class PresetLibrary:
    """Where presets are found: Flap's own folder, then the user's (the Blender side passes
    Blender's user presets folder; the command line has none). A name ending in .json is a
    path to a settings file of the same form, wherever it is."""

    def __init__(self, user_folder: Path | None = None):
        self.user_folder = user_folder
        self.folders = (PRESETS_DIR,) + ((user_folder,) if user_folder is not None else ())

    def names(self) -> list[str]:
        """Every preset's name, Flap's and the user's, sorted."""
        return sorted({path.stem for folder in self.folders if folder.is_dir() for path in folder.glob("*.json")})

    def find(self, name: str) -> Path:
        """The file of a preset: Flap's own by name, else the user's by name, else a path to a .json."""
        if name.endswith(".json"):
            path = Path(name)
            if _is_file(path):
                return path
            raise SettingError(f"No preset file '{path}'")
        if name and not any(separator in name for separator in "/\\"):  # a name, not a path
            for folder in self.folders:
                if _is_file(folder / f"{name}.json"):
                    return folder / f"{name}.json"
        raise SettingError(f"No preset '{name}'; presets are: {', '.join(self.names())}, or a path to a "
                           ".json settings file")

    def load(self, name: str) -> dict[str, Any]:
        """A preset's JSON document."""
        path = self.find(name)
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as error:
            raise SettingError(f"Preset '{name}' ({path}) is not valid JSON: {error}") from error
        except UnicodeDecodeError as error:
            raise SettingError(f"Preset '{name}' ({path}) is not text (UTF-8): {error}") from error
        except OSError as error:
            raise SettingError(f"Cannot read preset '{name}' ({path}): {error.strerror or error}") from error
        if not isinstance(document, dict):
            raise SettingError(f"Preset '{name}' ({path}) is not a JSON object of settings sections")
        return document

    def settings(self, name: str) -> RunSettings:
        """A preset's settings, validated (a SettingError names the file and the setting); read
        again only when the file changed (the panels ask on every redraw)."""
        path = self.find(name)
        stat = path.stat()
        stamp = (stat.st_mtime_ns, stat.st_size)
        cached = _read.get(path)
        if cached is None or cached[0] != stamp:
            document = self.load(str(path) if name.endswith(".json") else name)
            try:
                cached = (stamp, RunSettings.from_dict(document))
            except SettingError as error:
                raise SettingError(f"Preset '{name}' ({path}): {error}") from error
            _read[path] = cached
        return cached[1]

    def name_for(self, path: Path) -> str:
        """How to name a preset file: its name if that name finds this very file, else its path."""
        path = Path(path).resolve()
        if path.suffix == ".json":
            try:
                if self.find(path.stem).resolve() == path:
                    return path.stem
            except SettingError:
                pass
        return str(path)

    def check_new_name(self, name: str) -> str:
        """A name for a user's preset, stripped, or a SettingError saying what is wrong with it."""
        name = name.strip()
        if not USER_PRESET_NAME.fullmatch(name) or name.endswith(".json"):
            raise SettingError(f"'{name}' cannot name a preset: use 1 to 64 letters, digits, spaces, '_', '-' "
                               "or '.', starting with a letter or digit, without '.json'")
        if name.lower() in {path.stem.lower() for path in PRESETS_DIR.glob("*.json")}:
            raise SettingError(f"'{name}' is one of Flap's own presets, which are never overwritten: "
                               "choose another name")
        return name

    def save(self, name: str, settings: RunSettings, description: str) -> Path:
        """Write settings as the user's preset `name` (checked), atomically."""
        name = self.check_new_name(name)
        if self.user_folder is None:
            raise SettingError("There is no user presets folder to keep presets in")
        self.user_folder.mkdir(parents=True, exist_ok=True)
        document = json.dumps({"description": description, **settings.to_dict()}, indent=2).encode("utf-8")
        return write_atomically(self.user_folder / f"{name}.json", lambda stream: stream.write(document + b"\n"))


USER_PRESET_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9 _.-]{0,63}")
_read: dict[Path, tuple[tuple[int, int], RunSettings]] = {}  # path -> (file stamp, its settings)


def available() -> list[str]:
    """Flap's own presets."""
    return PresetLibrary().names()


def load(name: str) -> dict[str, Any]:
    """One of Flap's presets by name, or a settings file by its path (ending in .json)."""
    return PresetLibrary().load(name)


def settings(name: str) -> RunSettings:
    """One of Flap's presets (or a settings file) validated, a refusal naming the file."""
    return PresetLibrary().settings(name)


def build_settings(preset: dict[str, Any]) -> CreatureSettings:
    """The preset's "creature" section as CreatureSettings."""
    return _section("creature", CreatureSettings, preset.get("creature", {}))


def _is_file(path: Path) -> bool:
    """Whether a preset file is there; a name the system cannot even look up (too long, say)
    finds none."""
    try:
        return path.is_file()
    except OSError:
        return False
