"""Flap's engine: evolved flapping flight without Blender (numpy and mujoco only).

Grouped as PAPER.md tells it: `creature/` (a rig becomes bodies, joints and drag
triangles), `flight/` (the task and its physics), `evolution/` (the genetic algorithm
and runs on disk), `study/` (replaying and measuring champions), `animation/` (a flight
as the rig's motion). The Blender glue sees two seams: `rig` (the scene into the engine)
and `run_record` (the engine into the .blend), beside `presets` and `errors`.
"""
