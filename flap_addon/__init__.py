"""Flap's engine: evolved flapping flight without Blender (numpy and mujoco only).

Grouped as PAPER.md tells it: `creature/` (a rig becomes bodies, joints and drag
triangles), `flight/` (the task and its physics), `evolution/` (the genetic algorithm
and runs on disk), `study/` (replaying and measuring champions), `animation/` (a flight
as the rig's motion). The Blender glue sees two seams: `rig` (the scene into the engine)
and `run_record` (the engine into the .blend), beside `presets` and `errors`, and this
package's `release` for the add-on's unregister.
"""

import sys


def release() -> None:
    """Let go of what the engine holds in the process beyond its own modules: MuJoCo's passive
    callback, if this copy's compiled kernel installed it. Nothing is imported (at Blender's exit
    the add-on's folder may be gone): a kernel module never imported installed nothing."""
    kernel = sys.modules.get(f"{__name__}.flight.compiled_aero")
    if kernel is not None:
        kernel.uninstall()
