"""Flap's operators, registered as one list."""

import bpy

from . import evolve_session
from .add_creature import FLAP_OT_add_creature
from .bake import FLAP_OT_bake
from .evolve import FLAP_OT_cancel, FLAP_OT_evolve
from .example_champion import FLAP_OT_load_example_champion
from .export_mjcf import FLAP_OT_export_mjcf
from .inspect import FLAP_OT_inspect
from .presets import FLAP_OT_apply_preset, FLAP_OT_save_preset
from .target import FLAP_OT_add_target

CLASSES = (FLAP_OT_add_creature, FLAP_OT_inspect, FLAP_OT_export_mjcf, FLAP_OT_add_target, FLAP_OT_apply_preset,
           FLAP_OT_save_preset, FLAP_OT_evolve, FLAP_OT_cancel, FLAP_OT_bake, FLAP_OT_load_example_champion)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    evolve_session.register()  # after flap.cancel: its Esc key needs the operator


def unregister():
    evolve_session.unregister()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
