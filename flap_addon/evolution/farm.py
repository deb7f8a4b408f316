"""A run's flights on a Ray cluster: each generation's genomes spread over actors that hold
the creature's simulator, the genetic algorithm on the driver (issue 18).

A flight's numbers do not depend on which others share its batch (every operation of the
controller and the simulator is elementwise or along a fixed axis), so the genomes split
over actors in order and their results joined in the same order are what one batch on one
machine gives, bit for bit: the history, champion and checkpoint of a run do not say where
it was flown. Ray is an optional extra of the command line (requirements-farm.txt), imported
only here and only when asked for; Blender's zip does not ship it.
"""

import io
import math
import os
import platform
import socket
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..creature.spec import CreatureSpec
from ..errors import SettingError
from ..flight import compiled_aero
from ..presets import RunSettings
from .run import VERSION_VARIABLE, versions
from .trials import Trials, TrialsEvaluation

ENGINE = Path(__file__).resolve().parents[1]  # flap_addon/, shipped to the cluster's workers
# Each actor reserves one CPU and keeps its maths libraries to it: unpinned, their thread
# pools fight over the node's cores (Ray issues 6814 and 3609).
MATHS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
INSTALL = "pip install -r requirements-farm.txt"
REACH_TIMEOUT = 5.0  # s: a head that does not answer a connection in this time is not there


def ray_module() -> Any:
    """The ray module, or a SettingError saying how to get it."""
    try:
        import ray
    except ImportError as error:
        raise SettingError(f"--ray needs the Ray package, which is not installed here ({error}): {INSTALL}") from error
    return ray


def connect(address: str | None, cpus: int | None = None) -> int:
    """Join the Ray cluster at `address` (host:port of its head, "auto" for the one `ray start`
    runs on this machine; None: start one here, of `cpus` CPUs or all), with the engine
    shipped to its workers; the cluster's CPUs. A SettingError names an address it cannot
    reach, at once: Ray itself waits minutes for a head that is not there."""
    ray = ray_module()
    if address is not None and address != "auto":  # auto: the cluster `ray start` runs on this machine
        check_reachable(address)
    os.environ.setdefault("RAY_ACCEL_ENV_VAR_OVERRIDE_ON_ZERO", "0")  # as Ray advises: else it warns every run
    variables = {**dict.fromkeys(MATHS_THREADS, "1"), VERSION_VARIABLE: versions()["flap"]}
    environment = {"py_modules": [str(ENGINE)], "env_vars": variables}
    try:
        ray.init(address=address, num_cpus=cpus if address is None else None, runtime_env=environment,
                 include_dashboard=False, log_to_driver=False, configure_logging=False)
    except (ConnectionError, RuntimeError, ValueError) as error:
        raise SettingError(f"Cannot reach the Ray cluster at '{address}' ({error}): is `ray start` running "
                           "there, and is the address its head's (host:port)?") from error
    return int(ray.cluster_resources().get("CPU", 0))


def check_reachable(address: str) -> None:
    """A SettingError unless something listens at the address's host and port."""
    host, separator, port = address.rpartition(":")
    if not separator or not host or not port.isdigit():
        raise SettingError(f"The Ray address '{address}' is not host:port (e.g. 192.168.1.20:6379, the head's "
                           "address that `ray start --head` prints)")
    try:
        socket.create_connection((host, int(port)), timeout=REACH_TIMEOUT).close()
    except OSError as error:
        raise SettingError(f"Cannot reach the Ray cluster at '{address}' ({error.strerror or error}): is "
                           "`ray start --head` running there, and is the port open?") from error


