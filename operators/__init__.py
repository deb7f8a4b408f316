"""Flap's operators, registered as one list: each module's CLASSES, in the order below."""

import bpy

from . import add_creature, bake, evolve, example_champion, export_mjcf, inspect, load_run, presets, target

MODULES = (add_creature, inspect, export_mjcf, target, presets, evolve, bake, example_champion, load_run)
CLASSES = tuple(cls for module in MODULES for cls in module.CLASSES)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
