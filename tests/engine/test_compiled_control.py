"""The control step in C (flight/compiled_control.py, kernel/control_kernel.c) against numpy's.

Every loop must fly the same bits, or champions evolved under one would not replay under
another: between MuJoCo's calls (numpy's drag) and inside MuJoCo's step (the compiled drag),
every controller and option, integrators, deaths, explosions and non-finite controls, a rig,
batch subsets; numpy's sum order; one batch call per INSIDE_CHUNK control steps; and the
slower ways where someone else's control callback holds MuJoCo's place, the library cannot
run or the flight does not fit the C loop's buffers. Built by `make kernel` before the tests.
"""

import ctypes
import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from flap_addon.creature.build import build_creature
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.creature.spec import CreatureSpec
from flap_addon.flight import compiled_aero, compiled_control, controller
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.presets import settings as preset_settings
from tests.engine.test_compiled_aero import no_kernel, unloaded  # noqa: F401  (fixtures)

ROOT = Path(__file__).resolve().parents[2]
DURATION = 3.0  # s: long enough for creatures to fall, fail and explode


@pytest.fixture(scope="module")
def paper():
    return build_creature(paper_rig())


def flights():
    """(id, flight settings) covering every branch of the control step."""
    natural = preset_settings("natural").flight
    paper = preset_settings("paper").flight
    return {
        "paper": paper,
        "paper-compiled": dataclasses.replace(paper, drag="substep", kernel="compiled"),
        "natural": natural,
        "natural-implicitfast": dataclasses.replace(natural, integrator="implicitfast"),
        "natural-held-numpy": dataclasses.replace(natural, drag="held", kernel="numpy"),
        "natural-steady-no-early-stop": dataclasses.replace(natural, steady_rate=2.0),
        "modulated": dataclasses.replace(paper, controller="modulated"),
        "modulated-steered-range": dataclasses.replace(natural, controller="modulated", wingbeat_range=(0.5, 2.0)),
        "mirrored-unsteered": dataclasses.replace(natural, steering_offsets=False, objective="approach"),
        "reflexes-tilt-roll": dataclasses.replace(paper, roll_reflex=0.6, pitch_reflex=-0.4, reflex_lead=0.05,
                                                  tilt_limit=90.0, roll_input=True),
        "rates-no-roll": dataclasses.replace(paper, rate_inputs=True, hidden_units=7),
        "reflexes-tilt-rates-compiled": dataclasses.replace(paper, drag="substep", kernel="compiled", roll_reflex=0.6,
                                                            pitch_reflex=-0.4, tilt_limit=90.0, rate_inputs=True),
    }


