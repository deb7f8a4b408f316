"""The compiled kernel (flight/compiled_aero.py, kernel/aero_kernel.c) against numpy and physics.

Its arithmetic against NumpyDrag (the reference) on random states, its forces through MuJoCo's
passive callback against numpy's through xfrc_applied, analytic flights, determinism over
threads and batch subsets, other models left alone, and the fallback to numpy when the
library cannot run. Built by `make kernel` (tools/build_kernel.py) before the tests.
"""

import ctypes
import dataclasses

import mujoco
import numpy as np
import pytest

from flap_addon.creature.build import build_creature
from flap_addon.creature.inspection import summary_lines
from flap_addon.creature.paper_creature import paper_rig
from flap_addon.evolution.champion import Champion
from flap_addon.evolution.run import EvolutionRun
from flap_addon.evolution.trials import reproduces
from flap_addon.flight import compiled_aero, controller
from flap_addon.flight.aero_batch import AeroBatch
from flap_addon.flight.drag import DragSurfaces, NumpyDrag
from flap_addon.flight.drag_merge import merged_surfaces
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.flight.task import FlightSettings
from flap_addon.flight.vacuum import vacuum_flight
from flap_addon.presets import settings as preset_settings
from flap_addon.study import drag_accuracy
from flap_addon.study.robustness import assess_champion, describe
from tests.engine.test_drag import (CD, PLATE_MASS, PLATE_SIDE, RHO, TERMINAL, assert_close_per_body,
                                    plate_creature, plate_surface, random_creature_states)

COMPILED = FlightSettings(kernel="compiled")


@pytest.fixture(scope="module")
def paper():
    return build_creature(paper_rig())


@pytest.fixture(scope="module")
def kernel():
    return compiled_aero.load()


def random_twists(rng, count, bodies):
    return np.concatenate([rng.normal(0.0, 8.0, (count, bodies, 3)), rng.normal(0.0, 15.0, (count, bodies, 3))],
                          axis=2)


# --- the arithmetic ---------------------------------------------------------------------


@pytest.mark.parametrize("aero, bluff, merge", [("drag", None, 0.0), ("lift", None, 0.0), ("lift", 0.35, 0.0),
                                                 ("lift", 0.35, 5.0)],
                         ids=["drag", "lift", "lift-bluff", "lift-panels"])
def test_the_kernel_computes_numpy_s_wrenches(paper, kernel, aero, bluff, merge):
    """To 1e-12 of each body's largest component, on random twists: every law, the bluff Cd,
    merged panels (bodies whose triangle counts are not multiples of the vector's lanes)."""
    surfaces = DragSurfaces.from_bodies(paper.bodies, RHO, CD, surfaces=merged_surfaces(paper.bodies, merge),
                                        aero=aero, bluff_coefficient=bluff)
    twists = random_twists(np.random.default_rng(11), 25, surfaces.body_count)
    table = compiled_aero.table(surfaces, np.arange(1, surfaces.body_count + 1))
    compiled, expected = kernel.wrenches(table, twists), NumpyDrag(surfaces, 25).wrenches(twists)
    for row in range(25):
        assert_close_per_body(compiled[row], expected[row], 1e-12)


def test_the_kernel_refuses_a_table_it_cannot_read(paper, kernel):
    surfaces = DragSurfaces.from_bodies(paper.bodies, RHO, CD)
    table = compiled_aero.table(surfaces, np.arange(1, surfaces.body_count + 1))
    twists = np.zeros((1, surfaces.body_count, 6))
    for broken in (table[:-1], np.concatenate([[0.0], table[1:]])):  # short; not Flap's
        with pytest.raises(ValueError, match="cannot read"):
            kernel.wrenches(broken, twists)


@pytest.mark.parametrize("aero", ["drag", "lift"])
def test_the_callback_applies_numpy_s_forces(paper, aero):
    """MuJoCo's state -> cvel -> the kernel -> qfrc_passive gives the accelerations that the
    numpy path's sensors -> NumpyDrag -> xfrc_applied gives, from random states."""
    flight = FlightSettings(aero=aero, drag_coefficient=3.4, bluff_drag_coefficient=0.35)
    numpy_air, compiled_air = (AeroBatch(paper, dataclasses.replace(flight, kernel=kernel), 9, threads=1)
                               for kernel in ("numpy", "compiled"))
    rows = np.arange(9)
    qpos, qvel = random_creature_states(np.random.default_rng(12), numpy_air.model, 9)
    for air in (numpy_air, compiled_air):
        air.reset(rows)
        air.qpos[rows], air.qvel[rows] = qpos, qvel
        air.batch.forward(rows)
    numpy_air.apply_drag(rows)
    for air in (numpy_air, compiled_air):
        air.batch.forward(rows)
    with_numpy, with_kernel = numpy_air.batch.bind("qacc"), compiled_air.batch.bind("qacc")
    without = AeroBatch(paper, dataclasses.replace(flight, drag_coefficient=0.0, bluff_drag_coefficient=0.0), 9)
    without.reset(rows)
    without.qpos[rows], without.qvel[rows] = qpos, qvel
    without.batch.forward(rows)
    assert np.abs(with_numpy - without.batch.bind("qacc")).min(axis=1).max() > 1.0  # the drag matters here
    np.testing.assert_allclose(with_kernel, with_numpy, rtol=0, atol=1e-12 * np.abs(with_numpy).max())
    assert not compiled_air.xfrc.any()  # the compiled path writes no xfrc_applied


