"""`python -m flap_addon bench`: what a generation costs against bare MuJoCo stepping.

A benchmark, not a test: it prints tables, for whoever optimises the flight
loop. Everything runs on one model (the paper creature) in one process, and
each round times every case once, so a burst of load elsewhere on a small,
shared machine hits them all alike; times are medians over rounds, and each ratio
is the median over rounds of that round's ratio. Dense creatures are made by
subdividing the paper creature's triangles (`subdivide`), which the drag-panel
tests reuse. `--json FILE` also writes the medians, every round's times, the ratios
(RATIOS: stable keys), the targets' verdicts (TARGETS), the machine, MuJoCo and the
compiled kernel's library.
"""

import dataclasses
import datetime
import functools
import json
import os
import platform
import statistics
import time
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, ParamSpec, TypeVar

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import NDArray

from .. import presets
from ..creature.build import build_creature
from ..creature.paper_creature import paper_rig
from ..creature.spec import BodySpec, CreatureSpec, DragSurface
from ..evolution.gaits import grid_gaits, search_gaits
from ..evolution.trials import Trials
from ..flight import compiled_aero, compiled_control, controller
from ..flight.aero_batch import VELOCITY_STAGE
from ..flight.drag import DragSurfaces, NumpyDrag
from ..flight.drag_merge import merged_surfaces
from ..flight.simulator import Evaluation, FlightSimulator
from . import drag_accuracy

POPULATION = 40
MERGE_ANGLE = 5.0  # degrees, the merged variant of the triangle scaling
SEED = 0
ACCURACY_GENOMES, ACCURACY_SPREAD = 20, 1.0  # the accuracy table's flights: genes U(±1), flapping hard
BARE = "one step() call"  # bare stepping, constant controls: what the generations are divided by
# The paper preset's generation as each drag computation flies it: (its flight settings'
# changes, FlightSimulator's control). "compiled": compiled_aero's kernel, the drag inside
# MuJoCo's step at every RK4 stage. Control "auto" is the control step in C
# (compiled_control.py), as every preset ships; each "… numpy loop" flies the same flights
# with numpy's control step, as before it (and wherever the library cannot run).
DRAGS: dict[str, dict[str, str]] = {"held": {"drag": "held", "kernel": "numpy"},
                                    "substep": {"drag": "substep", "kernel": "numpy"},
                                    "compiled": {"drag": "substep", "kernel": "compiled"}}
NUMPY_LOOP = " numpy loop"
VARIANTS: dict[str, tuple[dict[str, str], str]] = {
    name + suffix: (changes, control) for name, changes in DRAGS.items()
    for suffix, control in (("", "auto"), (NUMPY_LOOP, "numpy"))}
# A generation of each preset on its own paper creature: (preset, its flight settings' changes,
# FlightSimulator's control). natural ships on the compiled kernel; on numpy's (per substep,
# the numpy loop) it flies as it did before issue 15, and still does where the library cannot run.
COMPARED_PRESETS: dict[str, tuple[str, dict[str, str], str]] = {
    "default": ("default", {}, "auto"), "default numpy loop": ("default", {}, "numpy"),
    "natural numpy": ("natural", {"kernel": "numpy"}, "numpy"),
    "natural compiled": ("natural", {"kernel": "compiled"}, "auto")}
