"""`python -m flap_addon evolve|replay|robustness|bench`: the engine without Blender."""

import argparse
import os
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from . import presets
from .creature.spec import CreatureSpec
from .errors import FlapError, SettingError
from .evolution.gaits import search_words
from .evolution.run import EvolutionRun, TrialsFactory, builtin_creature
from .flight.task import DRAG_RULES


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m flap_addon", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    evolve = commands.add_parser("evolve", help="evolve a wing controller, one line per generation")
    evolve.add_argument("--preset", help=f"settings: a name in presets/ ({', '.join(presets.available())}) "
                        "or a path to a .json file of the same form; default: paper")
    evolve.add_argument("--generations", type=int, required=True, help="generations in all (with --resume: "
                        "the total to reach)")
    evolve.add_argument("--seed", type=int, help="fixes the run (default 0)")
    evolve.add_argument("--out", type=Path, required=True, help="run directory")
    evolve.add_argument("--creature", type=Path, help="creature spec (.creature.npz from Export MuJoCo); "
                        "default: the built-in paper creature")
    evolve.add_argument("--target", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="where to fly, in Blender's frame (default: the preset's)")
    evolve.add_argument("--resume", action="store_true", help="continue the run in --out exactly")
    evolve.add_argument("--threads", type=int, default=0, help="simulation threads (0: all CPUs); "
                        "results do not depend on it")
    evolve.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                        help="fly each generation on a Ray cluster (host:port of its head; none: a cluster "
                        "on this machine), bit for bit what one machine gives; needs requirements-farm.txt")
    evolve.add_argument("--workers", type=int, help="with --ray: actors to fly on (default: one a CPU of the "
                        "cluster)")
    evolve.add_argument("--watch-stdin", action="store_true", help="stop when standard input closes "
                        "(the program that started this one has gone)")
    evolve.add_argument("--low-priority", action="store_true", help="run below interactive programs "
                        "(Blender's UI stays smooth; spare CPU still goes to the run)")

    sweep = commands.add_parser("sweep", help="evolve many seeds at once, each a run directory, and tabulate "
                                "them; the best run copied to OUT/best")
    sweep.add_argument("--seeds", required=True, help="seeds and ranges: 1-32, 1,4,9 or 1-4,9")
    sweep.add_argument("--generations", type=int, required=True, help="generations each seed's run reaches")
    sweep.add_argument("--preset", help="settings, as evolve's (default: paper)")
    sweep.add_argument("--creature", type=Path, help="creature spec, as evolve's (default: the built-in one)")
    sweep.add_argument("--out", type=Path, required=True, help="folder of the runs (OUT/seed-S), OUT/sweep.csv "
                       "and OUT/best; a sweep into it again goes on where it stopped")
    sweep.add_argument("--ray", nargs="?", const="", metavar="ADDRESS", help="each seed a task on a Ray cluster, "
                       "as many at once as it has CPUs (address as evolve's); without it, one after another here")
    sweep.add_argument("--threads", type=int, default=0, help="without --ray: simulation threads (0: all CPUs)")
    sweep.add_argument("--no-table", action="store_true", help="evolve the seeds' runs only, each started or "
                       "resumed, writing no sweep.csv or best/ (a farm task a seed: a sweep of all seeds after "
                       "them writes those)")

    replay = commands.add_parser("replay", help="re-fly a run's champion and write a trace")
    replay.add_argument("run", type=Path, help="run directory written by evolve")
    replay.add_argument("--out", type=Path, required=True, help="trace CSV to write")
    replay.add_argument("--drag", choices=DRAG_RULES, help="drag rule (default: the run's)")
    replay.add_argument("--cd", type=float, help="drag coefficient (default: the run's)")

    robust = commands.add_parser("robustness", help="fly a run's champion as recorded, from perturbed "
                                 "starts and under both drag rules, and in vacuum; print a table")
    robust.add_argument("run", type=Path, help="run directory written by evolve, or a champion .json")
    robust.add_argument("--starts", type=int, default=10, help="perturbed starts per drag rule (default 10; "
                        "±1 cm position, ±0.1 m/s velocity per axis)")
    robust.add_argument("--seed", type=int, default=0, help="fixes the perturbed starts (default 0)")
    robust.add_argument("--json", type=Path, help="also write the whole result here as JSON")
    robust.add_argument("--threads", type=int, default=1, help="simulation threads (default 1); "
                        "results do not depend on it")

    bench = commands.add_parser("bench", help="time a generation against bare MuJoCo stepping, then "
                                "what an animator waits for (Inspect on dense meshes, Cancel)")
    bench.add_argument("--quick", action="store_true", help="fewer repeats and sizes (a smoke run)")
    bench.add_argument("--json", type=Path, help="also write the generation bench's medians, every round's times, "
                       "its ratios and the machine here as JSON (docs/performance.md)")

    args = parser.parse_args(argv)
    try:
        if args.command == "evolve":
            return _evolve(args)
        if args.command == "replay":
            return _replay(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "robustness":
            return _robustness(args)
        from .study.bench import FULL, QUICK, run_bench
        from .study.bench_interactive import run_interactive_bench
        if args.json:
            _require_file_path(args.json, "--json")
        run_bench(QUICK if args.quick else FULL, args.json)
        run_interactive_bench(quick=args.quick)
        return 0
    except FlapError as error:
        print(f"flap: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a file that cannot be read or written: what and why, not a traceback
        print(f"flap: {error.strerror or error}{f': {error.filename}' if error.filename else ''}", file=sys.stderr)
        return 2


def _evolve(args: argparse.Namespace) -> int:
    if args.watch_stdin:
        threading.Thread(target=_exit_at_end_of_input, daemon=True).start()
    if args.low_priority and hasattr(os, "nice"):  # Windows: the parent sets the priority class
        os.nice(10)
    trials = _farm(args)
    if args.resume:
        if args.target or args.creature or args.preset or args.seed is not None:
            raise SettingError("--resume continues a run with its own creature, settings and seed: "
                               "drop --preset/--seed/--target/--creature")
        run = EvolutionRun.resume(args.out, threads=args.threads, trials=trials)
        print(f"Resuming {args.out} at generation {run.generation} (seed {run.seed})", flush=True)
    else:
        preset, seed = args.preset or "paper", 0 if args.seed is None else args.seed
        settings = presets.settings(preset)
        if args.target:
            settings = settings.replace("flight", target=tuple(args.target))
        spec = CreatureSpec.load(args.creature) if args.creature else builtin_creature(settings)
        if settings.evolution.gait_seeds:
            print(f"Before generation 1: {search_words(settings.evolution)} (setting "
                  "'gait_seeds')", flush=True)
        run = EvolutionRun.start(args.out, spec, settings, seed, threads=args.threads, trials=trials)
        print(f"Evolving '{spec.name}' ({spec.triangle_count} triangles) with preset '{preset}', "
              f"seed {seed}, into {args.out}", flush=True)
    if run.gait_warning:
        print(f"Warning: {run.gait_warning}", flush=True)
    while run.generation < args.generations:
        print(run.step().line(), flush=True)
    champion = run.champion
    if champion is not None:
        print(f"Champion: fitness {champion.fitness:.1f} from generation {champion.generation}; "
              f"{args.out / 'champion.json'}", flush=True)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .evolution import sweep

    seeds = sweep.parse_seeds(args.seeds)
    if args.generations < 1:
        raise SettingError(f"--generations must be 1 or more, not {args.generations}")
    settings = presets.settings(args.preset or "paper")
    spec = CreatureSpec.load(args.creature) if args.creature else builtin_creature(settings)
    if args.ray is not None:
        from .evolution import farm

        cpus = farm.connect(args.ray or None)
        print(f"Sweeping {len(seeds)} seeds on Ray ({args.ray or 'a cluster on this machine'}), "
              f"{cpus} at a time", flush=True)
    results = sweep.sweep(args.out, spec, settings, seeds, args.generations, on_ray=args.ray is not None,
                          threads=args.threads, tabulate=not args.no_table, report=lambda line: print(line, flush=True))
    if not args.no_table:
        print(sweep.describe(results), flush=True)
    return 0


def _farm(args: argparse.Namespace) -> TrialsFactory | None:
    """With --ray, the cluster joined (or started here) and what flies the run on it."""
    if args.ray is None:
        if args.workers is not None:
            raise SettingError("--workers is for --ray: without it the run flies here, on --threads")
        return None
    if args.workers is not None and args.workers < 1:
        raise SettingError(f"--workers must be 1 or more, not {args.workers}")
    from .evolution import farm

    cpus = farm.connect(args.ray or None)
    workers = args.workers or cpus
    print(f"Flying on Ray ({args.ray or 'a cluster on this machine'}): {workers} actors, the cluster's "
          f"{cpus} CPUs", flush=True)
    return farm.farm_trials(workers)


def _exit_at_end_of_input() -> None:
    """Blender started this run and holds the other end of stdin: when Blender is gone
    (quit or crashed), stop. The run's files are whole after every generation."""
    while os.read(sys.stdin.fileno(), 4096):  # unbuffered: no lock held at interpreter exit
        pass
    os._exit(3)


def _replay(args: argparse.Namespace) -> int:
    from .study.replay import describe, replay, write_trace
    _require_file_path(args.out, "--out")
    champion, evaluation = replay(args.run, drag=args.drag, drag_coefficient=args.cd)
    write_trace(evaluation, args.out)
    print(f"Replayed {args.run}: {describe(champion, evaluation)}; trace in {args.out}")
    return 0


def _robustness(args: argparse.Namespace) -> int:
    from .study.robustness import assess, describe
    if args.starts < 0:
        raise SettingError("--starts must be 0 or more")
    if args.json:
        _require_file_path(args.json, "--json")
    result = assess(args.run, starts=args.starts, seed=args.seed, threads=args.threads)
    print(describe(result))
    if args.json:
        args.json.write_text(result.to_json() + "\n", encoding="utf-8")
        print(f"Written {args.json}")
    return 0


def _require_file_path(path: Path, option: str) -> None:
    """A file to write, refused before any flight if it names a folder or is in none."""
    if path.is_dir():
        raise SettingError(f"{option} '{path}' is a folder: name the file to write")
    if not path.parent.is_dir():
        raise SettingError(f"{option} '{path}': there is no folder '{path.parent}' to write it in")
