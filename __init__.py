"""Flap: evolve flapping flight for a rigged winged creature.

Blender's entry point only: each sub-package registers its own classes, and they
are unregistered in reverse. The engine (`flap_addon`) is imported lazily by the
operators that need it.
"""

from . import settings, operators, panels

_PACKAGES = (settings, operators, panels)


def register():
    for package in _PACKAGES:
        package.register()


def unregister():
    for package in reversed(_PACKAGES):
        package.unregister()