# The JSON's "ratios": key -> (case, the case it is divided by), both timed in the same rounds;
# each is the median over rounds of that round's ratio. "replayed": the same flights stepped bare.
# Without a suffix: as Flap ships (the control step in C); "_numpy_loop": numpy's control step.
RATIOS: dict[str, tuple[str, str]] = {
    **{f"{name}_same_flights{suffix}": (f"{name}{loop}", f"{name} replayed") for name in DRAGS
       for suffix, loop in (("", ""), ("_numpy_loop", NUMPY_LOOP))},
    **{f"{name}_constant_controls{suffix}": (f"{name}{loop}", BARE) for name in DRAGS
       for suffix, loop in (("", ""), ("_numpy_loop", NUMPY_LOOP))},
    **{f"{name}_vs_numpy_loop": (name, f"{name}{NUMPY_LOOP}") for name in DRAGS},  # what the C loop saves
    "compiled_vs_substep": ("compiled", "substep"),  # the compiled kernel against numpy per substep
    "per_control_step_constant_controls": ("per control step", BARE),  # MuJoCo's call overhead
    "per_substep_constant_controls": ("per substep", BARE),
    "held_replayed_constant_controls": ("held replayed", BARE),  # flapping flights' dearer physics
    "substep_replayed_constant_controls": ("substep replayed", BARE),
    "compiled_replayed_constant_controls": ("compiled replayed", BARE),
    "natural_vs_default": ("natural numpy", "default numpy loop"),  # both as before issue 15
    "natural_compiled_vs_default": ("natural compiled", "default"),  # both as they ship
    "natural_compiled_vs_default_numpy_loop": ("natural compiled", "default numpy loop"),  # …and default before
    "natural_compiled_vs_numpy": ("natural compiled", "natural numpy"),
}
# Targets, printed as verdicts and written in the JSON, never asserted: the numpy loop's
# (generation ÷ bare physics), issue 15's for the compiled kernel and for natural's generation
# (against default as it ships, and as it was when the issue was written: on numpy's loop).
TARGETS = {"held_constant_controls": 2.0, "held_same_flights": 2.0, "substep_constant_controls": 3.0,
           "substep_same_flights": 3.0, "compiled_constant_controls": 1.6, "compiled_same_flights": 1.15,
           "natural_compiled_vs_default": 1.0, "natural_compiled_vs_default_numpy_loop": 1.0}
# One step() call of a generation: the rows stepped, their ctrl and xfrc_applied, nstep.
_StepCall = tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], int]
_Parameters = ParamSpec("_Parameters")
_Result = TypeVar("_Result")


@dataclasses.dataclass(frozen=True)
class BenchSize:
    """How much the bench flies: FULL (`bench`) or QUICK (`bench --quick`, a smoke run)."""

    rounds: int  # interleaved rounds, each timing every case once
    duration: float | None = None  # s every flight flies (None: its preset's)
    population: int = POPULATION
    quick: bool = False  # the scaling table at two sizes, one round of two control steps
    details: bool = True  # the profile, the scaling table and the gait searches (printed only)


FULL = BenchSize(5)
QUICK = BenchSize(1, duration=2.0, quick=True)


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


