"""flap.apply_preset and flap.save_preset: the evolution settings as named JSON presets.

Flap's own presets are presets/*.json, read-only; the user's are JSON files of the same
form in Blender's user scripts folder (presets/flap), listed with them in the panel's
preset menu (panels/presets_menu.py), which runs these operators as Blender's preset
menus do.
"""

import json
import re
from pathlib import Path

import bpy

from ..flap_addon.atomic import write_atomically
from ..flap_addon.errors import FlapError, SettingError
from ..settings import preset_file, preset_settings, shipped_presets_dir, user_presets_dir

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9 _.-]{0,63}")


def preset_name_for(path: Path) -> str:
    """What `Scene.flap.preset` holds for a preset file: its name if that name finds this
    very file (one of Flap's presets or the user's), else its path."""
    path = Path(path).resolve()
    if path.suffix == ".json":
        try:
            if preset_file(path.stem).resolve() == path:
                return path.stem
        except SettingError:
            pass
    return str(path)


def check_user_preset_name(name: str) -> str:
    """The name stripped, or a SettingError saying what is wrong with it."""
    name = name.strip()
    if not NAME_PATTERN.fullmatch(name) or name.endswith(".json"):
        raise SettingError(f"'{name}' cannot name a preset: use 1 to 64 letters, digits, spaces, '_', '-' "
                           "or '.', starting with a letter or digit, without '.json'")
    shipped = {path.stem.lower() for path in shipped_presets_dir().glob("*.json")}
    if name.lower() in shipped:
        raise SettingError(f"'{name}' is one of Flap's own presets, which are never overwritten: "
                           "choose another name")
    return name


class FLAP_OT_apply_preset(bpy.types.Operator):
    """Load a preset's evolution settings into the panel"""

    bl_idname = "flap.apply_preset"
    bl_label = "Apply Flap Preset"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(
        name="File", subtype="FILE_PATH", options={"SKIP_SAVE"},
        description="The preset's .json file (the preset menu sets it)")
    name: bpy.props.StringProperty(
        name="Name", options={"SKIP_SAVE"},
        description="A preset by name, Flap's own or yours (used when File is empty)")

    def execute(self, context):
        settings = context.scene.flap
        chosen = preset_name_for(Path(bpy.path.abspath(self.filepath))) if self.filepath else self.name
        try:
            preset_settings(chosen)  # refused here, by name, rather than printed by the update
            settings.preset = chosen  # its update (settings._preset_chosen) loads the values
        except FlapError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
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

    def execute(self, context):
        try:
            name = check_user_preset_name(self.name)
            if self.remove_name:
                return self._remove(name)
            settings = context.scene.flap
            values = settings.run_settings(context).to_dict()
            base = Path(settings.preset).stem
            folder = user_presets_dir(create=True)
            if folder is None:
                raise SettingError("Blender has no user scripts folder to keep presets in")
            document = json.dumps({"description": f"Saved in Blender from preset '{base}'", **values}, indent=2)
            path = write_atomically(folder / f"{name}.json",
                                    lambda stream: stream.write(document.encode("utf-8") + b"\n"))
        except (FlapError, OSError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        settings.preset = name
        self.report({"INFO"}, f"Saved preset '{name}' ({path})")
        return {"FINISHED"}

    def _remove(self, name):
        folder = user_presets_dir()
        path = folder / f"{name}.json" if folder is not None else None
        if path is None or not path.is_file():
            raise SettingError(f"You have no preset '{name}' to remove")
        path.unlink()  # a panel still set to it says so, and keeps its values
        self.report({"INFO"}, f"Removed preset '{name}'")
        return {"FINISHED"}


CLASSES = (FLAP_OT_apply_preset, FLAP_OT_save_preset)
