"""The sidebar's evolution settings, presets and target, and every Flap panel's draw.

On the real extension. Presets saved here go to Blender's user presets folder under
names starting with `flap-test-`, removed after each test.
"""

import importlib
import json
import math
import uuid

import bpy
import mujoco
import numpy as np
import pytest

from flap_addon import presets as engine_presets
from flap_addon.creature import mass_model as engine_mass_model
from flap_addon.evolution.gaits import grid_gaits

EVOLUTION_DEFAULTS = {"target": None, "preset": "natural", "population": 40, "generations": 200, "seed": 0,
                      "duration": 20.0, "air_density": 1.28, "drag_coefficient": 3.4, "show_plot": True,
                      "density": 100.0, "shell_thickness": 0.01, "motor_force_limit": 0.0}


@pytest.fixture(autouse=True)
def modules(extension_module):
    global properties, blender_presets, errors, sidebar, presets_menu, run_summary, run_record, run_storage
    global extension_presets, scene_rig, allometry, robustness, flight_quality
    module = importlib.import_module
    properties = module(f"{extension_module}.blender.properties")
    blender_presets = module(f"{extension_module}.blender.presets")
    errors = module(f"{extension_module}.flap_addon.errors")
    sidebar = module(f"{extension_module}.panels.sidebar")
    presets_menu = module(f"{extension_module}.panels.presets_menu")
    run_summary = module(f"{extension_module}.panels.run_summary")
    run_record = module(f"{extension_module}.flap_addon.run_record")
    run_storage = module(f"{extension_module}.blender.run_storage")
    extension_presets = module(f"{extension_module}.flap_addon.presets")
    scene_rig = module(f"{extension_module}.blender.scene_rig")
    allometry = module(f"{extension_module}.flap_addon.creature.allometry")
    robustness = module(f"{extension_module}.flap_addon.study.robustness")
    flight_quality = module(f"{extension_module}.blender.flight_quality")


@pytest.fixture
def user_presets():
    """The user's presets folder; presets this test saves there are removed after it."""
    folder = blender_presets.user_presets_dir(create=True)
    before = set(folder.glob("*.json"))
    yield folder
    for path in set(folder.glob("flap-test-*.json")) - before:
        path.unlink()


def _test_name():
    return f"flap-test-{uuid.uuid4().hex[:8]}"


def settings():
    return bpy.context.scene.flap


def shipped_dir():
    """The presets folder of the Flap under test (the installed copy's in the real Blender)."""
    return extension_presets.PRESETS_DIR


# Properties


def test_the_evolution_settings_exist_with_tooltips_and_the_default_presets_values():
    properties = bpy.types.Scene.bl_rna.properties["flap"].fixed_type.properties
    for name, default in EVOLUTION_DEFAULTS.items():
        assert len(properties[name].description) > 20, f"{name} has no real tooltip"
        value = getattr(settings(), name)
        assert value == (pytest.approx(default) if isinstance(default, float) else default), name
    assert properties["target"].fixed_type.identifier == "Object"
    default = engine_presets.settings("natural")
    assert settings().population == default.evolution.population
    assert settings().duration == default.flight.duration
    assert settings().air_density == pytest.approx(default.flight.air_density)
    assert settings().drag_coefficient == pytest.approx(default.flight.drag_coefficient)
    assert settings().mass_model == default.creature.mass_model == "auto"  # a game rig flies untouched
    mass_models = [item.identifier for item in properties["mass_model"].enum_items]
    assert sorted(mass_models) == sorted(engine_mass_model.MASS_MODELS)
    assert [item.identifier for item in properties["forward_axis"].enum_items] == list(
        engine_presets.CreatureSettings.FIELDS["forward_axis"].choices)
    assert settings().wing_sweep == default.creature.wing_sweep == "balance"  # game rigs model wings swept back
    assert sorted(item.identifier for item in properties["wing_sweep"].enum_items) == sorted(
        engine_presets.CreatureSettings.FIELDS["wing_sweep"].choices)


