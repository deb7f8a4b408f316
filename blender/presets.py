"""The presets Blender sees: the engine's `PresetLibrary` over Flap's own folder and the
user's, Blender's user scripts folder's presets/flap.

Everything about finding, naming and reading a preset is the engine's; this adds only
Blender's side of it: where the user's presets live, and '//' paths relative to the .blend.
"""

from pathlib import Path

import bpy

from ..flap_addon.errors import SettingError
from ..flap_addon.presets import PresetLibrary, RunSettings

USER_PRESETS = "presets/flap"  # below Blender's user scripts folder


def user_presets_dir(create: bool = False) -> Path | None:
    """The folder of the user's own presets (None if Blender has no user scripts folder)."""
    path = bpy.utils.user_resource("SCRIPTS", path=USER_PRESETS, create=create)
    return Path(path) if path else None


def library(create: bool = False) -> PresetLibrary:
    """Flap's presets and the user's (their folder made first when `create`)."""
    return PresetLibrary(user_presets_dir(create=create))


def _as_found(name: str) -> str:
    """A preset's name as the library finds it: a '.json' path made absolute ('//' is the .blend's folder)."""
    return bpy.path.abspath(name) if name.endswith(".json") else name


def preset_settings(name: str) -> RunSettings:
    """The preset's settings, validated. A preset that is not found is the fault of the
    setting 'preset' and says so; a preset that is found but bad names its file and setting."""
    presets, found = library(), _as_found(name)
    try:
        presets.find(found)
    except SettingError as error:
        message = str(error)
        raise SettingError(f"Setting 'preset': {message[:1].lower()}{message[1:]}") from error
    return presets.settings(found)


def preset_name_for(path: Path) -> str:
    """What `Scene.flap.preset` holds for a preset file: its name if that name finds this
    very file (one of Flap's presets or the user's), else its path."""
    return library().name_for(path)


def shipped_preset_names() -> set[str]:
    """Flap's own presets' names, lower case: a user's preset may not take one (in any case)."""
    return {name.lower() for name in PresetLibrary().names()}
