"""flap.export_mjcf: the MuJoCo model, its drag surfaces and the creature spec, on disk."""

from pathlib import Path

import bpy
from bpy_extras.io_utils import ExportHelper

from ..flap_addon.errors import FlapError
from .scene_rig import ReadsCreature, creature_from_scene


class FLAP_OT_export_mjcf(ReadsCreature, bpy.types.Operator, ExportHelper):
    """Write the creature's MuJoCo model (MJCF), <name>.drag.npz and <name>.creature.npz"""

    bl_idname = "flap.export_mjcf"
    bl_label = "Export MuJoCo Model"
    bl_options = {"REGISTER"}

    filename_ext = ".xml"
    filter_glob: bpy.props.StringProperty(default="*.xml", options={"HIDDEN"})

    def execute(self, context):
        try:
            from ..flap_addon.flight.mujoco_model import export_model
        except ImportError as error:
            self.report({"ERROR"}, f"Export MuJoCo Model needs the mujoco module in Blender's Python: {error}")
            return {"CANCELLED"}
        if not self.filepath:
            self.report({"ERROR"}, "Export MuJoCo Model: no file path given")
            return {"CANCELLED"}
        path = Path(bpy.path.abspath(self.filepath))
        if not path.parent.is_dir():
            self.report({"ERROR"}, f"Export MuJoCo Model: folder '{path.parent}' does not exist")
            return {"CANCELLED"}
        try:
            _armature, spec = creature_from_scene(context)
            written = export_model(spec, path)
        except FlapError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        except OSError as error:
            self.report({"ERROR"}, f"Export MuJoCo Model: cannot write '{path}': {error}")
            return {"CANCELLED"}
        self.report({"INFO"}, "Wrote " + ", ".join(str(p) for p in written.values()))
        return {"FINISHED"}