def test_the_bone_overrides_are_the_engines_roles_labelled_as_in_the_panel():
    properties_of = bpy.types.Scene.bl_rna.properties["flap"].fixed_type.properties
    assert [(prop, label) for _role, prop, label in properties.ROLE_OVERRIDES] == [
        ("body_bone", "Body"), ("head_bone", "Head"), ("tail_bone", "Tail"), ("wing_left_bone", "Left Wing"),
        ("wing_right_bone", "Right Wing")]
    assert [properties_of[prop].name for _role, prop, _label in properties.ROLE_OVERRIDES] == [
        "Body", "Head", "Tail", "Left Wing", "Right Wing"]
    assert settings().overrides() == {}


def test_flap_run_is_kept_on_objects():
    assert bpy.types.Object.bl_rna.properties["flap_run"].fixed_type.identifier == "Text"


# run_settings


@pytest.mark.parametrize("name", ["default", "paper", "quick", "tuned"])
def test_untouched_panel_values_give_exactly_the_presets_settings(name):
    """Blender keeps floats in single precision (1.28 reads 1.2799999…): a run from the
    panel equals the command line's run of the same preset all the same."""
    assert bpy.ops.flap.apply_preset(name=name) == {"FINISHED"}
    # to_dict: the extension's copy of the engine has classes of its own
    assert settings().run_settings(bpy.context).to_dict() == engine_presets.settings(name).to_dict()
    assert settings().run_settings(bpy.context).flight.air_density == engine_presets.settings(name).flight.air_density


def test_run_settings_is_the_preset_with_the_panels_values_and_the_target_objects_place():
    bpy.ops.flap.apply_preset(name="paper")
    flap = settings()
    flap.population, flap.duration, flap.air_density, flap.drag_coefficient = 24, 7.5, 1.2, 0.9
    flap.density, flap.shell_thickness, flap.motor_force_limit = 150.0, 0.02, 200.0
    parent = bpy.data.objects.new("Parent", None)
    target = bpy.data.objects.new("Goal", None)
    for obj in (parent, target):
        bpy.context.scene.collection.objects.link(obj)
    target.parent = parent
    parent.location, target.location = (1.0, 1.0, 1.0), (4.0, -4.0, 29.0)  # no view layer update: its job
    flap.target = target

    run = flap.run_settings(bpy.context)
    assert run.evolution.population == 24 and run.flight.duration == 7.5
    assert (run.flight.air_density, run.flight.drag_coefficient) == (1.2, 0.9)  # as typed, not 1.2000000476…
    assert (run.creature.density, run.creature.shell_thickness, run.creature.motor_force_limit) == (150.0, 0.02, 200.0)
    assert run.flight.target == pytest.approx((5.0, -3.0, 30.0))
    paper = engine_presets.settings("paper")
    assert run.flight.drag == "held" == paper.flight.drag  # the preset's own settings stay
    assert run.flight.control_step == paper.flight.control_step and run.evolution.elites == paper.evolution.elites

    flap.target = None
    assert flap.run_settings(bpy.context).flight.target == paper.flight.target


def test_setting_preset_from_a_script_loads_its_values_first():
    flap = settings()
    flap.preset = "quick"
    assert (flap.population, flap.duration) == (16, 5.0)
    flap.population = 8
    assert flap.run_settings(bpy.context).evolution.population == 8
    assert flap.run_settings(bpy.context).flight.duration == 5.0


@pytest.mark.parametrize("change, named", [
    ({"duration": math.nan}, "'duration'"),
    ({"air_density": math.nan}, "'air_density'"),
    ({"preset": "no such preset"}, "'preset'"),
    ({"preset": "quick", "population": 2}, "'elites'"),  # quick keeps 2 elites: they need a third
])
def test_run_settings_refuses_bad_values_by_name(change, named):
    for name, value in change.items():
        setattr(settings(), name, value)
    with pytest.raises(errors.SettingError, match=named):
        settings().run_settings(bpy.context)


