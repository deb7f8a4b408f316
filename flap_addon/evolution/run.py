"""An evolution run on disk: generations, history, champion and exact resume.

A run directory holds the creature it evolves (`creature.npz`), `history.csv`
(one row a generation), `champion.json` (the best genome so far with its
settings and fitness) and `checkpoint.npz` (the GA's whole state). Every file
is replaced atomically after each generation, so an interrupted run resumes
from its last finished generation and produces the history an unbroken run
would have produced (the `seconds` column aside, which is wall time).
"""

import functools
import json
import os
import tempfile
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..archive import read_arrays
from ..atomic import write_atomically
from ..creature.build import build_creature
from ..creature.paper_creature import paper_rig
from ..creature.spec import CreatureSpec
from ..errors import SettingError
from ..flight import compiled_aero, controller
from ..presets import RunSettings
from ..schema import COUNT, NON_NEGATIVE, OBJECT, REAL, TEXT, Flag, Listing, Nullable, Record, check
from .champion import Champion
from .gaits import no_flier_warning, search_gaits
from .ga import RealCodedGA
from .history import HISTORY_ROW, GenerationStats, history_csv
from .trials import Trials, TrialsEvaluation

# What flies a run's generations: made with the creature, settings, seed and population.
TrialsFactory = Callable[[CreatureSpec, RunSettings, int, int], "Evaluator"]


class Evaluator(Protocol):
    """Trials, or what stands for it (farm.FarmTrials)."""

    def evaluate(self, genomes: NDArray[np.float64], early_stop: bool = True) -> TrialsEvaluation: ...

CHECKPOINT_FORMAT = "flap-checkpoint"
CHECKPOINT_VERSION = 1
_CHECKPOINTED = ("fitness", "generation", "airborne", "closest")  # the champion in a checkpoint's header
_MANIFEST = Path(__file__).resolve().parents[2] / "blender_manifest.toml"
# Flap's version where the engine runs without the manifest beside it (a farm's workers, to
# which farm.connect ships flap_addon/ alone and this variable with it).
VERSION_VARIABLE = "FLAP_VERSION"


def versions() -> dict[str, str]:
    """The versions a result depends on, recorded with it."""
    return dict(_versions())


@functools.cache
def _versions() -> tuple[tuple[str, str], ...]:
    """Read once a process: every generation's save records them twice."""
    flap = os.environ.get(VERSION_VARIABLE, "unknown")  # a copy of the engine without its manifest
    if _MANIFEST.is_file():
        flap = tomllib.loads(_MANIFEST.read_text(encoding="utf-8")).get("version", flap)
    return (("flap", flap), ("mujoco", mujoco.__version__), ("numpy", np.__version__))


def builtin_creature(settings: RunSettings) -> CreatureSpec:
    """The paper creature, from the same geometry as `flap.add_creature`."""
    return build_creature(paper_rig(), settings.creature)


