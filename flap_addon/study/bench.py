"""`python -m flap_addon bench`: what a generation costs against bare MuJoCo stepping.

A benchmark, not a test: it prints tables, for whoever optimises the flight
loop. Everything runs on one model (the paper creature) in one process, and
each round times every case once, so a burst of load elsewhere on a small,
shared machine hits them all alike; times are medians over rounds. Dense
creatures are made by subdividing the paper creature's triangles
(`subdivide`), which the drag-panel tests reuse.
"""

import dataclasses
import functools
import os
import statistics
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from typing import ParamSpec, TypeVar

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import NDArray

from .. import presets
from ..creature.build import build_creature
from ..creature.paper_creature import paper_rig
from ..creature.spec import BodySpec, CreatureSpec, DragSurface
from ..evolution.gaits import best_gaits, grid_gaits
from ..evolution.trials import Trials
from ..flight import controller
from ..flight.aero_batch import VELOCITY_STAGE
from ..flight.drag import DragSurfaces, NumpyDrag
from ..flight.drag_merge import merged_surfaces
from ..flight.simulator import FlightSimulator

POPULATION = 40
TARGETS = {"held": 2.0, "substep": 3.0}  # generation ÷ bare physics
MERGE_ANGLE = 5.0  # degrees, the merged variant of the triangle scaling
SEED = 0
# One step() call of a generation: the rows stepped, their ctrl and xfrc_applied, nstep.
_StepCall = tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], int]
_Parameters = ParamSpec("_Parameters")
_Result = TypeVar("_Result")


def subdivide(spec: CreatureSpec, segments: int) -> CreatureSpec:
    """The creature with every triangle cut into segments² (each edge into `segments`)."""
    return dataclasses.replace(spec, bodies=tuple(subdivide_body(b, segments) for b in spec.bodies))


def subdivide_body(body: BodySpec, segments: int) -> BodySpec:
    """Same shape, mass and area in segments² times the triangles, neighbours still sharing
    vertices (points on an original edge are numbered by the edge, so both sides agree)."""
    n, faces = segments, np.asarray(body.faces)
    # Lattice point (i, j) of a triangle abc: a + (b - a)·i/n + (c - a)·j/n, i + j <= n.
    lattice = [(i, j) for j in range(n + 1) for i in range(n + 1 - j)]
    index = {point: k for k, point in enumerate(lattice)}
    edges = np.sort(faces[:, [0, 1, 1, 2, 0, 2]].reshape(-1, 2), axis=1)
    unique, edge = np.unique(edges, axis=0, return_inverse=True)
    edge = edge.reshape(-1, 3)
    first_edge_point = len(body.vertices)
    first_inner_point = first_edge_point + len(unique) * (n - 1)
    ids = np.empty((len(faces), len(lattice)), np.int64)
    for corner, point in enumerate(((0, 0), (n, 0), (0, n))):
        ids[:, index[point]] = faces[:, corner]
    steps = np.arange(1, n)
    for side, start, points in ((0, 0, [(s, 0) for s in steps]), (1, 1, [(n - s, s) for s in steps]),
                                (2, 0, [(0, s) for s in steps])):
        from_low_end = faces[:, start] == unique[edge[:, side], 0]
        along = np.where(from_low_end[:, None], steps, n - steps)
        ids[:, [index[p] for p in points]] = first_edge_point + edge[:, side, None] * (n - 1) + along - 1
    inner = [k for k, (i, j) in enumerate(lattice) if i > 0 and j > 0 and i + j < n]
    ids[:, inner] = first_inner_point + np.arange(len(faces) * len(inner)).reshape(len(faces), -1)
    corners = body.vertices[faces]
    weights = np.array(lattice, float) / n
    points = (corners[:, None, 0] + weights[None, :, :1] * (corners[:, None, 1] - corners[:, None, 0])
              + weights[None, :, 1:] * (corners[:, None, 2] - corners[:, None, 0]))
    vertices = np.empty((first_inner_point + len(faces) * len(inner), 3))
    vertices[ids.reshape(-1)] = points.reshape(-1, 3)
    small = []
    for j in range(n):
        for i in range(n - j):
            small.append((index[i, j], index[i + 1, j], index[i, j + 1]))
            if i + j < n - 1:
                small.append((index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]))
    new_faces = ids[:, np.array(small)].reshape(-1, 3)
    surface = DragSurface.of_triangles(vertices[new_faces], np.repeat(body.surface.closed, len(small)))
    return dataclasses.replace(body, vertices=vertices, faces=new_faces, surface=surface)