def test_a_damaged_preset_file_is_refused_naming_the_file_and_the_setting(user_presets):
    name = _test_name()
    (user_presets / f"{name}.json").write_text(json.dumps({"flight": {"wind": 3}}), encoding="utf-8")
    with pytest.raises(RuntimeError, match="wind"):
        bpy.ops.flap.apply_preset(name=name)
    assert settings().preset == "natural"
    settings()["preset"] = name  # as an old file could hold it (no update)
    with pytest.raises(errors.SettingError, match=f"{name}.*wind"):
        settings().run_settings(bpy.context)


# Presets


def test_apply_preset_sets_the_panel_from_the_file_and_is_undoable():
    bpy.ops.ed.undo_push(message="start")
    bpy.ops.ed.undo_push(message="before")
    path = shipped_dir() / "quick.json"
    assert bpy.ops.flap.apply_preset("EXEC_DEFAULT", True, filepath=str(path)) == {"FINISHED"}
    assert settings().preset == "quick"
    assert (settings().population, settings().duration) == (16, 5.0)
    bpy.ops.ed.undo()
    assert (settings().preset, settings().population, settings().duration) == ("natural", 40, 20.0)
    bpy.ops.ed.redo()
    assert (settings().preset, settings().population) == ("quick", 16)
    assert {"REGISTER", "UNDO"} <= set(bpy.types.FLAP_OT_apply_preset.bl_options)


def test_a_preset_file_outside_the_preset_folders_is_kept_by_its_path(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"evolution": {"population": 12}, "flight": {"target": [1, 2, 30]}}))
    assert bpy.ops.flap.apply_preset(filepath=str(path)) == {"FINISHED"}
    assert settings().preset == str(path) and settings().population == 12
    assert settings().run_settings(bpy.context).flight.target == (1.0, 2.0, 30.0)


def test_save_preset_writes_what_apply_preset_reads_back(user_presets):
    name = _test_name()
    bpy.ops.flap.apply_preset(name="paper")
    flap = settings()
    flap.population, flap.duration, flap.drag_coefficient, flap.motor_force_limit = 30, 12.5, 0.8, 150.0
    saved = flap.run_settings(bpy.context)
    assert bpy.ops.flap.save_preset(name=name) == {"FINISHED"}
    path = user_presets / f"{name}.json"
    document = json.loads(path.read_text(encoding="utf-8"))
    assert set(document) == {"description", "creature", "flight", "evolution"}
    assert document["evolution"]["population"] == 30 and document["flight"]["drag"] == "held"
    assert engine_presets.settings(str(path)).to_dict() == saved.to_dict()  # the engine reads it as any preset
    assert flap.preset == name

    bpy.ops.flap.apply_preset(name="default")
    assert (flap.population, flap.motor_force_limit) == (40, 0.0)
    assert bpy.ops.flap.apply_preset(filepath=str(path)) == {"FINISHED"}
    assert flap.preset == name  # a user preset goes by its name
    assert (flap.population, flap.duration, flap.motor_force_limit) == (30, 12.5, 150.0)
    assert flap.run_settings(bpy.context).to_dict() == saved.to_dict()

    assert bpy.ops.flap.save_preset(name=name, remove_name=True) == {"FINISHED"}
    assert not path.exists()


@pytest.mark.parametrize("name", ["paper", "Default", "QUICK", "", "   ", "../escape", "a/b", "x.json",
                                  ".hidden", "x" * 65])
def test_save_preset_refuses_flaps_own_names_and_bad_names(user_presets, name):
    shipped = {path: path.read_bytes() for path in shipped_dir().glob("*.json")}
    before = sorted(user_presets.iterdir())
    with pytest.raises(RuntimeError, match="preset"):
        bpy.ops.flap.save_preset(name=name)
    assert {path: path.read_bytes() for path in shipped_dir().glob("*.json")} == shipped
    assert sorted(user_presets.iterdir()) == before
    assert settings().preset == "natural"


def test_save_preset_never_removes_flaps_own():
    with pytest.raises(RuntimeError, match="never overwritten"):
        bpy.ops.flap.save_preset(name="quick", remove_name=True)
    assert (shipped_dir() / "quick.json").is_file()


# Target


