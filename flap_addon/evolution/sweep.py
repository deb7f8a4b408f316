"""Many seeds of one preset on one creature (issue 18): each seed a normal run directory,
DIR/seed-S, a table of what each found (DIR/sweep.csv), and the best seed's run copied to
DIR/best/.

On a Ray cluster every seed is one task on one CPU, as many at once as it has CPUs; without
one they run here one after another. A task evolves in a folder of its worker's and sends the
run's files back when it ends, so the nodes share no disk. A seed whose run is already in DIR
is resumed from it, or left alone once it has its generations: a sweep started again goes on
where the last one stopped.
"""

import csv
import io
import re
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import astuple, dataclass, fields
from pathlib import Path
from typing import Any

from ..atomic import write_atomically
from ..creature.spec import CreatureSpec
from ..errors import SettingError
from ..presets import RunSettings
from ..study.robustness import REACH, milestones
from .champion import Champion
from .farm import check_versions, ray_module
from .history import read_history
from .run import EvolutionRun, versions

RUN_FILES = ("creature.npz", "checkpoint.npz", "champion.json", "history.csv")  # history last: see EvolutionRun.save
BEST = "best"


@dataclass(frozen=True)
class SeedResult:
    """A seed's run as the sweep's table shows it."""

    seed: int
    generations: int
    best: float  # the champion's fitness
    closest: float  # m, the champion's nearest approach to the target
    reached: bool  # the champion stayed up the whole flight and came within robustness.REACH m
    to_reach: int | None  # the first generation that did (robustness.milestones); None if none has


def parse_seeds(text: str) -> list[int]:
    """'1-32', '1,4,9' or '1-4,9': the seeds in order, each once; a SettingError otherwise."""
    seeds: list[int] = []
    for part in text.split(","):
        found = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if found is None or (found[2] is not None and int(found[2]) < int(found[1])):
            raise SettingError(f"--seeds takes seeds and ranges such as 1-32 or 1,4,9, not '{text}'")
        last = int(found[2] if found[2] is not None else found[1])
        seeds.extend(seed for seed in range(int(found[1]), last + 1) if seed not in seeds)
    return seeds


def seed_directory(out: Path, seed: int) -> Path:
    return out / f"seed-{seed}"


def generations_done(directory: Path) -> int:
    """Generations in a seed's run directory (0 without one)."""
    history = directory / "history.csv"
    return len(read_history(history)) if history.is_file() else 0


def evolve_to(directory: Path, spec: CreatureSpec, settings: RunSettings, seed: int, generations: int,
              threads: int) -> None:
    """The seed's run in `directory` evolved to `generations`: resumed if it has a checkpoint,
    else started."""
    if (directory / "checkpoint.npz").is_file():
        run = EvolutionRun.resume(directory, threads)
    else:
        run = EvolutionRun.start(directory, spec, settings, seed, threads)
    while run.generation < generations:
        run.step()


def evolve_seed(files: dict[str, bytes], settings: dict[str, Any], seed: int, generations: int,
                driver_versions: dict[str, str]) -> dict[str, bytes]:
    """evolve_to in a folder of the worker's from the seed's files (at least its creature.npz),
    on one thread, by the versions of the driver's Flap, MuJoCo and numpy; the run's files after."""
    check_versions(driver_versions)
    with tempfile.TemporaryDirectory(prefix="flap-sweep-") as folder:
        directory = Path(folder) / "run"
        write_run(directory, files)
        evolve_to(directory, CreatureSpec.load(directory / "creature.npz"), RunSettings.from_dict(settings), seed,
                  generations, threads=1)
        return read_run(directory)


def read_run(directory: Path) -> dict[str, bytes]:
    """A seed's run files there, by name."""
    return {name: (directory / name).read_bytes() for name in RUN_FILES if (directory / name).is_file()}


def write_run(directory: Path, files: dict[str, bytes]) -> None:
    """A seed's files into its directory, each replaced whole, history last."""
    directory.mkdir(parents=True, exist_ok=True)
    for name in RUN_FILES:
        if name in files:
            data = files[name]
            write_atomically(directory / name, lambda stream, data=data: stream.write(data))  # type: ignore[misc]


