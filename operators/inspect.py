"""flap.inspect: what Flap finds in the rig, shown in the panel and the report."""

import bpy

from ..flap_addon.errors import FlapError
from .scene_rig import ReadsCreature, creature_from_scene


class FLAP_OT_inspect(ReadsCreature, bpy.types.Operator):
    """Detect the creature's bodies, bones, triangles and masses, and show what was found"""

    bl_idname = "flap.inspect"
    bl_label = "Inspect Creature"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from ..flap_addon.report import headline, summary_lines

        try:
            armature, spec = creature_from_scene(context)
        except FlapError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        settings = context.scene.flap
        settings.inspection.clear()
        for line in summary_lines(spec):
            settings.inspection.add().text = line
        settings.inspected_armature = armature.name
        for line in summary_lines(spec)[1:]:
            print(line)
        level = {"WARNING"} if spec.warnings else {"INFO"}
        self.report(level, headline(spec) + (f"; {len(spec.warnings)} warning(s)" if spec.warnings else ""))
        return {"FINISHED"}
