"""Flap's operators, registered as one list."""

import bpy

from .add_creature import FLAP_OT_add_creature
from .export_mjcf import FLAP_OT_export_mjcf
from .inspect import FLAP_OT_inspect

CLASSES = (FLAP_OT_add_creature, FLAP_OT_inspect, FLAP_OT_export_mjcf)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
