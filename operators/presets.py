"""flap.apply_preset and flap.save_preset: the evolution settings as named JSON presets.

Flap's own presets are presets/*.json, read-only; the user's are JSON files of the same
form in Blender's user scripts folder (presets/flap), listed with them in the panel's
preset menu (panels/presets_menu.py), which runs these operators as Blender's preset
menus do. Finding, naming and writing presets is the engine's `PresetLibrary`
(`blender.presets`).
"""

from pathlib import Path

import bpy

from ..blender.file_paths import file_path_options
from ..blender.presets import library, preset_name_for, preset_settings
from ..blender.refusals import reports_refusals
from ..flap_addon.errors import SettingError


class FLAP_OT_apply_preset(bpy.types.Operator):
    """Load a preset's evolution settings into the panel"""

    bl_idname = "flap.apply_preset"
    bl_label = "Apply Flap Preset"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(
        name="File", subtype="FILE_PATH", options=file_path_options("SKIP_SAVE"),
        description="The preset's .json file (the preset menu sets it)")
    name: bpy.props.StringProperty(
        name="Name", options={"SKIP_SAVE"},
        description="A preset by name, Flap's own or yours (used when File is empty)")

    @reports_refusals
    def execute(self, context):
        settings = context.scene.flap
        chosen = preset_name_for(Path(bpy.path.abspath(self.filepath))) if self.filepath else self.name
        preset_settings(chosen)  # refused here, by name, rather than printed by the update
        settings.preset = chosen  # its update (properties._preset_chosen) loads the values
        self.report({"INFO"}, f"Flap settings from preset '{Path(chosen).stem}'")
        return {"FINISHED"}


class FLAP_OT_save_preset(bpy.types.Operator):
    """Save the panel's evolution settings as a preset of your own (or remove one of yours)"""

    bl_idname = "flap.save_preset"
    bl_label = "Save Flap Preset"
    bl_options = {"REGISTER", "UNDO"}

    name: bpy.props.StringProperty(
        name="Name", default="My Preset",
        description="The preset's name: letters, digits, spaces, '_', '-' or '.'; not one of Flap's own")
    remove_name: bpy.props.BoolProperty(
        name="Remove", options={"HIDDEN", "SKIP_SAVE"},
        description="Remove your preset of this name instead of saving")

    def invoke(self, context, _event):
        if self.remove_name:
            return self.execute(context)
        return context.window_manager.invoke_props_dialog(self)

    @reports_refusals
    def execute(self, context):
        presets = library()  # saving makes the user's folder if need be
        name = presets.check_new_name(self.name)
        if self.remove_name:
            return self._remove(presets, name)
        settings = context.scene.flap
        description = f"Saved in Blender from preset '{Path(settings.preset).stem}'"
        try:
            path = presets.save(name, settings.run_settings(context), description)
        except OSError as error:
            raise SettingError(str(error)) from error
        settings.preset = name
        self.report({"INFO"}, f"Saved preset '{name}' ({path})")
        return {"FINISHED"}

    def _remove(self, presets, name):
        folder = presets.user_folder
        path = folder / f"{name}.json" if folder is not None else None
        if path is None or not path.is_file():
            raise SettingError(f"You have no preset '{name}' to remove")
        try:
            path.unlink()  # a panel still set to it says so, and keeps its values
        except OSError as error:
            raise SettingError(f"Cannot remove preset '{name}': {error}") from error
        self.report({"INFO"}, f"Removed preset '{name}'")
        return {"FINISHED"}


CLASSES = (FLAP_OT_apply_preset, FLAP_OT_save_preset)
