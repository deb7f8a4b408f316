"""Evolution runs on real MuJoCo: determinism, exact resume, replay, failure scoring, the CLI."""

import csv
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from flap_addon import cli, presets
from flap_addon.errors import SettingError
from flap_addon.evolution import run as evolution
from flap_addon.evolution.history import HISTORY_COLUMNS
from flap_addon.evolution.run import EvolutionRun, builtin_creature
from flap_addon.flight.aero_batch import RECENT_MUJOCO_WARNINGS
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.study import replay

ROOT = Path(__file__).resolve().parents[2]
# Small and short: 8 creatures flying 2 s each.
SMALL = presets.settings("quick").replace("evolution", population=8).replace("flight", duration=2.0)


@pytest.fixture(scope="module")
def spec():
    return builtin_creature(SMALL)


def history_rows(directory):
    """history.csv without the wall-time column."""
    with open(Path(directory) / "history.csv", newline="") as stream:
        rows = list(csv.reader(stream))
    assert tuple(rows[0]) == HISTORY_COLUMNS
    seconds = rows[0].index("seconds")
    return [row[:seconds] + row[seconds + 1:] for row in rows]


def checkpoint(directory):
    with np.load(Path(directory) / "checkpoint.npz", allow_pickle=False) as data:
        header = json.loads(str(data["header"]))
        return header, {key: data[key].copy() for key in data.files if key != "header"}


def champion(directory):
    return json.loads((Path(directory) / "champion.json").read_text())


def assert_same_run(a, b):
    """Two run directories hold the same evolution (wall times aside)."""
    assert history_rows(a) == history_rows(b)
    ca, cb = champion(a), champion(b)
    assert ca["genome"] == cb["genome"] and ca["fitness"] == cb["fitness"]
    assert {k: v for k, v in ca.items() if k != "versions"} == {k: v for k, v in cb.items() if k != "versions"}
    (ha, xa), (hb, xb) = checkpoint(a), checkpoint(b)
    assert ha["ga"] == hb["ga"]  # generation and the generator's state
    assert xa.keys() == xb.keys()
    for key in xa:
        assert xa[key].tobytes() == xb[key].tobytes(), key


def evolve(directory, spec, generations, seed=5, threads=1, settings=SMALL):
    run = EvolutionRun.start(directory, spec, settings, seed, threads=threads)
    for _ in range(generations):
        run.step()
    return run


@pytest.fixture(scope="module")
def small_run(tmp_path_factory, spec):
    """Three generations of a small run, shared by the replay tests (read only)."""
    directory = tmp_path_factory.mktemp("run")
    evolve(directory, spec, 3, seed=2)
    return directory


# --- determinism and resume -------------------------------------------------------------

def test_same_seed_same_run_on_one_or_two_threads(tmp_path, spec):
    one = evolve(tmp_path / "one", spec, 3, threads=1)
    two = evolve(tmp_path / "two", spec, 3, threads=2)
    assert_same_run(tmp_path / "one", tmp_path / "two")
    assert one.champion.fitness == two.champion.fitness
    assert len(history_rows(tmp_path / "one")) == 4
    # and the seed matters: another seed is another evolution
    evolve(tmp_path / "other", spec, 1, seed=6)
    assert history_rows(tmp_path / "other")[1] != history_rows(tmp_path / "one")[1]


def test_re_evaluating_the_elites_changes_nothing_but_the_cost(tmp_path, spec):
    """Evaluation is deterministic: an elite flown again scores what it scored (the GA
    tuning experiment of docs/reproduction.md leaves this setting out for that reason)."""
    kept = evolve(tmp_path / "kept", spec, 3)
    again = evolve(tmp_path / "again", spec, 3, settings=SMALL.replace("evolution", reevaluate_elites=True))
    def scores(directory):  # airborne and closest count the creatures flown: the elites too, flown again
        with open(directory / "history.csv", newline="") as stream:
            return [(row["best"], row["mean"], row["worst"], row["champion_airborne"]) for row in csv.DictReader(stream)]

    assert scores(tmp_path / "kept") == scores(tmp_path / "again")
    assert kept.champion.fitness == again.champion.fitness
    assert np.array_equal(kept.ga.population, again.ga.population)


