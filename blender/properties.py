"""Flap's settings, all in one PointerProperty at `Scene.flap`, and `Object.flap_run`.

The evolution's settings are a preset (`blender.presets`: Flap's own or the user's)
with the panel's values on top: `FlapSettings.run_settings` merges them. Setting
`preset` loads that preset's values into the panel's properties, as choosing it in
the menu does, so a script sets `preset` first and its own values after. The panel's
defaults are Flap's default preset's (and the engine's role labels): written once, there.
"""

import bpy

from ..flap_addon.errors import FlapError
from ..flap_addon import presets
from ..flap_addon.rig import ROLE_LABELS
from .presets import preset_settings

# (role, property, label as the panel shows it)
ROLE_OVERRIDES = tuple((role, f"{role}_bone", label.title()) for role, label in ROLE_LABELS.items())

# The panel's evolution settings: (property, preset section, setting in that section).
PANEL_SETTINGS = (
    ("population", "evolution", "population"),
    ("duration", "flight", "duration"),
    ("air_density", "flight", "air_density"),
    ("drag_coefficient", "flight", "drag_coefficient"),
    ("forward_axis", "creature", "forward_axis"),
    ("physical_span", "creature", "physical_span"),
    ("wing_sweep", "creature", "wing_sweep"),
    ("mass_model", "creature", "mass_model"),
    ("total_mass", "creature", "total_mass"),
    ("density", "creature", "density"),
    ("shell_thickness", "creature", "shell_thickness"),
    ("motor_force_limit", "creature", "motor_force_limit"),
)
DEFAULT_PRESET = "natural"
_DEFAULTS = presets.settings(DEFAULT_PRESET)  # Flap's own: a user's preset of that name does not change them
CREATURE, FLIGHT, EVOLUTION = _DEFAULTS.creature, _DEFAULTS.flight, _DEFAULTS.evolution
FORWARD_AXIS_ITEMS = tuple(  # the engine's choices: "auto", then the armature's axes
    ("auto", "Auto", "Read off the rig: along a lying torso, or the level way a standing one faces") if axis == "auto"
    else (axis, f"Forward {axis.upper()}", f"The creature faces the armature's {axis.upper()} axis")
    for axis in presets.CreatureSettings.FIELDS["forward_axis"].choices)
MASS_MODEL_ITEMS = (
    ("auto", "Auto", "The density's mass, but no heavier than a pigeon's wing loading (60 N/m²): what "
     "flapping carries here"),
    ("animal", "Animal", "A bird's mass for the wings' area (S = 0.16 m²·M^0.72, Rayner 1988)"),
    ("total", "Total Mass", "The total mass below, shared as the density shares it"),
    ("density", "Density", "Every body at the density below (the study: balsa, 100 kg/m³)"),
)
WING_SWEEP_ITEMS = (
    ("balance", "Balance", "Hold the wings as a flier does: each pitched up more than 25° (game rigs model them so, "
     "as at rest) turned about its span to 20°, then both turned forward at the shoulders, never back, until square "
     "to the flight and over the creature's weight or ahead of it; the bake shows them there. Wings already so are "
     "left alone"),
    ("rest", "As Modelled", "Fly the wings as the rig has them at rest; wings pitched up drag more than they lift, "
     "and wings far behind the weight pitch the creature nose down"),
)

RUN_ON_ITEMS = (
    ("LOCAL", "This Computer", "Fly every generation here, in a child process"),
    ("RAY", "Ray Cluster", "Fly every generation on a Ray cluster's CPUs, bit for bit what this computer gives "
     "(the Python with Ray is set in Flap's preferences)"),
)

# The measures of a flight's quality that can be poor (the engine's names: study.robustness.shortcomings).
FLIGHT_QUALITY_ITEMS = (
    ("aloft", "Aloft", "Down on the floor before the flight's end"),
    ("upright", "Upright", "Upright less than 95% of the flight"),
    ("wingbeat", "Wingbeat", "A wingbeat outside 0.5 to 1.5 times the natural one"),
    ("vacuum_drift", "Vacuum Drift", "A drift from free fall in vacuum over 0.5 m"),
)


def _is_armature(_settings, obj):
    return obj.type == "ARMATURE"


def _override(label):
    return bpy.props.StringProperty(
        name=label,
        description=f"Bone whose chain (it and its children) makes the {label.lower()}; "
        "empty to detect it from the bone names and the mesh",
    )


def apply_preset_values(settings, name: str) -> None:
    """Set the panel's evolution settings to those of the preset `name`."""
    chosen = preset_settings(name)
    for prop, section, key in PANEL_SETTINGS:
        setattr(settings, prop, getattr(getattr(chosen, section), key))


def _exact(value, preset_value):
    """A panel value as the run uses it. Blender keeps floats in single precision, so 1.28
    reads back as 1.2799999713897705: a value the preset has (to that precision) is the
    preset's own, any other the shortest decimal of that single (what was typed). Then a
    run from the panel equals the command line's run of the same preset."""
    if not isinstance(value, float):
        return value
    import numpy as np
    single = np.float32(value)
    if isinstance(preset_value, (int, float)) and np.float32(preset_value) == single:
        return float(preset_value)
    return float(str(single)) if np.isfinite(single) else value