def test_add_target_puts_an_empty_at_the_presets_target_and_points_at_it(tmp_path):
    bpy.ops.flap.add_creature()
    creature = bpy.context.active_object
    path = tmp_path / "far.json"
    path.write_text(json.dumps({"flight": {"target": [12.5, -7.0, 33.0]}}))
    bpy.ops.flap.apply_preset(filepath=str(path))
    assert bpy.ops.flap.add_target() == {"FINISHED"}
    target = settings().target
    assert target is not None and target.name == "Flap Target" and target.type == "EMPTY"
    assert tuple(target.location) == pytest.approx((12.5, -7.0, 33.0))
    assert target.empty_display_type == "SPHERE" and target.empty_display_size == 3.0
    assert target.name in bpy.context.scene.collection.objects
    assert bpy.context.active_object == creature  # the creature is still the one found
    assert settings().run_settings(bpy.context).flight.target == pytest.approx((12.5, -7.0, 33.0))

    target.location = (0.0, 10.0, 25.0)
    assert settings().run_settings(bpy.context).flight.target == pytest.approx((0.0, 10.0, 25.0))
    bpy.ops.flap.add_target()  # another one starts at the preset's point again
    assert settings().target.name == "Flap Target.001"
    assert tuple(settings().target.location) == pytest.approx((12.5, -7.0, 33.0))


# Panels, drawn into a layout that checks each call against Blender's RNA


LAYOUT_RNA = bpy.types.UILayout.bl_rna


class CheckedProperties:
    """An operator button's properties: only the operator's own can be set."""

    def __init__(self, idname):
        category, name = idname.split(".")
        object.__setattr__(self, "_rna", getattr(getattr(bpy.ops, category), name).get_rna_type())

    def __setattr__(self, name, value):
        assert name in self._rna.properties, f"{self._rna.identifier} has no property '{name}'"


class CheckedLayout:
    """Stands for a UILayout where background mode cannot make one: each call must be a
    UILayout function with its own parameters (icons among Blender's, enum values valid),
    prop() must name a property of its data, operator() and menu() registered ones;
    calls are recorded as (function, arguments)."""

    def __init__(self, calls):
        object.__setattr__(self, "_calls", calls)

    def __setattr__(self, name, value):
        prop = LAYOUT_RNA.properties.get(name)
        assert prop is not None and not prop.is_readonly, f"UILayout has no settable '{name}'"
        if prop.type == "ENUM":
            assert value in prop.enum_items.keys(), f"UILayout.{name} = {value!r}"

    def __getattr__(self, name):
        function = LAYOUT_RNA.functions.get(name)
        if function is None:
            raise AttributeError(name)
        inputs = [p for p in function.parameters if not p.is_output]
        outputs = [p for p in function.parameters if p.is_output]

        def call(*args, **kwargs):
            assert len(args) <= len(inputs), f"{name}: too many arguments {args}"
            given = {p.identifier: value for p, value in zip(inputs, args)} | kwargs
            known = {p.identifier: p for p in inputs}
            for key, value in given.items():
                assert key in known, f"UILayout.{name}() has no parameter '{key}'"
                if known[key].type == "ENUM" and not known[key].is_enum_flag:
                    assert value in known[key].enum_items.keys(), f"{name}({key}={value!r})"
            required = {p.identifier for p in inputs if p.is_required}
            assert required <= set(given), f"{name}() lacks {required - set(given)}"
            self._calls.append((name, given))
            if name in ("prop", "prop_search"):
                data, prop = given["data"], given["property"]
                assert prop in data.bl_rna.properties, f"{data} has no property '{prop}'"
            if name == "prop_search":
                assert given["search_property"] in given["search_data"].bl_rna.properties
            if name == "operator":
                assert _operator_exists(given["operator"]), f"no operator {given['operator']}"
                return CheckedProperties(given["operator"])
            if name == "menu":
                assert getattr(bpy.types, given["menu"], None) is not None, f"no menu {given['menu']}"
            if outputs and outputs[0].type == "POINTER" and outputs[0].fixed_type.identifier == "UILayout":
                return CheckedLayout(self._calls)
            return None

        return call


