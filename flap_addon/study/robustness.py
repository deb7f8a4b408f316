"""How robust a run's champion is, and what its recorded flight looks like.

`assess(directory)` flies the champion of a run directory (written by `evolve`):

- as recorded: from the run's own start (and its training starts, when the run scored
  each genome over several: `reproduced` says whether their aggregate is exactly the
  fitness in champion.json);
- from `starts` perturbed starts (default 10): each axis of the start position offset
  uniform in ±1 cm and of the start velocity in ±0.1 m/s, from a Generator of its own
  seeded by `seed` (a stream apart from `trials.trial_starts`', so these are not the
  starts the run trained on);
- both under the run's own drag rule and under the other one ("held" / "substep").

Every flight reports its fitness, whether it stayed airborne the whole duration (head
above the floor, 10 m, for all 20 s under the paper's settings), its closest approach to
the target and whether that came within `REACH` (3 m). The recorded flight under the run's
own drag rule is also kept (`RecordedFlight`, for figures) and measured: wingbeat frequency
against the creature's natural one (a bird of its size's, creature.allometry), body roll and
pitch ranges and the shares of time upright (tilted under `UPRIGHT_TILT`) and upside down
(from the torso's pose after every physics substep: a light torso under unlimited motors
turns tens of degrees in one control step, too fast for roll sampled at 60 Hz to be
unwrapped), time above the floor, when the head first came within `REACH` of the target and
how often its path turned around (the study's champion circled); and the genome is flown
once more in vacuum for its drift from free fall (flight.vacuum).
From history.csv come the generations (and wall seconds) to the first best fitness of
`FITNESS_MILESTONE` (6,700) and to the first generation in which a creature came within
3 m while the champion stayed airborne (see `milestones`).

`assess` also takes a champion file (champion.json's form, e.g. presets/champions/example.json)
instead of a run directory: flown on its own creature (replay.load_champion_file), with no
history, so no milestones.
"""

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..animation.quaternions import roll_pitch_yaw
from ..creature.allometry import natural_wingbeat
from ..creature.spec import CreatureSpec
from ..evolution.champion import Champion
from ..evolution.ga import EvolutionSettings
from ..evolution.history import read_history
from ..evolution.trials import flight_count, reproduces
from ..flight.simulator import Evaluation, FlightSimulator
from ..flight.task import DRAG_RULES
from ..flight import vacuum
from .replay import load_champion, load_champion_file

REACH = 3.0  # m: "came to the target"
UPRIGHT_TILT = 60.0  # degrees: a torso whose up axis is nearer than this to world vertical is upright
# A flight to render (issue 14): upright this share of the time at the least, beating within these
# times its natural wingbeat, drifting in vacuum no more than flight.vacuum.HONEST_DRIFT.
UPRIGHT_SHARE = 0.95
WINGBEAT_BAND = (0.5, 1.5)
TURN_CHORD = 1.0  # s: a path's heading is read over chords this long (the head wobbles with each beat)
FITNESS_MILESTONE = 6700.0  # the study's 10,000 over 30 s, on our 20 s scale (PAPER.md)
# Each axis of the start, uniform in ±these: the jitters a run's own trial starts default to.
POSITION_JITTER = EvolutionSettings.start_position_jitter  # m
VELOCITY_JITTER = EvolutionSettings.start_velocity_jitter  # m/s
_STREAM = 0x524F42  # "ROB": this module's perturbations, apart from trial_starts' 0x5747


@dataclass(frozen=True)
class AssessedFlight:
    """One flight of the champion."""

    condition: str  # "recorded" (the run's plain start) or "perturbed"
    drag: str  # the drag rule it flew under
    start: list[float]  # position offset (m) and velocity (m/s), x y z each
    fitness: float  # -inf for a failed simulation
    airborne: bool  # above the floor the whole duration
    closest: float  # m, head to target
    failed: bool

    @property
    def reached(self) -> bool:
        return bool(self.closest < REACH)