# --- physics ----------------------------------------------------------------------------


def test_a_falling_plate_reaches_the_analytic_terminal_velocity():
    """sqrt(2mg/(ρ·Cd·A)) to 1e-9, as under numpy (test_drag.py), the drag inside the step."""
    inertia = PLATE_MASS * PLATE_SIDE**2 / 12 * np.array([1.0, 1.0, 2.0])
    plate = plate_creature(plate_surface(PLATE_SIDE, PLATE_SIDE, 2, 2), PLATE_MASS, inertia)
    air = AeroBatch(plate, COMPILED, 1, position=(0.0, 0.0, 100.0), threads=1)
    rows = np.arange(1)
    air.reset(rows)
    speeds = []
    for _ in range(3 * 60):
        air.advance(rows)
        speeds.append(-air.qvel[0, 2])
    assert air.compiled and speeds[5] < 0.9 * TERMINAL and np.all(np.diff(speeds) > -1e-12)
    assert speeds[-1] == pytest.approx(TERMINAL, rel=1e-9)
    np.testing.assert_allclose(air.qvel[0, 3:], 0.0, atol=1e-12)  # face first, no spin
    np.testing.assert_allclose(air.batch.bind("qfrc_passive")[0, :6], [0, 0, PLATE_MASS * 9.8, 0, 0, 0], atol=1e-9)


def test_in_vacuum_a_flapping_creature_s_flight_is_numpy_s_to_the_bit(paper):
    """No air: the kernel adds exactly nothing, so the flight is the numpy path's, bit for bit,
    and its centre of mass falls as numpy's does (vacuum.py judges how freely)."""
    flight = vacuum_flight(preset_settings("natural").flight)
    genomes = np.random.default_rng(13).uniform(-1, 1, (4, controller.genes(flight)))
    flights = [FlightSimulator(paper, dataclasses.replace(flight, kernel=kernel, duration=2.0), 4, threads=1)
               .evaluate(genomes, early_stop=False, trace=True) for kernel in ("numpy", "compiled")]
    assert np.array_equal(flights[0].trace["com"], flights[1].trace["com"])
    assert np.ptp(flights[0].trace["angles"][:, :, 0]) > 0.5  # the wings did beat


def test_the_drag_at_every_stage_is_nearer_a_fine_reference_than_per_substep(paper):
    """RK4 needs the force at each of its stages: recomputed there, a flapping flight stays
    nearer the same flight at 32 substeps than with the drag held over each substep, and that
    nearer than held over the control step (drag_accuracy.py; the reference is the per-stage
    one, which numpy's per-substep flight at 32 substeps is still further from)."""
    flight = preset_settings("natural").flight
    genomes = np.random.default_rng(14).uniform(-1, 1, (6, controller.genes(flight)))
    errors = {rule: np.median(error) for rule, error in drag_accuracy.head_errors(paper, flight, genomes, 0.25).items()}
    assert errors["stage"] < 0.2 * errors["substep"] < 0.2 * errors["held"], errors
    assert errors["substep at 32"] > errors["stage"]


# --- determinism and neighbours ----------------------------------------------------------


def test_the_same_flights_on_one_or_two_threads_and_in_any_subset(paper):
    flight = dataclasses.replace(preset_settings("natural").flight, kernel="compiled", duration=3.0)
    genomes = np.random.default_rng(15).uniform(-1, 1, (7, controller.genes(flight)))
    one, two = (FlightSimulator(paper, flight, 7, threads=threads).evaluate(genomes, trace=True)
                for threads in (1, 2))
    assert np.array_equal(one.fitness, two.fitness) and np.array_equal(one.trace["com"], two.trace["com"])
    subset = FlightSimulator(paper, flight, 3, threads=2).evaluate(genomes[2:5], trace=True)
    steps = len(subset.trace["com"])  # until its last creature fell
    assert np.array_equal(subset.fitness, one.fitness[2:5])
    assert np.array_equal(subset.trace["com"], one.trace["com"][:steps, 2:5])