def wrench_errors(bodies: tuple[BodySpec, ...], surfaces: Sequence[DragSurface], twists: NDArray[np.float64],
                  chunk: int = 64) -> tuple[float, float]:
    """Worst body's RMS force and torque error of `surfaces` against exact per-triangle drag,
    relative to the exact RMS, over (n, bodies, 6) body twists (in chunks: dense meshes are big)."""
    exact = NumpyDrag(DragSurfaces.from_bodies(bodies, 1.0, 1.0), chunk)
    merged = NumpyDrag(DragSurfaces.from_bodies(bodies, 1.0, 1.0, surfaces=surfaces), chunk)
    reference, error = np.zeros((len(bodies), 2)), np.zeros((len(bodies), 2))  # force, torque
    for start in range(0, len(twists), chunk):
        part = twists[start:start + chunk]
        wrench = exact.wrenches(part).copy()
        for total, values in ((reference, wrench), (error, merged.wrenches(part) - wrench)):
            total += (values.reshape(len(part), len(bodies), 2, 3) ** 2).sum(axis=(0, 3))
    relative = np.sqrt(error / reference)
    return float(relative[:, 0].max()), float(relative[:, 1].max())


def run_bench(quick: bool = False) -> None:
    repeats = 1 if quick else 5
    settings = presets.settings("paper")
    if quick:
        settings = settings.replace("flight", duration=2.0)
    flight = settings.flight
    spec = build_creature(paper_rig(), settings.creature)
    substeps = flight.control_steps * flight.substeps
    genomes = _genomes(settings, POPULATION)
    simulators = {drag: FlightSimulator(spec, settings.replace("flight", drag=drag).flight, POPULATION)
                  for drag in TARGETS}
    model = simulators["held"].air.model
    print(f"Flap bench: paper creature ({spec.triangle_count} triangles), population {POPULATION}, "
          f"{flight.duration:g} s = {substeps} substeps; MuJoCo {mujoco.__version__}, numpy {np.__version__}")
    print(f"threads: 0 = all CPUs ({simulators['held'].air.batch.nthread} threads; os.cpu_count() "
          f"{os.cpu_count()}) for bare and full alike; medians of {repeats} interleaved rounds; "
          f"load average {os.getloadavg()[0]:.1f} at the start\n")
    cases: dict[str, Callable[[], object]] = {"one step() call": _bare_case(model, substeps, substeps),
                                              "per control step": _bare_case(model, substeps, flight.substeps),
                                              "per substep": _bare_case(model, substeps, 1)}
    failures: dict[str, int] = {}
    identical: dict[str, bool] = {}
    twists: dict[str, NDArray[np.float64]] = {}
    for drag, simulator in simulators.items():
        calls, twists[drag], failures[drag] = _record(simulator, genomes)  # also a warm-up
        cases[drag] = functools.partial(simulator.evaluate, genomes, early_stop=False)
        cases[f"{drag} replayed"], identical[drag] = _replay_case(simulator, calls)
    times = _interleaved(cases, repeats)
    median = {name: statistics.median(values) for name, values in times.items()}
    ratio = {name: statistics.median(a / b for a, b in zip(values, times["one step() call"]))
             for name, values in times.items()}

    print("Bare mujoco.batch.Batch stepping, constant ctrl, nothing bound but ctrl:")
    for name, chunk in (("one step() call", substeps), ("per control step", flight.substeps), ("per substep", 1)):
        print(f"  {name:<18} nstep={chunk:<5} {median[name]:7.3f} s  "
              f"{_per_substep(median[name], POPULATION, substeps)}  ÷ one call {ratio[name]:4.2f}")
    print("\nFull generation (FlightSimulator.evaluate, early_stop=False), paper preset, genomes "
          f"U(±{settings.evolution.initial_range:g}), seed {SEED}; 'replayed': the same flights' ctrl and "
          "xfrc_applied fed to a bare batch in the same step() calls (bit-identical physics, no Python):")
    for drag in TARGETS:
        replayed = f"{drag} replayed"
        same = statistics.median(a / b for a, b in zip(times[drag], times[replayed]))
        print(f"  drag {drag:<8} {median[drag]:7.3f} s  {_per_substep(median[drag], POPULATION, substeps)}  "
              f"÷ bare {ratio[drag]:4.2f} ({_verdict(ratio[drag], drag)})  "
              f"÷ its flights stepped bare {same:4.2f} ({_verdict(same, drag)})  failed creatures {failures[drag]}")
        print(f"    replayed {median[replayed]:7.3f} s  {_per_substep(median[replayed], POPULATION, substeps)}  "
              f"÷ bare {ratio[replayed]:4.2f}  (bit-identical: {'yes' if identical[drag] else 'NO'})")

    bare_calls = {"held": median["per control step"], "substep": median["per substep"]}
    replays = {drag: median[f"{drag} replayed"] for drag in TARGETS}
    _profile(simulators, genomes, median["one step() call"], bare_calls, replays)
    _triangle_scaling(spec, settings, model, twists["substep"], quick)
    _preset_costs(repeats, quick)
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")


