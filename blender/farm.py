"""Evolving on a Ray cluster from Blender (issue 18): Flap's preference naming the Python
with Ray, and the cluster the scene's Evolve settings ask for.

Blender's Python has no Ray and Flap does not ship it, so a run on a cluster is a child of
another interpreter, the user's (`flap_addon.run_record.ray_cluster`); which one is
a fact of this computer, not of a scene, so it is a preference. The address and the
workers are the scene's (`Scene.flap.run_on`, `ray_address`, `ray_workers`).
"""

import bpy

from ..flap_addon.errors import SettingError
from ..flap_addon.run_record import ray_cluster as checked_cluster

ADDON = __package__.rpartition(".")[0]  # the extension's module: its preferences' key


class FlapPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    ray_python: bpy.props.StringProperty(
        name="Python with Ray", subtype="FILE_PATH",
        description="An interpreter with Ray and Flap's MuJoCo and numpy, for Evolve's Run On: Ray Cluster "
        "(e.g. a virtual environment's bin/python); Blender's own Python has no Ray",
    )

    def draw(self, _context):
        import mujoco
        import numpy

        layout = self.layout
        layout.prop(self, "ray_python")
        layout.label(text=f"For Run On: Ray Cluster. It needs Ray and Flap's MuJoCo and numpy: pip install "
                     f"mujoco-core=={mujoco.__version__} numpy=={numpy.__version__} ray", icon="INFO")


NO_RAY_PYTHON = ("Run On: Ray Cluster needs a Python with Ray: set it in Flap's preferences (Edit ▸ Preferences ▸ "
                 "Add-ons ▸ Flap ▸ Python with Ray)")


def ray_python(context) -> str:
    """The Python with Ray that Flap's preferences name ('' for none), as an absolute path."""
    return bpy.path.abspath(context.preferences.addons[ADDON].preferences.ray_python)


def ray_cluster(context):
    """The cluster the scene's run flies on (a RayCluster; None: this computer), checked: a
    SettingError names the interpreter or the address at fault before anything starts."""
    settings = context.scene.flap
    if settings.run_on != "RAY":
        return None
    python = ray_python(context)
    if not python:
        raise SettingError(NO_RAY_PYTHON)
    return checked_cluster(python, settings.ray_address.strip(), settings.ray_workers)


def register():
    bpy.utils.register_class(FlapPreferences)


def unregister():
    bpy.utils.unregister_class(FlapPreferences)