class Drawn:
    """`self` for a panel's or menu's draw: its layout, and Menu's path_menu."""

    path_menu = bpy.types.Menu.path_menu

    def __init__(self, cls):
        self.bl_idname = cls.__name__
        self.layout = CheckedLayout([])
        for name in ("preset_operator", "preset_add_operator", "preset_extensions"):
            if hasattr(cls, name):
                setattr(self, name, getattr(cls, name))
        self._is_preset = getattr(cls, "_is_preset", None)
        if self._is_preset is not None:
            self._is_preset = self._is_preset.__get__(self)

    @property
    def calls(self):
        return self.layout._calls


def flap_panels():
    return [cls for cls in bpy.types.Panel.__subclasses__()
            if getattr(cls, "bl_category", None) == "Flap" and cls.is_registered]


def draw_all():
    """Each Flap panel that polls true drawn: {panel name: its calls}."""
    drawn = {}
    for cls in flap_panels():
        if hasattr(cls, "poll") and not cls.poll(bpy.context):
            continue
        panel = Drawn(cls)
        cls.draw(panel, bpy.context)
        drawn[cls.__name__] = panel.calls
    return drawn


def _texts(calls):
    return [given.get("text") for name, given in calls if name in ("label", "progress", "operator", "menu")]


def _operators(calls):
    return [given["operator"] for name, given in calls if name == "operator"]


def test_the_sidebar_has_the_new_panels_in_order():
    names = [cls.__name__ for cls in sidebar.CLASSES]
    assert names[-4:] == ["FLAP_PT_target", "FLAP_PT_evolution_settings", "FLAP_PT_evolve", "FLAP_PT_results"]
    assert {cls.__name__ for cls in flap_panels()} == set(names)


def test_every_panel_draws_in_an_empty_scene():
    drawn = draw_all()
    assert "FLAP_PT_inspection" not in drawn  # nothing inspected yet
    settings_calls = drawn["FLAP_PT_evolution_settings"]
    assert [g["property"] for n, g in settings_calls if n == "prop"] == list(sidebar.EVOLUTION_SETTINGS)
    assert ("menu", {"menu": "FLAP_MT_presets", "text": "natural", "icon": "PRESET"}) in settings_calls
    assert "flap.save_preset" in _operators(settings_calls)
    assert _operators(drawn["FLAP_PT_target"]) == ["flap.add_target"]
    assert "Flies to (40.0, 40.0, 20.0) m, from the preset" in _texts(drawn["FLAP_PT_target"])
    assert "No evolution for this creature yet" in _texts(drawn["FLAP_PT_results"])
    assert ("prop", {"data": settings(), "property": "show_plot", "icon": "GRAPH"}) in drawn["FLAP_PT_results"]
    evolve_texts = _texts(drawn["FLAP_PT_evolve"])
    assert "Evolve Flight" in evolve_texts and "Preview Champion" in evolve_texts and "Bake" in evolve_texts


def _operator_exists(idname: str) -> bool:
    category, name = idname.split(".")
    try:
        getattr(getattr(bpy.ops, category), name).get_rna_type()
    except KeyError:
        return False
    return True


def test_evolve_panel_draws_where_to_run_and_the_run_bake_and_example_buttons(extension_module):
    calls = draw_all()["FLAP_PT_evolve"]
    buttons = [(given.get("operator"), given.get("text")) for name, given in calls if name == "operator"]
    assert buttons == [("flap.evolve", "Evolve Flight"), ("flap.bake", "Preview Champion"), ("flap.bake", "Bake"),
                       ("flap.load_example_champion", None), ("flap.load_run", None)]
    assert [given["property"] for name, given in calls if name == "prop"] == ["run_on"]
    settings().run_on = "RAY"
    preferences = bpy.context.preferences.addons[extension_module].preferences
    before, preferences.ray_python = preferences.ray_python, ""
    try:
        calls = draw_all()["FLAP_PT_evolve"]
        assert [given["property"] for name, given in calls if name == "prop"] == ["run_on", "ray_address",
                                                                                 "ray_workers"]
        assert _texts(calls)[0].startswith("Run On: Ray Cluster needs a Python with Ray")
        preferences.ray_python = "/opt/ray/bin/python"
        assert _texts(draw_all()["FLAP_PT_evolve"])[0] == "Evolve Flight"  # checked when Evolve is pressed
    finally:
        preferences.ray_python = before


