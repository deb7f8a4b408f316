"""Re-fly a run's champion and write what it did, one row per control step."""

import csv
import json
import math
from pathlib import Path

import numpy as np

from ..creature.spec import CreatureSpec
from ..errors import SettingError
from ..evolution.trials import flight_count
from ..flight import controller
from ..flight.simulator import Evaluation, FlightSimulator
from ..presets import RunSettings

ANGLE_COLUMNS = tuple(f"target_{name}" for name in controller.TARGET_NAMES) + controller.TARGET_NAMES
TRACE_COLUMNS = ("time", "head_x", "head_y", "head_z", "com_x", "com_y", "com_z", "body_qw", "body_qx",
                 "body_qy", "body_qz", "body_roll", "body_pitch", "body_yaw") + ANGLE_COLUMNS + ("fitness",)


def load_champion(directory) -> tuple[dict, CreatureSpec]:
    directory = Path(directory)
    path = directory / "champion.json"
    if not path.is_file():
        raise SettingError(f"No champion in '{directory}' (no champion.json): run evolve first")
    return read_champion(path), CreatureSpec.load(directory / "creature.npz")


def read_champion(path, what: str = "the champion file") -> dict:
    """A champion file (champion.json's form), or a SettingError naming it as `what`."""
    try:
        champion = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise SettingError(f"Cannot read {what} '{path}': {error}") from error
    if not isinstance(champion, dict) or champion.get("format") != "flap-champion":
        raise SettingError(f"'{path}' is not a Flap champion file")
    return champion


def replay(directory, drag: str | None = None, drag_coefficient: float | None = None,
           threads: int = 1) -> tuple[dict, Evaluation]:
    """Fly the champion alone under its own settings, or with the drag rule or Cd changed."""
    champion, spec = load_champion(directory)
    settings = RunSettings.from_dict(champion["settings"])
    changes = {key: value for key, value in (("drag", drag), ("drag_coefficient", drag_coefficient))
               if value is not None}
    if changes:
        settings = settings.replace("flight", **changes)
    simulator = FlightSimulator(spec, settings.flight, capacity=1, threads=threads)
    return champion, simulator.evaluate(np.array(champion["genome"]), trace=True)


def write_trace(evaluation: Evaluation, path) -> Path:
    """The trace of the first creature as CSV, with a header row."""
    trace = {name: values[:, 0] for name, values in evaluation.trace.items()}
    roll, pitch, yaw = _euler(trace["orientation"])
    columns = [trace["time"], *trace["head"].T, *trace["com"].T, *trace["orientation"].T, roll, pitch, yaw,
               *trace["target_angles"].T, *trace["angles"].T, trace["fitness"]]
    path = Path(path)
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(TRACE_COLUMNS)
        writer.writerows(zip(*(np.asarray(column).tolist() for column in columns)))
    return path


def _euler(quaternions: np.ndarray):
    """Roll (about forward), pitch (nose up) and yaw of the torso, degrees."""
    w, x, y, z = quaternions.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = -np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return (np.degrees(angle) for angle in (roll, pitch, yaw))


def describe(champion: dict, evaluation: Evaluation) -> str:
    fitness = float(evaluation.fitness[0])
    recorded = champion["fitness"]
    settings = RunSettings.from_dict(champion["settings"])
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
