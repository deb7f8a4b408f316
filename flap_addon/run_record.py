"""A whole evolution run as one JSON document, to keep inside a .blend file.

The run directory's files (creature, checkpoint, history, champion) go into one
record: the champion and history as plain JSON, the two binary files as base64
lines. Written back into a directory, the record resumes and replays exactly as
the original directory would, on any machine. No pickle anywhere.
"""

import base64
import io
import json
import math
from pathlib import Path

from .atomic import write_atomically
from .creature.spec import CreatureSpec
from .errors import SettingError
from .evolution.history import history_csv, read_history
from .presets import RunSettings

RECORD_FORMAT = "flap-run"
RECORD_VERSION = 1
BINARY_FILES = ("creature.npz", "checkpoint.npz")
_LINE = 76  # base64 characters a line: the Text Editor shows the record as short lines


def pack(directory, generations: int | None = None) -> dict:
    """The record of the run in `directory` (`generations`: the total the run aims at)."""
    directory = Path(directory)
    champion_path = directory / "champion.json"
    champion = json.loads(champion_path.read_text(encoding="utf-8")) if champion_path.is_file() else None
    history = read_history(directory / "history.csv")
    files = {name: _lines((directory / name).read_bytes()) for name in BINARY_FILES}
    return {"format": RECORD_FORMAT, "version": RECORD_VERSION,
            "generation": len(history), "generations": generations, "champion": champion,
            "history": history, "files": files}


def from_champion(champion: dict, spec: CreatureSpec) -> dict:
    """A record holding only a champion (no history, no checkpoint): one to bake, not resume."""
    buffer = io.BytesIO()
    spec.write(buffer)
    return {"format": RECORD_FORMAT, "version": RECORD_VERSION, "generation": 0, "generations": None,
            "champion": champion, "history": [], "files": {"creature.npz": _lines(buffer.getvalue())}}


def _lines(data: bytes) -> list[str]:
    encoded = base64.b64encode(data).decode("ascii")
    return [encoded[at:at + _LINE] for at in range(0, len(encoded), _LINE)]


def dumps(record: dict) -> str:
    return json.dumps(record, indent=1)


def loads(text: str, where: str = "the stored run") -> dict:
    """A record from its JSON text, refused by name if it is not one this Flap reads."""
    try:
        record = json.loads(text)
    except json.JSONDecodeError as error:
        raise SettingError(f"{where} is not valid JSON ({error}): was the text edited?") from error
    if not isinstance(record, dict) or record.get("format") != RECORD_FORMAT:
        raise SettingError(f"{where} is not a Flap run record")
    if record.get("version") != RECORD_VERSION:
        raise SettingError(f"{where} has record version {record.get('version')}; this Flap reads "
                           f"version {RECORD_VERSION}")
    if "creature.npz" not in record.get("files", {}):
        raise SettingError(f"{where} lacks its creature (creature.npz)")
    return record


def unpack(record: dict, directory) -> Path:
    """Write the run's files into `directory`, ready for `EvolutionRun.resume` or `replay`."""
    if "checkpoint.npz" not in record["files"]:
        raise SettingError("The stored run holds a champion only (an example, or one loaded from a file): "
                           "it can be baked, not resumed; evolve afresh instead")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    for name in BINARY_FILES:
        data = base64.b64decode("".join(record["files"][name]), validate=True)
        write_atomically(directory / name, lambda stream, data=data: stream.write(data))
    if record.get("champion") is not None:
        text = json.dumps(record["champion"], indent=1).encode()
        write_atomically(directory / "champion.json", lambda stream: stream.write(text))
    history = history_csv(record["history"]).encode()
    write_atomically(directory / "history.csv", lambda stream: stream.write(history))
    return directory


def creature(record: dict) -> CreatureSpec:
    """The creature the run evolved (as it was then, whatever became of the rig since)."""
    return CreatureSpec.load(io.BytesIO(base64.b64decode("".join(record["files"]["creature.npz"]),
                                                         validate=True)))


def champion(record: dict) -> tuple[RunSettings, list[float], dict]:
    """(settings, genome, the champion's record) of the best genome so far."""
    best = record.get("champion")
    if best is None:
        raise SettingError("The stored run has no champion yet: evolve at least one generation")
    genome = best["genome"]
    if not all(math.isfinite(x) for x in genome):
        raise SettingError("The stored champion's genome is not finite: was the text edited?")
    return RunSettings.from_dict(best["settings"]), genome, best