def test_a_model_without_the_table_is_stepped_untouched(paper, kernel):
    """The callbacks are process-global: a numpy flight with them installed is the flight without them."""
    flight = FlightSettings()
    genomes = np.random.default_rng(16).uniform(-1, 1, (3, controller.genes(flight)))

    def fly():
        return FlightSimulator(paper, dataclasses.replace(flight, duration=1.0), 3, threads=1) \
            .evaluate(genomes, trace=True).trace["com"]

    assert mujoco.get_mjcb_passive() is kernel.passive and mujoco.get_mjcb_control() is kernel.control
    with_callback = fly()
    mujoco.set_mjcb_passive(None)
    mujoco.set_mjcb_control(None)
    try:
        without = fly()
    finally:
        kernel.install()
    assert np.array_equal(with_callback, without)


def test_a_run_records_its_kernel_and_its_champion_replays_with_it(paper, tmp_path):
    """A champion of the compiled kernel reproduces its fitness exactly (with 40 genomes or
    alone), and numpy's flight of that genome is another flight: the kernel is in the record."""
    settings = preset_settings("default").replace("flight", kernel="compiled", duration=2.0)
    run = EvolutionRun.start(tmp_path / "run", paper, settings.replace("evolution", population=8), seed=3)
    for _ in range(2):
        run.step()
    champion = Champion.of_run(tmp_path / "run")
    assert champion.settings.flight.kernel == "compiled"
    assert reproduces(champion, paper)
    as_numpy = dataclasses.replace(champion, settings=champion.settings.replace("flight", kernel="numpy"))
    assert not reproduces(as_numpy, paper)
    # robustness flies it under held drag too, which is numpy's
    assessed = assess_champion(champion, paper, starts=2)
    assert assessed.kernel == "compiled" and "on the compiled kernel" in describe(assessed)
    assert {flight.drag for flight in assessed.flights} == {"substep", "held"}
    assert COMPILED.with_drag("held").kernel == "numpy" and COMPILED.with_drag("substep").kernel == "compiled"


# --- when the library cannot run --------------------------------------------------------


@pytest.fixture
def unloaded(monkeypatch):
    """compiled_aero as in a process that has not loaded the library yet (restored afterwards)."""
    monkeypatch.setattr(compiled_aero, "_loaded", None)
    monkeypatch.setattr(compiled_aero, "_refusal", None)
    monkeypatch.setattr(compiled_aero, "_said", [])


@pytest.fixture
def no_kernel(unloaded, monkeypatch, tmp_path):
    """... and where the library is missing."""
    monkeypatch.setattr(compiled_aero, "KERNEL_FOLDER", tmp_path / "empty")


def test_without_the_library_numpy_flies_and_says_so_once(paper, no_kernel, capsys, tmp_path):
    assert compiled_aero.kernel_for(COMPILED) == "numpy"
    air = AeroBatch(paper, COMPILED, 2)
    assert not air.compiled
    errors = capsys.readouterr().err
    assert errors.count("is not installed") == 1 and "numpy computes the drag (per substep) and the control step instead" in errors
    assert summary_lines(paper)[-1].startswith("Drag kernel: numpy only (the compiled kernel")
    settings = preset_settings("default").replace("flight", kernel="compiled", duration=0.5)
    run = EvolutionRun.start(tmp_path / "run", paper, settings.replace("evolution", population=4), seed=1)
    assert run.settings.flight.kernel == "numpy"  # what it flies with is what it records


def test_a_library_for_another_mujoco_is_refused(monkeypatch):
    monkeypatch.setattr(mujoco, "mj_version", lambda: 3_999_999)
    with pytest.raises(compiled_aero.KernelUnavailable, match="built for MuJoCo 4000001, this is MuJoCo 3999999"):
        compiled_aero.Kernel(compiled_aero.library_path(compiled_aero.this_platform()))


def test_a_reloaded_add_on_takes_its_own_callback_back_and_unregistering_removes_it(kernel, unloaded):
    """A second load of the library (the add-on disabled and enabled again: a fresh module)
    takes the place of the first one's callback; uninstall leaves MuJoCo with none."""
    again = compiled_aero.Kernel(kernel.path)
    again.install()
    assert mujoco.get_mjcb_passive() is again.passive and mujoco.get_mjcb_control() is again.control
    compiled_aero.uninstall()
    try:
        assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    finally:
        kernel.install()


def test_another_passive_callback_keeps_its_place(kernel, unloaded):
    other = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(lambda model, data: None)
    mujoco.set_mjcb_passive(other)
    try:
        assert compiled_aero.kernel_for(COMPILED) == "numpy"
        assert mujoco.get_mjcb_passive() is other
        assert "another passive callback" in compiled_aero.description()
    finally:
        mujoco.set_mjcb_passive(None)
        kernel.install()