class FlightWorker:
    """One actor's share of the flights: the creature (sent once, as its .npz bytes) and its
    simulator, scoring genomes as the run's Trials do."""

    def __init__(self, creature: bytes, settings: dict[str, Any], seed: int, capacity: int,
                 driver_versions: dict[str, str]):
        check_versions(driver_versions)
        run_settings = RunSettings.from_dict(settings)
        flight = run_settings.flight
        here = compiled_aero.kernel_for(flight)
        if here != flight.kernel:  # another kernel flies other numbers: refuse, never fall back
            raise SettingError(f"Worker on {platform.node()}: the run flies with the '{flight.kernel}' drag "
                               f"kernel, which cannot run here ({compiled_aero.unavailable()})")
        self.trials = Trials(CreatureSpec.load(io.BytesIO(creature)), run_settings, seed, capacity, threads=1)

    def evaluate(self, genomes: NDArray[np.float64], early_stop: bool) -> TrialsEvaluation:
        return self.trials.evaluate(genomes, early_stop)

    def process(self) -> int:
        """Its process id (a test kills it)."""
        return os.getpid()


def check_versions(driver: dict[str, str]) -> None:
    """A SettingError unless this worker runs the Flap, MuJoCo and numpy the run's driver does:
    another version may fly other numbers."""
    here = versions()
    differ = [f"{name} {here[name]} (the run's {driver[name]})" for name in driver if here.get(name) != driver[name]]
    if differ:
        raise SettingError(f"Worker on {platform.node()} has {', '.join(differ)}: it may fly other numbers; "
                           "install the same versions on every node")


def actor_count(workers: int | None) -> int:
    """The actors a run flies on: `workers`, or one a CPU of the connected cluster; a
    SettingError without a cluster, or for more than its CPUs (an actor waits for a CPU of its
    own, so the generation would never end)."""
    ray = ray_module()
    if not ray.is_initialized():
        raise SettingError("Flying on Ray needs a cluster: farm.connect() first")
    cpus = int(ray.cluster_resources().get("CPU", 0))
    workers = workers or max(cpus, 1)
    if workers > cpus:
        raise SettingError(f"{workers} workers for a Ray cluster of {cpus} CPUs: each takes one CPU; "
                           f"ask for {cpus} or fewer")
    return workers


class FarmTrials:
    """Trials.evaluate on `workers` Ray actors (every CPU of the cluster by default), each
    restarted by Ray if it dies and its flights flown again (`max_restarts`, `max_task_retries`)."""

    def __init__(self, spec: CreatureSpec, settings: RunSettings, seed: int, capacity: int,
                 workers: int | None = None):
        ray = ray_module()
        workers = actor_count(workers)
        actor = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=-1)(FlightWorker)
        share, creature = math.ceil(capacity / workers), spec.to_bytes()
        self._ray = ray
        self.actors = [actor.remote(creature, settings.to_dict(), seed, share, versions()) for _ in range(workers)]

    def evaluate(self, genomes: NDArray[np.float64], early_stop: bool = True) -> TrialsEvaluation:
        """As Trials.evaluate: the genomes in consecutive shares, one an actor, joined in order."""
        return self.gather(self.submit(genomes, early_stop))

    def submit(self, genomes: NDArray[np.float64], early_stop: bool = True) -> list[Any]:
        """The flights sent, a share an actor (Ray's object refs), not waited for."""
        shares = [share for share in np.array_split(np.atleast_2d(genomes), len(self.actors)) if len(share)]
        return [actor.evaluate.remote(share, early_stop) for actor, share in zip(self.actors, shares)]

    def gather(self, pending: list[Any]) -> TrialsEvaluation:
        """What `submit`'s flights gave, joined in order (an actor that died meanwhile is restarted
        and its share flown again)."""
        parts = self._ray.get(pending)
        return TrialsEvaluation(*(np.concatenate([getattr(part, name) for part in parts])
                                  for name in TrialsEvaluation.__dataclass_fields__))


def farm_trials(workers: int | None = None) -> Callable[[CreatureSpec, RunSettings, int, int], FarmTrials]:
    """EvolutionRun's `trials` factory for a run flown on the connected cluster, its actors
    counted (and too many refused) now, before the run's gait search."""
    count = actor_count(workers)
    return lambda spec, settings, seed, capacity: FarmTrials(spec, settings, seed, capacity, count)