def test_a_bad_setting_is_shown_in_the_settings_panel():
    settings().duration = math.nan
    texts = _texts(draw_all()["FLAP_PT_evolution_settings"])
    assert any("'duration'" in (text or "") for text in texts)


def test_every_panel_draws_with_an_inspected_creature_and_a_target():
    bpy.ops.flap.add_creature()
    bpy.ops.flap.inspect()
    bpy.ops.flap.add_target()
    drawn = draw_all()
    inspection = [given["text"] for name, given in drawn["FLAP_PT_inspection"] if name == "label"]
    assert inspection == [line.text for line in settings().inspection]  # no region: one line each
    assert any(text.startswith("Flies to (40.0, 40.0, 20.0) m, from 'Flap Target'")
               for text in _texts(drawn["FLAP_PT_target"]))
    assert [given["property"] for name, given in drawn["FLAP_PT_roles"] if name == "prop_search"] == [
        prop for _role, prop, _label in properties.ROLE_OVERRIDES]


def _stored_run(directory, generations_goal=5, generations=2):
    """The scene's creature with a short stored run (the engine's, stored as flap.evolve does)."""
    bpy.ops.flap.add_creature()
    bpy.ops.flap.apply_preset(name="quick")
    settings().population, settings().duration = 4, 0.3
    armature, spec = scene_rig.creature_from_scene(bpy.context)
    new = run_record.NewRun(spec, settings().run_settings(bpy.context), 0)
    evolution = iter(run_record.EvolutionHere(directory, generations_goal, new))
    for _ in range(generations):
        _line, record = next(evolution)
    run_storage.store_run(armature, record)
    return armature, record


def test_results_panel_shows_a_stored_run(tmp_path):
    _armature, record = _stored_run(tmp_path / "run")
    calls = draw_all()["FLAP_PT_results"]
    progress = [given for name, given in calls if name in ("progress", "label") and "Generation" in
                (given.get("text") or "")]
    assert progress and progress[0]["text"].startswith("Generation 2 / 5")
    if "progress" in LAYOUT_RNA.functions:  # Blender 4.0 and newer
        assert progress[0]["factor"] == pytest.approx(0.4)
    texts = _texts(calls)
    best = max(row["best"] for row in record.history)
    assert sidebar.format_fitness(best) in texts and "Best" in texts and "Failures" in texts
    assert "Time Left" not in texts  # not running
    assert run_summary.summary(bpy.context).warning is None  # no gait search to warn of


def test_results_panel_warns_when_no_fixed_wingbeat_kept_the_creature_up(tmp_path):
    bpy.ops.flap.add_creature()
    bpy.ops.flap.apply_preset(name="natural")  # its gait search flies a grid of fixed wingbeats first
    settings().population, settings().duration = 4, 0.3
    armature, spec = scene_rig.creature_from_scene(bpy.context)
    chosen = settings().run_settings(bpy.context)
    falling = chosen.replace("flight", floor=chosen.flight.start[2] - 0.05)  # none stays above it
    _line, record = next(iter(run_record.EvolutionHere(tmp_path / "run", 2, run_record.NewRun(spec, falling, 0))))
    run_storage.store_run(armature, record)
    shown = run_summary.summary(bpy.context)
    assert shown.warning == record.gait_warning
    grid = len(grid_gaits(chosen.evolution.gait_wingbeats))
    assert shown.warning.startswith(f"None of the {grid:,} fixed wingbeats of the gait search kept '{spec.name}' up")
    labels = [(given["text"], given.get("icon")) for name, given in draw_all()["FLAP_PT_results"] if name == "label"]
    assert (shown.warning, "ERROR") in labels


