"""The "Flap" tab of the 3D viewport's sidebar.

Creature (with Roles, Physical Build, Inspection), Target, Evolution Settings, Evolve
and Results, top to bottom. The Evolve panel draws the evolution's and the bake's
buttons (operators/evolve.py, operators/bake.py); Results shows the run's summary
(`run_summary`), the same data as the viewport's fitness plot, and its champion's flight
quality once measured (blender/flight_quality.py), a warning beside each poor measure.
"""

import math
from pathlib import Path

import bpy

from ..blender import farm, live_run
from ..blender.presets import preset_settings
from ..blender.properties import ROLE_OVERRIDES
from ..flap_addon.errors import FlapError
from .run_summary import RunSummary, summary
from .status_bar import format_duration

EVOLUTION_SETTINGS = ("population", "generations", "seed", "duration", "air_density", "drag_coefficient",
                      "motor_force_limit")
SHORT_LABELS = {"motor_force_limit": "Motor Limit"}  # the full name is cut in a narrow sidebar
STATES = {"running": "Evolving", "finished": "Finished", "cancelled": "Cancelled", "stored": "Stored run",
          "champion": "A champion without its run (bake it)"}


def wrap_text(text: str, width: float | None, measure) -> list[str]:
    """Words of `text` in lines no wider than `width` as `measure(str)` (pixels) sees them;
    a word wider than that on a line of its own. `width` None: one line."""
    words = text.split()
    if width is None or not words:
        return [text]
    lines, line = [], words[0]
    for word in words[1:]:
        if measure(f"{line} {word}") <= width:
            line = f"{line} {word}"
        else:
            lines.append(line)
            line = word
    return [*lines, line]


def _text_measure(context):
    """(width available to a label in this sidebar, a function measuring text), or (None, None)
    where nothing is drawn (no region: a script or the tests)."""
    region = context.region
    if region is None or region.width <= 1:
        return None, None
    import blf
    scale = context.preferences.system.ui_scale
    points = context.preferences.ui_styles[0].widget.points

    def measure(text):
        blf.size(0, points * scale)
        return blf.dimensions(0, text)[0]

    # the panel's margins and the tab bar (about 50 px at scale 1), and a label's icon
    return region.width - 50 * scale - 20 * scale, measure


def wrapped_label(layout, context, text: str, icon: str = "NONE") -> None:
    """A label broken into lines that fit the sidebar (a label never wraps by itself); the
    lines after the first are indented by an icon's width, so each text stands apart."""
    width, measure = _text_measure(context)
    for index, part in enumerate(wrap_text(text, width, measure)):
        layout.label(text=part, icon=icon if index == 0 else "BLANK1")


def format_seconds(seconds) -> str:
    """As the status bar shows a time (45 s, 12 min, 3 h 05 min); a dash when unknown."""
    if seconds is None or not math.isfinite(seconds):
        return "–"
    return format_duration(seconds)


def format_fitness(value) -> str:
    return f"{value:,.1f}" if isinstance(value, (int, float)) and math.isfinite(value) else "–"


def results_rows(run: RunSummary) -> list[tuple[str, str]]:
    """The Results panel's (label, value) rows for a run's summary."""
    closest = run.history[-1].get("closest") if run.history else None
    rows = [("Best", format_fitness(run.best)), ("Mean", format_fitness(run.mean)),
            ("Closest Approach", f"{closest:.2f} m" if isinstance(closest, float) and math.isfinite(closest)
             else "–"),
            ("Elapsed", format_seconds(run.elapsed))]
    if run.running:
        rows.append(("Time Left", format_seconds(run.eta)))
    rows.append(("Failures", str(run.failures)))
    return rows


def format_number(value, digits: int, unit: str = "") -> str:
    """A measure to `digits` decimals, or "–" when it is not known (negative: flight_quality.UNKNOWN)."""
    return f"{value:.{digits}f}{unit}" if math.isfinite(value) and value >= 0 else "–"


def quality_rows(settings) -> list[tuple[str, str, bool]]:
    """The Results panel's flight quality rows (label, value, whether it is poor) from the
    measures kept on Scene.flap (blender/flight_quality.py)."""
    poor = settings.flight_poor
    wingbeat = (f"{format_number(settings.flight_wingbeat, 1, ' Hz')} "
                f"(natural {format_number(settings.flight_natural_wingbeat, 1)})")
    return [("Aloft", f"{settings.flight_aloft:.0%}", "aloft" in poor),
            ("Upright", f"{settings.flight_upright:.0%}", "upright" in poor),
            ("Wingbeat", wingbeat, "wingbeat" in poor),
            ("Vacuum Drift", format_number(settings.flight_vacuum_drift, 2, " m"), "vacuum_drift" in poor)]


def progress(run: RunSummary) -> tuple[float, str]:
    """(fraction done, its text) for the Results panel's bar."""
    done, goal = run.generation, run.generations
    factor = min(max(done / goal, 0.0), 1.0) if goal else 0.0
    text = f"Generation {done} / {goal}"
    return factor, f"{text}: {run.preparing}" if run.preparing else text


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
        chosen = settings.armature or context.active_object
        # a script may set Flap ▸ Armature to any object; only an armature has bones to search
        armature = chosen if chosen is not None and chosen.type == "ARMATURE" else None
        layout.label(text="Empty: detected from names and mesh")
        for _role, prop, label in ROLE_OVERRIDES:
            if armature is not None:
                layout.prop_search(settings, prop, armature.data, "bones", text=label)
            else:
                layout.prop(settings, prop, text=label)
        layout.prop(settings, "forward_axis")