def genomes_for(flight, rng, count=24):
    """Calm and wild genomes, one not finite: some fly, some fall, fail or explode."""
    genomes = rng.uniform(-1.0, 1.0, (count, controller.genes(flight)))
    genomes[count // 2:] *= 25.0
    genomes[-1, 3] = np.nan
    return genomes


def fly_both(spec, flight, genomes, **evaluate):
    """The Evaluation, the batch's final qpos and its step() calls under each loop."""
    results = {}
    for control in ("numpy", "auto"):
        simulator = FlightSimulator(spec, flight, len(genomes), threads=1, control=control)
        calls = counting_steps(simulator)
        results[simulator.control] = (simulator.evaluate(genomes, **evaluate),
                                      simulator.air.qpos[:len(genomes)].copy(), calls)
    return results["numpy"], results["compiled"]


def counting_steps(simulator):
    """A list that gets every step() call's nstep, as the simulator's batch makes them."""
    calls, step = [], simulator.air.batch.step
    simulator.air.batch.step = lambda *args, **kwargs: (calls.append(kwargs["nstep"]), step(*args, **kwargs))[1]
    return calls


def assert_same_flights(numpy_side, compiled_side, early_stop=True):
    """Every result equal, and the end state of each creature that flew to the end (one that
    stopped flies on unseen to the end of its call inside MuJoCo's step)."""
    (expected, expected_qpos, _), (got, got_qpos, _) = numpy_side, compiled_side
    for field in ("fitness", "failed", "exploded", "steps", "closest"):
        np.testing.assert_array_equal(getattr(got, field), getattr(expected, field), err_msg=field)
    whole = ~expected.failed & (expected.airborne if early_stop else True)
    np.testing.assert_array_equal(got_qpos[whole], expected_qpos[whole])


@pytest.mark.parametrize("name", list(flights()))
def test_the_compiled_step_flies_numpy_s_bits(paper, name):
    flight = dataclasses.replace(flights()[name], duration=DURATION)
    genomes = genomes_for(flight, np.random.default_rng(5))
    early_stop = "no-early-stop" not in name
    numpy_side, compiled_side = fly_both(paper, flight, genomes, early_stop=early_stop)
    assert_same_flights(numpy_side, compiled_side, early_stop)
    evaluation = numpy_side[0]
    assert evaluation.failed[-1] and np.isfinite(evaluation.fitness[:-1]).any()  # the NaN genome failed, others flew
    assert len(set(evaluation.steps)) > 2  # creatures stopped at different steps: the rows thinned


def test_explosions_and_perturbed_starts_are_numpy_s(paper):
    flight = dataclasses.replace(preset_settings("paper").flight, duration=DURATION, speed_limit=6.0)
    genomes = genomes_for(flight, np.random.default_rng(8))
    starts = np.random.default_rng(9).normal(0.0, 0.5, (len(genomes), 6))
    numpy_side, compiled_side = fly_both(paper, flight, genomes, starts=starts)
    assert_same_flights(numpy_side, compiled_side)
    assert numpy_side[0].exploded.any()


def test_inside_mujoco_a_call_flies_a_chunk_of_control_steps(paper):
    """Under the compiled drag: a call per INSIDE_CHUNK control steps (after the reset's),
    not one a control step, and fewer as creatures stop."""
    flight = dataclasses.replace(preset_settings("natural").flight, duration=DURATION)
    genomes = genomes_for(flight, np.random.default_rng(2), count=8)
    (_, _, numpy_calls), (evaluation, _, compiled_calls) = fly_both(paper, flight, genomes, early_stop=False)
    steps = flight.control_steps
    chunk = compiled_control.INSIDE_CHUNK * flight.substeps
    assert numpy_calls == [flight.substeps] * steps
    assert compiled_calls == [chunk] * (steps // compiled_control.INSIDE_CHUNK) + \
        ([steps % compiled_control.INSIDE_CHUNK * flight.substeps] if steps % compiled_control.INSIDE_CHUNK else [])
    assert evaluation.airborne.any()


def test_someone_else_s_control_callback_leaves_flap_between_calls(paper, unloaded, monkeypatch):  # noqa: F811
    """With another control callback in MuJoCo's one place, Flap's control step runs between
    its calls, the same flights; the other callback keeps its place."""
    compiled_aero.load()
    foreign = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(lambda model, data: None)
    mujoco.set_mjcb_control(foreign)
    try:
        compiled_aero.load()
        assert mujoco.get_mjcb_control() is foreign and not compiled_control.inside_mujoco()
        assert "another control callback" in compiled_aero.description()
        flight = dataclasses.replace(preset_settings("natural").flight, duration=DURATION)
        genomes = genomes_for(flight, np.random.default_rng(7), count=8)
        numpy_side, compiled_side = fly_both(paper, flight, genomes)
        assert_same_flights(numpy_side, compiled_side)
        assert len(compiled_side[2]) == len(numpy_side[2])  # a call a control step: between calls
    finally:
        mujoco.set_mjcb_control(None)
        compiled_aero.load()  # Flap's back in its place
    assert compiled_control.inside_mujoco()


def test_a_rig_under_natural_is_numpy_s():
    spec = CreatureSpec.load(ROOT / "docs" / "runs" / "natural" / "armabee-natural-s3" / "creature.npz")
    flight = dataclasses.replace(preset_settings("natural").flight, duration=DURATION)
    genomes = genomes_for(flight, np.random.default_rng(3), count=12)
    assert_same_flights(*fly_both(spec, flight, genomes))


def test_a_genome_flies_alike_alone_and_in_any_batch(paper):
    flight = dataclasses.replace(preset_settings("natural").flight, duration=DURATION)
    genomes = genomes_for(flight, np.random.default_rng(4), count=10)
    whole = FlightSimulator(paper, flight, 10, threads=2).evaluate(genomes)
    part = FlightSimulator(paper, flight, 10, threads=1).evaluate(genomes[[7, 2, 5]])
    np.testing.assert_array_equal(part.fitness, whole.fitness[[7, 2, 5]])
    np.testing.assert_array_equal(part.steps, whole.steps[[7, 2, 5]])


@pytest.mark.parametrize("terms", [0, 1, 5, 7, 8, 9, 15, 16, 17, 64, 127, 128, 129, 200, 257, 1000])
def test_the_sum_is_numpy_s_to_the_bit(terms):
    """numpy sums a row pairwise past 7 terms (the servos' power of a rig with many servos)."""
    functions = compiled_control.functions()
    rng = np.random.default_rng(terms)
    rows = np.abs(rng.normal(0.0, 1.0, (50, terms)) * 10.0 ** rng.uniform(-8, 8, (50, terms)))
    expected = rows.sum(axis=1)
    got = [functions.sum(np.ascontiguousarray(row).ctypes.data_as(compiled_control._DOUBLE), terms) for row in rows]
    np.testing.assert_array_equal(got, expected)


def test_a_flight_too_large_for_the_c_buffers_flies_on_numpy(paper):
    flight = dataclasses.replace(preset_settings("paper").flight, hidden_units=compiled_control.MAX_HIDDEN + 1,
                                 duration=0.1)
    simulator = FlightSimulator(paper, flight, 2, threads=1)
    assert simulator.control == "numpy"
    assert np.isfinite(simulator.evaluate(np.zeros((2, controller.genes(flight)))).fitness).all()


def test_traces_fly_on_numpy_and_match_the_compiled_flight(paper):
    flight = dataclasses.replace(preset_settings("natural").flight, duration=DURATION)
    genomes = genomes_for(flight, np.random.default_rng(6), count=6)
    simulator = FlightSimulator(paper, flight, 6, threads=1)
    assert simulator.control == "compiled"
    traced = simulator.evaluate(genomes, trace=True)
    plain = simulator.evaluate(genomes)
    np.testing.assert_array_equal(plain.fitness, traced.fitness)
    np.testing.assert_array_equal(plain.steps, traced.steps)


def test_without_the_library_numpy_runs_the_control_step(paper, no_kernel, monkeypatch):  # noqa: F811
    monkeypatch.setattr(compiled_control, "_functions", None)
    flight = dataclasses.replace(preset_settings("paper").flight, duration=0.1)
    simulator = FlightSimulator(paper, flight, 2, threads=1)
    assert compiled_aero.unavailable() is not None and simulator.control == "numpy"
    assert np.isfinite(simulator.evaluate(np.zeros((2, controller.genes(flight)))).fitness).all()


def test_an_unknown_control_is_refused(paper):
    with pytest.raises(ValueError, match="control must be"):
        FlightSimulator(paper, preset_settings("paper").flight, 1, control="fortran")
