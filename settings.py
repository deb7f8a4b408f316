"""Flap's settings, all in one PointerProperty at `Scene.flap`."""

import bpy


def _is_armature(_settings, obj):
    return obj.type == "ARMATURE"


class FlapSettings(bpy.types.PropertyGroup):
    armature: bpy.props.PointerProperty(
        name="Armature",
        type=bpy.types.Object,
        poll=_is_armature,
        description="The winged creature's rig (if empty, the active armature is used)",
    )


CLASSES = (FlapSettings,)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.flap = bpy.props.PointerProperty(type=FlapSettings)


def unregister():
    del bpy.types.Scene.flap
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