def test_results_panel_shows_a_damaged_run_as_an_error(tmp_path):
    armature, _record = _stored_run(tmp_path / "run")
    armature.flap_run.from_string("{")
    shown = run_summary.summary(bpy.context)
    assert shown.state == "unreadable" and shown.error.startswith("Text 'Flap Run: FlapCreatureRig' is not valid")
    labels = [(given["text"], given.get("icon")) for name, given in draw_all()["FLAP_PT_results"] if name == "label"]
    assert (shown.error, "ERROR") in labels


def test_results_panel_shows_the_example_champions_flight_quality():
    bpy.ops.flap.load_example_champion()
    flap = settings()
    shown = run_summary.summary(bpy.context)
    record = run_storage.stored_record(flap.armature)
    assert shown.champion.startswith(f"Flap Run: FlapCreatureRig: generation {record.champion().generation}, fitness ")
    assert flap.flight_quality_of == shown.champion  # measured once, of this champion
    spec, flight = record.creature(), record.champion().settings.flight
    natural = allometry.natural_wingbeat(spec, flight.gravity, flight.air_density)
    assert flap.flight_natural_wingbeat == pytest.approx(natural, rel=1e-6) and 1.0 < natural < 3.0
    assert 0.0 <= flap.flight_upright <= 1.0 and flap.flight_wingbeat > 0.0
    assert math.isfinite(flap.flight_vacuum_drift) and flap.flight_vacuum_drift >= 0.0
    low, high = robustness.WINGBEAT_BAND
    assert flap.flight_poor == {name for name, poor in (
        ("aloft", flap.flight_aloft < 1.0), ("upright", flap.flight_upright < robustness.UPRIGHT_SHARE),
        ("wingbeat", not low * natural <= flap.flight_wingbeat <= high * natural),
        ("vacuum_drift", flap.flight_vacuum_drift > robustness.vacuum.HONEST_DRIFT)) if poor}
    assert flap.flight_poor == set()  # the shipped example is a flight to render
    calls = draw_all()["FLAP_PT_results"]
    labels = {given["text"]: given.get("icon") for name, given in calls if name == "label"}
    for label, poor in (("Aloft", "aloft"), ("Upright", "upright"), ("Wingbeat", "wingbeat"),
                        ("Vacuum Drift", "vacuum_drift")):
        assert labels[label] == ("ERROR" if poor in flap.flight_poor else "CHECKMARK"), label
    assert f"{flap.flight_upright:.0%}" in labels and f"{flap.flight_vacuum_drift:.2f} m" in labels
    assert f"{flap.flight_wingbeat:.1f} Hz (natural {natural:.1f})" in labels
    flap.flight_quality_of = "Flap Run: another creature's"  # measures of another champion are not shown
    assert "Flight Quality" in labels and "Flight Quality" not in _texts(draw_all()["FLAP_PT_results"])


def test_the_flight_quality_rows_say_what_is_not_known():
    # a measure not taken is stored as UNKNOWN, never as nan or inf (no NaN reaches Blender data)
    assert [flight_quality.known(value) for value in (math.nan, math.inf, -math.inf, 0.25)] == [-1.0] * 3 + [0.25]
    flap = settings()
    flap.flight_upright, flap.flight_wingbeat, flap.flight_natural_wingbeat = 0.975, -1.0, 1.68
    flap.flight_aloft, flap.flight_vacuum_drift, flap.flight_poor = 0.11, -1.0, {"aloft", "wingbeat", "vacuum_drift"}
    assert sidebar.quality_rows(flap) == [("Aloft", "11%", True), ("Upright", "98%", False),
                                          ("Wingbeat", "– (natural 1.7)", True), ("Vacuum Drift", "–", True)]
    descriptions = [item.description for item in
                    bpy.types.Scene.bl_rna.properties["flap"].fixed_type.properties["flight_poor"].enum_items]
    low, high = robustness.WINGBEAT_BAND
    assert "before the flight's end" in descriptions[0]
    assert f"{robustness.UPRIGHT_SHARE:.0%}" in descriptions[1] and f"{low:g} to {high:g}" in descriptions[2]
    assert f"{robustness.vacuum.HONEST_DRIFT:g} m" in descriptions[3]  # the tooltips say the engine's bounds