def run_directory(directory: Path | str, create: bool = False) -> Path:
    """A run's directory, made if `create`, refused before any work if it is a file or cannot be
    written (a generation's files are written when it ends: finding out then would lose it)."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise SettingError(f"'{directory}' is a file, not a run directory: choose a folder (--out)")
    if not directory.is_dir():
        if not create:
            raise SettingError(f"No run to resume in '{directory}' (no such folder)")
        try:
            directory.mkdir(parents=True)
        except OSError as error:
            raise SettingError(f"Cannot make the run directory '{directory}' ({error.strerror}): choose a "
                               "folder you can write to (--out)") from error
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as error:
        raise SettingError(f"Cannot write in the run directory '{directory}' ({error.strerror}): choose a "
                           "folder you can write to (--out)") from error
    return directory


@dataclass(frozen=True)
class Checkpoint:
    """checkpoint.npz read and checked whole, before a run resumes from it: its header field by
    field, its settings, and arrays the shape those settings need (one place for all of it)."""

    seed: int
    settings: RunSettings
    ga: dict[str, Any]  # RealCodedGA.from_state's state
    history: list[GenerationStats]
    champion: dict[str, Any] | None  # the champion's header fields (_CHECKPOINTED)
    champion_genome: NDArray[np.float64] | None
    gait_search: dict[str, Any] | None  # GaitSearch.summary of the run's gait search, if it had one

    @classmethod
    def read(cls, path: Path) -> "Checkpoint":
        if not path.is_file():
            raise SettingError(f"No run to resume in '{path.parent}' (no checkpoint.npz)")
        arrays = read_arrays(path, lambda why: SettingError(f"Cannot read the checkpoint '{path}' ({why}): the run "
                                                            "cannot resume from it"))
        try:
            header = json.loads(str(arrays["header"]))
        except (KeyError, ValueError) as error:
            raise SettingError(f"Cannot read the checkpoint '{path}': no header of JSON ({error!r})") from error
        if not isinstance(header, dict) or header.get("format") != CHECKPOINT_FORMAT or \
                header.get("version") != CHECKPOINT_VERSION:
            raise SettingError(f"'{path}' is not a Flap checkpoint of version {CHECKPOINT_VERSION}")
        check(header, _CHECKPOINT_HEADER, f"The checkpoint '{path}':")
        try:
            settings = RunSettings.from_dict(header["settings"])
        except SettingError as error:
            raise SettingError(f"The checkpoint '{path}': {error}") from error
        population, genes = settings.evolution.population, controller.genes(settings.flight)
        shapes = {"population": (population, genes), "fitness": (population,)}
        if header["champion"] is not None:
            shapes["champion_genome"] = (genes,)
        for name, shape in shapes.items():
            array = arrays.get(name)
            if array is None or array.dtype.kind != "f" or array.shape != shape:
                found = "none" if array is None else f"{array.dtype} of shape {array.shape}"
                raise SettingError(f"The checkpoint '{path}': its array '{name}' must be numbers of shape {shape} "
                                   f"(population {population}, {genes} genes, as its settings say), not {found}")
        if not (np.isfinite(arrays["population"]).all() and np.isfinite(arrays.get("champion_genome", 0)).all()):
            raise SettingError(f"The checkpoint '{path}': its genomes are not finite")
        generation = header["ga"]["generation"]
        if len(header["history"]) != generation:
            raise SettingError(f"The checkpoint '{path}': its history has {len(header['history'])} rows, not one "
                               f"a generation ({generation})")
        try:
            np.random.default_rng().bit_generator.state = header["ga"]["rng"]
        except (KeyError, TypeError, ValueError, OverflowError) as error:
            raise SettingError(f"The checkpoint '{path}': its random state cannot be restored ({error!r})") from error
        return cls(header["seed"], settings, {**header["ga"], "population": arrays["population"],
                                              "fitness": arrays["fitness"]},
                   [GenerationStats(**row) for row in header["history"]], header["champion"],
                   arrays.get("champion_genome"), header.get("gait_search"))


_CHECKPOINT_HEADER = Record({
    "format": TEXT, "version": COUNT, "seed": COUNT, "settings": OBJECT, "versions": OBJECT,
    "ga": Record({"generation": COUNT, "rng": OBJECT}, name="the GA's state"),
    "history": Listing(HISTORY_ROW, wanted="a list of history rows"),
    "champion": Nullable(Record({"fitness": REAL, "generation": COUNT, "airborne": Flag(), "closest": REAL},
                                name="a champion")),
    "gait_search": Record({"flown": COUNT, "airborne": COUNT, "longest": NON_NEGATIVE}, name="a gait search"),
}, optional=("versions", "gait_search"), name="a checkpoint header")


class EvolutionRun:
    """One seed's evolution in one directory."""

    def __init__(self, directory: Path | str, spec: CreatureSpec, settings: RunSettings, seed: int, threads: int = 0,
                 centres: NDArray[np.float64] | None = None, gait_search: dict[str, Any] | None = None,
                 trials: TrialsFactory | None = None):
        """`centres`: the genomes the first population starts around (RealCodedGA), found by the
        gait search `gait_search` sums up (GaitSearch.summary); `trials` makes what flies the
        generations (farm.farm_trials: on a Ray cluster), Trials on `threads` here if None."""
        self.directory = Path(directory)
        self.spec, self.settings, self.seed = spec, settings, seed
        self.gait_search = gait_search
        genes = controller.genes(settings.flight)
        self.ga = RealCodedGA(settings.evolution, genes, seed, centres)
        self.history: list[GenerationStats] = []
        self.champion: Champion | None = None
        population = settings.evolution.population
        self.trials = Trials(spec, settings, seed, population, threads) if trials is None else \
            trials(spec, settings, seed, population)

    @classmethod
    def start(cls, directory: Path | str, spec: CreatureSpec, settings: RunSettings, seed: int,
              threads: int = 0, trials: TrialsFactory | None = None) -> "EvolutionRun":
        directory = run_directory(directory, create=True)
        if (directory / "checkpoint.npz").exists():
            raise SettingError(f"'{directory}' already holds a run: pass --resume to continue it, "
                               "or choose another --out")
        spec.save(directory / "creature.npz")
        # the kernel this run flies with is the one it records (compiled, unless it cannot run here)
        settings = settings.replace("flight", kernel=compiled_aero.kernel_for(settings.flight))
        gaits = settings.evolution.gait_seeds
        if not gaits:
            return cls(directory, spec, settings, seed, threads, trials=trials)
        search = search_gaits(spec, settings.flight, settings.evolution.gait_wingbeats, threads)
        return cls(directory, spec, settings, seed, threads, search.best(gaits)[0], search.summary, trials)

    @classmethod
    def resume(cls, directory: Path | str, threads: int = 0, trials: TrialsFactory | None = None) -> "EvolutionRun":
        directory = run_directory(directory)
        checkpoint = Checkpoint.read(directory / "checkpoint.npz")
        run = cls(directory, CreatureSpec.load(directory / "creature.npz"), checkpoint.settings, checkpoint.seed,
                  threads, gait_search=checkpoint.gait_search, trials=trials)
        run.ga = RealCodedGA.from_state(checkpoint.settings.evolution, checkpoint.ga)
        run.history = checkpoint.history
        if checkpoint.champion is not None:
            assert checkpoint.champion_genome is not None  # Checkpoint.read saw to it
            run.champion = run._champion(checkpoint.champion_genome, **checkpoint.champion)
        return run

    @property
    def generation(self) -> int:
        return self.ga.generation

    @property
    def gait_warning(self) -> str | None:
        """GaitSearch.warning of the run's gait search (None without one, or when a gait flew)."""
        return None if self.gait_search is None else no_flier_warning(self.spec.name, self.gait_search)

    def step(self) -> GenerationStats:
        """Evaluate one generation, breed the next, and save everything."""
        began = time.perf_counter()
        evaluated = np.flatnonzero(self.ga.pending())
        evaluation = self.trials.evaluate(self.ga.ask())
        generation = self.ga.generation
        genomes, fitness = self.ga.tell(evaluation.fitness)
        finite = fitness[np.isfinite(fitness)]
        best = int(np.argmax(fitness))
        if self.champion is None or fitness[best] > self.champion.fitness:
            flown = int(np.searchsorted(evaluated, best))  # a new best was flown just now
            self.champion = self._champion(genomes[best], float(fitness[best]), generation,
                                           bool(evaluation.airborne[flown]), float(evaluation.closest[flown]))
        stats = GenerationStats(
            generation=generation, best=float(fitness[best]),
            mean=float(finite.mean()) if len(finite) else float("nan"),
            worst=float(finite.min()) if len(finite) else float("nan"),
            seconds=time.perf_counter() - began, failures=int(evaluation.failed.sum()),
            airborne=int(evaluation.airborne.sum()), closest=float(evaluation.closest.min()),
            champion_airborne=int(self.champion.airborne))
        self.history.append(stats)
        self.save()
        return stats

    def save(self) -> None:
        state = self.ga.state()
        champion = None if self.champion is None else {key: self.champion.document[key] for key in _CHECKPOINTED}
        header = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "seed": self.seed,
                  "settings": self.settings.to_dict(), "versions": versions(),
                  "ga": {"generation": state["generation"], "rng": state["rng"]},
                  "history": [stats.__dict__ for stats in self.history], "champion": champion}
        if self.gait_search is not None:
            header["gait_search"] = self.gait_search
        arrays = {"header": np.array(json.dumps(header)), "population": state["population"],
                  "fitness": state["fitness"]}
        if self.champion is not None:
            arrays["champion_genome"] = self.champion.genome
        write_atomically(self.directory / "checkpoint.npz", lambda stream: np.savez(stream, **arrays))
        if self.champion is not None:
            self.champion.write(self.directory / "champion.json")
        # Last: a reader that sees a generation in the history finds the other files there too.
        history = history_csv([stats.__dict__ for stats in self.history]).encode()
        write_atomically(self.directory / "history.csv", lambda stream: stream.write(history))

    def _champion(self, genome: NDArray[np.float64], fitness: float, generation: int, airborne: bool,
                  closest: float) -> Champion:
        return Champion.new(genome, fitness, generation, self.settings, self.seed, creature=self.spec.name,
                            airborne=airborne, closest=closest, versions=versions())
