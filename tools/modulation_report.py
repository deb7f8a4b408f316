"""How much each run's champion modulates its wingbeat, as Markdown tables.

    .venv/bin/python tools/modulation_report.py RUN_DIR [RUN_DIR ...] [--threads 1]

For each finished run directory (written by `python -m flap_addon evolve`): the
champion's fitness and generation, the first generation whose champion stayed
airborne the whole flight (history.csv's champion_airborne), the champion's closest
approach and the run's (any creature flown), then the champion flown again alone
(flap_addon.study.replay) and measured by
flap_addon.study.modulation: the standard deviation of its wingbeat parameters after the
first second, and the correlation of its left − right flap amplitude with the target
azimuth, each per control step and per whole wingbeat (beat means). A second table
gives every wingbeat parameter's standard deviation, per step and per beat, and a third
its mean (right against left: the wingbeat's asymmetry).

The champion is also scored again over its run's own trials (for a run scored over
several flights, their mean or min): the first table gives that re-flown fitness beside
the recorded one and whether it came back exactly. A champion recorded under other
arithmetic (another CPU's exp, sin or BLAS, before flap_addon/flight/portable_math.py)
need not: its flight now is another flight than the one its evolution scored, and
everything measured here is of the flight now. The fitness, the generations and the run's
closest approach are the evolution's record (champion.json, history.csv).
"""

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flap_addon.evolution import trials  # noqa: E402  (needs the root on sys.path)
from flap_addon.evolution.history import read_history  # noqa: E402
from flap_addon.flight.controller import WINGBEAT_NAMES  # noqa: E402
from flap_addon.study import modulation, replay  # noqa: E402


def run_row(directory: Path, threads: int) -> tuple[list[str], list[str], list[str]]:
    history = read_history(directory / "history.csv")
    airborne = next((str(row["generation"]) for row in history if row["champion_airborne"] == 1), "never")
    run_closest = min(row["closest"] for row in history)
    champion, flown = replay.replay(directory, threads=threads)
    settings = champion.settings
    scored = trials.Trials(replay.load_champion(directory)[1], settings, champion.seed, capacity=1, threads=threads)
    reflown = float(scored.evaluate(champion.genome[None]).fitness[0])
    measured = modulation.measure(flown, settings.flight.control_step)
    w, b = measured.wingbeat_std, measured.beat_std

    def pair(name: str) -> str:  # per step | per beat
        return f"{w[name]:.3g} \\| {b[name]:.3g}"

    summary = [directory.name, settings.flight.controller, f"{champion.fitness:.1f}",
               f"{reflown:.1f}" if math.isfinite(reflown) else "failed", "yes" if reflown == champion.fitness else "no",
               str(champion.generation),
               airborne, f"{flown.closest[0]:.2f}", f"{run_closest:.2f}",
               f"{flown.steps[0] * settings.flight.control_step:.1f}", str(measured.beats), pair("frequency"),
               pair("right_flap_amplitude"), pair("left_flap_amplitude"),
               f"{measured.flap_difference_std:.3g} \\| {measured.beat_flap_difference_std:.3g}",
               f"{_signed(measured.azimuth_correlation)} \\| {_signed(measured.beat_azimuth_correlation)}"]
    detail = [directory.name, settings.flight.controller] + [pair(name) for name in WINGBEAT_NAMES]
    means = [directory.name, settings.flight.controller] + [f"{measured.wingbeat_mean[name]:.3g}"
                                                            for name in WINGBEAT_NAMES]
    return summary, detail, means


def _signed(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value:+.2f}"


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="run directories")
    parser.add_argument("--threads", type=int, default=1, help="simulation threads for the replays")
    args = parser.parse_args(argv)
    rows = [run_row(directory, args.threads) for directory in args.runs]
    exact = sum(row[0][4] == "yes" for row in rows)
    print(f"Of the {len(rows)} champions, {exact} scored their recorded fitness again exactly (*exact*). "
          "*recorded fitness*, *champion from gen*, *champion airborne 20 s from gen* and *run closest* are the "
          "evolution's record (champion.json, history.csv); *re-flown fitness* and every other column are of "
          "the champion flown now. Where *exact* is no, that is another flight than the one its evolution "
          "scored, as for a run recorded under other arithmetic (another CPU's exp, sin or BLAS, before "
          "flap_addon/flight/portable_math.py): a chaotic flight grows a difference in the last bit into "
          "another flight.\n")
    print("Standard deviations after the first second, per control step \\| per wingbeat (beat means).\n")
    print(table(["run", "controller", "recorded fitness", "re-flown fitness", "exact", "champion from gen",
                 "champion airborne 20 s from gen", "champion closest m", "run closest m", "champion flew s",
                 "beats", "std frequency Hz", "std R flap amplitude rad", "std L flap amplitude rad",
                 "std L−R flap amplitude rad", "corr(L−R amplitude, azimuth)"], [row[0] for row in rows]))
    print()
    print(table(["run", "controller"] + list(WINGBEAT_NAMES), [row[1] for row in rows]))
    print("\nMeans after the first second (Hz, rad; the phases circular).\n")
    print(table(["run", "controller"] + list(WINGBEAT_NAMES), [row[2] for row in rows]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
