"""A two-node Ray cluster on 127.0.0.1 (`ray start --head`, a second `ray start --address`,
one CPU each), started and stopped by the test that asks for it (the fixture `two_nodes`,
its head's address). `ray stop` ends every Ray process of this user, so no other cluster
may be running: the modules using it import Ray only here, never `ray.init` themselves."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RAY = [sys.executable, "-m", "ray.scripts.scripts"]
ENVIRONMENT = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "PYTHONPATH": str(ROOT)}
STARTS = 180  # s: the most `ray start` may take on a loaded machine
NO_RAY = ("Ray is not installed in this Python (the farm extra: pip install -r requirements-farm.txt; "
          "make test installs it)")


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.fixture
def two_nodes():
    pytest.importorskip("ray", reason=NO_RAY)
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
