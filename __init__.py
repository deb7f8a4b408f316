"""Flap: evolve flapping flight for a rigged winged creature.

Blender's entry point only: each sub-package registers its own classes, and they
are unregistered in reverse. The Blender glue is imported inside register(), so
this file imports without bpy (the engine tests and pytest's package collection
import it too).
"""


def _packages():
    from . import operators, panels, settings

    return (settings, operators, panels)


def register():
    for package in _packages():
        package.register()


def unregister():
    for package in reversed(_packages()):
        package.unregister()