def test_results_rows_and_progress_for_a_live_run():
    history = [{"generation": g, "best": 100.0 * g, "mean": 0.0, "worst": 0.0, "failures": 1, "closest": 9.0}
               for g in range(2)]
    history += [{"generation": g, "best": 100.0 * g, "mean": 0.0, "worst": 0.0, "failures": 0, "closest": 9.0}
                for g in range(2, 29)]
    history.append({"generation": 29, "best": 12345.678, "mean": float("nan"), "worst": float("-inf"),
                    "failures": 1, "closest": 2.345})  # the newest generation's, and failures in all
    live = run_summary.RunSummary("Bird", "running", 120, history, elapsed=125.4, eta=3725.0)
    assert sidebar.results_rows(live) == [("Best", "12,345.7"), ("Mean", "–"), ("Closest Approach", "2.35 m"),
                                          ("Elapsed", "2 min"), ("Time Left", "1 h 02 min"),
                                          ("Failures", "3")]
    assert sidebar.progress(live) == (0.25, "Generation 30 / 120")
    assert sidebar.progress(run_summary.RunSummary("Bird", "champion", 0, [], 0.0))[0] == 0.0
    assert [sidebar.format_seconds(s) for s in (None, math.nan, 0.4, 59.6, 3600)] == ["–", "–", "0 s", "1 min",
                                                                                    "1 h 00 min"]


def test_wrapping_keeps_every_word_and_fits_the_width():
    text = "Warning: 'wing.L' has 12 degenerate triangles (zero area), left out of the drag surface"
    measure = lambda line: 7 * len(line)  # noqa: E731
    lines = sidebar.wrap_text(text, 140, measure)
    assert " ".join(lines) == text and len(lines) > 2
    assert all(measure(line) <= 140 or " " not in line for line in lines)
    assert sidebar.wrap_text(text, None, measure) == [text]
    assert sidebar.wrap_text("averyveryverylongword", 20, measure) == ["averyveryverylongword"]
    assert sidebar.wrap_text("", 100, measure) == [""]


def test_preset_menu_lists_flaps_presets_then_the_users(user_presets):
    name = _test_name()
    bpy.ops.flap.save_preset(name=name)
    lookalike = user_presets / "Quick.json"  # a user file named like one of Flap's is left out
    made = not lookalike.exists()
    if made:
        lookalike.write_text("{}", encoding="utf-8")
    try:
        menu = Drawn(presets_menu.FLAP_MT_presets)
        presets_menu.FLAP_MT_presets.draw(menu, bpy.context)
    finally:
        if made:
            lookalike.unlink()
    applied = [given["text"] for call, given in menu.calls
               if call == "operator" and given["operator"] == "flap.apply_preset"]
    shipped = sorted(path.stem for path in shipped_dir().glob("*.json"))
    assert applied[:len(shipped)] == shipped
    assert name in applied[len(shipped):] and "Quick" not in applied
    removes = [given for call, given in menu.calls if call == "operator" and given.get("icon") == "REMOVE"]
    assert len(removes) == len(applied) - len(shipped)  # only the user's presets can be removed
    assert any(call == "operator" and given.get("icon") == "ADD" for call, given in menu.calls)


def test_flaps_preferences_draw_the_python_with_ray_and_what_it_needs(extension_module):
    preferences = bpy.context.preferences.addons[extension_module].preferences

    class Drawing:  # the preferences, with a checked layout to draw into
        layout = CheckedLayout([])

        def __getattr__(self, name):
            return getattr(preferences, name)

    drawing = Drawing()
    type(preferences).draw(drawing, bpy.context)
    calls = drawing.layout._calls
    assert [given["property"] for name, given in calls if name == "prop"] == ["ray_python"]
    assert f"mujoco-core=={mujoco.__version__} numpy=={np.__version__} ray" in _texts(calls)[0]
