"""Continue a run's population under other settings: the experiment behind natural flight's curriculum.

    .venv/bin/python tools/objective_curriculum.py FROM_RUN NEW_RUN GENERATIONS [--preset natural]

Evolved under the natural objective from the start, the study's creature finds flight on one
seed in two: the objective's factors rank an upright glider that falls above a tumbler that
stays up, and the tumbler is the stepping stone eq. (10) climbs (docs/natural-flight.md). So
this takes FROM_RUN's last population, evolved under eq. (10), and evolves it GENERATIONS more
under --preset (a name or a .json path) into NEW_RUN, a run directory like any other
(`robustness NEW_RUN`, `--resume` to go on): every genome is scored afresh under the new
settings before it is bred from, so no fitness of the old objective survives, and the
champion and the generations are the new run's own. The creature is FROM_RUN's; the preset must give its genomes
the same length (the same controller and inputs).
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from flap_addon.creature.spec import CreatureSpec  # noqa: E402
from flap_addon.errors import SettingError  # noqa: E402
from flap_addon.evolution.ga import RealCodedGA  # noqa: E402
from flap_addon.evolution.run import Checkpoint, EvolutionRun, run_directory  # noqa: E402
from flap_addon.flight import controller  # noqa: E402
from flap_addon.presets import PresetLibrary  # noqa: E402


def continued(source: Path | str, out: Path | str, preset: str, threads: int = 1) -> EvolutionRun:
    """A new run in `out` whose first population is `source`'s last, all of it still to score."""
    source = run_directory(source)
    checkpoint = Checkpoint.read(source / "checkpoint.npz")
    # The first population is the source's: no gait search for one (EvolutionSettings.gait_seeds).
    settings = PresetLibrary().settings(preset).replace("evolution", gait_seeds=0)
    old, new = controller.genes(checkpoint.settings.flight), controller.genes(settings.flight)
    if old != new:
        raise SettingError(f"Run '{source}' has genomes of {old} genes and preset '{preset}' needs {new}: "
                           "choose a preset with the run's controller and network inputs")
    run = EvolutionRun.start(out, CreatureSpec.load(source / "creature.npz"), settings, checkpoint.seed, threads)
    state = dict(checkpoint.ga)
    state["fitness"] = np.full(len(state["population"]), np.nan)  # every genome scored afresh
    state["generation"] = 0  # the new run's own count, so that it resumes as any run does
    run.ga = RealCodedGA.from_state(settings.evolution, state)
    return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", help="run directory whose last population goes on")
    parser.add_argument("out", help="the new run directory")
    parser.add_argument("generations", type=int, help="generations to evolve under the preset")
    parser.add_argument("--preset", default="natural", help="settings to go on under (default: natural)")
    args = parser.parse_args(argv)
    try:
        run = continued(args.source, args.out, args.preset)
    except SettingError as error:
        print(f"objective_curriculum: {error}", file=sys.stderr)
        return 2
    for _ in range(args.generations):
        stats = run.step()
        print(f"{stats.line()}  airborne {stats.airborne}  closest {stats.closest:.2f} m", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
