"""The "Flap" sidebar tab, registered as one list."""

import bpy

from .sidebar import CLASSES


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
