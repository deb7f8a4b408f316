"""The "Flap" tab of the 3D viewport's sidebar."""

import bpy

from ..settings import ROLE_OVERRIDES


class FlapPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Flap"


class FLAP_PT_creature(FlapPanel, bpy.types.Panel):
    bl_label = "Creature"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.flap
        layout.prop(settings, "armature")
        row = layout.row(align=True)
        row.operator("flap.add_creature", icon="OUTLINER_OB_ARMATURE")
        row = layout.row(align=True)
        row.operator("flap.inspect", icon="VIEWZOOM")
        row.operator("flap.export_mjcf", text="Export MJCF", icon="EXPORT")


class FlapCreatureSubPanel(FlapPanel):
    bl_parent_id = "FLAP_PT_creature"
    bl_options = {"DEFAULT_CLOSED"}


class FLAP_PT_roles(FlapCreatureSubPanel, bpy.types.Panel):
    bl_label = "Roles"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.flap
        armature = settings.armature or (context.active_object if context.active_object
                                         and context.active_object.type == "ARMATURE" else None)
        layout.label(text="Empty: detected from names and mesh")
        for _role, prop, label in ROLE_OVERRIDES:
            if armature is not None:
                layout.prop_search(settings, prop, armature.data, "bones", text=label)
            else:
                layout.prop(settings, prop, text=label)


class FLAP_PT_body_settings(FlapCreatureSubPanel, bpy.types.Panel):
    bl_label = "Physical Build"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        settings = context.scene.flap
        for prop in ("density", "shell_thickness", "motor_force_limit"):
            layout.prop(settings, prop)


class FLAP_PT_inspection(FlapPanel, bpy.types.Panel):
    bl_label = "Inspection"
    bl_parent_id = "FLAP_PT_creature"

    @classmethod
    def poll(cls, context):
        return len(context.scene.flap.inspection) > 0

    def draw(self, context):
        column = self.layout.column(align=True)
        for line in context.scene.flap.inspection:
            icon = "ERROR" if line.text.startswith("Warning") else "NONE"
            column.label(text=line.text, icon=icon)


CLASSES = (FLAP_PT_creature, FLAP_PT_roles, FLAP_PT_body_settings, FLAP_PT_inspection)