@dataclass(frozen=True)
class RecordedFlight:
    """One creature's flight, cut to what it flew above the floor: per control step (`time`
    from the end of the first, `head` position, wing `target_angles` and `angles` in
    radians, TARGET_NAMES order) and per physics substep (`body_time` from 0, the torso's
    `body_orientation`, w x y z, its `roll`, unwrapped, and `pitch`, degrees)."""

    time: NDArray[np.float64]
    head: NDArray[np.float64]
    target_angles: NDArray[np.float64]
    angles: NDArray[np.float64]
    body_time: NDArray[np.float64]
    body_orientation: NDArray[np.float64]
    roll: NDArray[np.float64]
    pitch: NDArray[np.float64]

    @classmethod
    def of(cls, evaluation: Evaluation, index: int) -> "RecordedFlight":
        """Creature `index` of an evaluation flown with trace and poses (a batch's series go on
        for its longest flight, the others repeating their last values: those are cut)."""
        assert evaluation.trace is not None and evaluation.poses is not None  # flown with trace and poses
        steps = max(int(evaluation.steps[index]), 1)
        trace = {name: values[:steps, index] for name, values in evaluation.trace.items()}
        poses = evaluation.poses
        samples = int(poses.samples[index])
        orientation = poses.orientation[:samples, index, poses.bodies.index("body")]
        return cls(trace["time"], trace["head"], trace["target_angles"], trace["angles"],
                   poses.time[:samples], orientation, *roll_pitch(orientation))


@dataclass(frozen=True)
class FlightMeasures:
    """The shape of one flight, from its trace (the rows flown above the floor)."""

    wingbeat_hz: float  # flapping cycles per second of the wing that swings more; nan if it did not cycle twice
    natural_wingbeat_hz: float  # a bird of the creature's size's (creature.allometry); nan if not known
    # Degrees, min and max; unwrapped, so whole turns add 360 each. Near pitch ±90 roll is ill
    # defined (a small turn can swing it by up to 180 in one substep): read it as turns, roughly.
    roll_range: tuple[float, float]
    pitch_range: tuple[float, float]  # degrees, min and max (nose up positive)
    upright: float  # share of the flight's substeps with the torso tilted under UPRIGHT_TILT
    inverted: float  # share of the flight's substeps with the torso's up axis pointing down
    time_above_floor: float  # s until the head first came down to the floor (the duration if never)
    arrival: float  # s until the head first came within REACH of the target; nan if never
    turns: float  # whole turns of the path seen from above, positive to the left (path_turns)
    vacuum_drift: float  # m, the genome's centre of mass from free fall in vacuum (flight.vacuum); nan if not known
    aloft: float  # share of the flight's control steps flown above the floor (1: all of it); nan if not known


@dataclass(frozen=True)
class Milestone:
    """The first generation of a history that met a condition."""

    generation: int  # as numbered in history.csv (the first is 0)
    seconds: float  # wall time of generations 0..generation together (history's seconds column)


