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
import time
import tomllib
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..atomic import write_atomically
from ..creature.build import build_creature
from ..creature.paper_creature import paper_rig
from ..creature.spec import CreatureSpec
from ..errors import SettingError
from ..flight import controller
from ..presets import RunSettings
from .champion import Champion
from .ga import RealCodedGA
from .history import GenerationStats, history_csv
from .trials import Trials

CHECKPOINT_FORMAT = "flap-checkpoint"
CHECKPOINT_VERSION = 1
_CHECKPOINTED = ("fitness", "generation", "airborne", "closest")  # the champion in a checkpoint's header
_MANIFEST = Path(__file__).resolve().parents[2] / "blender_manifest.toml"


def versions() -> dict[str, str]:
    """The versions a result depends on, recorded with it."""
    return dict(_versions())


@functools.cache
def _versions() -> tuple[tuple[str, str], ...]:
    """Read once a process: every generation's save records them twice."""
    flap = "unknown"
    if _MANIFEST.is_file():
        flap = tomllib.loads(_MANIFEST.read_text(encoding="utf-8")).get("version", flap)
    return (("flap", flap), ("mujoco", mujoco.__version__), ("numpy", np.__version__))


def builtin_creature(settings: RunSettings) -> CreatureSpec:
    """The paper creature, from the same geometry as `flap.add_creature`."""
    return build_creature(paper_rig(), settings.creature)


class EvolutionRun:
    """One seed's evolution in one directory."""

    def __init__(self, directory: Path | str, spec: CreatureSpec, settings: RunSettings, seed: int, threads: int = 0):
        self.directory = Path(directory)
        self.spec, self.settings, self.seed = spec, settings, seed
        genes = controller.genes(settings.flight)
        self.ga = RealCodedGA(settings.evolution, genes, seed)
        self.history: list[GenerationStats] = []
        self.champion: Champion | None = None
        self.trials = Trials(spec, settings, seed, settings.evolution.population, threads)

    @classmethod
    def start(cls, directory: Path | str, spec: CreatureSpec, settings: RunSettings, seed: int,
              threads: int = 0) -> "EvolutionRun":
        directory = Path(directory)
        if (directory / "checkpoint.npz").exists():
            raise SettingError(f"'{directory}' already holds a run: pass --resume to continue it, "
                               "or choose another --out")
        directory.mkdir(parents=True, exist_ok=True)
        spec.save(directory / "creature.npz")
        return cls(directory, spec, settings, seed, threads)

    @classmethod
    def resume(cls, directory: Path | str, threads: int = 0) -> "EvolutionRun":
        directory = Path(directory)
        path = directory / "checkpoint.npz"
        if not path.is_file():
            raise SettingError(f"No run to resume in '{directory}' (no checkpoint.npz)")
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data["header"]))
            population, fitness = data["population"], data["fitness"]
            champion_genome = data["champion_genome"] if "champion_genome" in data.files else None
        if header.get("format") != CHECKPOINT_FORMAT or header.get("version") != CHECKPOINT_VERSION:
            raise SettingError(f"'{path}' is not a Flap checkpoint of version {CHECKPOINT_VERSION}")
        settings = RunSettings.from_dict(header["settings"])
        run = cls(directory, CreatureSpec.load(directory / "creature.npz"), settings, header["seed"], threads)
        run.ga = RealCodedGA.from_state(settings.evolution, {**header["ga"], "population": population,
                                                             "fitness": fitness})
        try:
            run.history = [GenerationStats(**row) for row in header["history"]]
        except TypeError as error:
            raise SettingError(f"'{path}' has a history this Flap cannot read ({error})") from error
        if header["champion"] is not None:
            assert champion_genome is not None  # saved with every champion
            run.champion = run._champion(champion_genome, **header["champion"])
        return run

    @property
    def generation(self) -> int:
        return self.ga.generation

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