def test_resume_gives_the_unbroken_run(tmp_path, spec):
    evolve(tmp_path / "unbroken", spec, 3)
    evolve(tmp_path / "broken", spec, 1)
    run = EvolutionRun.resume(tmp_path / "broken", threads=1)
    assert run.generation == 1 and len(run.history) == 1
    while run.generation < 3:
        run.step()
    assert_same_run(tmp_path / "unbroken", tmp_path / "broken")

    evolve(tmp_path / "cli", spec, 1)
    done = subprocess.run([sys.executable, "-m", "flap_addon", "evolve", "--resume", "--generations", "3",
                           "--out", str(tmp_path / "cli"), "--threads", "1"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "Resuming" in done.stdout and "at generation 1" in done.stdout
    assert [line.split()[1] for line in done.stdout.splitlines() if line.startswith("generation")] == ["1", "2"]
    assert_same_run(tmp_path / "unbroken", tmp_path / "cli")


def test_an_interrupted_write_leaves_the_last_checkpoint(tmp_path, spec, monkeypatch):
    evolve(tmp_path / "unbroken", spec, 3)
    run = evolve(tmp_path / "cut", spec, 1)
    before = (tmp_path / "cut" / "checkpoint.npz").read_bytes()
    (tmp_path / "cut" / "checkpoint.npz.partial").write_bytes(b"PK\x03\x04 stale half of a zip")
    (tmp_path / "cut" / "history.csv.partial").write_text("generation,best\n0,")

    def dies_half_way(stream, **arrays):
        stream.write(b"PK\x03\x04 half a checkpoint")
        raise OSError("No space left on device")

    monkeypatch.setattr(evolution.np, "savez", dies_half_way)
    with pytest.raises(OSError, match="No space left"):
        run.step()  # generation 1 flown, its save interrupted
    monkeypatch.undo()
    assert (tmp_path / "cut" / "checkpoint.npz").read_bytes() == before
    assert len(history_rows(tmp_path / "cut")) == 2  # header and generation 0
    run = EvolutionRun.resume(tmp_path / "cut", threads=1)
    assert run.generation == 1
    while run.generation < 3:
        run.step()
    assert_same_run(tmp_path / "unbroken", tmp_path / "cut")


def test_a_directory_without_a_run_cannot_be_resumed(tmp_path):
    with pytest.raises(SettingError, match="No run to resume in .*no checkpoint.npz"):
        EvolutionRun.resume(tmp_path)


def test_the_same_genomes_score_the_same_alone_together_and_every_time(spec):
    """What determinism, resume and replay rest on, tested where chaos magnifies any
    difference: random controllers flying 5 s, some of them tumbling."""
    settings = presets.settings("quick")
    genomes = np.random.default_rng(8).uniform(-3, 3, (40, 418))
    together = FlightSimulator(spec, settings.flight, 40, threads=2)
    first = together.evaluate(genomes)
    assert together.evaluate(genomes).fitness.tobytes() == first.fitness.tobytes()
    # alone: the ones that flew the whole 5 s (the long flights, where chaos has time to act)
    long = np.flatnonzero(first.airborne)[:8]
    assert len(long) >= 3
    alone = FlightSimulator(spec, settings.flight, 1, threads=1)
    assert np.array([alone.evaluate(genomes[i]).fitness[0] for i in long]).tobytes() == first.fitness[long].tobytes()
    part = FlightSimulator(spec, settings.flight, 40, threads=1).evaluate(genomes[::5]).fitness
    assert part.tobytes() == first.fitness[::5].tobytes()


# --- replay ---------------------------------------------------------------------------------

def test_replay_gives_the_recorded_fitness(small_run):
    recorded = champion(small_run)
    record, flown = replay.replay(small_run)
    assert record.genome.tolist() == recorded["genome"]
    assert float(flown.fitness[0]) == recorded["fitness"]
    assert math.isfinite(recorded["fitness"])
    assert "the same as recorded" in replay.describe(record, flown)


def test_replay_of_a_chaotic_champion_is_exact(tmp_path, spec):
    settings = presets.settings("quick")  # 16 creatures, 5 s
    simulator = FlightSimulator(spec, settings.flight, 40, threads=2)
    genomes = np.random.default_rng(1).uniform(-3, 3, (40, 418))
    base = simulator.evaluate(genomes)
    nudged = simulator.evaluate(genomes + 1e-9)
    change = np.abs(nudged.fitness - base.fitness) / np.abs(base.fitness)
    change[~(np.isfinite(change) & base.airborne)] = 0
    chaotic = int(np.argmax(change))
    # A 1e-9 nudge of every gene moves this creature's fitness by more than 5%: chaos.
    assert change[chaotic] > 0.05
    order = np.argsort(np.where(np.isfinite(base.fitness), base.fitness, np.inf), kind="stable")
    others = order[:15]  # the 15 lowest scores, all well below the chaotic one's
    assert chaotic not in others and base.fitness[others].max() < 0.9 * base.fitness[chaotic]
    population = np.vstack([genomes[others[:7]], genomes[chaotic], genomes[others[7:]]])
    run = EvolutionRun.start(tmp_path, spec, settings, seed=0, threads=2)
    run.ga.population = population
    run.step()  # flown among 15 others, on two threads
    assert run.champion.genome.tobytes() == genomes[chaotic].tobytes()
    record, flown = replay.replay(tmp_path)  # flown alone, on one thread
    assert float(flown.fitness[0]) == record.fitness == run.champion.fitness


def test_replay_with_other_drag(small_run):
    recorded = champion(small_run)["fitness"]
    assert SMALL.flight.drag == "substep"
    held = float(replay.replay(small_run, drag="held")[1].fitness[0])
    assert held != recorded and math.isfinite(held)
    assert float(replay.replay(small_run, drag="substep")[1].fitness[0]) == recorded
    thin = float(replay.replay(small_run, drag_coefficient=0.3)[1].fitness[0])
    assert thin != recorded and math.isfinite(thin)


def read_trace(path):
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float)


def test_the_trace_has_the_promised_columns(small_run, tmp_path):
    record, flown = replay.replay(small_run)
    header, table = read_trace(replay.write_trace(flown, tmp_path / "trace.csv"))
    promised = ["time", "head_x", "head_y", "head_z", "com_x", "com_y", "com_z",
                "target_right_flap", "target_left_flap", "target_right_feather", "target_left_feather",
                "right_flap", "left_flap", "right_feather", "left_feather", "fitness"]
    assert all(name in header for name in promised)
    assert header[0] == "time" and header[-1] == "fitness"
    assert {"body_qw", "body_qx", "body_qy", "body_qz"} <= set(header)  # the torso's orientation
    assert len(header) == len(set(header)) == table.shape[1]
    column = {name: table[:, header.index(name)] for name in header}
    steps = int(flown.steps[0])
    # a row per control step flown (a fall's last row is the step that reached the floor)
    assert len(table) == (steps if flown.airborne[0] else steps + 1)
    np.testing.assert_allclose(column["time"], np.arange(1, len(table) + 1) / 60, rtol=1e-12)
    assert column["fitness"][-1] == record.fitness
    assert column["head_z"][0] == pytest.approx(20.0, abs=0.1)
    quaternion = np.column_stack([column[f"body_q{c}"] for c in "wxyz"])
    np.testing.assert_allclose(np.linalg.norm(quaternion, axis=1), 1.0, rtol=1e-9)
    # the whole creature's centre of mass sits between head and tail, near the torso
    head = np.column_stack([column[f"head_{c}"] for c in "xyz"])
    com = np.column_stack([column[f"com_{c}"] for c in "xyz"])
    assert (np.linalg.norm(head - com, axis=1) < 1.5).all()
    # actual wing angles stay within the joint ranges; targets within the amplitudes
    assert (np.abs(column["right_flap"]) <= math.pi / 2 + 1e-6).all()
    assert (np.abs(column["target_right_flap"]) <= 4 * math.pi / 9).all()


# --- failures and the floor -----------------------------------------------------------------

def test_nan_controls_and_unstable_simulations_score_worst(spec):
    genomes = np.random.default_rng(3).uniform(-1, 1, (3, 418))
    healthy = FlightSimulator(spec, SMALL.flight, 3, threads=1).evaluate(genomes)
    assert np.isfinite(healthy.fitness).all() and not healthy.failed.any()

    with_nan = genomes.copy()
    with_nan[1, 5] = np.nan  # one weight: every output nan, so nan controls
    flown = FlightSimulator(spec, SMALL.flight, 3, threads=1).evaluate(with_nan)
    assert flown.failed.tolist() == [False, True, False]
    assert flown.fitness[1] == -math.inf
    assert flown.fitness[[0, 2]].tolist() == healthy.fitness[[0, 2]].tolist()  # the others fly on

    # Servos 100 times stiffer than the explicit step can take: MuJoCo finds the state
    # unstable and resets it (the creature would reappear at its start and fly on).
    stiff = dataclasses.replace(spec, servos=tuple(dataclasses.replace(s, kp=100 * s.kp) for s in spec.servos))
    simulator = FlightSimulator(stiff, SMALL.flight, 3, threads=1)
    RECENT_MUJOCO_WARNINGS.clear()
    flown = simulator.evaluate(genomes)
    assert (simulator.air.warnings(np.arange(3)) > 0).all()  # MuJoCo counted the resets
    assert any("unstable" in message for message in RECENT_MUJOCO_WARNINGS)
    assert flown.failed.all() and (flown.fitness == -math.inf).all()
    assert (flown.steps < 5).all()  # the evaluation stopped at the reset


def test_failures_are_counted_and_the_run_goes_on(tmp_path):
    # Without rotor inertia on the wing joints, and with the cheaper implicitfast step,
    # the simulation cannot take a wild controller (build.py): a genome of range 10
    # blows this creature up within a few steps, and MuJoCo resets it. Genes of range 1
    # fly it without failing.
    settings = (SMALL.replace("creature", servo_armature=0.0).replace("flight", integrator="implicitfast")
                .replace("evolution", initial_range=1.0))
    spec = builtin_creature(settings)
    probe = FlightSimulator(spec, settings.flight, 40, threads=2)
    candidates = np.random.default_rng(4).uniform(-10, 10, (40, 418))
    flown = probe.evaluate(candidates)
    reset = np.flatnonzero(flown.failed & (probe.air.warnings(np.arange(40)) > 0) & (flown.steps < 20))
    assert len(reset)
    blows_up = candidates[reset[0]]

    run = EvolutionRun.start(tmp_path, spec, settings, seed=1, threads=1)
    run.ga.population[2] = np.nan
    run.ga.population[5] = blows_up
    scored = []
    tell = run.ga.tell

    def tell_and_keep(fitness):  # what each generation scored, kept for the checks below
        result = tell(fitness)
        scored.append(result[1])
        return result

    run.ga.tell = tell_and_keep
    first = run.step()
    assert scored[0][2] == scored[0][5] == -math.inf
    assert np.isfinite(np.delete(scored[0], [2, 5])).all()  # U(±1) genes fly without failing
    assert first.failures == 2
    finite = np.delete(scored[0], [2, 5])
    assert (first.mean, first.worst, first.best) == (float(finite.mean()), float(finite.min()), float(finite.max()))
    second = run.step()  # and the run goes on
    assert second.generation == 1 and second.failures == int(np.isinf(scored[1]).sum())
    assert math.isfinite(run.champion.fitness)
    assert history_rows(tmp_path)[1][HISTORY_COLUMNS.index("failures") - 1] == "2"


def test_the_flight_ends_at_the_floor_and_the_sum_so_far_counts(spec):
    flight = SMALL.replace("flight", duration=4.0).flight
    simulator = FlightSimulator(spec, flight, 8, threads=1)
    genomes = np.random.default_rng(5).uniform(-1, 1, (8, 418))
    result = simulator.evaluate(genomes, trace=True)
    fell = np.flatnonzero(~result.failed & ~result.airborne)
    assert len(fell)
    creature = int(fell[0])
    steps = int(result.steps[creature])
    heads = result.trace["head"][:, creature]
    assert heads[steps, 2] <= 10.0 < heads[:steps, 2].min()  # the step that reached the floor was the last
    assert (result.trace["fitness"][steps:, creature] == result.fitness[creature]).all()

    # Fly the same controls again, in the same kind of batch, and add up eq. (10) by hand.
    model = simulator.air.model
    head = model.body("head").id
    servos = [model.actuator(name).id for name in ("wing_right_flap", "wing_left_flap",
                                                   "wing_right_feather", "wing_left_feather")]
    air, rows = simulator.air, np.array([0])
    air.reset(rows)
    forward = air.xmat[0, head].reshape(3, 3)[:, 0]  # the head's x axis, which the fitness calls forward
    tail_to_head = air.xipos[0, head] - air.xipos[0, model.body("tail").id]
    assert forward @ tail_to_head / np.linalg.norm(tail_to_head) > 0.95  # at the start: it is forward
    target, total = (40.0, 40.0, 40.0), 0.0
    for step in range(steps + 1):
        air.ctrl[0, servos] = result.trace["target_angles"][step, creature]
        air.advance(rows)
        x, y, z = (float(v) for v in air.xipos[0, head])
        assert (x, y, z) == tuple(heads[step])
        if z <= 10.0:
            break
        to = (target[0] - x, target[1] - y, target[2] - z)
        d = math.sqrt(to[0] ** 2 + to[1] ** 2 + to[2] ** 2)
        forward = air.xmat[0, head].reshape(3, 3)[:, 0]
        g = sum(float(forward[i]) * to[i] for i in range(3)) / d
        total += 900 / (1 + d * d) + math.copysign(g * g, g)
    assert step == steps
    assert result.fitness[creature] == pytest.approx(total, rel=1e-12)
    # Without the stop the creature keeps scoring below the floor.
    longer = simulator.evaluate(genomes, early_stop=False)
    assert longer.fitness[creature] != result.fitness[creature]


# --- command line ---------------------------------------------------------------------------

def flap(*arguments, timeout=120):
    return subprocess.run([sys.executable, "-m", "flap_addon", *map(str, arguments)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_command_line_evolve_and_replay(tmp_path, capsys):
    out = tmp_path / "run"
    done = flap("evolve", "--preset", "quick", "--generations", 2, "--seed", 3, "--out", out)
    assert done.returncode == 0, done.stderr
    lines = [line.split() for line in done.stdout.splitlines() if line.startswith("generation")]
    assert [line[1] for line in lines] == ["0", "1"]
    for line in lines:
        assert (line[0], line[2], line[4], line[6], line[9], line[10]) == (
            "generation", "best", "mean", "worst", "s", "failures")
        best, mean, worst = float(line[3]), float(line[5]), float(line[7])
        assert best >= mean >= worst and float(line[8]) > 0 and int(line[11]) >= 0
    assert "Champion: fitness" in done.stdout

    history = history_rows(out)
    with open(out / "history.csv", newline="") as stream:
        table = list(csv.DictReader(stream))
    assert [row["generation"] for row in table] == ["0", "1"] and len(history) == 3
    for row, line in zip(table, lines):
        assert f"{float(row['best']):.1f}" == line[3] and row["failures"] == line[11]
        assert float(row["seconds"]) > 0
    record = champion(out)
    assert len(record["genome"]) == 418 and record["fitness"] == max(float(r["best"]) for r in table)
    assert presets.RunSettings.from_dict(record["settings"]) == presets.settings("quick")
    assert record["seed"] == 3
    assert record["versions"] == {"flap": "0.1.0", "mujoco": mujoco.__version__, "numpy": np.__version__}
    header, _ = checkpoint(out)
    assert header["ga"]["generation"] == 2 and header["seed"] == 3

    again = flap("evolve", "--preset", "quick", "--generations", 2, "--seed", 3, "--out", out)
    assert again.returncode == 2
    assert "already holds a run: pass --resume" in again.stderr and not again.stdout.count("generation ")
    assert history_rows(out) == history  # untouched
    assert cli.main(["evolve", "--resume", "--generations", "3", "--out", str(out), "--target", "1", "2", "3"]) == 2
    assert cli.main(["evolve", "--resume", "--generations", "3", "--out", str(out), "--seed", "4"]) == 2
    assert cli.main(["evolve", "--resume", "--generations", "3", "--out", str(out), "--preset", "paper"]) == 2
    assert cli.main(["evolve", "--resume", "--generations", "3", "--out", str(tmp_path / "none")]) == 2
    refused = capsys.readouterr().err.splitlines()
    assert all(line.startswith("flap: --resume continues a run with its own creature, settings and seed")
               for line in refused[:3])
    assert refused[3].startswith("flap: No run to resume in")
    assert history_rows(out) == history  # refused resumes change nothing
    assert history_rows(out) == history

    trace = tmp_path / "trace.csv"
    shown = flap("replay", out, "--out", trace)
    assert shown.returncode == 0, shown.stderr
    assert "the same as recorded" in shown.stdout
    header, table = read_trace(trace)
    assert table[-1, header.index("fitness")] == record["fitness"]
    assert header == list(replay.TRACE_COLUMNS)
