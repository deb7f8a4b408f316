"""What a Ray farm costs a generation, measured on a local cluster, and what it would give on
8, 32 and 128 workers (issue 18's scale on paper).

    .venv/bin/python tools/farm_scaling.py [--rounds 3] [--json OUT]

Measured, each the median of --rounds, on the paper preset's creature and genomes (40, each
flown once the whole 20 s, as a generation flies them at its slowest):

- a generation here, on one thread;
- the same generation on a local cluster of 1 and of 2 workers;
- the farm's overhead alone: a generation whose flights last one control step (the genomes
  sent, scheduled and the results sent back, next to nothing flown), on 1 and 2 workers.

The projection takes a generation on N workers as the slowest actor's share, ⌈flights/N⌉·c
with c a flight as one worker flew it, plus the overhead: one worker's, and the difference
between two workers' and one's for each further worker (the driver submits and gathers one
task an actor; 0 where that difference is within the noise). A generation cannot fly faster
than its flights allow, one a worker, so past N = flights (40 for the paper preset, 80 for
natural's two starts) more workers only add overhead.
"""

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from flap_addon import presets  # noqa: E402  (needs the root on sys.path)
from flap_addon.evolution import farm  # noqa: E402
from flap_addon.evolution.run import builtin_creature  # noqa: E402
from flap_addon.evolution.trials import Trials, flight_count  # noqa: E402
from flap_addon.flight import controller  # noqa: E402

PROJECTED = (8, 32, 40, 128)
POPULATION = 40


def timed(evaluate, genomes, rounds: int) -> float:
    """Median seconds of `evaluate(genomes)` over `rounds`, after one call to warm up."""
    evaluate(genomes)
    times = []
    for _ in range(rounds):
        began = time.perf_counter()
        evaluate(genomes)
        times.append(time.perf_counter() - began)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path, help="also write the measurements and projection here")
    args = parser.parse_args(argv)
    settings = presets.settings("paper")
    instant = settings.replace("flight", duration=settings.flight.control_step)
    creature = builtin_creature(settings)
    genomes = np.random.default_rng(0).uniform(-3, 3, size=(POPULATION, controller.genes(settings.flight)))
    flights = POPULATION * flight_count(settings)

    here = Trials(creature, settings, 0, POPULATION, threads=1)
    local = timed(lambda g: here.evaluate(g, early_stop=False), genomes, args.rounds)
    farm.connect(None, cpus=2)
    on_farm, overhead = {}, {}
    for workers in (1, 2):
        full = farm.FarmTrials(creature, settings, 0, POPULATION, workers)
        on_farm[workers] = timed(lambda g: full.evaluate(g, early_stop=False), genomes, args.rounds)
        del full
        bare = farm.FarmTrials(creature, instant, 0, POPULATION, workers)
        overhead[workers] = timed(lambda g: bare.evaluate(g, early_stop=False), genomes, args.rounds)
        del bare
    per_flight = (on_farm[1] - overhead[1]) / flights  # as a worker flies it
    slope = max(overhead[2] - overhead[1], 0.0)  # a task more to submit and gather (0 where within noise)
    rows = []
    for workers in (1, 2, *PROJECTED):
        cost = math.ceil(flights / workers) * per_flight + overhead[1] + slope * (workers - 1)
        rows.append({"workers": workers, "generation_s": cost, "speedup": local / cost,
                     "measured_s": on_farm.get(workers)})
    print(f"A paper generation ({flights} flights × {settings.flight.duration:g} s) here on one thread: {local:.2f} s "
          f"({local / flights * 1000:.1f} ms a flight)")
    for workers in (1, 2):
        print(f"  on a local cluster of {workers}: {on_farm[workers]:.2f} s; its overhead alone (flights of one "
              f"control step): {overhead[workers] * 1000:.0f} ms")
    print(f"Projected with {per_flight * 1000:.1f} ms a flight on a worker and {overhead[1] * 1000:.0f} ms + "
          f"{slope * 1000:.1f} ms a further worker of overhead (speedup against one thread here)")
    print(f"{'workers':>8} {'generation s':>13} {'speedup':>8} {'measured s':>11}")
    for row in rows:
        measured = f"{row['measured_s']:.2f}" if row["measured_s"] is not None else "–"
        print(f"{row['workers']:>8} {row['generation_s']:>13.2f} {row['speedup']:>8.1f} {measured:>11}")
    if args.json:
        args.json.write_text(json.dumps({"local_s": local, "per_flight_s": per_flight, "farm_s": on_farm,
                                         "overhead_s": overhead, "projection": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
