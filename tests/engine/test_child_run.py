"""The evolution child process: followed by reading its directory, stopped three ways."""

import signal
import time

import pytest

from flap_addon import presets
from flap_addon.evolution.child_run import ChildRun
from flap_addon.evolution.history import read_history

QUICK = presets.PRESETS_DIR / "quick.json"


def _wait(condition, timeout=60.0):
    began = time.monotonic()
    while not condition():
        assert time.monotonic() - began < timeout, "timed out"
        time.sleep(0.02)


@pytest.fixture
def child(tmp_path):
    run = ChildRun.start(tmp_path / "run", 10_000, settings_file=QUICK, seed=1, threads=1)
    yield run
    run.cancel()


def test_new_generations_come_once_each_in_order(child):
    seen = []
    began = time.monotonic()
    while len(seen) < 3:
        assert time.monotonic() - began < 60, "no generations came"
        seen += child.new_generations()
        time.sleep(0.02)
    assert [row["generation"] for row in seen] == list(range(len(seen)))


def test_the_child_stops_by_itself_when_its_parent_goes(child):
    _wait(lambda: (child.directory / "history.csv").exists())
    child.process.stdin.close()  # what Blender's exit (or crash) does to the pipe
    child.process.wait(timeout=5)
    assert child.returncode == 3 and not child.cancelled
    assert read_history(child.directory / "history.csv")  # its finished generations stay


def test_cancel_ends_the_child_and_a_kill_is_described(child, tmp_path):
    """Cancel, untimed (`make bench` times it): when it returns the child is stopped and reaped."""
    _wait(lambda: (child.directory / "history.csv").exists())
    child.cancel()
    assert child.returncode in (-signal.SIGTERM, -signal.SIGKILL) and not child.running
    assert read_history(child.directory / "history.csv")  # its finished generations stay
    killed = ChildRun.start(tmp_path / "killed", 10_000, settings_file=QUICK, seed=1, threads=1)
    killed.process.kill()
    killed.process.wait()
    assert killed.describe_end() == "the evolution process was killed (signal 9)"
    killed.close()


def test_a_failing_child_says_why(tmp_path):
    failing = ChildRun.start(tmp_path / "bad", 3, settings_file=tmp_path / "missing.json", seed=1)
    failing.process.wait(timeout=60)
    failing.close()
    assert failing.returncode == 2
    assert "No preset" in failing.describe_end() and "missing.json" in failing.describe_end()