def sweep(out: Path, spec: CreatureSpec, settings: RunSettings, seeds: list[int], generations: int, *,
          on_ray: bool = False, threads: int = 0, tabulate: bool = True,
          report: Callable[[str], None] = print) -> list[SeedResult]:
    """Every seed's run in `out` up to `generations` (those that have them left alone) and,
    with `tabulate`, the table written to out/sweep.csv and the best seed's run copied to
    out/best/ (a farm's seed task leaves them to the task after all seeds); the results."""
    out.mkdir(parents=True, exist_ok=True)
    due = [seed for seed in seeds if generations_done(seed_directory(out, seed)) < generations]
    for seed in seeds:
        if seed not in due:
            report(f"seed {seed}: {generations} generations already")
    if on_ray:
        _sweep_on_ray(out, spec.to_bytes(), settings, due, generations, report)
    else:
        for seed in due:
            evolve_to(seed_directory(out, seed), spec, settings, seed, generations, threads)
            report(_line(result_of(seed_directory(out, seed), seed)))
    results = [result_of(seed_directory(out, seed), seed) for seed in seeds]
    if not tabulate:
        return results
    write_table(out / "sweep.csv", results)
    best = max(results, key=lambda result: result.best)
    shutil.rmtree(out / BEST, ignore_errors=True)
    shutil.copytree(seed_directory(out, best.seed), out / BEST)
    return results


def _sweep_on_ray(out: Path, creature: bytes, settings: RunSettings, seeds: list[int], generations: int,
                  report: Callable[[str], None]) -> None:
    """The seeds as tasks of one CPU each on the connected cluster, each written as it ends."""
    ray = ray_module()
    if not ray.is_initialized():
        raise SettingError("A sweep on Ray needs a cluster: farm.connect() first")
    task = ray.remote(num_cpus=1, max_retries=-1)(evolve_seed)
    pending = {task.remote(_resumable(seed_directory(out, seed)) or {"creature.npz": creature},
                           settings.to_dict(), seed, generations, versions()): seed for seed in seeds}
    while pending:
        [done], _ = ray.wait(list(pending), num_returns=1)
        seed = pending.pop(done)
        write_run(seed_directory(out, seed), ray.get(done))
        report(_line(result_of(seed_directory(out, seed), seed)))


def _resumable(directory: Path) -> dict[str, bytes] | None:
    """A seed's run files, None when it has no checkpoint to resume from."""
    return read_run(directory) if (directory / "checkpoint.npz").is_file() else None


def result_of(directory: Path, seed: int) -> SeedResult:
    champion = Champion.of_run(directory)
    history = read_history(directory / "history.csv")
    reached = milestones(history)[1]
    return SeedResult(seed, len(history), champion.fitness, champion.closest,
                      champion.airborne and champion.closest < REACH, None if reached is None else reached.generation)


def _line(result: SeedResult) -> str:
    reached = f"reached from generation {result.to_reach}" if result.reached else "did not reach"
    return (f"seed {result.seed}: {result.generations} generations, best {result.best:,.1f}, closest "
            f"{result.closest:.2f} m, {reached}")


def write_table(path: Path, results: list[SeedResult]) -> None:
    text = io.StringIO()
    table = csv.writer(text, lineterminator="\n")
    table.writerow([field.name for field in fields(SeedResult)])
    table.writerows(["" if value is None else value for value in astuple(result)] for result in results)
    data = text.getvalue().encode()
    write_atomically(path, lambda stream: stream.write(data))


def describe(results: list[SeedResult]) -> str:
    """The table, as the command line prints it."""
    rows = [f"{'seed':>6} {'generations':>11} {'best':>12} {'closest m':>10}  reached (generation)"]
    for result in results:
        reached = f"yes ({result.to_reach})" if result.reached else "no"
        rows.append(f"{result.seed:>6} {result.generations:>11} {result.best:>12,.1f} {result.closest:>10.2f}  "
                    f"{reached}")
    best = max(results, key=lambda result: result.best)
    reached_count = sum(result.reached for result in results)
    rows.append(f"{reached_count} of {len(results)} seeds reached; the best, seed {best.seed}, is in {BEST}/")
    return "\n".join(rows)
