"""Following a child-process run as Blender's timer would, tick after tick (timers never
fire in background mode); the timeouts only stop a stuck test, they time nothing."""

import time


def follow(live_run, timeout: float = 120.0) -> None:
    """Tick until the run ends."""
    began = time.monotonic()
    while live_run.current() is not None:
        assert time.monotonic() - began < timeout, "the run did not end"
        live_run.tick()
        time.sleep(0.02)


def wait_for_generations(live_run, count: int, timeout: float = 60.0) -> None:
    """Tick until the live run has `count` generations."""
    began = time.monotonic()
    while live_run.current().generation < count:
        assert time.monotonic() - began < timeout, "no generation came"
        live_run.tick()
        time.sleep(0.02)