def run_bench(size: BenchSize = FULL, json_path: Path | None = None) -> dict[str, Any]:
    """Time and print the bench; write what it measured to `json_path` as JSON (and return it)."""
    started, load_at_start = datetime.datetime.now(datetime.timezone.utc), os.getloadavg()[0]
    population, refusal = size.population, compiled_aero.unavailable()
    variants = {name: (changes, control) for name, (changes, control) in VARIANTS.items()
                if refusal is None or changes["kernel"] != "compiled"}  # without the library: numpy's only
    settings = _shortened(presets.settings("paper"), size)
    flight = settings.flight
    spec = build_creature(paper_rig(), settings.creature)
    substeps = flight.control_steps * flight.substeps
    genomes = _genomes(settings, population)
    simulators = {name: FlightSimulator(spec, settings.replace("flight", **changes).flight, population,
                                        control=control)
                  for name, (changes, control) in variants.items()}
    model = simulators["substep"].air.model  # the creature's model without a drag table: MuJoCo alone
    threads = simulators["substep"].air.batch.nthread
    print(f"Flap bench: paper creature ({spec.triangle_count} triangles), population {population}, "
          f"{flight.duration:g} s = {substeps} substeps; MuJoCo {mujoco.__version__}, numpy {np.__version__}")
    print(f"threads: 0 = all CPUs ({threads} threads; os.cpu_count() {os.cpu_count()}) for bare and full alike; "
          f"medians of {size.rounds} interleaved rounds; load average {load_at_start:.1f} at the start")
    print(f"{compiled_aero.description()}\n")
    cases: dict[str, Callable[[], object]] = {BARE: _bare_case(model, substeps, substeps, population),
                                              "per control step": _bare_case(model, substeps, flight.substeps,
                                                                             population),
                                              "per substep": _bare_case(model, substeps, 1, population)}
    failures: dict[str, int] = {}
    identical: dict[str, bool] = {}
    twists: dict[str, NDArray[np.float64]] = {}
    flown: dict[str, Evaluation] = {}
    for name, simulator in simulators.items():
        cases[name] = functools.partial(simulator.evaluate, genomes, early_stop=False)
        drag = _drag_of(name)
        if drag == name:  # the control step in C, perhaps inside MuJoCo's calls: not replayable
            flown[name] = simulator.evaluate(genomes, early_stop=False)  # also a warm-up
            failures[name] = int(flown[name].failed.sum())
            continue
        # numpy's loop, a call a control step (after its drag's C loop): the replay of both
        calls, twists[drag], evaluation = _record(simulator, genomes)  # also a warm-up
        failures[name] = int(evaluation.failed.sum())
        identical[drag] = all(np.array_equal(getattr(evaluation, field), getattr(flown[drag], field))
                              for field in ("fitness", "failed", "steps", "closest"))
        replay, identical[name] = _replay_case(simulator, calls, simulator.air.model)
        if simulator.air.compiled:  # its flights stepped bare: on the model without the drag table
            replay = _replay_case(simulator, calls, model)[0]
        cases[f"{drag} replayed"] = replay
    times = _interleaved(cases, size.rounds)
    median = {name: statistics.median(values) for name, values in times.items()}

    print("Bare mujoco.batch.Batch stepping, constant ctrl, nothing bound but ctrl:")
    for name, chunk in ((BARE, substeps), ("per control step", flight.substeps), ("per substep", 1)):
        print(f"  {name:<18} nstep={chunk:<5} {median[name]:7.3f} s  "
              f"{_per_substep(median[name], population, substeps)}  ÷ one call {_ratio(times, name, BARE):4.2f}")
    print("\nFull generation (FlightSimulator.evaluate, early_stop=False), paper preset, genomes "
          f"U(±{settings.evolution.initial_range:g}), seed {SEED}; 'replayed': the same flights' ctrl and "
          "xfrc_applied fed to a bare batch in the same step() calls (bit-identical physics, no Python);\n"
          "compiled kernel: drag 'substep', kernel 'compiled' (the drag inside MuJoCo's step at every RK4 stage, "
          "with the control step in C inside MuJoCo's step, one step() call per "
          f"{compiled_control.INSIDE_CHUNK} control steps), replayed: its ctrl on the model without its drag table "
          "(MuJoCo alone); 'numpy loop': numpy's control step, between MuJoCo's calls, whose calls are replayed:")
    for name, simulator in simulators.items():
        drag = _drag_of(name)
        replayed = f"{drag} replayed"
        label = ("compiled kernel" if simulator.air.compiled else f"drag {drag}") + \
            (", control step in C" if simulator.control == "compiled" else ", numpy loop")
        print(f"  {label:<36} {median[name]:7.3f} s  {_per_substep(median[name], population, substeps)}  "
              f"÷ bare {_judged(times, name, BARE)}  ÷ its flights stepped bare {_judged(times, name, replayed)}"
              f"  failed creatures {failures[name]}")
        same = "yes" if identical[name] else "NO"
        if drag == name:
            print(f"    the same flights as numpy's loop: {same}")
            continue
        note = f"no drag; with the table: bit-identical {same}" if simulator.air.compiled else f"bit-identical: {same}"
        print(f"    replayed {median[replayed]:7.3f} s  {_per_substep(median[replayed], population, substeps)}  "
              f"÷ bare {_ratio(times, replayed, BARE):4.2f}  ({note})")
    if refusal is None:
        print(f"  compiled kernel ÷ drag substep (numpy) {_ratio(times, 'compiled', 'substep'):4.2f}")
    else:
        print(f"  no compiled kernel: {refusal}")

    if size.details:
        bare_calls = {name: median["per substep" if _drag_of(name) == "substep" else "per control step"]
                      for name in simulators}
        replays = {name: median[f"{_drag_of(name)} replayed"] for name in simulators}
        _profile(simulators, genomes, median[BARE], bare_calls, replays)
        _triangle_scaling(spec, settings, model, twists["substep"], size.quick)
    generation = list(times)
    groups = {"generation": generation, "presets": _preset_costs(size, refusal is None, times)}
    accuracy = _accuracy() if refusal is None and size.details else None
    load_at_end = os.getloadavg()[0]
    print(f"\nload average {load_at_end:.1f} at the end")
    ratios = {key: _ratio(times, case, divisor) if case in times and divisor in times else None
              for key, (case, divisor) in RATIOS.items()}
    kernel = compiled_aero.load() if refusal is None else None
    result = {
        "format": 1, "date": started.isoformat(timespec="seconds"), "size": dataclasses.asdict(size),
        "setup": {"creature": "paper", "triangles": spec.triangle_count, "preset": "paper", "seed": SEED,
                  "population": population, "duration": flight.duration, "substeps": substeps},
        "machine": {**_machine(), "batch_threads": threads, "load_average": [load_at_start, load_at_end]},
        "mujoco": mujoco.__version__, "numpy": np.__version__,
        "kernel": {"description": compiled_aero.description(), "unavailable": refusal,
                   "library": None if kernel is None else kernel.path.name,
                   "vector_width": None if kernel is None else kernel.vector_width},
        "medians": {name: statistics.median(values) for name, values in times.items()},
        "times": times, "groups": groups, "ratios": ratios,
        "ratio_definitions": {key: list(definition) for key, definition in RATIOS.items()},
        "targets": {key: {"at_most": target, "met": _met(ratios[key], target)} for key, target in TARGETS.items()},
        "failed_creatures": failures, "bit_identical_replays": identical, "accuracy": accuracy,
    }
    if json_path is not None:
        json_path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        print(f"Written {json_path}")
    return result


