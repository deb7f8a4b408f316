"""Every champion under docs/runs flown again, its fitness compared bit for bit with the one
its run recorded: the check before changing what the flights run on (MuJoCo, numpy, the
compiled kernel; docs/mujoco-4.1.md is what it found for MuJoCo 4.1.0).

    python tools/replay_champions.py [RUNS] [--only TEXT] [--json FILE]

A champion is scored as its run scored it (`replayed_fitness`: every flight of a run that scores
several, the way `reproduces` checks), on the creature.npz beside it, else on the built-in
creature its settings build (the tuning runs keep none). Prints a line a champion and how
many replay exactly; --json writes the rows.
"""

import argparse
import json
import sys
from pathlib import Path

from flap_addon.evolution.trials import replayed_fitness
from flap_addon.flight import compiled_aero
from flap_addon.study.replay import load_champion_file

ROOT = Path(__file__).resolve().parent.parent


def replay_row(champion_path: Path, runs: Path) -> dict:
    champion, spec = load_champion_file(champion_path)
    replayed = replayed_fitness(champion, spec)
    recorded = float(champion.fitness)
    return {"run": champion_path.parent.relative_to(runs).as_posix(),
            "kernel": compiled_aero.kernel_for(champion.settings.flight),
            "recorded": recorded, "replayed": replayed, "exact": replayed == recorded,
            "relative_change": abs(replayed - recorded) / abs(recorded) if recorded else abs(replayed)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("runs", nargs="?", type=Path, default=ROOT / "docs" / "runs")
    parser.add_argument("--only", default="", help="only the runs whose path holds this text")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args(argv)
    runs = args.runs.resolve()
    paths = sorted(path for path in runs.rglob("champion.json") if args.only in path.parent.as_posix())
    if not paths:
        parser.error(f"no champion.json under {args.runs}" + (f" with '{args.only}'" if args.only else ""))
    rows = []
    for path in paths:
        row = replay_row(path, runs)
        rows.append(row)
        print(f"{'exact  ' if row['exact'] else 'DIFFERS'} {row['run']:45} {row['kernel']:8} "
              f"recorded {row['recorded']!r:22} replayed {row['replayed']!r:22} "
              f"relative change {row['relative_change']:.2g}", flush=True)
    exact = sum(row["exact"] for row in rows)
    print(f"{exact} of {len(rows)} champions replay their recorded fitness exactly")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
