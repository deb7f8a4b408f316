"""The reproduction study's figures and tables, regenerated from run directories.

    .venv/bin/python tools/reproduction.py \\
        --runs paper=/work/runs/paper-s1,/work/runs/paper-s2 limited=/work/runs/exp/a-s1 \\
        --out docs/figures [--roll NAME=LABEL,LABEL ...] [--figures LABEL,...] [--starts 10] [--seed 0]
        [--seconds 2] [--threads 1]

Each `--runs` item is a group, LABEL=DIR[,DIR...] (one run directory per seed, written
by `python -m flap_addon evolve`). Every run is read from a snapshot of its
champion.json, creature.npz and history.csv (a run still evolving replaces them each
generation) and its champion assessed by `flap_addon.study.robustness`, whose flight from
the run's own start the figures show. Each champion is also scored again over its run's
own trials (flap_addon.evolution.trials): the tables give that re-flown fitness beside
the recorded one and say whether it came back exactly. A champion evolved under other
arithmetic (another CPU's exp, sin or BLAS, before flap_addon/flight/portable_math.py)
need not: its flights now are then other flights than the one its evolution scored,
and the tables say so rather than stop. Into OUT, per run NAME (LABEL-sSEED) of the groups --figures names
(default: all):

- NAME-fitness.svg: best, mean and worst fitness per generation (the study's Fig. 2),
  log y when every value is positive, else linear (the title says which), with the
  6,700 milestone dashed;
- NAME-flapping.svg, NAME-feathering.svg: the champion's target (dashed) and actual
  angles, right and left wing, over the first --seconds s (Fig. 3);
- NAME-path-top.svg (x-y) and NAME-path-side.svg (x-z): the head's path, start and
  target marked, equal axes;
- NAME.json: the robustness result, with the re-flown fitness (`reflown_fitness`) and the
  run's settings (`settings`, champion.json's with the defaults of keys added since; read by
  tools/natural_targets.py);

and roll-NAME.svg for each `--roll` item (or, without any, roll.svg over every group when
there are two or more): the body roll of every champion of those groups over its flight,
a colour per group, titled with the settings the groups differ in; and tables.md: a
table per group, a row per run. The measurements are all flap_addon.study.robustness's; this
file only draws and writes.
"""

import argparse
import json
import shlex
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flap_addon.evolution.history import read_history  # noqa: E402  (needs the root on sys.path)
from flap_addon.evolution.trials import Trials  # noqa: E402
from flap_addon.flight.task import DRAG_RULES  # noqa: E402
from flap_addon.presets import RunSettings  # noqa: E402
from flap_addon.study import robustness  # noqa: E402
from flap_addon.study.replay import load_champion  # noqa: E402
from tools.svg_plot import COLOURS, Chart  # noqa: E402

RUN_FILES = ("champion.json", "creature.npz", "history.csv")
RIGHT, LEFT = COLOURS[0], COLOURS[1]


@dataclass
class Run:
    """One run directory, read and measured."""

    group: str
    name: str
    directory: Path
    settings: dict
    history: list[dict]
    result: robustness.Robustness
    flight: robustness.RecordedFlight  # the champion's, from its own start under its own drag rule
    reflown_fitness: float  # the champion scored again over its run's own trials, now

    @property
    def exact(self) -> bool:
        """Whether the re-flown fitness is bit for bit the recorded one."""
        return self.reflown_fitness == self.result.recorded_fitness


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", nargs="+", required=True, metavar="LABEL=DIR[,DIR...]",
                        help="a group of run directories (one per seed) under a label")
    parser.add_argument("--out", type=Path, required=True, help="folder for the figures and tables.md")
    parser.add_argument("--roll", nargs="+", default=[], metavar="NAME=LABEL,LABEL[,...]",
                        help="a roll figure comparing these groups (roll-NAME.svg)")
    parser.add_argument("--figures", type=lambda text: [label for label in text.split(",") if label],
                        metavar="LABEL,...", help="the groups whose runs get figures of their own (default: all)")
    parser.add_argument("--starts", type=int, default=10, help="perturbed starts per drag rule (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the perturbed starts (default 0)")
    parser.add_argument("--seconds", type=float, default=2.0, help="span of the angle figures, s (default 2)")
    parser.add_argument("--threads", type=int, default=1, help="simulation threads (default 1)")
    args = parser.parse_args(argv)
    groups = [_group(item) for item in args.runs]
    labels = [label for label, _ in groups]
    rolls = [_roll(item, labels) for item in args.roll] or ([("", labels)] if len(groups) > 1 else [])
    drawn = labels if args.figures is None else args.figures
    if not set(drawn) <= set(labels):
        raise SystemExit(f"--figures names groups that --runs does not: {', '.join(sorted(set(drawn) - set(labels)))}")
    args.out.mkdir(parents=True, exist_ok=True)
    runs, taken = [], set()
    for label, directories in groups:
        for directory in directories:
            run = read_run(label, directory, args.starts, args.seed, args.threads, taken)
            print(robustness.describe(run.result), flush=True)
            runs.append(run)
    written = []
    for run in runs:
        (args.out / f"{run.name}.json").write_text(result_json(run) + "\n", encoding="utf-8")
        if run.group in drawn:
            written += write_run_figures(run, args.out, args.seconds)
    for name, compared in rolls:
        written.append(_write(args.out / f"roll{'-' if name else ''}{name}.svg", roll_chart(runs, compared)))
    command = " ".join(["tools/reproduction.py", *map(shlex.quote, argv if argv is not None else sys.argv[1:])])
    tables = args.out / "tables.md"
    tables.write_text(tables_markdown(runs, labels, written, command, args.starts),
                      encoding="utf-8")
    print(f"Written {len(written)} figures and {tables}")
    return 0


