"""The preset menu: Flap's presets (presets/*.json), then the user's own (Blender's user
scripts folder, presets/flap) with a remove button each and a name field to save the
panel's settings as a new one, drawn by Blender's `Menu.path_menu` as its preset menus are."""

from pathlib import Path

import bpy

from ..blender.presets import library, shipped_preset_names


def _name(path: str) -> str:
    return Path(path).stem  # as typed when saved: what Scene.flap.preset holds


class FLAP_MT_presets(bpy.types.Menu):
    bl_label = "Flap Presets"
    bl_description = "Load the evolution settings of a preset, or save the panel's as one of your own"
    preset_operator = "flap.apply_preset"
    preset_add_operator = "flap.save_preset"
    preset_extensions = {".json"}

    def draw(self, _context):
        presets = library(create=True)
        shipped, user = presets.folders[0], presets.user_folder
        shipped_names = shipped_preset_names()
        self.path_menu([str(shipped)], self.preset_operator, filter_ext=self._is_preset, display_name=_name)
        self.layout.separator()
        if user is None or not user.is_dir():
            self.layout.label(text="No user scripts folder for presets of your own", icon="ERROR")
            return
        self.path_menu([str(user)], self.preset_operator, filter_ext=self._is_preset, display_name=_name,
                       filter_path=lambda name: Path(name).stem.lower() not in shipped_names,
                       add_operator=self.preset_add_operator)

    def _is_preset(self, extension: str) -> bool:
        return extension.lower() in self.preset_extensions


CLASSES = (FLAP_MT_presets,)