class FLAP_PT_body_settings(FlapCreatureSubPanel, bpy.types.Panel):
    bl_label = "Physical Build"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        settings = context.scene.flap
        layout.prop(settings, "physical_span")
        layout.prop(settings, "wing_sweep")
        layout.prop(settings, "mass_model")
        if settings.mass_model == "total":
            layout.prop(settings, "total_mass")
        for prop in ("density", "shell_thickness"):  # the motors' limit is with the evolution settings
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
            wrapped_label(column, context, line.text, icon)


class FLAP_PT_target(FlapPanel, bpy.types.Panel):
    bl_label = "Target"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.flap
        row = layout.row(align=True)
        row.prop(settings, "target", text="")
        row.operator("flap.add_target", text="Add Target", icon="EMPTY_AXIS")
        if settings.target is not None:
            point, source = tuple(settings.target.matrix_world.translation), f"'{settings.target.name}'"
        else:
            try:
                point, source = preset_settings(settings.preset).flight.target, "the preset"
            except FlapError:
                return  # Evolution Settings shows what is wrong with the preset
        wrapped_label(layout, context, f"Flies to ({point[0]:.1f}, {point[1]:.1f}, {point[2]:.1f}) m, "
                      f"from {source}", "TRACKER")


class FLAP_PT_evolution_settings(FlapPanel, bpy.types.Panel):
    bl_label = "Evolution Settings"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.flap
        row = layout.row(align=True)
        row.menu("FLAP_MT_presets", text=Path(settings.preset).stem or "Presets", icon="PRESET")
        row.operator("flap.save_preset", text="", icon="ADD")
        column = layout.column()
        column.use_property_split = True
        column.use_property_decorate = False
        for prop in EVOLUTION_SETTINGS:
            if prop in SHORT_LABELS:
                column.prop(settings, prop, text=SHORT_LABELS[prop])
            else:
                column.prop(settings, prop)
        try:
            settings.run_settings(context, use_target_object=False)
        except FlapError as error:
            wrapped_label(layout.column(align=True), context, str(error), "ERROR")


class FLAP_PT_evolve(FlapPanel, bpy.types.Panel):
    bl_label = "Evolve"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.flap
        column = layout.column()
        column.use_property_split = True
        column.use_property_decorate = False
        column.prop(settings, "run_on")
        if settings.run_on == "RAY":
            column.prop(settings, "ray_address")
            column.prop(settings, "ray_workers")
            if not farm.ray_python(context):
                wrapped_label(layout.column(align=True), context, farm.NO_RAY_PYTHON, "ERROR")
        column = layout.column()
        column.scale_y = 1.4
        if live_run.current() is not None:
            column.operator("flap.cancel", text="Cancel", icon="CANCEL")
        else:
            column.operator("flap.evolve", text="Evolve Flight", icon="PLAY")
        column = layout.column(align=True)
        column.operator("flap.bake", text="Preview Champion", icon="HIDE_OFF").preview = True
        column.operator("flap.bake", text="Bake", icon="ACTION")
        column = layout.column(align=True)
        column.operator("flap.load_example_champion", icon="IMPORT")
        column.operator("flap.load_run", icon="FILE_FOLDER")


class FLAP_PT_results(FlapPanel, bpy.types.Panel):
    bl_label = "Results"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.flap
        run = summary(context)
        if run is None:
            layout.label(text="No evolution for this creature yet", icon="INFO")
        else:
            if run.error is not None:
                wrapped_label(layout, context, run.error[:1].upper() + run.error[1:], "ERROR")
            else:
                wrapped_label(layout, context, STATES[run.state], "SORTTIME" if run.running else "CHECKMARK")
            if run.warning is not None:
                wrapped_label(layout, context, run.warning, "ERROR")
            if run.generations:  # a champion without its run has no progress to show
                factor, text = progress(run)
                if hasattr(layout, "progress"):  # Blender 4.0 and newer
                    layout.progress(factor=factor, text=text)
                else:
                    layout.label(text=f"{text} ({factor:.0%})")
            column = layout.column(align=True)
            for label, value in results_rows(run):
                split = column.split(factor=0.5)
                split.label(text=label)
                split.label(text=value)
            if run.champion is not None and run.champion == settings.flight_quality_of:
                column = layout.column(align=True)
                column.label(text="Flight Quality")
                for label, value, poor in quality_rows(settings):
                    split = column.split(factor=0.5)
                    split.label(text=label, icon="ERROR" if poor else "CHECKMARK")
                    split.label(text=value)
        layout.prop(settings, "show_plot", icon="GRAPH")


CLASSES = (FLAP_PT_creature, FLAP_PT_roles, FLAP_PT_body_settings, FLAP_PT_inspection, FLAP_PT_target,
           FLAP_PT_evolution_settings, FLAP_PT_evolve, FLAP_PT_results)