COMPARED_PRESETS = ("default", "natural")  # the natural preset's budget: 1.5x the default's generation (issue 14)


def _preset_costs(repeats: int, quick: bool) -> None:
    """A whole generation of each preset on its own paper creature (every flight of every genome:
    EvolutionSettings.flights_per_genome), all flying the whole duration."""
    cases: dict[str, Callable[[], object]] = {}
    compared: dict[str, tuple[presets.RunSettings, CreatureSpec]] = {}
    for name in COMPARED_PRESETS:
        settings = presets.settings(name)
        if quick:
            settings = settings.replace("flight", duration=2.0)
        creature = build_creature(paper_rig(), settings.creature)
        compared[name] = settings, creature
        trials = Trials(creature, settings, SEED, POPULATION)
        cases[name] = functools.partial(trials.evaluate, _genomes(settings, POPULATION), early_stop=False)
        cases[name]()  # a warm-up
    times = _interleaved(cases, repeats)
    first = COMPARED_PRESETS[0]
    print(f"\nA generation of each preset (Trials.evaluate, early_stop=False, {POPULATION} genomes "
          f"U(±initial_range), seed {SEED}, each flying its preset's flights_per_genome), medians of {repeats} "
          "interleaved rounds:")
    for name in COMPARED_PRESETS:
        ratio = statistics.median(a / b for a, b in zip(times[name], times[first]))
        print(f"  {name:<10} {statistics.median(times[name]):7.3f} s  ÷ {first} {ratio:4.2f}")
    for name in COMPARED_PRESETS:
        _gait_search_cost(name, *compared[name], statistics.median(times[name]))


def _gait_search_cost(name: str, settings: presets.RunSettings, creature: CreatureSpec, generation: float) -> None:
    """What a preset's gait search (EvolutionSettings.gait_seeds) adds, once, to a run."""
    if not settings.evolution.gait_seeds:
        return
    started = time.perf_counter()
    best_gaits(creature, settings.flight, settings.evolution.gait_seeds)
    spent = time.perf_counter() - started
    print(f"  {name}'s gait search, once a run ({len(grid_gaits()):,} fixed wingbeats, each flown until it "
          f"falls, as a run flies them): {spent:.3f} s, {spent / generation:.1f} of its generations above")


def _verdict(ratio: float, drag: str) -> str:
    return f"target ≤ {TARGETS[drag]:.1f}: {'ok' if ratio <= TARGETS[drag] else 'over'}"


def _genomes(settings: presets.RunSettings, count: int) -> NDArray[np.float64]:
    genes = controller.genes(settings.flight)
    spread = settings.evolution.initial_range
    return np.random.default_rng(SEED).uniform(-spread, spread, (count, genes))