def _accuracy() -> dict[str, dict[str, dict[str, float]]]:
    """Each drag rule's head error against a 32-substep flight (drag_accuracy.py), after one
    control step and after half a second, for the default and natural presets; printed, and
    {preset: {"<duration> s": {rule: median and largest error, m}}} for the JSON."""
    print(f"\nAccuracy: the head's distance from the same flight at {drag_accuracy.REFERENCE_SUBSTEPS} substeps "
          f"on the compiled kernel ({ACCURACY_GENOMES} genomes U(±{ACCURACY_SPREAD:g}), the floor off), "
          "median and largest over the genomes, mm:")
    result: dict[str, dict[str, dict[str, float]]] = {}
    for name in ("default", "natural"):
        settings = presets.settings(name)
        spec = build_creature(paper_rig(), settings.creature)
        genomes = np.random.default_rng(SEED).uniform(-ACCURACY_SPREAD, ACCURACY_SPREAD,
                                                      (ACCURACY_GENOMES, controller.genes(settings.flight)))
        result[name] = {}
        for duration in (settings.flight.control_step, 0.5):
            errors = drag_accuracy.head_errors(spec, settings.flight, genomes, duration)
            result[name][f"{duration:.4g} s"] = {f"{rule} {kind}": float(value) for rule, error in errors.items()
                                                 for kind, value in (("median", np.median(error)),
                                                                     ("largest", error.max()))}
            print(f"  {name:<8} after {duration:6.4f} s: " + ", ".join(
                f"{rule} {1000 * np.median(error):.3f} / {1000 * error.max():.3f}" for rule, error in errors.items()))
    return result


