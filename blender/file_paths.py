"""Options for Flap's file path properties, on every Blender Flap supports.

Flap resolves a blend-relative path ('//name.xml') itself (`bpy.path.abspath`). Blender 4.5
and newer want a property that takes one declared so (the PATH_SUPPORTS_BLEND_RELATIVE
option; without it every '//' path set warns that it is not supported), and Blender 4.2
knows no such option (a property given it is dropped at registration). Told apart by the
feature, `Property.is_path_supports_blend_relative`, not by version number.
"""

import bpy

BLEND_RELATIVE = "PATH_SUPPORTS_BLEND_RELATIVE"


def declares_blend_relative() -> bool:
    """Blender has the option (4.5 and newer)."""
    return "is_path_supports_blend_relative" in bpy.types.Property.bl_rna.properties


def file_path_options(*options: str) -> set[str]:
    """`options` for a StringProperty of subtype FILE_PATH whose '//' paths Flap resolves."""
    return {*options, BLEND_RELATIVE} if declares_blend_relative() else set(options)