@dataclass
class Robustness:
    """Everything `assess` found about one run; `to_dict` / `to_json` serialise it."""

    run: str
    seed: int
    generations: int  # rows of history.csv (0 when none was given)
    wall_seconds: float  # sum of its seconds column
    champion_generation: int
    recorded_fitness: float  # champion.json's
    reproduced: bool  # the run's own start(s) and drag gave exactly recorded_fitness
    training_flights: int  # flights the run scored each genome by (trial starts × drag rules; 1: the study's)
    trial_fitness: str  # how it combined them ("mean" or "min")
    drag: str  # the run's own drag rule
    perturbation_seed: int
    flights: list[AssessedFlight] = field(default_factory=list)
    measures: FlightMeasures | None = None  # of the recorded flight under the run's drag
    to_fitness: Milestone | None = None  # best fitness >= FITNESS_MILESTONE first
    to_reach: Milestone | None = None  # a creature within REACH m while the champion stays up
    kernel: str = "numpy"  # the kernel of its own drag rule's flights (FlightSettings.kernel); held is numpy's
    recorded_flight: RecordedFlight | None = field(default=None, repr=False, compare=False)  # not serialised

    def flight(self, condition: str, drag: str) -> list[AssessedFlight]:
        return [f for f in self.flights if f.condition == condition and f.drag == drag]

    def recorded(self, drag: str | None = None) -> AssessedFlight:
        return self.flight("recorded", drag or self.drag)[0]

    def robust_count(self, drag: str) -> tuple[int, int]:
        """(k, n): k of the n perturbed starts under `drag` stayed airborne and came within REACH."""
        perturbed = self.flight("perturbed", drag)
        return sum(f.airborne and f.reached for f in perturbed), len(perturbed)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values: non-finite numbers (a failed flight, no wingbeat) become None."""
        values = asdict(self)
        del values["recorded_flight"]
        for flight, record in zip(self.flights, values["flights"]):
            record["reached"] = flight.reached
        values["robust"] = {drag: list(self.robust_count(drag)) for drag in DRAG_RULES}
        finite: dict[str, Any] = _finite(values)
        return finite

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, allow_nan=False)


def assess(run: Path | str, starts: int = 10, seed: int = 0, threads: int = 1,
           position_jitter: float = POSITION_JITTER, velocity_jitter: float = VELOCITY_JITTER) -> Robustness:
    """The champion of the run directory `run`, with its history's milestones, or of the
    champion file `run` on its own creature (no history: no milestones)."""
    run = Path(run)
    if run.is_file():
        (champion, spec), history = load_champion_file(run), []
    else:
        champion, spec = load_champion(run)
        history = read_history(run / "history.csv")
    return assess_champion(champion, spec, history, starts, seed, threads, position_jitter, velocity_jitter,
                           name=str(run))


def assess_champion(champion: Champion, spec: CreatureSpec, history: Sequence[Mapping[str, float]] = (),
                    starts: int = 10, seed: int = 0, threads: int = 1,
                    position_jitter: float = POSITION_JITTER, velocity_jitter: float = VELOCITY_JITTER,
                    name: str = "") -> Robustness:
    """`assess` for a champion and its creature (flown under the champion's own settings)."""
    settings = champion.settings
    perturbed = perturbed_starts(starts, seed, position_jitter, velocity_jitter)
    own = settings.flight.drag
    result = Robustness(run=name, seed=champion.seed, generations=len(history),
                        wall_seconds=float(sum(row["seconds"] for row in history)),
                        champion_generation=champion.generation,
                        recorded_fitness=champion.fitness, reproduced=False,
                        training_flights=flight_count(settings),
                        trial_fitness=settings.evolution.trial_fitness, drag=own, perturbation_seed=seed,
                        kernel=settings.flight.kernel)
    genome = champion.genome
    result.reproduced = reproduces(champion, spec, threads)
    for drag in (own, *(rule for rule in DRAG_RULES if rule != own)):
        flight = settings.flight.with_drag(drag)
        simulator = FlightSimulator(spec, flight, capacity=1 + len(perturbed), threads=threads)
        flown = np.concatenate([np.zeros((1, 6)), perturbed])
        evaluation = simulator.evaluate(np.repeat(genome[None], len(flown), axis=0), trace=drag == own,
                                        poses=drag == own, starts=flown)
        for index in range(len(flown)):
            result.flights.append(AssessedFlight("recorded" if index == 0 else "perturbed", drag,
                                         flown[index].tolist(), float(evaluation.fitness[index]),
                                         bool(evaluation.airborne[index]), float(evaluation.closest[index]),
                                         bool(evaluation.failed[index])))
        if drag == own:
            result.recorded_flight = RecordedFlight.of(evaluation, 0)
            result.measures = measure_champion(champion, spec, result.recorded_flight, threads)
    result.to_fitness, result.to_reach = milestones(history)
    return result


def perturbed_starts(count: int, seed: int, position_jitter: float = POSITION_JITTER,
                     velocity_jitter: float = VELOCITY_JITTER) -> NDArray[np.float64]:
    """(count, 6) starts: position offset and velocity, each axis uniform in ±its jitter."""
    rng = np.random.default_rng([seed, _STREAM])
    jitter = np.repeat([position_jitter, velocity_jitter], 3)
    starts: NDArray[np.float64] = rng.uniform(-1.0, 1.0, (count, 6)) * jitter
    return starts


def roll_pitch(quaternions: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Roll (unwrapped: continuous through ±180, so samples must be under half a turn apart)
    and pitch, degrees, of a series of torso orientations (w x y z)."""
    roll, pitch, _ = roll_pitch_yaw(np.asarray(quaternions))
    return np.degrees(np.unwrap(np.radians(roll))), pitch


def wingbeat_frequency(time: NDArray[np.float64], angle: NDArray[np.float64]) -> float:
    """Cycles per second of a flapping angle: upward crossings of its mean, counted with a
    hysteresis of a quarter of its standard deviation (servo ripple is not a wingbeat),
    interpolated between samples; (crossings - 1) / (last - first). nan under two crossings."""
    time, swing = np.asarray(time, float), np.asarray(angle, float) - np.mean(angle)
    band = 0.25 * float(np.std(swing))
    if band == 0.0:
        return math.nan
    crossings, armed = [], False
    for k in range(1, len(swing)):
        armed |= swing[k - 1] < -band
        if armed and swing[k - 1] < 0.0 <= swing[k]:
            fraction = -swing[k - 1] / (swing[k] - swing[k - 1])
            crossings.append(time[k - 1] + fraction * (time[k] - time[k - 1]))
            armed = False
    if len(crossings) < 2:
        return math.nan
    frequency: float = (len(crossings) - 1) / (crossings[-1] - crossings[0])
    return frequency


def measure_champion(champion: Champion, spec: CreatureSpec, recorded: RecordedFlight | None = None,
                     threads: int = 1) -> FlightMeasures:
    """Every measure of a champion's flight on its creature under its own settings: those of
    `recorded` (its flight from its plain start, flown here when not given), its creature's
    natural wingbeat and its drift in vacuum (which flies the genome once more)."""
    flight = champion.settings.flight
    if recorded is None:
        simulator = FlightSimulator(spec, flight, capacity=1, threads=threads)
        recorded = RecordedFlight.of(simulator.evaluate(champion.genome[None], trace=True, poses=True), 0)
    return measure(recorded, flight.control_step, flight.target, control_steps=flight.control_steps,
                   natural_wingbeat_hz=natural_wingbeat(spec, flight.gravity, flight.air_density),
                   vacuum_drift=float(vacuum.vacuum_drift(spec, flight, champion.genome, threads)[0]))


def measure(flight: RecordedFlight, control_step: float, target: ArrayLike, control_steps: int = 0,
            natural_wingbeat_hz: float = math.nan, vacuum_drift: float = math.nan) -> FlightMeasures:
    """Wingbeat, roll and pitch ranges, time upright, upside down and above the floor (of the
    whole flight's `control_steps`: aloft), arrival at `target` and turns of one flight; the
    measures not read off a flight are given (0 steps, nan: not known)."""
    roll, pitch = flight.roll, flight.pitch
    _, x, y, _ = flight.body_orientation.T
    up_z = 1.0 - 2.0 * (x * x + y * y)  # the torso's z axis, world z component: the cosine of its tilt
    near = np.flatnonzero(np.linalg.norm(flight.head - np.asarray(target, float), axis=1) < REACH)
    flapping = flight.angles[:, int(np.argmax(flight.angles[:, :2].std(axis=0)))]  # a wing may all but rest
    return FlightMeasures(wingbeat_frequency(flight.time, flapping), natural_wingbeat_hz,
                          (float(roll.min()), float(roll.max())), (float(pitch.min()), float(pitch.max())),
                          float(np.mean(up_z > math.cos(math.radians(UPRIGHT_TILT)))),
                          float(np.mean(up_z < 0.0)), len(flight.time) * control_step,
                          float(flight.time[near[0]]) if len(near) else math.nan,
                          path_turns(flight.time, flight.head), vacuum_drift,
                          min(len(flight.time) / control_steps, 1.0) if control_steps else math.nan)


def shortcomings(measures: FlightMeasures) -> tuple[str, ...]:
    """The measures that make a flight one not to render, of "aloft" (down before the end),
    "upright" (under UPRIGHT_SHARE), "wingbeat" (outside WINGBEAT_BAND times the natural
    wingbeat) and "vacuum_drift" (over flight.vacuum.HONEST_DRIFT); a measure not known (nan)
    is one of them."""
    low, high = WINGBEAT_BAND
    natural = measures.natural_wingbeat_hz
    return tuple(name for name, good in (("aloft", measures.aloft == 1.0),
                                         ("upright", measures.upright >= UPRIGHT_SHARE),
                                         ("wingbeat", low * natural <= measures.wingbeat_hz <= high * natural),
                                         ("vacuum_drift", measures.vacuum_drift <= vacuum.HONEST_DRIFT))
                 if not good)


def path_turns(time: NDArray[np.float64], head: NDArray[np.float64], chord: float = TURN_CHORD) -> float:
    """Whole turns of a path seen from above, positive to the left (anticlockwise): the
    unwrapped change of the heading of its successive `chord`-second chords, over 360°.
    Chords of a creature hovering in place point anywhere: read it as rough. 0 under two chords."""
    if len(time) < 2:
        return 0.0
    stride = max(1, int(round(chord / float(time[1] - time[0]))))
    chords = np.diff(np.asarray(head, float)[::stride, :2], axis=0)
    if len(chords) < 2:
        return 0.0
    heading = np.unwrap(np.arctan2(chords[:, 1], chords[:, 0]))
    return float((heading[-1] - heading[0]) / (2 * math.pi))


def milestones(history: Sequence[Mapping[str, float]], fitness: float = FITNESS_MILESTONE,
               reach: float = REACH) -> tuple[Milestone | None, Milestone | None]:
    """The first generation whose best-so-far fitness is at least `fitness`, and the first
    whose `closest` (the nearest approach of any creature flown that generation) is under
    `reach` m while `champion_airborne` is 1 (the best so far stays up the whole duration).

    The history does not say which creature came closest, so the second is not
    necessarily one creature within 3 m that also stayed up: the champion that stays up
    and the creature that came near may differ. None when never met (or, for the second,
    when the history has no champion_airborne column).
    """
    return (first_milestone(history, lambda row: row["best"] >= fitness),
            first_milestone(history, lambda row: row["closest"] < reach and row.get("champion_airborne", 0) == 1))


def first_milestone(history: Sequence[Mapping[str, float]],
                    condition: Callable[[Mapping[str, float]], bool]) -> Milestone | None:
    """The first row of a history that meets `condition`, with the wall time up to it."""
    seconds = np.cumsum([row["seconds"] for row in history])
    index = next((i for i, row in enumerate(history) if condition(row)), None)
    return None if index is None else Milestone(int(history[index]["generation"]), float(seconds[index]))


def describe(result: Robustness) -> str:
    """A short readable table of `result`: a row per drag rule and start kind (for the
    perturbed starts, counts of n and the medians of fitness and closest approach)."""
    trained = "" if result.training_flights == 1 else f"{result.trial_fitness} of {result.training_flights} flights, "
    run = (f"{result.generations} generations ({result.wall_seconds / 60:.1f} min)" if result.generations
           else "a champion without its run's history")
    lines = [f"{result.run}: seed {result.seed}, {run}, champion of generation {result.champion_generation}, "
             f"fitness {result.recorded_fitness:.1f} ({trained}"
             f"{'reproduced exactly' if result.reproduced else 'NOT reproduced'}), drag '{result.drag}'"
             + (" on the compiled kernel (every RK4 stage)" if result.kernel == "compiled" else ""),
             f"  {'flights':<22} {'fitness':>10} {'airborne':>9} {'closest m':>10} {'< 3 m':>6} {'both':>6}"]
    for drag in (result.drag, *(rule for rule in DRAG_RULES if rule != result.drag)):
        for condition in ("recorded", "perturbed"):
            flights = result.flight(condition, drag)
            if not flights:
                continue
            n = len(flights)
            k = sum(f.airborne and f.reached for f in flights)
            label = f"{condition}{f' x{n}' if condition == 'perturbed' else ''}, {drag}"
            lines.append(f"  {label:<22} {float(np.median([f.fitness for f in flights])):10.1f} "
                         f"{sum(f.airborne for f in flights):>5}/{n:<3} "
                         f"{float(np.median([f.closest for f in flights])):10.2f} "
                         f"{sum(f.reached for f in flights):>3}/{n:<2} {k:>3}/{n:<2}")
    if result.measures is not None:
        m = result.measures
        lines.append(f"recorded flight: aloft {m.aloft:.0%} of it, upright {m.upright:.0%} of the time (tilted under {UPRIGHT_TILT:g} deg), "
                     f"upside down {m.inverted:.0%}, wingbeat {m.wingbeat_hz:.2f} Hz against a natural "
                     f"{m.natural_wingbeat_hz:.2f} Hz, vacuum drift {m.vacuum_drift:.2f} m, roll "
                     f"{m.roll_range[0]:.0f} to {m.roll_range[1]:.0f} deg, pitch {m.pitch_range[0]:.0f} to "
                     f"{m.pitch_range[1]:.0f} deg, {m.time_above_floor:.2f} s above the floor, "
                     f"within {REACH:g} m of the target "
                     + ("never" if math.isnan(m.arrival) else f"from {m.arrival:.1f} s")
                     + f", {m.turns:+.1f} turns (+: left); "
                     + (f"not one to render ({', '.join(poor)})" if (poor := shortcomings(m)) else "one to render"))
    if result.generations:
        lines.append(f"to best fitness {FITNESS_MILESTONE:,.0f}: {format_milestone(result.to_fitness)}; "
                     f"to a creature within {REACH:g} m, champion airborne: {format_milestone(result.to_reach)}")
    else:
        lines.append("milestones: none, a champion file has no history.csv (assess its run directory for them)")
    return "\n".join(lines)


def format_milestone(milestone: Milestone | None) -> str:
    if milestone is None:
        return "never"
    return f"generation {milestone.generation} ({milestone.seconds / 60:.1f} min)"


def _finite(value: object) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    return value
