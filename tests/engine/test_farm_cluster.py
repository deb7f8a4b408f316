"""A run on a two-node Ray cluster on 127.0.0.1 (tests/ray_nodes.py), started and stopped
here: the command line's `--ray ADDRESS` gives the run the same machine gives. Its own module,
after test_farm.py: `ray stop` ends every Ray process of this user, so no other cluster may be
running."""

import subprocess
import sys
from pathlib import Path

import pytest

from tests.ray_nodes import ENVIRONMENT, NO_RAY, two_nodes  # noqa: F401  (a fixture)

pytest.importorskip("ray", reason=NO_RAY)

from tests.engine.test_farm import run_files  # noqa: E402  (after the skip: the farm needs Ray)

ROOT = Path(__file__).resolve().parents[2]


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
