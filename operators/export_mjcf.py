"""flap.export_mjcf: the MuJoCo model, its drag surfaces and the creature spec, on disk."""

from pathlib import Path

import bpy
from bpy_extras.io_utils import ExportHelper

from ..blender.file_paths import file_path_options
from ..blender.refusals import reports_refusals
from ..blender.scene_rig import ReadsCreature, creature_from_scene
from ..flap_addon import rig
from ..flap_addon.errors import FlapError


class FLAP_OT_export_mjcf(ReadsCreature, bpy.types.Operator, ExportHelper):
    """Write the creature's MuJoCo model (MJCF), <name>.drag.npz and <name>.creature.npz"""

    bl_idname = "flap.export_mjcf"
    bl_label = "Export MuJoCo Model"
    bl_options = {"REGISTER"}

    filename_ext = ".xml"
    filter_glob: bpy.props.StringProperty(default="*.xml", options={"HIDDEN"})
    # ExportHelper's, with '//' paths declared as resolved (execute: bpy.path.abspath)
    filepath: bpy.props.StringProperty(name="File Path", description="Filepath used for exporting the file",
                                       maxlen=1024, subtype="FILE_PATH", options=file_path_options())

    @reports_refusals
    def execute(self, context):
        if not self.filepath:
            raise FlapError("Export MuJoCo Model: no file path given")
        path = Path(bpy.path.abspath(self.filepath))
        if not path.parent.is_dir():
            raise FlapError(f"Export MuJoCo Model: folder '{path.parent}' does not exist")
        _armature, spec = creature_from_scene(context)
        try:
            written = rig.export_mjcf(spec, path)
        except ImportError as error:
            raise FlapError(f"Export MuJoCo Model needs the mujoco module in Blender's Python: {error}") from error
        except OSError as error:
            raise FlapError(f"Export MuJoCo Model: cannot write '{path}': {error}") from error
        self.report({"INFO"}, "Wrote " + ", ".join(str(p) for p in written.values()))
        return {"FINISHED"}


CLASSES = (FLAP_OT_export_mjcf,)
