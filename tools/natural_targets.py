"""Issue 14's targets for natural flight, checked per creature and preset from robustness results.

    .venv/bin/python tools/natural_targets.py \\
        --runs paper-natural=docs/figures/natural/paper-natural-s1.json,... paper-default=... \\
        [--folder DIR] [--generations 100] [--out targets.md]

Each `--runs` item is a group, LABEL=JSON[,JSON...]: the NAME.json files tools/reproduction.py
writes, one per run (seed), each flap_addon.study.robustness's `Robustness.to_dict()` with
`reflown_fitness` and the run's `settings` (for a file written before it kept them, the
settings are read from the run directory's champion.json, the file's `run`). Or `--folder DIR`:
every DIR/*.json, grouped by name, LABEL-sSEED.json. Writes a markdown table with a row per
group and one with a row per run (to --out, else to standard output). The targets, per run:

- *reaches*: its champion, flown from the run's own start under its own drag rule (the
  `flights` entry "recorded"), stays airborne the whole flight and comes within REACH (3 m) of
  the target, and was found within --generations generations (default 100); the group meets
  it when at least REACH_SHARE of its seeds do (4 of 5);
- *upright*: the torso tilted under 60° for at least UPRIGHT_SHARE (95%) of that flight and
  never upside down;
- *wingbeat*: within WINGBEAT_BAND (0.5-1.5) times the creature's natural (allometric)
  wingbeat and not *pinned*, within PINNED (2%) of a limit of the controller's range
  (`wingbeat_limits`);
- *perturbed*: of the perturbed starts under the run's drag rule, at least PERTURBED_SHARE
  (8 of 10) stay airborne and reach the target;
- *vacuum*: the genome's drift from free fall in vacuum under HONEST_DRIFT (0.5 m) in the flight;

and a group meets each of the last four when every seed does. The measurements are all
flap_addon.study.robustness's; this file only reads, counts and writes.
"""

import argparse
import json
import math
import re
import shlex
import statistics
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flap_addon.flight.controller import FREQUENCY_RANGE  # noqa: E402  (needs the root on sys.path)
from flap_addon.flight.vacuum import HONEST_DRIFT  # noqa: E402
from flap_addon.presets import RunSettings  # noqa: E402
from flap_addon.study.robustness import REACH, UPRIGHT_SHARE, UPRIGHT_TILT, WINGBEAT_BAND  # noqa: E402

GENERATIONS = 100  # the issue's: within 100 generations (of a population of 40)
REACH_SHARE = 0.8  # of a group's seeds: 4 of 5
PERTURBED_SHARE = 0.8  # of a run's perturbed starts: 8 of 10
PINNED = 0.02  # a wingbeat within this share of a limit of the controller's range is pinned there
TARGETS = ("reaches", "upright", "wingbeat", "perturbed", "vacuum")
YES, NO = "✓", "✗"


@dataclass(frozen=True)
class RunTargets:
    """One run's robustness result, read for the targets."""

    name: str
    seed: int
    generations: int  # rows of its history
    population: int
    champion_generation: int
    airborne: bool  # the champion's recorded flight, under the run's own drag rule
    closest: float  # m; nan if not known
    to_reach: int | None  # history's first generation with a creature within REACH, champion airborne
    upright: float  # share of the flight; nan if not known
    inverted: float
    wingbeat_hz: float
    natural_hz: float
    limits_hz: tuple[float, float]  # the controller's wingbeat range
    robust: tuple[int, int]  # perturbed starts under the run's drag: (airborne and reached, flown)
    vacuum_drift: float  # m; nan if not known
    duration: float  # s, the flight's

    @property
    def ratio(self) -> float:
        """Wingbeat over the natural one; nan if either is not known."""
        return self.wingbeat_hz / self.natural_hz if self.natural_hz > 0 else math.nan

    @property
    def pinned(self) -> bool:
        return pinned(self.wingbeat_hz, self.limits_hz)

    def meets(self, limit: int = GENERATIONS) -> dict[str, bool]:
        """Each target of TARGETS, met or not (a measure not known is not met)."""
        low, high = WINGBEAT_BAND
        k, n = self.robust
        return {"reaches": self.airborne and self.closest < REACH and self.champion_generation < limit,
                "upright": self.upright >= UPRIGHT_SHARE and self.inverted == 0.0,
                "wingbeat": low <= self.ratio <= high and not self.pinned,
                "perturbed": n > 0 and k >= PERTURBED_SHARE * n - 1e-9,
                "vacuum": self.vacuum_drift < HONEST_DRIFT}