def _shortened(settings: presets.RunSettings, size: BenchSize) -> presets.RunSettings:
    return settings if size.duration is None else settings.replace("flight", duration=size.duration)


def _machine() -> dict[str, Any]:
    """The CPU's model (from /proc/cpuinfo where there is one) and how many threads it runs."""
    try:
        lines = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        lines = []
    models = [line.split(":", 1)[1].strip() for line in lines if line.startswith("model name") and ":" in line]
    return {"cpu": models[0] if models else platform.processor() or None, "threads": os.cpu_count(),
            "platform": platform.platform(), "python": platform.python_version()}


def _preset_costs(size: BenchSize, compiled: bool, times: dict[str, list[float]]) -> list[str]:
    """A whole generation of each preset on its own paper creature (every flight of every genome:
    EvolutionSettings.flights_per_genome), all flying the whole duration; their times go into
    `times`, and their names are returned."""
    cases: dict[str, Callable[[], object]] = {}
    compared: dict[str, tuple[presets.RunSettings, CreatureSpec]] = {}
    for name, (preset, changes, control) in COMPARED_PRESETS.items():
        if changes.get("kernel") == "compiled" and not compiled:
            continue
        settings = _shortened(presets.settings(preset), size).replace("flight", **changes)
        creature = build_creature(paper_rig(), settings.creature)
        compared[name] = settings, creature
        trials = Trials(creature, settings, SEED, size.population, control=control)
        cases[name] = functools.partial(trials.evaluate, _genomes(settings, size.population), early_stop=False)
        cases[name]()  # a warm-up
    measured = _interleaved(cases, size.rounds)
    times.update(measured)
    first = next(iter(cases))
    print(f"\nA generation of each preset (Trials.evaluate, early_stop=False, {size.population} genomes "
          f"U(±initial_range), seed {SEED}, each flying its preset's flights_per_genome; natural on either "
          f"kernel), medians of {size.rounds} interleaved rounds:")
    for name in cases:
        print(f"  {name:<17} {statistics.median(times[name]):7.3f} s  ÷ {first} {_judged(times, name, first)}")
    if size.details:
        for name in cases:
            _gait_search_cost(name, *compared[name], statistics.median(times[name]))
    return list(cases)


def _gait_search_cost(name: str, settings: presets.RunSettings, creature: CreatureSpec, generation: float) -> None:
    """What a preset's gait search (EvolutionSettings.gait_seeds) adds, once, to a run."""
    if not settings.evolution.gait_seeds:
        return
    started = time.perf_counter()
    wingbeats = settings.evolution.gait_wingbeats
    search_gaits(creature, settings.flight, wingbeats).best(settings.evolution.gait_seeds)
    spent = time.perf_counter() - started
    print(f"  {name}'s gait search, once a run ({len(grid_gaits(wingbeats)):,} fixed wingbeats, each flown until it "
          f"falls, as a run flies them): {spent:.3f} s, {spent / generation:.1f} of its generations above")


def _ratio(times: Mapping[str, Sequence[float]], case: str, divisor: str) -> float:
    """The median over rounds of the round's ratio of two cases timed in the same rounds."""
    return statistics.median(a / b for a, b in zip(times[case], times[divisor], strict=True))


def _judged(times: Mapping[str, Sequence[float]], case: str, divisor: str) -> str:
    """The ratio, and its verdict where TARGETS has a target for it."""
    ratio = _ratio(times, case, divisor)
    key = next((key for key in TARGETS if RATIOS[key] == (case, divisor)), None)
    if key is None:
        return f"{ratio:4.2f}"
    return f"{ratio:4.2f} (target ≤ {TARGETS[key]:g}: {'ok' if ratio <= TARGETS[key] else 'over'})"


