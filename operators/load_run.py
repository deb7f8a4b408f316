"""flap.load_run: a run the command line evolved (a sweep's best/, a farm's seed-S) onto the
creature, its champion baked at once.

A run from elsewhere is read whole and checked before anything changes (`RunRecord.read`);
it is stored as a run of the armature's own, in a new Text (the armature's earlier run stays
in the file), then baked and its flight quality measured, as Load Example Champion does. A
rig without the bones the run was evolved on is refused, and the armature keeps its run.
A run with its checkpoint resumes from Blender like one evolved here.
"""

import bpy

from ..blender import live_run
from ..blender.file_paths import file_path_options
from ..blender.flight_quality import measure_flight
from ..blender.refusals import reports_refusals
from ..blender.run_storage import require_saved_here, store_run
from ..blender.scene_rig import ReadsCreature, find_armature
from ..flap_addon.errors import FlapError, SettingError
from ..flap_addon.run_record import RunRecord
from .bake import bake, push_own_undo_step, require_bones


class FLAP_OT_load_run(live_run.WaitsForTheLiveRun, ReadsCreature, bpy.types.Operator):
    """Load a run directory that Flap's command line wrote (a sweep's best/, a farm's seed) onto the creature and
    bake its champion"""

    bl_idname = "flap.load_run"
    bl_label = "Load Run"
    bl_options = {"REGISTER", "UNDO"}

    directory: bpy.props.StringProperty(
        name="Run Directory", subtype="DIR_PATH", options=file_path_options(),
        description="A folder holding champion.json, creature.npz and history.csv (and checkpoint.npz to resume)")
    filter_folder: bpy.props.BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})

    def invoke(self, context, _event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @reports_refusals
    def execute(self, context):
        if not self.directory:
            raise SettingError("Load Run: no run directory given")
        armature = find_armature(context)
        require_saved_here(armature)
        record = RunRecord.read(bpy.path.abspath(self.directory))
        require_bones(armature, record.creature(), f"{record.where} was evolved on another rig (choose that rig as "
                      "Flap ▸ Armature)")
        earlier = armature.flap_run
        text = store_run(armature, record)
        try:
            baked = bake(context)
        except FlapError:
            armature.flap_run = earlier
            bpy.data.texts.remove(text)
            raise
        measure_flight(armature, record)
        for warning in baked.warnings:
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, f"Loaded {record.where} into Text '{text.name}': {baked.summary}")
        push_own_undo_step(self)
        return {"FINISHED"}


CLASSES = (FLAP_OT_load_run,)
