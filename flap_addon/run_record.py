"""The stored run: the seam from the engine to the .blend file.

A whole evolution run as one JSON document: the run directory's files (creature,
checkpoint, history, champion) in one record, the champion and history as plain
JSON, the two binary files as base64 lines. Written back into a directory, the
record resumes and replays exactly as the original directory would, on any
machine. No pickle anywhere.

The Blender side keeps records and asks them for what it shows and keys: the
champion, the creature it was evolved on, the baked flight (`RunRecord.bake`). It
evolves through `EvolutionHere` (in this process, a record after every generation)
or `evolve_in_child` (a child process it follows). With `flap_addon.rig` (the scene
into the engine), this is all of the engine the glue uses; see docs/architecture.md.
"""

import base64
import binascii
import functools
import io
import json
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .animation.quaternions import continuous
from .archive import read_arrays
from .atomic import write_atomically
from .creature.spec import CreatureSpec
from .errors import SettingError, SpecError
from .evolution.champion import EXAMPLE, Champion
from .evolution.ga import FAILED
from .evolution.history import HISTORY_ROW, history_csv, read_history
from .presets import RunSettings
from .schema import COUNT, OBJECT, TEXT, TEXTS, Listing, Nullable, Record, check

if TYPE_CHECKING:  # the simulation (mujoco) is imported only by what flies
    from .animation.bake import BakedMotion
    from .animation.bake_child import BakeInChild
    from .evolution.child_run import ChildRun, RayCluster
    from .study.robustness import FlightMeasures

__all__ = ["RunRecord", "NewRun", "EvolutionHere", "evolve_in_child", "ray_cluster", "continuous"]

RECORD_FORMAT = "flap-run"
RECORD_VERSION = 1
BINARY_FILES = ("creature.npz", "checkpoint.npz")
_LINE = 76  # base64 characters a line: the Text Editor shows the record as short lines