def _bare_case(model: mujoco.MjModel, substeps: int, chunk: int,
               population: int = POPULATION) -> Callable[[], None]:
    """Bare stepping of `population` simulations from the start, `chunk` substeps a call."""
    batch = mujoco.batch.Batch(model, population, 0, persistent=True)
    ctrl = batch.bind("ctrl")

    def fly() -> None:
        batch.reset(stage=VELOCITY_STAGE)
        ctrl[:] = 0.1
        for _ in range(substeps // chunk):
            batch.step(nstep=chunk, stage=VELOCITY_STAGE)
    return fly


def _record(simulator: FlightSimulator, genomes: NDArray[np.float64],
            every: int = 100) -> tuple[list[_StepCall], NDArray[np.float64], int]:
    """One generation's step() calls with the ctrl and xfrc_applied each started from, body
    twists met in flight by creatures that did not fail (every `every`-th call, for the panel
    errors: a state blowing up would swamp them) and how many failed."""
    air = simulator.air
    calls: list[_StepCall] = []
    samples: list[tuple[NDArray[np.intp], NDArray[np.float64]]] = []
    step = air.batch.step

    def recording(ids: NDArray[np.intp], nstep: int, stage: int) -> None:
        if len(calls) % every == every - 1:
            samples.append((ids.copy(), air.sensors[ids].reshape(len(ids), len(air.bodies), 6).copy()))
        calls.append((ids.copy(), air.ctrl[ids].copy(), air.xfrc[ids].copy(), nstep))
        step(ids, nstep=nstep, stage=stage)

    air.batch.step = recording
    try:
        failed = simulator.evaluate(genomes, early_stop=False).failed
    finally:
        del air.batch.step
    twists = np.concatenate([twist[~failed[ids]] for ids, twist in samples])
    return calls, twists, int(failed.sum())


def _replay_case(simulator: FlightSimulator,
                 calls: list[_StepCall]) -> tuple[Callable[[], None], bool]:
    """The recorded flights on a bare batch of the same model, and whether they end where
    the simulator's did (they should, bit for bit: same model, same inputs)."""
    batch = mujoco.batch.Batch(simulator.air.model, simulator.capacity, 0, persistent=True)
    ctrl, xfrc, qpos = batch.bind("ctrl"), batch.bind("xfrc_applied"), batch.bind("qpos")

    def fly() -> None:
        batch.reset(stage=VELOCITY_STAGE)
        xfrc[:] = 0.0
        for ids, controls, forces, nstep in calls:
            ctrl[ids], xfrc[ids] = controls, forces
            batch.step(ids, nstep=nstep, stage=VELOCITY_STAGE)

    fly()
    return fly, bool(np.array_equal(qpos, simulator.air.qpos, equal_nan=True))


class _Timers:
    """Seconds spent in wrapped callables, by name."""

    def __init__(self) -> None:
        self.seconds: defaultdict[str, float] = defaultdict(float)

    def wrap(self, name: str, function: Callable[_Parameters, _Result]) -> Callable[_Parameters, _Result]:
        def timed(*args: _Parameters.args, **kwargs: _Parameters.kwargs) -> _Result:
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds[name] += time.perf_counter() - start
        return timed


def _profile(simulators: dict[str, FlightSimulator], genomes: NDArray[np.float64], physics: float,
             bare_calls: dict[str, float], replays: dict[str, float]) -> None:
    """Where a generation's time goes beyond bare physics, held and per-substep drag side by side.

    bare_calls: bare stepping in the calls each drag rule makes (nstep=4 or 1); replays: its
    flights replayed in those calls.
    """
    columns = {drag: _profile_rows(simulator, genomes, physics, bare_calls[drag], replays[drag])
               for drag, simulator in simulators.items()}
    totals = {drag: rows[-1][1] for drag, rows in columns.items()}
    print(f"\nProfile of one generation ({len(genomes)} creatures, seconds and share; timers around calls):")
    print(f"  {'':<72}" + "".join(f"{drag:>16}" for drag in columns))
    for index, (label, _) in enumerate(columns["substep"]):
        cells = []
        for drag, rows in columns.items():
            value = rows[index][1]
            share = "" if label == "total" else f"{100 * value / totals[drag]:4.0f}%"
            cells.append(f"{value:9.3f} {share:>5}")
        print(f"  {label:<72}" + "".join(f"{cell:>16}" for cell in cells))
    print(f"  {'total ÷ bare physics':<72}" + "".join(f"{totals[d] / physics:>16.2f}" for d in columns))


def _profile_rows(simulator: FlightSimulator, genomes: NDArray[np.float64], physics: float, bare_calls: float,
                  replay: float) -> list[tuple[str, float]]:
    air, timers = simulator.air, _Timers()
    air.batch.step = timers.wrap("step", air.batch.step)
    air.drag.wrenches = timers.wrap("wrenches", air.drag.wrenches)
    air.apply_drag = timers.wrap("apply_drag", air.apply_drag)
    air.warnings = timers.wrap("warnings", air.warnings)
    simulator._inputs = timers.wrap("inputs", simulator._inputs)
    outputs = controller.Network.outputs
    controller.Network.outputs = timers.wrap("network", outputs)
    try:
        total = _timed(functools.partial(simulator.evaluate, genomes, early_stop=False))
    finally:
        controller.Network.outputs = outputs
        del air.batch.step, air.drag.wrenches, air.apply_drag, air.warnings, simulator._inputs
    seconds = timers.seconds
    timed = ("step", "apply_drag", "network", "inputs", "warnings")
    return [("bare physics (constant ctrl, one step() call)", physics),
            ("step() call overhead (bare in the generation's calls, minus the above)", bare_calls - physics),
            ("flapping flights' dearer physics (replayed, minus the above)", replay - bare_calls),
            ("step() beyond its replay (caches, bound outputs, one run's noise)", seconds["step"] - replay),
            ("drag wrenches (NumpyDrag)", seconds["wrenches"]),
            ("drag gathers, rotation to world, scatter (rest of apply_drag)",
             seconds["apply_drag"] - seconds["wrenches"]),
            ("network (Network.outputs)", seconds["network"]),
            ("network inputs (FlightSimulator._inputs)", seconds["inputs"]),
            ("warning counters", seconds["warnings"]),
            ("fitness, targets, ctrl writes, loop (rest of evaluate)", total - sum(seconds[n] for n in timed)),
            ("total", total)]


def _triangle_scaling(spec: CreatureSpec, settings: presets.RunSettings, model: mujoco.MjModel,
                      twists: NDArray[np.float64], quick: bool) -> None:
    """Per-substep cost as triangles and population grow, exact and with merged panels."""
    flight = settings.replace("flight", drag="substep").flight
    segment_counts, populations, rounds = ((1, 2), (POPULATION,), 1) if quick else ((1, 2, 5, 10),
                                                                                     (POPULATION, 10 * POPULATION), 3)
    print(f"\nScaling, per-substep drag, µs per creature-substep (medians of {rounds}; bare: physics alone). "
          f"Merged: drag_merge_angle {MERGE_ANGLE:g}°;\nerror: worst body's RMS force / torque error vs exact "
          f"per-triangle drag, over {len(twists)} body twists met in the flights above:")
    print(f"  {'triangles':>9} {'population':>10} {'steps':>5} {'bare':>6} {'exact':>8} {'merged':>7} "
          f"{'panels':>6} {'force err':>9} {'torque err':>10}")
    bare = {}
    for population in populations:
        fly = _bare_case(model, 960, 960, population=population)
        bare[population] = statistics.median(_timed(fly) for _ in range(rounds)) / (population * 960) * 1e6
    for segments in segment_counts:
        dense = subdivide(spec, segments)
        panels = merged_surfaces(dense.bodies, MERGE_ANGLE)
        force_error, torque_error = wrench_errors(dense.bodies, panels, twists)
        for population in populations:
            # About a second a run: the estimate is µs per creature-substep, exact drag.
            estimate = 15 + 0.017 * dense.triangle_count
            steps = 2 if quick else int(np.clip(1e6 / (estimate * population * flight.substeps), 4, 240))
            short = dataclasses.replace(flight, duration=steps * flight.control_step)
            genomes = _genomes(settings, population)
            cases = [functools.partial(FlightSimulator(dense, dataclasses.replace(short, drag_merge_angle=angle),
                                                       population).evaluate, genomes, early_stop=False)
                     for angle in (0.0, MERGE_ANGLE)]
            per_substep = [statistics.median(_timed(case) for _ in range(rounds))
                           / (population * steps * flight.substeps) * 1e6 for case in cases]
            print(f"  {dense.triangle_count:>9} {population:>10} {steps:>5} {bare[population]:>6.2f} "
                  f"{per_substep[0]:>8.2f} {per_substep[1]:>7.2f} {sum(p.count for p in panels):>6} "
                  f"{100 * force_error:>8.2f}% {100 * torque_error:>9.2f}%")


def _interleaved(cases: dict[str, Callable[[], object]], repeats: int) -> dict[str, list[float]]:
    """Each case's times over `repeats` rounds, every round timing every case once (so a burst
    of load elsewhere hits them all alike)."""
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, case in cases.items():
            times[name].append(_timed(case))
    return times


def _timed(function: Callable[[], object]) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def _per_substep(seconds: float, population: int, substeps: int) -> str:
    return f"{seconds / (population * substeps) * 1e6:6.2f} µs/creature-substep"