def _group(item: str) -> tuple[str, list[Path]]:
    label, equals, directories = item.partition("=")
    if not equals or not label or not directories:
        raise SystemExit(f"--runs takes LABEL=DIR[,DIR...], not '{item}'")
    return label, [Path(d) for d in directories.split(",") if d]


def _roll(item: str, labels: list[str]) -> tuple[str, list[str]]:
    name, equals, compared = item.partition("=")
    compared = [label for label in compared.split(",") if label]
    if not equals or not name or _safe(name) != name or len(compared) < 2 or not set(compared) <= set(labels):
        raise SystemExit(f"--roll takes NAME=LABEL,LABEL[,...] of two or more --runs labels, not '{item}'")
    return name, compared


def read_run(group: str, directory: Path, starts: int, seed: int, threads: int, taken: set) -> Run:
    """Snapshot a run directory's files, assess its champion and score it again."""
    with tempfile.TemporaryDirectory(prefix="flap-reproduction-") as snapshot:
        for name in RUN_FILES:
            if (directory / name).is_file():
                shutil.copy2(directory / name, snapshot)
        result = robustness.assess(snapshot, starts=starts, seed=seed, threads=threads)
        reflown = reflown_fitness(Path(snapshot), threads)
        history = read_history(Path(snapshot) / "history.csv")
        recorded = json.loads((Path(snapshot) / "champion.json").read_text(encoding="utf-8"))["settings"]
        settings = RunSettings.from_dict(recorded).to_dict()  # a key added since the run holds its default
    result.run = str(directory)
    name = f"{group}-s{result.seed}"
    while name in taken:
        name += "'"
    taken.add(name)
    return Run(group, _safe(name), directory, settings, history, result, result.recorded_flight, reflown)


def reflown_fitness(directory: Path, threads: int) -> float:
    """A run's champion scored again over its run's own trials (their mean or min when
    several), as its evolution scored it; -inf for a failed simulation."""
    champion, spec = load_champion(directory)
    trials = Trials(spec, champion.settings, champion.seed, capacity=1, threads=threads)
    return float(trials.evaluate(champion.genome[None]).fitness[0])


def result_json(run: Run) -> str:
    """The robustness result as JSON, with the re-flown fitness (None if it failed) and the run's settings."""
    values = run.result.to_dict()
    values["reflown_fitness"] = run.reflown_fitness if np.isfinite(run.reflown_fitness) else None
    values["settings"] = run.settings
    return json.dumps(values, indent=1, allow_nan=False)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def write_run_figures(run: Run, out: Path, seconds: float) -> list[Path]:
    charts = {"fitness": fitness_chart(run), "flapping": angle_chart(run, 0, "flapping", seconds),
              "feathering": angle_chart(run, 2, "feathering", seconds),
              "path-top": path_chart(run, 1, "top view"), "path-side": path_chart(run, 2, "side view")}
    return [_write(out / f"{run.name}-{kind}.svg", chart) for kind, chart in charts.items()]