def _number(value: Any) -> float:
    """A JSON number, or nan for None (to_dict's non-finite)."""
    return math.nan if value is None else float(value)


def wingbeat_limits(flight: Mapping[str, Any], natural_hz: float) -> tuple[float, float]:
    """The lowest and highest wingbeat (Hz) the run's controller can beat at: the paper's phase
    advances by o0 ∈ [0, 1] rad a control step (up to 9.55 Hz at 1/60 s); the modulated one's
    frequency spans flight.wingbeat_range times the natural wingbeat, or FREQUENCY_RANGE for (0, 0)."""
    if flight.get("controller", "paper") == "paper":
        return 0.0, 1.0 / (2 * math.pi * float(flight["control_step"]))
    low, high = (float(x) for x in flight.get("wingbeat_range", (0.0, 0.0)))
    if low == 0.0 and high == 0.0:
        return float(FREQUENCY_RANGE[0]), float(FREQUENCY_RANGE[1])
    return low * natural_hz, high * natural_hz


def pinned(wingbeat_hz: float, limits_hz: tuple[float, float], share: float = PINNED) -> bool:
    """Whether a wingbeat is within `share` of a (non-zero) limit of the range."""
    return any(limit > 0 and abs(wingbeat_hz - limit) <= share * limit for limit in limits_hz)


def run_targets(name: str, result: Mapping[str, Any], settings: Mapping[str, Any]) -> RunTargets:
    """A reproduction NAME.json's dict and its run's settings (RunSettings.to_dict()'s form)."""
    drag = result["drag"]
    recorded = next((f for f in result["flights"] if f["condition"] == "recorded" and f["drag"] == drag), None)
    measures = result.get("measures") or {}
    natural = _number(measures.get("natural_wingbeat_hz"))
    to_reach = result.get("to_reach")
    k, n = result["robust"][drag]
    return RunTargets(name, int(result["seed"]), int(result["generations"]),
                      int(settings["evolution"]["population"]), int(result["champion_generation"]),
                      bool(recorded and recorded["airborne"]),
                      _number(recorded["closest"]) if recorded else math.nan,
                      None if to_reach is None else int(to_reach["generation"]),
                      _number(measures.get("upright")), _number(measures.get("inverted")),
                      _number(measures.get("wingbeat_hz")), natural, wingbeat_limits(settings["flight"], natural),
                      (int(k), int(n)), _number(measures.get("vacuum_drift")), float(settings["flight"]["duration"]))


