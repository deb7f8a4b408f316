"""Re-fly a run's champion and write what it did, one row per control step."""

import csv
import math
from pathlib import Path

import numpy as np

from ..animation.quaternions import roll_pitch_yaw
from ..creature.paper_creature import RIG_NAME
from ..creature.spec import CreatureSpec
from ..errors import SettingError
from ..evolution.champion import Champion
from ..evolution.run import builtin_creature
from ..evolution.trials import flight_count
from ..flight import controller
from ..flight.simulator import Evaluation, FlightSimulator

ANGLE_COLUMNS = tuple(f"target_{name}" for name in controller.TARGET_NAMES) + controller.TARGET_NAMES
TRACE_COLUMNS = ("time", "head_x", "head_y", "head_z", "com_x", "com_y", "com_z", "body_qw", "body_qx",
                 "body_qy", "body_qz", "body_roll", "body_pitch", "body_yaw") + ANGLE_COLUMNS + ("fitness",)


def load_champion(directory: Path | str) -> tuple[Champion, CreatureSpec]:
    """A run directory's champion and the creature it was evolved on."""
    return Champion.of_run(directory), CreatureSpec.load(Path(directory) / "creature.npz")


def load_champion_file(path: Path | str) -> tuple[Champion, CreatureSpec]:
    """A champion file (champion.json's form) and the creature it was evolved on: the
    creature.npz beside it, else the built-in creature built with the champion's own creature
    settings when the champion names it (as the shipped example does), else a SettingError."""
    path = Path(path)
    champion = Champion.read(path)
    named = champion.document.get("creature")
    beside = path.parent / "creature.npz"
    if beside.is_file():
        spec = CreatureSpec.load(beside)
        if named is not None and spec.name != named:
            raise SettingError(f"The champion file '{path}' was evolved on creature '{named}', but the "
                               f"creature.npz beside it is '{spec.name}': put the champion beside its own creature")
        return champion, spec
    if named == RIG_NAME:
        return champion, builtin_creature(champion.settings)
    creature = "a creature it does not name" if named is None else f"creature '{named}'"
    raise SettingError(f"The champion file '{path}' was evolved on {creature}, which is not built in, and there is "
                       f"no creature.npz beside it ('{beside}'): put the creature it was evolved on there (the "
                       "creature.npz of its run directory)")


def replay(directory: Path | str, drag: str | None = None, drag_coefficient: float | None = None,
           threads: int = 1) -> tuple[Champion, Evaluation]:
    """Fly the champion alone under its own settings, or with the drag rule or Cd changed."""
    champion, spec = load_champion(directory)
    settings = champion.settings
    if drag is not None:
        settings = settings.replace("flight", **{key: getattr(settings.flight.with_drag(drag), key)
                                                 for key in ("drag", "kernel")})
    if drag_coefficient is not None:
        settings = settings.replace("flight", drag_coefficient=drag_coefficient)
    simulator = FlightSimulator(spec, settings.flight, capacity=1, threads=threads)
    return champion, simulator.evaluate(champion.genome, trace=True)


def write_trace(evaluation: Evaluation, path: Path | str) -> Path:
    """The trace of the first creature as CSV, with a header row."""
    assert evaluation.trace is not None  # flown with trace=True, as replay does
    trace = {name: values[:, 0] for name, values in evaluation.trace.items()}
    roll, pitch, yaw = roll_pitch_yaw(trace["orientation"])
    columns = [trace["time"], *trace["head"].T, *trace["com"].T, *trace["orientation"].T, roll, pitch, yaw,
               *trace["target_angles"].T, *trace["angles"].T, trace["fitness"]]
    path = Path(path)
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(TRACE_COLUMNS)
        writer.writerows(zip(*(np.asarray(column).tolist() for column in columns)))
    return path


def describe(champion: Champion, evaluation: Evaluation) -> str:
    fitness = float(evaluation.fitness[0])
    recorded = champion.fitness
    settings = champion.settings
    flights = flight_count(settings)
    if flights > 1:  # the record scores all its run's trial flights, not this one alone
        same = (f"from its plain start alone; its recorded {recorded!r} is the "
                f"{settings.evolution.trial_fitness} of {flights} training flights")
    else:
        same = "the same as recorded" if fitness == recorded else f"recorded {recorded!r}"
    state = "failed" if evaluation.failed[0] else (
        "airborne the whole flight" if evaluation.airborne[0] else "fell to the floor")
    return (f"fitness {fitness!r} ({same}); {state} after {int(evaluation.steps[0])} steps; "
            f"closest approach {evaluation.closest[0]:.2f} m" if math.isfinite(evaluation.closest[0])
            else f"fitness {fitness!r} ({same}); {state}")