def _write(path: Path, chart: Chart) -> Path:
    path.write_text(chart.svg(), encoding="utf-8")
    return path


def fitness_chart(run: Run) -> Chart:
    """Best, mean and worst per generation; log y when every value is positive."""
    generation = [row["generation"] for row in run.history]
    columns = {name: [row[name] for row in run.history] for name in ("best", "mean", "worst")}
    finite = [v for values in columns.values() for v in values if np.isfinite(v)]
    log = bool(finite) and min(finite) > 0
    chart = Chart(f"{run.name}: fitness per generation ({'log' if log else 'linear'} y)", "generation",
                  "fitness", log_y=log)
    for name, values in columns.items():
        chart.add(name, generation, values)
    return chart.reference(robustness.FITNESS_MILESTONE, f"{robustness.FITNESS_MILESTONE:,.0f}")


def angle_chart(run: Run, first: int, kind: str, seconds: float) -> Chart:
    """Target (dashed) and actual angles of both wings, degrees, over the first seconds."""
    time = run.flight.time
    shown = time <= seconds + 1e-9
    chart = Chart(f"{run.name}: {kind} angles, first {seconds:g} s", "time (s)", f"{kind} angle (deg)")
    for column, side, colour in ((first, "right", RIGHT), (first + 1, "left", LEFT)):
        chart.add(f"{side} target", time[shown], np.degrees(run.flight.target_angles[shown, column]),
                  colour=colour, dash=True)
        chart.add(f"{side} actual", time[shown], np.degrees(run.flight.angles[shown, column]), colour=colour)
    return chart


def path_chart(run: Run, axis: int, view: str) -> Chart:
    """The head's path seen from above (axis 1: y) or the side (axis 2: z), equal axes."""
    flight = run.settings["flight"]
    head, start, target = run.flight.head, flight["start"], flight["target"]
    names = "xyz"
    chart = Chart(f"{run.name}: flight path, {view}", "x (m)", f"{names[axis]} (m)", equal_axes=True)
    chart.add("head", head[:, 0], head[:, axis], colour=COLOURS[0])
    chart.add("start", [start[0]], [start[axis]], marker="circle", colour=COLOURS[2])
    chart.add("target", [target[0]], [target[axis]], marker="square", colour=COLOURS[1])
    if axis == 2:
        chart.reference(flight["floor"], "floor")
    return chart


def roll_chart(runs: list[Run], groups: list[str]) -> Chart:
    """Every champion's body roll over its flight (every physics substep), one colour per group."""
    chart = Chart(f"Body roll, {settings_difference(runs, groups)}", "time (s)", "roll (deg, unwrapped)")
    for index, group in enumerate(groups):
        for number, run in enumerate(r for r in runs if r.group == group):
            chart.add(group if number == 0 else "", run.flight.body_time, run.flight.roll,
                      colour=COLOURS[index % len(COLOURS)])
    return chart


TITLED_DIFFERENCES = 2  # settings a title names; more (two presets, say) would not fit its width


def settings_difference(runs: list[Run], groups: list[str]) -> str:
    """The settings in which the groups' first runs differ, as "name a / b"; when more differ
    than a title can hold, the groups and how many."""
    firsts = [_flat(next(r for r in runs if r.group == group).settings) for group in groups]
    keys = sorted(key for key in set().union(*firsts) if len({repr(f.get(key)) for f in firsts}) > 1)
    if not keys:
        return "same settings"
    if len(keys) > TITLED_DIFFERENCES:
        return f"{' / '.join(groups)} ({len(keys)} settings differ)"
    return "; ".join(f"{key} " + " / ".join(f"{f.get(key)!r}" for f in firsts) for key in keys)


def _flat(settings: dict) -> dict:
    return {f"{section}.{key}": value for section, values in settings.items() for key, value in values.items()}