def settings_of(result: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """The run's settings: the file's own, else its run directory's champion.json (with defaults)."""
    if "settings" in result:
        return dict(result["settings"])
    champion = Path(result["run"]) / "champion.json"
    if not champion.is_file():
        raise SystemExit(f"{path} holds no settings and its run's {champion} is not there")
    recorded = json.loads(champion.read_text(encoding="utf-8"))["settings"]
    return RunSettings.from_dict(recorded).to_dict()


def read_run(path: Path) -> RunTargets:
    result = json.loads(path.read_text(encoding="utf-8"))
    return run_targets(path.stem, result, settings_of(result, path))


def group_label(name: str) -> str:
    """A reproduction run's group: its NAME, LABEL-sSEED (a prime or more when seeds repeat), less the seed."""
    return re.sub(r"-s\d+'*$", "", name)


def group_meets(runs: Sequence[RunTargets], limit: int = GENERATIONS) -> dict[str, tuple[int, bool]]:
    """Per target: how many of the runs meet it, and whether the group does (REACH_SHARE of
    them for *reaches*, every one for the others)."""
    met = [run.meets(limit) for run in runs]
    counts = {target: sum(m[target] for m in met) for target in TARGETS}
    needed = {target: len(runs) for target in TARGETS}
    needed["reaches"] = math.ceil(REACH_SHARE * len(runs) - 1e-9)
    return {target: (counts[target], bool(runs) and counts[target] >= needed[target]) for target in TARGETS}


def _median(values: Sequence[float]) -> float:
    known = [v for v in values if not math.isnan(v)]
    return statistics.median(known) if known else math.nan


def _min(values: Sequence[float]) -> float:
    known = [v for v in values if not math.isnan(v)]
    return min(known) if known else math.nan


def _max(values: Sequence[float]) -> float:
    known = [v for v in values if not math.isnan(v)]
    return max(known) if known else math.nan


def _mark(met: bool) -> str:
    return YES if met else NO


def _share(value: float) -> str:
    return "?" if math.isnan(value) else f"{value:.0%}"


def _float(value: float, digits: int = 2) -> str:
    return "?" if math.isnan(value) else f"{value:.{digits}f}"


def _span(values: Sequence[int | float]) -> str:
    low, high = min(values), max(values)
    return f"{low:g}" if low == high else f"{low:g}-{high:g}"


def group_row(label: str, runs: Sequence[RunTargets], limit: int = GENERATIONS) -> str:
    meets = group_meets(runs, limit)
    n = len(runs)
    reaches = [run.to_reach for run in runs if run.meets(limit)["reaches"]]
    ratios = [run.ratio for run in runs]
    robust = [run.robust[0] for run in runs]
    flown = _span([run.robust[1] for run in runs])
    known = [r for r in ratios if not math.isnan(r)]
    cells = [label, n, _span([run.generations for run in runs]), _span([run.population for run in runs]),
             f"{meets['reaches'][0]}/{n} {_mark(meets['reaches'][1])}"
             + (f" (to d < {REACH:g}: gen {_median([float(g) for g in reaches if g is not None]):.0f})"
                if any(g is not None for g in reaches) else ""),
             f"{_share(_median([run.upright for run in runs]))} / {_share(_min([run.upright for run in runs]))}",
             f"{_share(_max([run.inverted for run in runs]))}",
             (f"{_median(known):.2f} ({min(known):.2f}-{max(known):.2f})" if known else "?")
             + f", {sum(run.pinned for run in runs)} pinned",
             f"{statistics.median(robust):g} / {min(robust)} of {flown}",
             f"{_float(_max([run.vacuum_drift for run in runs]))}",
             *(f"{meets[target][0]}/{n} {_mark(meets[target][1])}" for target in TARGETS[1:]),
             _mark(all(met for _, met in meets.values()))]
    return "| " + " | ".join(str(cell) for cell in cells) + " |"


def run_row(run: RunTargets, limit: int = GENERATIONS) -> str:
    meets = run.meets(limit)
    cells = [run.name, run.seed, run.generations, run.champion_generation, run.population,
             "yes" if run.airborne else "no", _float(run.closest),
             "never" if run.to_reach is None else run.to_reach,
             _share(run.upright), _share(run.inverted), _float(run.wingbeat_hz), _float(run.natural_hz),
             _float(run.ratio), f"{run.limits_hz[0]:.2f}-{run.limits_hz[1]:.2f}", "yes" if run.pinned else "no",
             f"{run.robust[0]}/{run.robust[1]}", _float(run.vacuum_drift), *(_mark(meets[t]) for t in TARGETS)]
    return "| " + " | ".join(str(cell) for cell in cells) + " |"


def markdown(groups: Sequence[tuple[str, Sequence[RunTargets]]], command: str, limit: int = GENERATIONS) -> str:
    low, high = WINGBEAT_BAND
    lines = ["# Natural flight: the targets", "", f"Generated by `{command}`.", "",
             f"- *reaches*: seeds whose champion, flown from its run's own start under its own drag rule, stayed "
             f"airborne the whole flight and came within {REACH:g} m of the target, found within {limit} "
             f"generations; met ({YES}) by at least {REACH_SHARE:.0%} of the seeds (4 of 5). In brackets the "
             f"median, over those seeds, of the first generation in which a creature came within {REACH:g} m "
             "while the best so far stayed airborne (history.csv).",
             f"- *upright*: the share of that flight with the torso tilted under {UPRIGHT_TILT:g}°, median / min "
             f"over seeds; *inverted*: the largest share upside down. Met by a seed upright at least "
             f"{UPRIGHT_SHARE:.0%} of the time and never upside down.",
             f"- *wingbeat / natural*: the wingbeat over the creature's natural (allometric) one, median "
             f"(range); met by a seed within {low:g}-{high:g}× and not *pinned*, within {PINNED:.0%} of a limit of "
             "its controller's range (the paper controller's o0 ≤ 1 rad a control step: 9.55 Hz; the modulated "
             "one's flight.wingbeat_range times the natural wingbeat).",
             f"- *perturbed*: of the perturbed starts (±1 cm, ±0.1 m/s per axis) under the run's own drag rule, "
             f"how many stayed airborne and came within {REACH:g} m, median / min over seeds; met by a seed with "
             f"at least {PERTURBED_SHARE:.0%} of them (8 of 10).",
             f"- *vacuum drift*: the genome's centre of mass from free fall in vacuum over the flight, the "
             f"largest over seeds (m); met by a seed under {HONEST_DRIFT:g} m.",
             "- Each target's column counts the seeds that meet it; the group meets *upright*, *wingbeat*, "
             "*perturbed* and *vacuum* when every seed does. *all*: the group meets every target.", "",
             "| group | seeds | generations | population | reaches d < 3 m, airborne | upright, median / min "
             "| inverted, max | wingbeat / natural | perturbed reaching, median / min | vacuum drift, max (m) "
             "| upright | wingbeat | perturbed | vacuum | all |",
             "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|:-:|:-:|:-:|:-:|:-:|"]
    lines += [group_row(label, runs, limit) for label, runs in groups]
    lines += ["", "## Runs", "",
              "| run | seed | generations | champion's generation | population | airborne | closest (m) "
              f"| to d < {REACH:g} | upright | inverted | wingbeat (Hz) | natural (Hz) | ratio | controller's "
              "range (Hz) | pinned | perturbed | vacuum drift (m) | " + " | ".join(TARGETS) + " |",
              "|---|--:|--:|--:|--:|:-:|--:|--:|--:|--:|--:|--:|--:|--:|:-:|--:|--:|" + ":-:|" * len(TARGETS)]
    lines += [run_row(run, limit) for _, runs in groups for run in runs]
    return "\n".join(lines) + "\n"


def _group(item: str) -> tuple[str, list[Path]]:
    label, equals, paths = item.partition("=")
    if not equals or not label or not paths:
        raise SystemExit(f"--runs takes LABEL=JSON[,JSON...], not '{item}'")
    return label, [Path(p) for p in paths.split(",") if p]


def folder_groups(folder: Path) -> list[tuple[str, list[Path]]]:
    """Every FOLDER/*.json, grouped by group_label, groups and runs in name order."""
    groups: dict[str, list[Path]] = {}
    for path in sorted(folder.glob("*.json")):
        groups.setdefault(group_label(path.stem), []).append(path)
    return list(groups.items())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", nargs="+", default=[], metavar="LABEL=JSON[,JSON...]",
                        help="a group of reproduction NAME.json files (one per seed) under a label")
    parser.add_argument("--folder", type=Path, help="every NAME.json here, grouped by NAME less its -sSEED")
    parser.add_argument("--generations", type=int, default=GENERATIONS,
                        help=f"the champion must come from a generation before this (default {GENERATIONS})")
    parser.add_argument("--out", type=Path, help="the markdown file to write (default: standard output)")
    args = parser.parse_args(argv)
    paths = [_group(item) for item in args.runs] + (folder_groups(args.folder) if args.folder else [])
    if not paths:
        raise SystemExit("Give --runs or --folder")
    groups = [(label, [read_run(path) for path in files]) for label, files in paths]
    command = " ".join(["tools/natural_targets.py", *map(shlex.quote, argv if argv is not None else sys.argv[1:])])
    text = markdown(groups, command, args.generations)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text, encoding="utf-8")
        print(f"Written {args.out}")
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