@dataclass(frozen=True)
class RunRecord:
    """A run as stored: its history, its champion (as champion.json holds it, None before
    the first generation ends) and its files; `generations` is the total the run aims at
    (None for a champion without its run) and `ended` how it ended, once it has."""

    generation: int
    generations: int | None
    champion_document: dict[str, Any] | None
    history: list[dict[str, Any]]
    files: dict[str, list[str]]
    ended: str | None = None
    where: str = field(default="the stored run", compare=False)  # named in refusals
    # The creature decoded once: a bake asks for it four times, each decode a whole check of it.
    _creature: CreatureSpec | None = field(default=None, init=False, repr=False, compare=False)

    @classmethod
    def pack(cls, directory: Path | str, generations: int | None = None, ended: str | None = None) -> "RunRecord":
        """The record of the run in `directory` (FileNotFoundError before its first generation)."""
        directory = Path(directory)
        champion_path = directory / "champion.json"
        champion = json.loads(champion_path.read_text(encoding="utf-8")) if champion_path.is_file() else None
        history = read_history(directory / "history.csv")
        files = {name: _lines((directory / name).read_bytes()) for name in BINARY_FILES}
        return cls(len(history), generations, champion, history, files, ended)

    @classmethod
    def read(cls, directory: Path | str) -> "RunRecord":
        """The run an `evolve` or a `sweep` wrote in `directory` (a sweep's best/, a farm's
        seed-S), checked whole as a stored record is: a SettingError names the directory and
        what is wrong with it. Without its checkpoint (docs/runs keep none) it is a champion
        and its history, to bake, not to resume."""
        directory = Path(directory)
        try:
            missing = [name for name in ("champion.json", "creature.npz", "history.csv")
                       if not (directory / name).is_file()]
            if missing:
                raise SettingError(f"'{directory}' is not a Flap run: it has no {' or '.join(missing)} (a run "
                                   "directory holds what `evolve` and `sweep` write there)")
            champion = json.loads((directory / "champion.json").read_text(encoding="utf-8"))
            history = read_history(directory / "history.csv")
            files = {name: _lines((directory / name).read_bytes()) for name in BINARY_FILES
                     if (directory / name).is_file()}
        except OSError as error:  # e.g. a name too long, a folder not to be read
            raise SettingError(f"The run in '{directory}' cannot be read ({error.strerror or error})") from error
        except (UnicodeDecodeError, json.JSONDecodeError, KeyError, ValueError) as error:
            raise SettingError(f"The run in '{directory}' cannot be read ({type(error).__name__}: {error})") from error
        where = f"the run in '{directory}'"
        record = cls.loads(cls(len(history), len(history), champion, history, files).dumps(), where)
        record.champion()  # its genome and settings checked now, not when baked
        return record

    @classmethod
    def from_champion(cls, champion: Champion, spec: CreatureSpec) -> "RunRecord":
        """A record holding only a champion (no history, no checkpoint): one to bake, not resume."""
        return cls(0, None, champion.document, [], {"creature.npz": _lines(spec.to_bytes())})

    @classmethod
    def example(cls, name: str = EXAMPLE) -> "RunRecord":
        """A champion shipped with Flap on the built-in creature it was evolved on (as the engine
        builds it: the one read back from Blender's float32 vertices differs in the last digits,
        and flight is chaotic enough to notice)."""
        from .evolution.run import builtin_creature

        champion = Champion.example(name)
        return cls.from_champion(champion, builtin_creature(champion.settings))

    @classmethod
    def loads(cls, text: str, where: str = "the stored run") -> "RunRecord":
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
        files = record.get("files")
        if not isinstance(files, dict) or "creature.npz" not in files:
            raise SettingError(f"{where} lacks its creature (creature.npz)")
        check(record, _RECORD, where)
        if record["generation"] != len(record["history"]):
            raise SettingError(f"{where} is at generation {record['generation']} with {len(record['history'])} "
                               "history rows, not one a generation: was the text edited?")
        loaded = cls(record["generation"], record["generations"], record["champion"], record["history"], files,
                     record.get("ended"), where)
        for name in files:
            loaded._binary(name)  # whole: a truncated or garbled file is refused now, not when used
        return loaded

    def dumps(self) -> str:
        document: dict[str, Any] = {"format": RECORD_FORMAT, "version": RECORD_VERSION,
                                    "generation": self.generation, "generations": self.generations,
                                    "champion": self.champion_document, "history": self.history,
                                    "files": self.files}
        if self.ended is not None:
            document["ended"] = self.ended
        return json.dumps(document, indent=1)

    def with_ended(self, how: str) -> "RunRecord":
        return replace(self, ended=how)

    @property
    def resumable(self) -> bool:
        """Whether it holds the run itself (a checkpoint), not only a champion."""
        return "checkpoint.npz" in self.files

    @property
    def state(self) -> str:
        """How the run ended, else "stored" (a run) or "champion" (a champion without its run)."""
        return self.ended or ("stored" if self.resumable else "champion")

    @functools.cached_property
    def gait_warning(self) -> str | None:
        """The run's warning that none of its gait search's fixed wingbeats stayed up (None
        without a search, or when one did): from its checkpoint's header, read once (the
        panels ask on every redraw)."""
        from .evolution.gaits import no_flier_warning

        if not self.resumable:
            return None
        with np.load(io.BytesIO(self._binary("checkpoint.npz"))) as arrays:
            search = json.loads(str(arrays["header"])).get("gait_search")
        return None if search is None else no_flier_warning(self.creature().name, search)

    def unpack(self, directory: Path | str) -> Path:
        """Write the run's files into `directory`, ready to resume or replay."""
        if not self.resumable:
            raise SettingError("The stored run holds a champion only (an example, or one loaded from a file): "
                               "it can be baked, not resumed; evolve afresh instead")
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        for name in BINARY_FILES:
            data = self._binary(name)
            # (mypy cannot infer a lambda's type from a default argument, which keeps this loop's data)
            write_atomically(directory / name, lambda stream, data=data: stream.write(data))  # type: ignore[misc]
        if self.champion_document is not None:
            text = json.dumps(self.champion_document, indent=1).encode()
            write_atomically(directory / "champion.json", lambda stream: stream.write(text))
        history = history_csv(self.history).encode()
        write_atomically(directory / "history.csv", lambda stream: stream.write(history))
        return directory

    def creature(self) -> CreatureSpec:
        """The creature the run evolved (as it was then, whatever became of the rig since)."""
        if self._creature is None:
            data = io.BytesIO(self._binary("creature.npz"))
            try:
                spec = CreatureSpec.load(data)
            except SpecError as error:
                raise SettingError(f"{self.where}: its creature.npz cannot be read ({error}): was the text "
                                   "edited?") from error
            object.__setattr__(self, "_creature", spec)  # a frozen record: its creature never changes
            return spec
        return self._creature

    def champion(self) -> Champion:
        """The best genome so far, checked (format, finite genome of the right length)."""
        if self.champion_document is None:
            raise SettingError("The stored run has no champion yet: evolve at least one generation")
        return Champion.from_document(self.champion_document, self.where)

    def flight_quality(self, threads: int = 1) -> tuple["FlightMeasures", tuple[str, ...]]:
        """The champion's flight measured on the creature as evolved (study.robustness.measure_champion:
        it flies twice, once in vacuum) and which of its upright share, wingbeat against the natural
        one and vacuum drift make it one not to render (study.robustness.shortcomings)."""
        from .study.robustness import measure_champion, shortcomings

        measures = measure_champion(self._bakeable_champion(), self.creature(), threads=threads)
        return measures, shortcomings(measures)

    def bake(self, fps: float, armature_world: NDArray[np.float64], bone_rest: dict[str, NDArray[np.float64]],
             threads: int = 1, first_frame: int = 0) -> "BakedMotion":
        """The champion flown again on the creature as evolved and sampled at `fps`: the rig's
        motion (see animation.bake), everything finite, its size within the bake's limits."""
        from .animation.bake import bake_motion

        champion = self._bakeable_champion()
        return bake_motion(self.creature(), champion.settings, champion.genome, fps, armature_world, bone_rest,
                           threads, first_frame)

    def bake_in_child(self, fps: float, armature_world: NDArray[np.float64],
                      bone_rest: dict[str, NDArray[np.float64]], first_frame: int = 0) -> "BakeInChild":
        """`bake` in a child process, its limits checked here first (animation.bake_child)."""
        from .animation.bake import check_bake_size
        from .animation.bake_child import BakeInChild

        check_bake_size(self.creature(), self._bakeable_champion().settings, fps, first_frame)
        return BakeInChild.start(self.dumps(), fps, armature_world, bone_rest, first_frame)

    def _bakeable_champion(self) -> Champion:
        """The champion, refused if it failed (scored FAILED): a run whose every creature so far
        failed in the simulation (MuJoCo reset it, or it exploded) keeps the first of them."""
        from .animation.bake import BakeError

        champion = self.champion()
        if champion.fitness == FAILED:
            raise BakeError(f"The champion of {self.where} failed in the simulation, as every creature flown "
                            "so far did (its state stopped being finite, or a body moved faster than "
                            f"{champion.settings.flight.speed_limit:g} m/s): nothing to bake; Inspect the creature, "
                            "or evolve more generations")
        return champion

    def _binary(self, name: str) -> bytes:
        """A stored file's bytes, checked to be a whole zip (every member's CRC)."""
        try:
            data = base64.b64decode("".join(self.files[name]), validate=True)
        except (binascii.Error, ValueError) as error:
            raise SettingError(f"{self.where}: its {name} cannot be read (binascii.Error: {error}): was the text "
                               "edited?") from error
        read_arrays(io.BytesIO(data), lambda why: SettingError(f"{self.where}: its {name} cannot be read ({why}): "
                                                               "was the text edited?"))
        return data