def _preset_chosen(settings, _context):
    try:
        apply_preset_values(settings, settings.preset)
    except FlapError as error:  # an update cannot raise; run_settings reports it by name
        print(f"Flap: {error}")


def _redraw_viewports(_settings, context):
    for window in getattr(context.window_manager, "windows", ()):
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


class FlapInspectionLine(bpy.types.PropertyGroup):
    text: bpy.props.StringProperty(name="Text", description="One line of the last inspection")


class FlapSettings(bpy.types.PropertyGroup):
    armature: bpy.props.PointerProperty(
        name="Armature",
        type=bpy.types.Object,
        poll=_is_armature,
        description="The winged creature's rig (if empty, the active armature is used)",
    )
    forward_axis: bpy.props.EnumProperty(
        name="Flight Frame", items=FORWARD_AXIS_ITEMS, default=CREATURE.forward_axis,
        description="Which way the creature faces when it flies (it starts facing +X, upright): Auto reads it "
        "off the rig; choose an axis of the armature for a rig Auto reads wrong",
    )
    physical_span: bpy.props.FloatProperty(
        name="Physical Span", default=CREATURE.physical_span, min=0.0, soft_max=20.0, unit="LENGTH", precision=3,
        description="Tip-to-tip span to fly the creature at, e.g. 0.65 m to flap a game rig like a pigeon; 0 flies "
        "it at the rig's own size. The scene is its scale model (the target too); the bake comes back at the rig's size",
    )
    wing_sweep: bpy.props.EnumProperty(
        name="Wing Pose", items=WING_SWEEP_ITEMS, default=CREATURE.wing_sweep,
        description="How the wings are held at rest in flight: pitch and fore and aft (the inspection says how "
                    "far they were turned)",
    )
    mass_model: bpy.props.EnumProperty(
        name="Mass", items=MASS_MODEL_ITEMS, default=CREATURE.mass_model,
        description="How heavy the creature is (the inspection gives its wing loading)",
    )
    total_mass: bpy.props.FloatProperty(
        name="Total Mass", default=CREATURE.total_mass, min=0.0, soft_max=1000.0, unit="MASS",
        description="The creature's mass in kg, for the mass model Total Mass",
    )
    density: bpy.props.FloatProperty(
        name="Density", default=CREATURE.density, min=0.001, soft_max=2000.0, unit="NONE",
        description="Density of every body in kg/m³ (the study: balsa, 100)",
    )
    shell_thickness: bpy.props.FloatProperty(
        name="Sheet Thickness", default=CREATURE.shell_thickness, min=1e-5, soft_max=0.1, unit="LENGTH", precision=4,
        description="Thickness given to open sheets (e.g. a wing membrane of one layer of faces) to "
        "give them mass; closed surfaces are treated as solids",
    )
    motor_force_limit: bpy.props.FloatProperty(
        name="Motor Force Limit", default=CREATURE.motor_force_limit, min=0.0, soft_max=5000.0,
        description="Largest torque in N·m a wing servo may use; 0 means unlimited (as in the study)",
    )
    target: bpy.props.PointerProperty(
        name="Target", type=bpy.types.Object,
        description="The object whose world location the creature learns to fly to; empty to use the "
        "preset's target point",
    )
    preset: bpy.props.StringProperty(
        name="Preset", default=DEFAULT_PRESET, update=_preset_chosen,
        description="The preset the evolution settings start from: one of Flap's (natural, default, paper, quick, "
        "tuned), one of yours (saved with the preset menu's +), or a path to a .json settings file. Setting it "
        "loads its values into the settings below",
    )
    population: bpy.props.IntProperty(
        name="Population", default=EVOLUTION.population, min=2, soft_max=400,
        description="Creatures flown each generation (the study: 40)",
    )
    generations: bpy.props.IntProperty(
        name="Generations", default=200, min=1, soft_max=2000,
        description="Generations to reach in all: a resumed run continues up to this many",
    )
    seed: bpy.props.IntProperty(
        name="Seed", default=0, min=0,
        description="Seed of the evolution's random numbers: the same seed and settings evolve the same "
        "flight on this machine; another seed tries another way",
    )
    run_on: bpy.props.EnumProperty(
        name="Run On", items=RUN_ON_ITEMS, default="LOCAL",
        description="Where Evolve Flight flies the generations; the run and its champion are the same either way",
    )
    ray_address: bpy.props.StringProperty(
        name="Address", default="127.0.0.1:6379",
        description="The Ray cluster's head, host:port, as `ray start --head` prints it (127.0.0.1:6379: a "
        "cluster started on this computer)",
    )
    ray_workers: bpy.props.IntProperty(
        name="Workers", default=0, min=0, soft_max=512,
        description="Ray actors to fly on, one CPU each; 0 uses every CPU of the cluster",
    )
    duration: bpy.props.FloatProperty(
        name="Flight Duration", default=FLIGHT.duration, min=0.1, soft_max=120.0, unit="TIME_ABSOLUTE",
        description="Longest flight of each creature in seconds (it ends sooner if the creature falls "
        "to the preset's floor)",
    )
    air_density: bpy.props.FloatProperty(
        name="Air Density", default=FLIGHT.air_density, min=0.0, soft_max=10.0, precision=3,
        description="Density of the air in kg/m³ (the study: 1.28; 0 flies in a vacuum)",
    )
    drag_coefficient: bpy.props.FloatProperty(
        name="Drag Coefficient", default=FLIGHT.drag_coefficient, min=0.0, soft_max=5.0, precision=3,
        description="Drag coefficient Cd of the creature's surface triangles (the study: 1.1, on every one; "
        "natural: 3.4, a flapping plate's, on the wings and tail, the rest dragging as a bluff body)",
    )
    show_plot: bpy.props.BoolProperty(
        name="Show Fitness Plot", default=True, update=_redraw_viewports,
        description="Draw the best, mean and worst fitness of each generation in a corner of the 3D "
        "viewport while the creature has an evolution run",
    )
    inspection: bpy.props.CollectionProperty(type=FlapInspectionLine, description="Last inspection")
    inspected_armature: bpy.props.StringProperty(
        name="Inspected Armature", description="The armature the last inspection is about",
    )
    # The flight quality of the last champion measured (blender/flight_quality.py), shown in Results
    # while its run still holds that champion; Flap writes them, a script reads them.
    flight_quality_of: bpy.props.StringProperty(
        name="Flight Quality Of", description="The champion the flight quality below was measured of: its "
        "run's Text, generation and fitness (empty: none measured)",
    )
    flight_upright: bpy.props.FloatProperty(
        name="Upright", subtype="FACTOR", min=0.0, max=1.0,
        description="Share of the champion's flight with its torso tilted under 60° from upright",
    )
    flight_aloft: bpy.props.FloatProperty(
        name="Aloft", subtype="FACTOR", min=0.0, max=1.0,
        description="Share of the champion's flight flown above the floor (all of it: it never came down)",
    )
    flight_wingbeat: bpy.props.FloatProperty(
        name="Wingbeat", description="The champion's wingbeat in Hz (-1: its wings did not beat twice)",
    )
    flight_natural_wingbeat: bpy.props.FloatProperty(
        name="Natural Wingbeat", description="The wingbeat in Hz of a bird of the creature's mass, span "
        "and wing area in the flight's air (Pennycuick 2008)",
    )
    flight_vacuum_drift: bpy.props.FloatProperty(
        name="Vacuum Drift", description="How far in m the champion's centre of mass strays from free fall "
        "flown with no air and no floor: momentum the physics made from nothing (-1: that flight failed)",
    )
    flight_poor: bpy.props.EnumProperty(
        name="Poor Measures", items=FLIGHT_QUALITY_ITEMS, options={"ENUM_FLAG"},
        description="The measures of the champion's flight that make it one not to render",
    )

    def overrides(self) -> dict:
        return {role: getattr(self, prop) for role, prop, _label in ROLE_OVERRIDES if getattr(self, prop)}

    def run_settings(self, context, *, use_target_object: bool = True):
        """The `flap_addon.presets.RunSettings` of a run: the chosen preset with the panel's values
        applied, flying to the target object's world location if one is set (else the preset's
        target). Validated: a SettingError names the setting at fault."""
        chosen = preset_settings(self.preset)
        sections = {"creature": {}, "flight": {}, "evolution": {}}
        for prop, section, key in PANEL_SETTINGS:
            sections[section][key] = _exact(getattr(self, prop), getattr(getattr(chosen, section), key))
        if use_target_object and self.target is not None:
            evaluated = self.target.evaluated_get(context.evaluated_depsgraph_get())
            sections["flight"]["target"] = tuple(evaluated.matrix_world.translation)
        for section, changes in sections.items():
            chosen = chosen.replace(section, **changes)
        return chosen


# One bone override per role, named as the engine names the roles.
FlapSettings.__annotations__.update({prop: _override(label) for _role, prop, label in ROLE_OVERRIDES})

CLASSES = (FlapInspectionLine, FlapSettings)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.flap = bpy.props.PointerProperty(type=FlapSettings)
    # Overridable: a library override of an armature saves its run in the file that overrides it.
    bpy.types.Object.flap_run = bpy.props.PointerProperty(
        type=bpy.types.Text, name="Flap Run", override={"LIBRARY_OVERRIDABLE"},
        description="The text holding this creature's evolution run (champion, history, checkpoint), "
        "saved with the .blend: bake or resume from it later, on any machine")


def unregister():
    del bpy.types.Object.flap_run
    del bpy.types.Scene.flap
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
