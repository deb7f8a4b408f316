"""The GA tuning experiment: what the study leaves open, one change at a time.

    .venv/bin/python tools/ga_tuning.py run --out DIR [--configs NAME ...] [--seeds 1 2 3]
        [--generations 60] [--threads 1]
    .venv/bin/python tools/ga_tuning.py table DIR [--markdown OUT] [--threads 1]

Every config is the `default` preset (the study's task and creature, drag recomputed every
substep, one flight per genome, so a run is cheap) with one evolution setting changed.
`run` evolves each config and seed in DIR/CONFIG-sSEED until its champion itself stays
airborne for the whole flight and comes within 3 m of the target, or for --generations
(a run already there is resumed, so an interrupted sweep continues). `table` reads the
run directories and gives, per config, each seed's generations (and wall seconds) to the
6,700 milestone and to that reach, as the runs recorded them (history.csv, champion.json),
then the champion flown again now on the built-in creature (the run directories keep no
creature.npz, and the creature built now need not be bit for bit the one the run built):
its re-flown fitness, whether that is exactly the recorded one, and whether
the re-flown champion still stays up and comes within 3 m. A champion recorded under other
arithmetic (another CPU's exp, sin or BLAS, before flap_addon/flight/portable_math.py)
need not score the same again: its flight now is another flight than the one its run
scored. Several `run`s with disjoint configs may share DIR.

Re-evaluating elites is no config: evaluation is deterministic (a fixed start, or the
run's fixed trial starts), so an elite scores the same again and the run is unchanged.
"""

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flap_addon import presets  # noqa: E402
from flap_addon.evolution.champion import Champion  # noqa: E402
from flap_addon.evolution.history import read_history  # noqa: E402
from flap_addon.evolution.run import EvolutionRun, builtin_creature  # noqa: E402
from flap_addon.evolution.trials import Trials  # noqa: E402
from flap_addon.study.robustness import FITNESS_MILESTONE, REACH, first_milestone  # noqa: E402

BASE = "default"
# name -> the evolution settings it changes from the base (blx_alpha 0.5, mutation 0.01
# per gene of sd 0.5, genes uniform in ±3, tournaments of 2, 2 elites).
CONFIGS = {
    "base": {},
    "alpha0.3": {"blx_alpha": 0.3},
    "mutation-sd1": {"mutation_scale": 1.0},
    "mutation-p0.05": {"mutation_probability": 0.05},
    "init5": {"initial_range": 5.0},
    "tournament4": {"tournament_size": 4},
}


def reached(champion: Champion | None) -> bool:
    """The champion itself stayed up the whole flight and came within REACH of the target."""
    return champion is not None and champion.airborne and champion.closest < REACH


def evolve(directory: Path, config: str, seed: int, generations: int, threads: int) -> None:
    if (directory / "checkpoint.npz").exists():
        run = EvolutionRun.resume(directory, threads)
    else:
        settings = presets.settings(BASE).replace("evolution", **CONFIGS[config])
        run = EvolutionRun.start(directory, builtin_creature(settings), settings, seed, threads)
    while run.generation < generations and not reached(run.champion):
        stats = run.step()
        print(f"{directory.name}: {stats.line()}", flush=True)


def summary(directory: Path, threads: int = 1) -> dict:
    """One run's milestones as recorded: the best reaching 6,700, and the champion reaching
    the target (the last generation, as `run` stops there); and its champion flown again now
    on the built-in creature: its fitness, whether that is the recorded one exactly, and
    whether it still stays up and comes within REACH."""
    history = read_history(directory / "history.csv")
    champion = Champion.read(directory / "champion.json")
    last = len(history) - 1
    trials = Trials(builtin_creature(champion.settings), champion.settings, champion.seed, capacity=1,
                    threads=threads)
    flown = trials.evaluate(champion.genome[None])
    reflown = float(flown.fitness[0])
    return {"generations": len(history),
            "to_milestone": first_milestone(history, lambda row: row["best"] >= FITNESS_MILESTONE),
            "to_reach": first_milestone(history, lambda row: row["generation"] == last) if reached(champion)
            else None,
            "reflown": reflown, "exact": reflown == champion.fitness,
            "reflown_reached": bool(flown.airborne[0] and flown.closest[0] < REACH)}


def _cell(milestone) -> str:
    return "–" if milestone is None else f"{milestone.generation} ({milestone.seconds / 60:.1f} min)"


def table(directory: Path, threads: int = 1) -> str:
    rows, exact = [], 0
    for config, changes in CONFIGS.items():
        for run in sorted(directory.glob(f"{config}-s*")):
            result = summary(run, threads)
            exact += result["exact"]
            described = ", ".join(f"{key} {value}" for key, value in changes.items()) or "none"
            reflown = f"{result['reflown']:,.0f}" if math.isfinite(result["reflown"]) else "failed"
            rows.append(f"| {config} | {described} | {run.name.rsplit('-s', 1)[1]} | {result['generations']} | "
                        f"{_cell(result['to_milestone'])} | {_cell(result['to_reach'])} | {reflown} | "
                        f"{'yes' if result['exact'] else 'no'} | {'yes' if result['reflown_reached'] else 'no'} |")
    lines = [f"Of the {len(rows)} champions, {exact} scored their recorded fitness again exactly (*exact*). "
             "*generations run*, *to 6,700* and *champion within 3 m* are the runs' record (history.csv, "
             "champion.json: the generation at which the champion, as scored then, stayed up and came within "
             "3 m); *re-flown fitness* and *re-flown within 3 m* (stays up 20 s and comes within 3 m) are of the "
             "champion flown again now on the built-in creature (the runs keep no creature.npz; the one built now "
             "need not be bit for bit the one the run built). Where *exact* is no, that is another flight than "
             "the one its run scored, as for a run recorded under other arithmetic (another CPU's exp, sin or "
             "BLAS, before flap_addon/flight/portable_math.py).", "",
             "| config | changes | seed | generations run | to 6,700 | champion within 3 m | re-flown fitness | "
             "exact | re-flown within 3 m |",
             "|---|---|--:|--:|--:|--:|--:|:-:|:-:|"]
    return "\n".join(lines + rows) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run")
    run.add_argument("--out", type=Path, required=True)
    run.add_argument("--configs", nargs="+", choices=sorted(CONFIGS), default=list(CONFIGS))
    run.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    run.add_argument("--generations", type=int, default=60)
    run.add_argument("--threads", type=int, default=1)
    tabulate = commands.add_parser("table")
    tabulate.add_argument("directory", type=Path)
    tabulate.add_argument("--markdown", type=Path)
    tabulate.add_argument("--threads", type=int, default=1, help="simulation threads for the re-flown champions")
    args = parser.parse_args(argv)
    if args.command == "run":
        for config in args.configs:
            for seed in args.seeds:
                evolve(args.out / f"{config}-s{seed}", config, seed, args.generations, args.threads)
    else:
        text = table(args.directory, args.threads)
        if args.markdown:
            args.markdown.write_text(text)
        print(text, end="")


if __name__ == "__main__":
    main()
