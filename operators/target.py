"""flap.add_target: an Empty at the preset's target point, set as the flight's target."""

import bpy

from ..blender.refusals import reports_refusals

NAME = "Flap Target"
# The sphere's radius in m: DESIGN.md counts a flight within 3 m of the target as reaching it.
DISPLAY_SIZE = 3.0


class FLAP_OT_add_target(bpy.types.Operator):
    """Add an Empty at the preset's target point and make it the flight's target: move it to
    where the creature should fly"""

    bl_idname = "flap.add_target"
    bl_label = "Add Target"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    @reports_refusals
    def execute(self, context):
        settings = context.scene.flap
        point = settings.run_settings(context, use_target_object=False).flight.target
        target = bpy.data.objects.new(NAME, None)
        target.empty_display_type = "SPHERE"
        target.empty_display_size = DISPLAY_SIZE
        target.location = point
        (context.collection or context.scene.collection).objects.link(target)
        # Selection and the active object stay: the creature is found from them.
        settings.target = target
        self.report({"INFO"}, f"Added '{target.name}' at ({point[0]:g}, {point[1]:g}, {point[2]:g}): "
                    "the creature flies to it; move it anywhere")
        return {"FINISHED"}


CLASSES = (FLAP_OT_add_target,)
