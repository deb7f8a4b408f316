"""flap.add_creature: the study's creature as an ordinary rigged, skinned asset."""

import math

import bpy

from ..flap_addon import rig


class FLAP_OT_add_creature(bpy.types.Operator):
    """Add the study's winged creature (armature + skinned mesh, 2.4 m span) at the 3D cursor"""

    bl_idname = "flap.add_creature"
    bl_label = "Add Flap Creature"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        asset = rig.paper_asset()
        collection = context.collection
        location = context.scene.cursor.location.copy()
        if not all(math.isfinite(value) for value in location):  # a script can put the cursor at nan
            self.report({"WARNING"}, f"The 3D cursor's location ({location.x:g}, {location.y:g}, "
                        f"{location.z:g}) is not a number: the creature is added at the world origin")
            location.zero()

        armature_data = bpy.data.armatures.new(asset.name + "Rig")
        armature = bpy.data.objects.new(asset.name + "Rig", armature_data)
        armature.location = location
        armature.show_in_front = True
        collection.objects.link(armature)
        for obj in context.selected_objects:
            obj.select_set(False)
        context.view_layer.objects.active = armature
        armature.select_set(True)
        bpy.ops.object.mode_set(mode="EDIT")
        try:
            edit_bones = {}
            for name, parent, head, tail in asset.bones:
                bone = armature_data.edit_bones.new(name)
                bone.head, bone.tail = head, tail
                if parent is not None:
                    bone.parent = edit_bones[parent]
                edit_bones[name] = bone
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")

        mesh_data = bpy.data.meshes.new(asset.name)
        mesh_data.from_pydata(asset.vertices.tolist(), [], asset.quads.tolist())
        mesh_data.validate()
        mesh_data.update()
        mesh = bpy.data.objects.new(asset.name, mesh_data)
        collection.objects.link(mesh)
        mesh.parent = armature
        for bone, indices in asset.vertex_groups.items():
            mesh.vertex_groups.new(name=bone).add(indices.tolist(), 1.0, "REPLACE")
        modifier = mesh.modifiers.new("Armature", "ARMATURE")
        modifier.object = armature

        context.scene.flap.armature = armature
        self.report({"INFO"}, f"Added '{armature.name}' with mesh '{mesh.name}' (span 2.4 m)")
        return {"FINISHED"}


CLASSES = (FLAP_OT_add_creature,)
