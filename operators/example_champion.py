"""flap.load_example_champion: real evolved flight on the study's creature, without evolving.

The champion shipped in presets/champions/ was evolved on the built-in creature (the
one `flap.add_creature` makes). It is stored on that creature as a run of its own (a
champion only: it bakes, it does not resume), baked at once and its flight quality measured.
"""

import bpy

from ..blender.flight_quality import measure_flight
from ..blender.refusals import reports_refusals
from ..blender.run_storage import store_run
from ..blender.scene_rig import find_armature
from ..flap_addon.errors import FlapError
from ..flap_addon.run_record import RunRecord
from .bake import bake, push_own_undo_step

EXAMPLE = "example"  # presets/champions/example.json


class FLAP_OT_load_example_champion(bpy.types.Operator):
    """Add the study's creature with a shipped champion and bake its flight (no evolving needed)"""

    bl_idname = "flap.load_example_champion"
    bl_label = "Load Example Champion"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    @reports_refusals
    def execute(self, context):
        # The creature exactly as evolved: the one read back from Blender's float32
        # vertices differs in the last digits, and flight is chaotic enough to notice.
        record = RunRecord.example(EXAMPLE)
        before = set(bpy.data.objects)
        bpy.ops.flap.add_creature()  # the creature it was evolved on, at the 3D cursor
        try:
            armature = find_armature(context)
            store_run(armature, record)
            baked = bake(context)
        except FlapError:
            _remove_added(before)
            raise
        measure_flight(armature, record)
        for warning in baked.warnings:
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, "Example champion: " + baked.summary)
        push_own_undo_step(self)
        return {"FINISHED"}


def _remove_added(before: set) -> None:
    """Take back what this operator added (a cancelled operator leaves no undo step)."""
    for obj in set(bpy.data.objects) - before:
        data, text = obj.data, obj.flap_run
        bpy.data.objects.remove(obj)
        if isinstance(data, bpy.types.Armature) and data.users == 0:
            bpy.data.armatures.remove(data)
        elif isinstance(data, bpy.types.Mesh) and data.users == 0:
            bpy.data.meshes.remove(data)
        if text is not None:
            bpy.data.texts.remove(text)


CLASSES = (FLAP_OT_load_example_champion,)
