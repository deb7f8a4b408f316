"""Flap's settings, all in one PointerProperty at `Scene.flap`."""

import bpy

ROLE_OVERRIDES = (
    ("body", "body_bone", "Body"),
    ("head", "head_bone", "Head"),
    ("tail", "tail_bone", "Tail"),
    ("wing_left", "wing_left_bone", "Left Wing"),
    ("wing_right", "wing_right_bone", "Right Wing"),
)


def _is_armature(_settings, obj):
    return obj.type == "ARMATURE"


def _override(label):
    return bpy.props.StringProperty(
        name=label,
        description=f"Bone whose chain (it and its children) makes the {label.lower()}; "
        "empty to detect it from the bone names and the mesh",
    )


class FlapInspectionLine(bpy.types.PropertyGroup):
    text: bpy.props.StringProperty(name="Text", description="One line of the last inspection")


class FlapSettings(bpy.types.PropertyGroup):
    armature: bpy.props.PointerProperty(
        name="Armature",
        type=bpy.types.Object,
        poll=_is_armature,
        description="The winged creature's rig (if empty, the active armature is used)",
    )
    body_bone: _override("Body")
    head_bone: _override("Head")
    tail_bone: _override("Tail")
    wing_left_bone: _override("Left Wing")
    wing_right_bone: _override("Right Wing")
    density: bpy.props.FloatProperty(
        name="Density", default=100.0, min=0.001, soft_max=2000.0, unit="NONE",
        description="Density of every body in kg/m³ (the study: balsa, 100)",
    )
    shell_thickness: bpy.props.FloatProperty(
        name="Sheet Thickness", default=0.01, min=1e-5, soft_max=0.1, unit="LENGTH", precision=4,
        description="Thickness given to open sheets (e.g. a wing membrane of one layer of faces) to "
        "give them mass; closed surfaces are treated as solids",
    )
    motor_force_limit: bpy.props.FloatProperty(
        name="Motor Force Limit", default=0.0, min=0.0, soft_max=5000.0,
        description="Largest torque in N·m a wing servo may use; 0 means unlimited (as in the study)",
    )
    inspection: bpy.props.CollectionProperty(type=FlapInspectionLine, description="Last inspection")
    inspected_armature: bpy.props.StringProperty(
        name="Inspected Armature", description="The armature the last inspection is about",
    )

    def overrides(self) -> dict:
        return {role: getattr(self, prop) for role, prop, _label in ROLE_OVERRIDES if getattr(self, prop)}


CLASSES = (FlapInspectionLine, FlapSettings)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.flap = bpy.props.PointerProperty(type=FlapSettings)
    bpy.types.Object.flap_run = bpy.props.PointerProperty(
        type=bpy.types.Text, name="Flap Run",
        description="The text holding this creature's evolution run (champion, history, checkpoint), "
        "saved with the .blend: bake or resume from it later, on any machine")


def unregister():
    del bpy.types.Object.flap_run
    del bpy.types.Scene.flap
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
