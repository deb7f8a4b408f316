"""Read the creature out of the scene: the armature, its skinned meshes in rest pose.

Everything leaves here as plain arrays (`flap_addon.rig.Rig`); the engine does
the rest. The scene is left exactly as it was found.
"""

from contextlib import contextmanager

import numpy as np

from ..flap_addon import rig
from ..flap_addon.errors import MeshError, RigError


class ReadsCreature:
    """Poll for operators that read the rig: bones are only up to date outside Edit Mode."""

    @classmethod
    def poll(cls, context):
        if context.mode == "EDIT_ARMATURE":
            cls.poll_message_set("Leave the armature's Edit Mode first")
            return False
        return True


def find_armature(context):
    """Scene.flap.armature, else the active armature, else the armature of the active skinned mesh."""
    chosen = context.scene.flap.armature
    if chosen is not None:
        return chosen
    active = context.active_object
    if active is not None and active.type == "ARMATURE":
        return active
    if active is not None and active.type == "MESH":
        for modifier in active.modifiers:
            if modifier.type == "ARMATURE" and modifier.object is not None:
                return modifier.object
    raise RigError("No armature: select the creature's armature or set Flap ▸ Armature")


def skinned_meshes(context, armature):
    """Meshes of this view layer deformed by the armature (an Armature modifier pointing at it).

    Meshes in excluded collections are not evaluated by Blender, so they are not read either.
    """
    return [obj for obj in context.view_layer.objects if obj.type == "MESH" and any(
        m.type == "ARMATURE" and m.object == armature for m in obj.modifiers)]


def _check_scale(armature):
    scale = np.array(armature.matrix_world.to_scale())
    if not (np.isfinite(np.array(armature.matrix_world)).all() and np.abs(scale).min() > 0):
        shown = tuple(scale.tolist())
        raise RigError(f"Armature '{armature.name}' has a scale of {shown} (on it or a parent): its bones "
                       "have no size or direction; give it a scale above zero")
    if np.linalg.det(np.array(armature.matrix_world)[:3, :3]) < 0:
        raise RigError(f"Armature '{armature.name}' is mirrored (a negative scale on it or a parent): "
                       "apply the scale first (Object ▸ Apply ▸ Scale)")
    if scale.max() > scale.min() * (1 + 1e-4):
        shown = tuple(np.round(scale, 3).tolist())  # plain floats: numpy 2 prints np.float64(…)
        raise RigError(f"Armature '{armature.name}' has a non-uniform scale {shown}: "
                       "rotating its bones would shear the mesh; apply the scale first "
                       "(Object ▸ Apply ▸ Scale)")


@contextmanager
def rest_pose(context, armature, meshes):
    """Evaluate meshes with the armature in its rest pose, then put the pose back.

    The meshes are tagged first: some edits from Python (removing a vertex group)
    do not tag them, and their evaluated copies would be stale.
    """
    previous = armature.data.pose_position
    if previous != "REST":
        armature.data.pose_position = "REST"
    for obj in meshes:
        obj.update_tag(refresh={"DATA"})
    context.view_layer.update()
    try:
        yield context.evaluated_depsgraph_get()
    finally:
        if previous != "REST":
            armature.data.pose_position = previous
        context.view_layer.update()


def read_rig(context, armature) -> rig.Rig:
    if armature is None or armature.type != "ARMATURE":
        raise RigError("No armature: select the creature's armature or set Flap ▸ Armature")
    _check_scale(armature)
    to_world = np.array(armature.matrix_world)
    heads = _transform(to_world, np.array([bone.head_local for bone in armature.data.bones]).reshape(-1, 3))
    tails = _transform(to_world, np.array([bone.tail_local for bone in armature.data.bones]).reshape(-1, 3))
    bones = tuple(rig.Bone(bone.name, bone.parent.name if bone.parent else None, head, tail, bone.use_deform)
                  for bone, head, tail in zip(armature.data.bones, heads, tails))
    if not bones:
        raise RigError(f"Armature '{armature.name}' has no bones")
    meshes = skinned_meshes(context, armature)
    if not meshes:
        raise MeshError(f"Armature '{armature.name}' has no skinned mesh: give the creature's mesh an "
                        "Armature modifier pointing at it")
    bone_index = {bone.name: i for i, bone in enumerate(bones)}
    with rest_pose(context, armature, meshes) as depsgraph:
        skinned = tuple(_read_mesh(obj, depsgraph, bone_index) for obj in meshes)
    axes = to_world[:3, :3] / np.linalg.norm(to_world[:3, :3], axis=0)
    return rig.Rig(armature.name, bones, skinned, up_hint=axes[:, 2], axes=axes)


def _transform(matrix, points):
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def _read_mesh(obj, depsgraph, bone_index) -> rig.SkinnedMesh:
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        vertices = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", vertices)
        triangles = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", triangles)
        to_world = np.array(obj.matrix_world)
        vertices = _transform(to_world, vertices.reshape(-1, 3))
        triangles = triangles.reshape(-1, 3).astype(np.int64)
        if np.linalg.det(to_world[:3, :3]) < 0:  # a mirrored object: keep normals outward
            triangles = triangles[:, ::-1]
        group_bone = [bone_index.get(group.name, -1) for group in evaluated.vertex_groups]
        vertex, bone, weight = [], [], []
        for v in mesh.vertices:
            for g in v.groups:
                if g.group < len(group_bone) and group_bone[g.group] >= 0 and g.weight > 0:
                    vertex.append(v.index)
                    bone.append(group_bone[g.group])
                    weight.append(g.weight)
    finally:
        evaluated.to_mesh_clear()
    return rig.SkinnedMesh(obj.name, vertices, triangles, np.array(vertex, np.int64), np.array(bone, np.int64),
                       np.array(weight, float))


def creature_from_scene(context):
    """(armature, CreatureSpec) for the scene's creature: built with the run's own creature settings
    (the preset's `creature` section with the panel's values on top, as the command line builds
    from the preset) and the panel's bone overrides."""
    settings = context.scene.flap
    armature = find_armature(context)
    rig_read = read_rig(context, armature)
    build = settings.run_settings(context, use_target_object=False).creature
    return armature, rig.creature(rig_read, build, settings.overrides())