def tables_markdown(runs: list[Run], groups: list[str], figures: list[Path], command: str, starts: int) -> str:
    reach = f"{robustness.REACH:g} m"
    exact = sum(run.exact for run in runs)
    lines = ["# Reproduction: tables", "", f"Generated by `{command}`.", "",
             f"Of the {len(runs)} champions, {exact} scored their recorded fitness again exactly (*exact*, below).",
             "",
             f"- *robust*: of {starts} perturbed starts (±1 cm position, ±0.1 m/s velocity per axis, uniform), "
             f"how many stayed airborne the whole flight and came within {reach} of the target, under "
             "each drag rule (in brackets: how many stayed airborne at all); * marks the run's own rule.",
             "- *best fitness*: the champion's, as its evolution recorded it (champion.json); *re-flown*: the "
             "champion scored again now over its run's own trials (their mean or min when several); *exact*: "
             "whether the two are the same bits. *best fitness*, *generations*, *wall time* and the milestones "
             "are the evolution's record (champion.json, history.csv); every other column is of flights flown "
             "now. Where *exact* is no, those are other flights than the ones the evolution scored, as for a "
             "run recorded under other arithmetic (another CPU's exp, sin or BLAS, before "
             "flap_addon/flight/portable_math.py): a chaotic flight grows a difference in the last bit "
             "into another flight.",
             "- *airborne*, *closest*: the champion flown now from its run's own start under its own drag "
             "rule (the *recorded* start; the figures show this flight).",
             "- *wingbeat*: upward mean crossings per second of the flapping angle of the wing that swings more; *roll* "
             "(unwrapped, so whole turns add 360 each; ill defined near pitch ±90, read it as turns, roughly) "
             "and *pitch*: the torso's min to max over that flight, degrees, every physics substep; "
             "*inverted*: the share of that flight with the torso's up axis pointing down.",
             f"- *arrives*: when that flight's head first came within {reach} of the target (s); "
             "*turns*: whole turns of its path seen from above, + to the left (the heading of 1 s chords; "
             "rough while hovering).",
             f"- *to {robustness.FITNESS_MILESTONE:,.0f}*: the first generation (numbered from 0) whose best "
             "fitness reached it, with the wall time of the generations up to it.",
             f"- *to d < {reach}*: the first generation in which a creature flown came within {reach} while the "
             "best so far stayed airborne (history.csv does not say whether that was one creature).", ""]
    for group in groups:
        lines += [f"## {group}", "",
                  "| run | seed | generations | wall time | best fitness | re-flown | exact | airborne "
                  "| closest (m) | "
                  + " | ".join(f"robust, {drag}" for drag in DRAG_RULES)
                  + " | wingbeat (Hz) | roll (deg) | pitch (deg) | inverted | arrives | turns "
                  f"| to {robustness.FITNESS_MILESTONE:,.0f} | to d < {reach} |",
                  "|---|--:|--:|--:|--:|--:|:-:|:-:|--:|" + "--:|" * len(DRAG_RULES) + "--:|" * 8]
        lines += [_row(run) for run in runs if run.group == group]
        lines.append("")
    lines += ["## Figures", ""] + [f"- [{path.name}]({path.name})" for path in figures] + [""]
    return "\n".join(lines)


def _row(run: Run) -> str:
    result = run.result
    recorded = result.recorded()
    robust = []
    for drag in DRAG_RULES:
        k, n = result.robust_count(drag)
        up = sum(flight.airborne for flight in result.flight("perturbed", drag))
        robust.append(f"{k}/{n}{'*' if drag == result.drag else ''} ({up} up)")
    m = result.measures
    cells = [run.name, result.seed, result.generations, _duration(result.wall_seconds),
             f"{result.recorded_fitness:,.0f}", _fitness(run.reflown_fitness), "yes" if run.exact else "no",
             "yes" if recorded.airborne else "no", f"{recorded.closest:.2f}",
             *robust, f"{m.wingbeat_hz:.2f}", f"{m.roll_range[0]:.0f} to {m.roll_range[1]:.0f}",
             f"{m.pitch_range[0]:.0f} to {m.pitch_range[1]:.0f}", f"{m.inverted:.0%}",
             "never" if np.isnan(m.arrival) else f"{m.arrival:.1f} s", f"{m.turns:+.1f}",
             _milestone(result.to_fitness), _milestone(result.to_reach)]
    return "| " + " | ".join(str(cell) for cell in cells) + " |"


def _fitness(value: float) -> str:
    return f"{value:,.0f}" if np.isfinite(value) else "failed"


def _milestone(milestone: robustness.Milestone | None) -> str:
    return "never" if milestone is None else f"{milestone.generation} ({_duration(milestone.seconds)})"


def _duration(seconds: float) -> str:
    if seconds >= 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


if __name__ == "__main__":
    sys.exit(main())
