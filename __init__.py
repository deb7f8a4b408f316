"""Flap: evolve flapping flight for a rigged winged creature.

Blender's entry point only: each part registers its own classes, and they are
unregistered in reverse. The Blender glue is imported inside register(), so this
file imports without bpy (the engine tests and pytest's package collection import
it too).
"""


def _parts():
    from . import operators, panels
    from .blender import farm, live_run, properties

    # live_run after the operators: its Esc key calls flap.cancel.
    return (properties, farm, operators, live_run, panels)


def register():
    for part in _parts():
        part.register()


def unregister():
    for part in reversed(_parts()):
        part.unregister()
    from . import flap_addon

    flap_addon.release()  # MuJoCo's passive callback is the process's: leave it as found
