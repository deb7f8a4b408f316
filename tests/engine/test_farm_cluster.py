"""A run on a two-node Ray cluster on 127.0.0.1 (`ray start --head`, a second `ray start
--address`, one CPU each), started and stopped here: the command line's `--ray ADDRESS`
gives the run the same machine gives. Its own module, after test_farm.py: `ray stop` ends
every Ray process of this user, so no other cluster may be running."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="Ray is not installed in this Python (the farm extra: "
                    "pip install -r requirements-farm.txt; make test installs it)")

from tests.engine.test_farm import run_files  # noqa: E402  (after the skip: the farm needs Ray)

ROOT = Path(__file__).resolve().parents[2]
RAY = [sys.executable, "-m", "ray.scripts.scripts"]
ENVIRONMENT = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "PYTHONPATH": str(ROOT)}
STARTS = 180  # s: the most `ray start` may take on a loaded machine


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.fixture
def two_nodes():
    address = f"127.0.0.1:{free_port()}"
    common = ["--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats"]
    try:
        subprocess.run(RAY + ["start", "--head", f"--port={address.split(':')[1]}", "--include-dashboard=false",
                              *common], env=ENVIRONMENT, check=True, capture_output=True, timeout=STARTS)
        subprocess.run(RAY + ["start", f"--address={address}", *common], env=ENVIRONMENT, check=True,
                       capture_output=True, timeout=STARTS)
        yield address
    finally:
        subprocess.run(RAY + ["stop", "--force"], env=ENVIRONMENT, capture_output=True, timeout=STARTS)


def evolve(out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "flap_addon", "evolve", "--preset", "quick", "--generations", "2",
                           "--seed", "3", "--threads", "1", "--out", str(out), *extra], cwd=ROOT, env=ENVIRONMENT,
                          capture_output=True, text=True, timeout=600)


def test_a_run_on_two_nodes_is_the_run_here(two_nodes, tmp_path):
    on_nodes = evolve(tmp_path / "nodes", "--ray", two_nodes)
    assert on_nodes.returncode == 0, on_nodes.stderr
    assert f"Flying on Ray ({two_nodes}): 2 actors, the cluster's 2 CPUs" in on_nodes.stdout
    here = evolve(tmp_path / "here")
    assert here.returncode == 0, here.stderr
    assert run_files(tmp_path / "nodes") == run_files(tmp_path / "here")
