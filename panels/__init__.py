"""The "Flap" sidebar tab, the viewport's fitness plot and the status bar's progress,
registered as one list and two draw hooks."""

import bpy

from . import fitness_plot, status_bar
from .presets_menu import CLASSES as MENU_CLASSES
from .sidebar import CLASSES as PANEL_CLASSES

CLASSES = MENU_CLASSES + PANEL_CLASSES


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    fitness_plot.register()
    status_bar.register()


def unregister():
    status_bar.unregister()
    fitness_plot.unregister()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
