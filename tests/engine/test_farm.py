"""A run flown on a local Ray cluster (two CPUs) is bit for bit the run flown here, also
when a worker dies in the middle of a generation, and so is a sweep of seeds; a worker of
other versions refuses, and an address nothing answers at is refused at once, naming it. tests/engine/test_farm_cluster.py does the same on two nodes."""

import gc
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from tests.ray_nodes import NO_RAY

ray = pytest.importorskip("ray", reason=NO_RAY)

from flap_addon import cli, presets  # noqa: E402  (after the skip: the farm needs Ray)
from flap_addon.errors import SettingError  # noqa: E402
from flap_addon.evolution import farm, sweep  # noqa: E402
from flap_addon.evolution.run import EvolutionRun, builtin_creature, versions  # noqa: E402
from flap_addon.evolution.trials import Trials  # noqa: E402
from flap_addon.flight import compiled_aero, controller  # noqa: E402

SETTINGS = presets.settings("quick")


@pytest.fixture(scope="module")
def cluster():
    assert farm.connect(None, cpus=2) == 2
    yield
    ray.shutdown()


def run_files(directory: Path) -> dict[str, object]:
    """What a run leaves, less the seconds each generation took."""
    with np.load(directory / "checkpoint.npz") as arrays:
        header = json.loads(str(arrays["header"]))
        population, fitness = arrays["population"], arrays["fitness"]
    for row in header["history"]:
        row.pop("seconds")
    history = [line.split(",") for line in (directory / "history.csv").read_text().splitlines()]
    return {"champion": (directory / "champion.json").read_text(), "header": header,
            "population": population.tobytes(), "fitness": fitness.tobytes(),
            "history": [row[:4] + row[5:] for row in history]}


def test_a_run_on_the_cluster_is_the_run_here_also_resumed(cluster, tmp_path):
    creature = builtin_creature(SETTINGS)
    here = EvolutionRun.start(tmp_path / "here", creature, SETTINGS, seed=3, threads=1)
    on_farm = EvolutionRun.start(tmp_path / "farm", creature, SETTINGS, seed=3, threads=1,
                                 trials=farm.farm_trials(2))
    for _ in range(2):
        here.step(), on_farm.step()
    del on_farm  # the driver gone: its actors go with it, and the run resumes from its files
    gc.collect()
    resumed = EvolutionRun.resume(tmp_path / "farm", threads=1, trials=farm.farm_trials(2))
    resumed.step(), here.step()
    assert run_files(tmp_path / "farm") == run_files(tmp_path / "here")


def test_a_worker_killed_mid_generation_is_replaced_and_its_flights_flown_again(cluster):
    creature = builtin_creature(SETTINGS)
    genomes = np.random.default_rng(11).uniform(-3, 3, size=(40, controller.genes(SETTINGS.flight)))
    flown = farm.FarmTrials(creature, SETTINGS, 5, 40, workers=2)
    victim = ray.get(flown.actors[0].process.remote())
    pending = flown.submit(genomes)
    os.kill(victim, signal.SIGKILL)
    survived = flown.gather(pending)
    assert ray.get(flown.actors[0].process.remote()) != victim  # a new process took its place
    here = Trials(creature, SETTINGS, 5, 40, threads=1).evaluate(genomes)
    for name in ("fitness", "failed", "airborne", "closest"):
        np.testing.assert_array_equal(getattr(survived, name), getattr(here, name))


def test_workers_fly_the_compiled_kernel_shipped_to_them(cluster):
    # asked here, not in a skipif mark: loading the kernel at collection would install its callback
    # before tests/blender records Blender's state without Flap
    if compiled_aero.unavailable() is not None:
        pytest.skip(f"the compiled kernel cannot run here: {compiled_aero.unavailable()}")
    natural = presets.settings("natural").replace("flight", duration=0.5)
    creature = builtin_creature(natural)
    genomes = np.random.default_rng(2).uniform(-3, 3, size=(6, controller.genes(natural.flight)))
    on_farm = farm.FarmTrials(creature, natural, 1, 6, workers=2).evaluate(genomes)
    np.testing.assert_array_equal(on_farm.fitness, Trials(creature, natural, 1, 6, threads=1).evaluate(genomes).fitness)


def test_a_sweep_on_the_cluster_is_the_sweep_here(cluster, tmp_path):
    creature = builtin_creature(SETTINGS)
    for where, on_ray in (("here", False), ("farm", True)):
        sweep.sweep(tmp_path / where, creature, SETTINGS, [1, 2], 2, on_ray=on_ray, threads=1, report=lambda _: None)
    for seed in (1, 2):
        assert run_files(sweep.seed_directory(tmp_path / "farm", seed)) == \
            run_files(sweep.seed_directory(tmp_path / "here", seed))
    assert (tmp_path / "farm" / "sweep.csv").read_text() == (tmp_path / "here" / "sweep.csv").read_text()


def test_more_workers_than_the_cluster_has_cpus_are_refused_when_the_factory_is_made(cluster):
    # the command line makes it before the run starts, so before a gait search of a minute
    with pytest.raises(SettingError, match="3 workers for a Ray cluster of 2 CPUs: each takes one CPU"):
        farm.farm_trials(3)


def test_a_worker_of_other_versions_refuses_to_fly():
    driver = {**versions(), "mujoco": "0.0.1"}
    with pytest.raises(SettingError, match=r"has mujoco \S+ \(the run's 0.0.1\): it may fly other numbers"):
        farm.check_versions(driver)
    farm.check_versions(versions())  # the same versions: no complaint


def test_an_address_nothing_answers_at_is_refused_at_once_by_name(tmp_path, capsys):
    assert cli.main(["evolve", "--preset", "quick", "--generations", "1", "--out", str(tmp_path / "run"),
                     "--ray", "127.0.0.1:9"]) == 2
    assert "Cannot reach the Ray cluster at '127.0.0.1:9'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()  # nothing started
    with pytest.raises(SettingError, match="'head-node' is not host:port"):
        farm.connect("head-node")
