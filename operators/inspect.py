"""flap.inspect: what Flap finds in the rig, shown in the panel and the report."""

import bpy

from ..blender.refusals import reports_refusals
from ..blender.scene_rig import ReadsCreature, creature_from_scene
from ..flap_addon import rig


class FLAP_OT_inspect(ReadsCreature, bpy.types.Operator):
    """Detect the creature's bodies, bones, triangles and masses, and show what was found"""

    bl_idname = "flap.inspect"
    bl_label = "Inspect Creature"
    bl_options = {"REGISTER", "UNDO"}

    @reports_refusals
    def execute(self, context):
        armature, spec = creature_from_scene(context)
        settings = context.scene.flap
        settings.inspection.clear()
        lines = rig.inspection(spec)
        for line in lines:
            settings.inspection.add().text = line
        settings.inspected_armature = armature.name
        headline, *details = lines
        for line in details:  # the Info editor keeps them all; the status bar shows the last
            self.report({"WARNING"} if line.startswith("Warning") else {"INFO"}, line)
        self.report({"INFO"}, headline)
        return {"FINISHED"}


CLASSES = (FLAP_OT_inspect,)