# The record's JSON, field by field (its champion is checked as a champion when used).
_RECORD = Record({
    "format": TEXT, "version": COUNT, "generation": COUNT, "generations": Nullable(COUNT),
    "champion": Nullable(OBJECT), "history": Listing(HISTORY_ROW, wanted="a list of history rows"),
    "files": Record(dict.fromkeys(BINARY_FILES, TEXTS), optional=BINARY_FILES, name="the run's files"),
    "ended": Nullable(TEXT),
}, optional=("ended",), name="a run record")


def _lines(data: bytes) -> list[str]:
    encoded = base64.b64encode(data).decode("ascii")
    return [encoded[at:at + _LINE] for at in range(0, len(encoded), _LINE)]


@dataclass(frozen=True)
class NewRun:
    """What a new run starts from (a resumed one has all of it in its directory)."""

    spec: CreatureSpec
    settings: RunSettings
    seed: int

    @property
    def preparing(self) -> str | None:
        """What the run does before its first generation, in words (None: nothing worth saying)."""
        from .evolution.gaits import search_words

        evolution = self.settings.evolution
        return search_words(evolution) if evolution.gait_seeds else None


class EvolutionHere:
    """An evolution in this process up to `generations` (the run in `directory` resumed when
    `new` is None): iterating flies one generation a step and yields its line of progress
    and the run's record after it."""

    def __init__(self, directory: Path, generations: int, new: NewRun | None = None, threads: int = 0):
        from .evolution.run import EvolutionRun

        self.generations = generations
        self._run = EvolutionRun.resume(directory, threads) if new is None else \
            EvolutionRun.start(directory, new.spec, new.settings, new.seed, threads)

    @property
    def seed(self) -> int:
        return self._run.seed

    @property
    def generation(self) -> int:
        return self._run.generation

    def __iter__(self) -> Iterator[tuple[str, RunRecord]]:
        run = self._run
        while run.generation < self.generations:
            line = run.step().line()
            ended = "finished" if run.generation == self.generations else None
            yield line, RunRecord.pack(run.directory, self.generations, ended)


def ray_cluster(python: str, address: str, workers: int = 0) -> "RayCluster":
    """The Ray cluster at `address` for a child run to fly on from the interpreter `python`,
    checked: a SettingError names the address or the interpreter at fault (RayCluster.check)."""
    from .evolution.child_run import RayCluster

    cluster = RayCluster(python, address, workers)
    cluster.check()
    return cluster


def evolve_in_child(directory: Path, generations: int, new: NewRun | None = None,
                    cluster: "RayCluster | None" = None) -> "ChildRun":
    """Start evolving in a child process (resuming the run in `directory` when `new` is None),
    its flights flown here or on `cluster`; the child writes `directory` after every
    generation, `RunRecord.pack` reads it."""
    from .evolution.child_run import ChildRun

    if new is None:
        return ChildRun.start(directory, generations, resume=True, cluster=cluster)
    directory.mkdir(parents=True, exist_ok=True)
    settings_file = directory / "settings.json"
    settings_file.write_text(json.dumps(new.settings.to_dict()), encoding="utf-8")
    return ChildRun.start(directory, generations, seed=new.seed, settings_file=settings_file,
                          creature_file=new.spec.save(directory / "creature.npz"), cluster=cluster)
