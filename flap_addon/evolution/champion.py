"""The champion: a run's best genome with what it needs to fly again anywhere.

champion.json (and the champion inside a stored run, and the example shipped in
presets/champions/) is read here once and checked once: its format, its settings,
a finite genome of the length its controller needs. Everything else takes a
`Champion`, never the raw document.
"""

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..atomic import write_atomically
from ..errors import SettingError
from ..flight import controller
from ..presets import PRESETS_DIR, RunSettings
from ..schema import COUNT, NUMBERS, OBJECT, REAL, TEXT, Flag, Record, check

FORMAT = "flap-champion"
VERSION = 1
EXAMPLES_DIR = PRESETS_DIR / "champions"
EXAMPLE = "example"


@dataclass(frozen=True, eq=False)
class Champion:
    """A best genome, its fitness and the settings (and seed) it was scored under.

    `document` is the JSON form exactly as read or written (floats round-trip), so a
    champion passed on (into a stored run, say) keeps every key it came with; compare
    champions by it (a genome array has no single truth value, so `==` is identity)."""

    genome: NDArray[np.float64]  # (genes,), finite
    fitness: float  # over the flights its run scored each genome by (trials.flight_count)
    generation: int
    settings: RunSettings
    seed: int
    document: dict[str, Any] = field(repr=False)

    @property
    def airborne(self) -> bool:
        """Whether it stayed above the floor the whole duration when it was scored."""
        return bool(self.document.get("airborne", False))

    @property
    def closest(self) -> float:
        """Its smallest head-to-target distance when it was scored, m (nan if not recorded)."""
        return float(self.document.get("closest", math.nan))

    @classmethod
    def new(cls, genome: NDArray[np.float64], fitness: float, generation: int, settings: RunSettings, seed: int, *,
            creature: str, airborne: bool, closest: float, versions: dict[str, str]) -> "Champion":
        """A champion just found by a run, with champion.json's content: enough to replay it
        anywhere (floats round-trip exactly)."""
        document = {"format": FORMAT, "version": VERSION, "creature": creature, "seed": seed,
                    "generation": generation, "fitness": fitness, "airborne": airborne, "closest": closest,
                    "genome": [float(x) for x in genome], "settings": settings.to_dict(), "versions": versions}
        document = json.loads(json.dumps(document))  # as the file will hold it (tuples become lists)
        return cls(np.array(document["genome"]), fitness, generation, settings, seed, document)

    @classmethod
    def from_document(cls, document: object, where: str) -> "Champion":
        """A champion from its JSON form, or a SettingError naming `where` and what is wrong."""
        if not isinstance(document, dict) or document.get("format") != FORMAT:
            raise SettingError(f"{where} is not a Flap champion")
        if document.get("version") != VERSION:
            raise SettingError(f"{where} has champion version {document.get('version')}; this Flap reads "
                               f"version {VERSION}")
        check(document, _DOCUMENT, where)
        try:
            settings = RunSettings.from_dict(document["settings"])
        except SettingError as error:
            raise SettingError(f"{where}: {error}") from error
        genome = np.array(document["genome"], dtype=float)
        fitness, generation, seed = float(document["fitness"]), document["generation"], document.get("seed", 0)
        wanted = controller.genes(settings.flight)
        if genome.shape != (wanted,):
            raise SettingError(f"The champion's genome in {where} has {genome.size} genes, not the {wanted} "
                               "its settings need")
        if not np.isfinite(genome).all():
            raise SettingError(f"The champion's genome in {where} is not finite")
        return cls(genome, fitness, generation, settings, seed, document)

    @classmethod
    def read(cls, path: Path | str, what: str = "the champion file") -> "Champion":
        """A champion file (champion.json's form), or a SettingError naming it as `what`."""
        try:
            document = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as error:
            raise SettingError(f"Cannot read {what} '{path}': {error}") from error
        return cls.from_document(document, f"'{path}'")

    @classmethod
    def of_run(cls, directory: Path | str) -> "Champion":
        """The champion.json of a run directory written by `evolve`."""
        path = Path(directory) / "champion.json"
        if not path.is_file():
            raise SettingError(f"No champion in '{directory}' (no champion.json): run evolve first")
        return cls.read(path)

    @classmethod
    def example(cls, name: str = EXAMPLE) -> "Champion":
        """A champion shipped with Flap (presets/champions/), evolved on the built-in creature."""
        return cls.read(example_path(name), "the example champion")

    def write(self, path: Path) -> None:
        """As champion.json (atomically)."""
        text = json.dumps(self.document, indent=1).encode()
        write_atomically(path, lambda stream: stream.write(text))


# What champion.json holds (besides what a newer Flap may add, kept as it is).
_DOCUMENT = Record({"format": TEXT, "version": COUNT, "creature": TEXT, "seed": COUNT, "generation": COUNT,
                    "fitness": REAL, "airborne": Flag(), "closest": REAL, "genome": NUMBERS, "settings": OBJECT,
                    "versions": OBJECT}, optional=("creature", "seed", "airborne", "closest", "versions"), open=True,
                   name="a champion")


def example_path(name: str = EXAMPLE) -> Path:
    return EXAMPLES_DIR / f"{name}.json"
