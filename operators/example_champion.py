"""flap.load_example_champion: real evolved flight on the study's creature, without evolving.

The champion shipped in presets/champions/ was evolved on the built-in creature (the
one `flap.add_creature` makes). It is stored on that creature as a run of its own (a
champion only: it bakes, it does not resume) and baked at once.
"""

import bpy

from ..flap_addon.errors import FlapError
from .scene_rig import find_armature

EXAMPLE = "example"


def example_path(name: str = EXAMPLE):
    from ..flap_addon.presets import PRESETS_DIR
    return PRESETS_DIR / "champions" / f"{name}.json"


def load_example(name: str = EXAMPLE) -> dict:
    from ..flap_addon.study.replay import read_champion
    return read_champion(example_path(name), "the example champion")


class FLAP_OT_load_example_champion(bpy.types.Operator):
    """Add the study's creature with a shipped champion and bake its flight (no evolving needed)"""

    bl_idname = "flap.load_example_champion"
    bl_label = "Load Example Champion"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        from ..flap_addon import run_record
        from ..flap_addon.evolution.run import builtin_creature
        from ..flap_addon.presets import RunSettings
        from .bake import bake
        from .run_storage import store_record

        try:
            champion = load_example()
        except FlapError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        before = set(bpy.data.objects)
        bpy.ops.flap.add_creature()  # the creature it was evolved on, at the 3D cursor
        try:
            armature = find_armature(context)
            # The creature exactly as evolved: the one read back from Blender's float32
            # vertices differs in the last digits, and flight is chaotic enough to notice.
            spec = builtin_creature(RunSettings.from_dict(champion["settings"]))
            store_record(armature, run_record.from_champion(champion, spec), fresh=True)
            baked = bake(context)
        except FlapError as error:
            _remove_added(before)
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        for warning in baked.warnings:
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, "Example champion: " + baked.summary)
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
