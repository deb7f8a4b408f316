"""Following a child-process run as Blender's timer would, tick after tick (timers never
fire in background mode); the timeouts only stop a stuck test, they time nothing."""

import time

import bpy

# A run that ends in seconds: the quick preset, six creatures flying half a second.
SMALL = {"preset": "quick", "population": 6, "duration": 0.5, "seed": 3}


def small_settings(generations: int | None = None) -> None:
    """The scene's Flap settings set for a SMALL run (the preset first: it loads its values),
    of `generations` if given."""
    for name, value in SMALL.items():
        setattr(bpy.context.scene.flap, name, value)
    if generations is not None:
        bpy.context.scene.flap.generations = generations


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