def _met(ratio: float | None, target: float) -> bool | None:
    return None if ratio is None else ratio <= target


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
            every: int = 100) -> tuple[list[_StepCall], NDArray[np.float64], Evaluation]:
    """One generation's step() calls with the ctrl and xfrc_applied each started from, body
    twists met in flight by creatures that did not fail (every `every`-th call, for the panel
    errors: a state blowing up would swamp them) and the generation's Evaluation."""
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
        evaluation = simulator.evaluate(genomes, early_stop=False)
    finally:
        del air.batch.step
    twists = np.concatenate([twist[~evaluation.failed[ids]] for ids, twist in samples]) if samples \
        else np.empty((0, len(air.bodies), 6))  # a flight shorter than `every` calls
    return calls, twists, evaluation


def _drag_of(variant: str) -> str:
    """The DRAGS name of a VARIANTS name."""
    return variant.removesuffix(NUMPY_LOOP)


def _replay_case(simulator: FlightSimulator, calls: list[_StepCall],
                 model: mujoco.MjModel) -> tuple[Callable[[], None], bool]:
    """The recorded flights on a bare batch of `model`, and whether they end where the
    simulator's did (on its own model they should, bit for bit: same model, same inputs).
    Flights under the compiled kernel wrote no xfrc_applied: only their ctrl is fed."""
    batch = mujoco.batch.Batch(model, simulator.capacity, 0, persistent=True)
    ctrl, xfrc, qpos = batch.bind("ctrl"), batch.bind("xfrc_applied"), batch.bind("qpos")
    forces = not simulator.air.compiled

    def fly() -> None:
        batch.reset(stage=VELOCITY_STAGE)
        xfrc[:] = 0.0
        for ids, controls, applied, nstep in calls:
            ctrl[ids] = controls
            if forces:
                xfrc[ids] = applied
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
    """Where a generation's time goes beyond bare physics, held and per-substep drag and the
    compiled kernel side by side.

    bare_calls: bare stepping in the calls each variant makes (nstep=4 or 1); replays: its
    flights replayed in those calls (the compiled kernel's without its drag, which is
    therefore in its step() beyond the replay).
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
    wrapped = {(controller.Network, "outputs"): "network", (compiled_control.CompiledLoop, "control"): "c",
               (compiled_control.CompiledLoop, "score"): "c", (compiled_control.CompiledLoop, "settle"): "c"}
    originals = {place: getattr(*place) for place in wrapped}
    for (owner, attribute), timer in wrapped.items():
        setattr(owner, attribute, timers.wrap(timer, originals[owner, attribute]))
    try:
        total = _timed(functools.partial(simulator.evaluate, genomes, early_stop=False))
    finally:
        for (owner, attribute), original in originals.items():
            setattr(owner, attribute, original)
        del air.batch.step, air.drag.wrenches, air.apply_drag, air.warnings, simulator._inputs
    seconds = timers.seconds
    timed = ("step", "apply_drag", "network", "inputs", "warnings", "c")
    return [("bare physics (constant ctrl, one step() call)", physics),
            ("step() call overhead (bare in the generation's calls, minus the above)", bare_calls - physics),
            ("flapping flights' dearer physics (replayed, minus the above)", replay - bare_calls),
            ("step() beyond its replay (compiled: its drag; caches, one run's noise)", seconds["step"] - replay),
            ("drag wrenches (NumpyDrag)", seconds["wrenches"]),
            ("drag gathers, rotation to world, scatter (rest of apply_drag)",
             seconds["apply_drag"] - seconds["wrenches"]),
            ("network (Network.outputs)", seconds["network"]),
            ("network inputs (FlightSimulator._inputs)", seconds["inputs"]),
            ("warning counters", seconds["warnings"]),
            ("control step in C between calls (CompiledLoop.control, .score, .settle; inside: in step())",
             seconds["c"]),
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
