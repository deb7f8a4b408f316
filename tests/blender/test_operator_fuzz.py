"""Every Flap operator fuzzed, in the spirit of Blender's tests/python/bl_run_operators.py.

Each `flap.*` operator is called with argument sets made from its own RNA properties
(defaults, every enum item and boolean, extreme and hostile strings and paths, a value
of the wrong type, a property it does not have), executed (EXEC_DEFAULT) and invoked
(INVOKE_DEFAULT: in background Blender runs a dialog's or file browser's operator
directly, so every invoke is meaningful here), in scenes a user or a script can make
(`CONTEXTS`): empty, the creature, with a stored run, a damaged or tampered one, extreme
or broken settings, Edit, Pose and Weight Paint Mode, a hidden collection, a cursor at no
place, a Ray cluster that is not there. A call may finish, or be refused: a RuntimeError carrying the operator's own report, or bpy's
TypeError for arguments it cannot take. Never a Python traceback from Flap's code (raised,
or printed by an update, a draw or a poll), and a call that did not finish leaves the
scene, its stored runs, Scene.flap and the files it names as they were. After every call
Flap's panels, preset menu and status bar are drawn, as Blender would.

Each argument set runs once in each context, not combined with the others' values. Evolving
stays tiny: every context sets the quick preset with 4 creatures, 1 generation and 0.5 s
flights, and a run started in a child process is cancelled at once.
"""

import importlib
import json
import math
import tempfile
import traceback
import uuid
from dataclasses import dataclass
from pathlib import Path

import bpy
import pytest

from tests.blender.test_settings_panel import Drawn, draw_all

OPERATORS = ("add_creature", "add_target", "apply_preset", "bake", "cancel", "evolve", "export_mjcf", "inspect",
             "load_example_champion", "load_run", "save_preset")
CLEAN_RESULTS = ({"FINISHED"}, {"CANCELLED"}, {"PASS_THROUGH"})
TINY_RUN = {"preset": "quick", "population": 4, "generations": 1, "duration": 0.5}
# Scene.flap at its ends (Blender clamps inf to the largest single float); population and
# generations stay tiny, and the creature falls at once, so an evolution not refused is quick.
EXTREME_SETTINGS = {"duration": math.inf, "air_density": 0.0, "drag_coefficient": math.inf, "density": math.inf,
                    "shell_thickness": math.inf, "motor_force_limit": math.inf, "seed": 2**31 - 1}
# What the fuzz's preset names and files start with, removed after each test: this session's
# own, as the user's presets folder is shared with any other Blender or test run.
FUZZ = f"flap-fuzz-{uuid.uuid4().hex[:8]}"
WRONG_TYPES = {"BOOLEAN": "yes", "INT": "1", "FLOAT": "one", "STRING": 5, "ENUM": "NO_SUCH_ITEM"}


# --- the files and runs the argument sets and contexts use ---------------------------


@pytest.fixture(scope="module")
def places():
    """The folder of the paths handed to the operators (`write_places`). A folder of its own,
    not pytest's: a concurrent pytest may prune old ones."""
    with tempfile.TemporaryDirectory(prefix=f"{FUZZ}-") as folder:
        yield Path(folder)


def write_places(root: Path) -> None:
    """Files that are no preset, a folder named like one, and where the tests run from
    ('../' and an unsaved file's '//' paths land in `root`). Written for each test: an
    export may have written over them."""
    (root / "cwd").mkdir(exist_ok=True)
    (root / f"{FUZZ}-folder.json").mkdir(exist_ok=True)
    (root / f"{FUZZ}-garbage.json").write_bytes(b"\x00\xff{not json")
    (root / f"{FUZZ}-list.json").write_text("[1, 2, 3]")
    (root / f"{FUZZ}-wrong-types.json").write_text(json.dumps(
        {"flight": {"duration": "long", "target": [1, 2]}, "evolution": {"population": [4], "elites": None},
         "creature": {"density": {"kg": 1}}}))


@pytest.fixture(scope="module")
def runs(extension_module):
    """Stored runs as their Text holds them: a tiny one and the shipped example champion."""
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.flap.add_creature()
    _settings()
    assert bpy.ops.flap.evolve(mode="WAIT") == {"FINISHED"}
    texts = {"tiny": bpy.context.scene.flap.armature.flap_run.as_string()}
    run_record = importlib.import_module(f"{extension_module}.flap_addon.run_record")
    texts["example"] = run_record.RunRecord.example("example").dumps()
    bpy.ops.wm.read_homefile(use_empty=True)
    return texts


def _settings(extra=None):
    settings = bpy.context.scene.flap
    for name, value in {**TINY_RUN, **(extra or {})}.items():  # the preset first: it sets the others
        setattr(settings, name, value)


def _creature(run_text: str | None = None):
    bpy.ops.flap.add_creature()
    armature = bpy.context.scene.flap.armature
    if run_text is not None:  # as the .blend keeps a run: a Text the armature points at
        text = bpy.data.texts.new(f"Flap Run: {armature.name}")
        text.use_fake_user = True
        text.from_string(run_text)
        armature.flap_run = text
    return armature


def _edited(text: str, edit) -> str:
    """The run's JSON with `edit(document)` done to it, indented as stored (Text.from_string
    is slow on one long line)."""
    document = json.loads(text)
    edit(document)
    return json.dumps(document, indent=1)


def _tamper_fields(document) -> None:
    document["generations"] = "many"
    del document["history"][0]["failures"]
    document["champion"]["fitness"] = "high"


def _endless_flight(document) -> None:
    document["champion"]["settings"]["flight"]["duration"] = 1e308


def _truncate_files(document) -> None:
    for name, lines in document["files"].items():
        document["files"][name] = lines[: len(lines) // 2]


def _in_mode(obj, mode: str) -> None:
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode=mode)


def _mesh_of(armature):
    return next(child for child in armature.children if child.type == "MESH")


def _in_hidden_collection() -> None:
    """New objects go into a collection hidden in the viewport."""
    collection = bpy.data.collections.new("Hidden")
    bpy.context.scene.collection.children.link(collection)
    layer = bpy.context.view_layer.layer_collection.children[collection.name]
    layer.hide_viewport = True
    bpy.context.view_layer.active_layer_collection = layer


def _cursor_at(location) -> None:
    bpy.context.scene.cursor.location = location


def _mesh_as_armature(armature) -> None:
    """Scene.flap.armature set to the creature's mesh: the panel refuses it, a script need not."""
    bpy.context.scene.flap.armature = _mesh_of(armature)


# name -> builder(runs, places); each builds its scene in an empty file, after TINY_RUN.
CONTEXTS = {
    "empty scene": lambda runs, places: None,
    "creature": lambda runs, places: _creature(),
    "stored run": lambda runs, places: _creature(runs["tiny"]),
    "example champion": lambda runs, places: _creature(runs["example"]),
    "damaged run": lambda runs, places: _creature(runs["tiny"][: len(runs["tiny"]) // 2]),
    "tampered run fields": lambda runs, places: _creature(_edited(runs["tiny"], _tamper_fields)),
    "truncated run files": lambda runs, places: _creature(_edited(runs["tiny"], _truncate_files)),
    "run of an endless flight": lambda runs, places: _creature(_edited(runs["tiny"], _endless_flight)),
    "extreme settings": lambda runs, places: (_settings(EXTREME_SETTINGS), _creature(runs["tiny"])),
    "missing preset": lambda runs, places: (_settings({"preset": f"{FUZZ}-missing"}), _creature()),
    "preset of wrong types": lambda runs, places: (
        _settings({"preset": str(places / f"{FUZZ}-wrong-types.json")}), _creature()),
    "preset name too long": lambda runs, places: (_settings({"preset": "x" * 300}), _creature()),
    "armature edit mode": lambda runs, places: _in_mode(_creature(runs["tiny"]), "EDIT"),
    "pose mode": lambda runs, places: _in_mode(_creature(runs["tiny"]), "POSE"),
    "mesh edit mode": lambda runs, places: _in_mode(_mesh_of(_creature(runs["tiny"])), "EDIT"),
    "weight paint mode": lambda runs, places: _in_mode(_mesh_of(_creature(runs["tiny"])), "WEIGHT_PAINT"),
    "hidden collection": lambda runs, places: (_in_hidden_collection(), _creature(runs["tiny"])),
    "cursor not a number": lambda runs, places: _cursor_at((math.nan, 0.0, 0.0)),
    "creature far away": lambda runs, places: (_cursor_at((1e30, 0.0, 0.0)), _creature(runs["tiny"])),
    "a mesh as the armature": lambda runs, places: _mesh_as_armature(_creature(runs["tiny"])),
    "a Ray cluster nothing answers at": lambda runs, places: (
        _settings({"run_on": "RAY", "ray_address": "127.0.0.1:1"}), _creature(runs["tiny"])),
}


def build(context: str, runs, places) -> None:
    bpy.ops.wm.read_homefile(use_empty=True)
    _settings()
    CONTEXTS[context](runs, places)


# --- the argument sets ----------------------------------------------------------------


def _string_values(prop, places: Path) -> dict:
    long = "x" * 300  # longer than a file name may be
    if prop.subtype in ("FILE_PATH", "DIR_PATH", "FILE_NAME"):
        return {"empty": "", "long": long, "missing file": str(places / f"{FUZZ}-missing.json"),
                "missing folder": str(places / f"{FUZZ}-no-folder" / f"{FUZZ}.xml"),
                "a folder": str(places / f"{FUZZ}-folder.json"), "unwritable": f"/proc/{FUZZ}.xml",
                "../": f"../{FUZZ}-up.xml", "//..": f"//../{FUZZ}-blend-up.json",
                "not json": str(places / f"{FUZZ}-garbage.json"), "a JSON list": str(places / f"{FUZZ}-list.json"),
                "wrong types": str(places / f"{FUZZ}-wrong-types.json"), "not .json": "/etc/hostname",
                "new file": str(places / f"{FUZZ}-new.xml"), "unicode": str(places / f"{FUZZ}-Flügel ☃.xml")}
    return {"empty": "", "long": long, "unicode": f"{FUZZ} Flügel ☃", "../": f"../{FUZZ}", "a slash": f"{FUZZ}/a",
            "spaces": "   ", "dots": "..", "control": f"{FUZZ}\t\n", "Flap's own": "default", "quick": "quick",
            "a path": str(places / f"{FUZZ}-wrong-types.json"), "plain": f"{FUZZ} plain"}


def _values(prop, places: Path) -> dict:
    """label -> value for one property of the operator's RNA."""
    if prop.type == "BOOLEAN":
        return {"True": True, "False": False}
    if prop.type == "ENUM":
        return {item.identifier: item.identifier for item in prop.enum_items}
    if prop.type == "INT":
        return {"0": 0, "-1": -1, "min": prop.hard_min, "max": prop.hard_max}
    if prop.type == "FLOAT":
        return {"0": 0.0, "-1": -1.0, "huge": 1e308, "inf": math.inf, "-inf": -math.inf, "nan": math.nan}
    if prop.type == "STRING":
        return _string_values(prop, places)
    return {}


def argument_sets(operator: str, places: Path) -> dict:
    """label -> keyword arguments: the defaults, each property alone at each of its values and
    with a value of the wrong type, and a property the operator does not have."""
    rna = getattr(bpy.ops.flap, operator).get_rna_type()
    sets = {"defaults": {}}
    for prop in rna.properties:
        if prop.identifier == "rna_type":
            continue
        for label, value in _values(prop, places).items():
            sets[f"{prop.identifier}={label}"] = {prop.identifier: value}
        sets[f"{prop.identifier}=wrong type"] = {prop.identifier: WRONG_TYPES[prop.type]}
    sets["unknown property"] = {"flap_fuzz_unknown": 1}
    return sets


# --- one call, judged -----------------------------------------------------------------


@dataclass
class Fault:
    context: str
    operator: str
    execution: str
    arguments: str  # the argument set's label
    what: str

    def __str__(self):
        return f"[{self.context}] flap.{self.operator}({self.execution}, {self.arguments}): {self.what}"


def _last_line(text: str) -> str:
    """A traceback's last line (the exception), cut short: enough to find the fault."""
    lines = [line for line in text.strip().splitlines() if line.strip() and not line.startswith("Location:")]
    line = lines[-1].strip() if lines else text
    return line if len(line) <= 200 else line[:200] + "…"


def _from_flap(error: BaseException, flap_dir: str) -> bool:
    return any(frame.filename.startswith(flap_dir) for frame in traceback.extract_tb(error.__traceback__))


def call(operator: str, execution: str, arguments: dict, flap_dir: str) -> tuple[bool, str | None]:
    """(whether it finished, what was wrong with how it ended: None when clean)."""
    try:
        result = getattr(bpy.ops.flap, operator)(execution, **arguments)
    except RuntimeError as error:  # the operator's report, or a Python error inside it
        return False, _last_line(str(error)) if "Traceback" in str(error) else None
    except (TypeError, ValueError) as error:  # bpy refusing the arguments, unless raised in Flap
        if _from_flap(error, flap_dir):
            return False, _last_line("".join(traceback.format_exception(error)))
        return False, None
    except Exception as error:
        return False, f"{type(error).__name__}: {error}"
    if result not in CLEAN_RESULTS:
        return False, f"returned {result}"
    return result == {"FINISHED"}, None


def _matrix(matrix) -> tuple:
    return tuple(tuple(row) for row in matrix)


def _flap_values(settings) -> dict:
    values = {}
    for prop in settings.bl_rna.properties:
        value = getattr(settings, prop.identifier)
        if prop.type == "POINTER":
            value = getattr(value, "name", None)
        elif prop.type == "COLLECTION":
            value = [item.text for item in value]
        values[prop.identifier] = repr(value)  # repr: a nan equals itself
    return values


def fuzz_files(places: Path, user_presets: Path | None) -> set[Path]:
    """The files named like the fuzz's, where its calls may write: its folder, the user's
    presets folder and the folder above it (a preset name with '../')."""
    folders = [places, *([user_presets.parent] if user_presets else [])]
    return {path for folder in folders if folder.is_dir() for path in folder.rglob(f"{FUZZ}*") if path.is_file()}


def user_presets_files(user_presets: Path | None) -> dict[Path, bytes]:
    """The user's own presets, which the fuzz may save over or remove ("My Preset" is
    save_preset's default name): all but another test run's (flap-test-*, another fuzz's)."""
    if user_presets is None or not user_presets.is_dir():
        return {}
    return {path: path.read_bytes() for path in user_presets.iterdir() if path.is_file() and (
        path.name.startswith(FUZZ) or not path.name.startswith(("flap-test-", "flap-fuzz-")))}


def snapshot(places: Path, user_presets: Path | None) -> dict:
    """The scene and the files a failed call must leave as they were."""
    data = bpy.data
    objects = {}
    for obj in data.objects:
        animation = obj.animation_data
        objects[obj.name] = (obj.type, _matrix(obj.matrix_world), getattr(obj.parent, "name", None),
                             getattr(obj.data, "name", None), obj.mode, getattr(obj.flap_run, "name", None),
                             getattr(animation and animation.action, "name", None),
                             [track.name for track in animation.nla_tracks] if animation else [],
                             [_matrix(bone.matrix_basis) for bone in obj.pose.bones] if obj.pose else [])
    scene = bpy.context.scene
    return {
        "mode": bpy.context.mode,
        "objects": objects,
        "armatures": {a.name: (a.pose_position, [(b.name, tuple(b.head_local), tuple(b.tail_local)) for b in a.bones])
                      for a in data.armatures},
        "meshes": {m.name: len(m.vertices) for m in data.meshes},
        "actions": {a.name: (a.users, a.use_fake_user, tuple(a.frame_range)) for a in data.actions},
        "texts": {t.name: t.as_string() for t in data.texts},
        "scene": (scene.frame_start, scene.frame_end, scene.frame_current, scene.render.fps, scene.render.fps_base),
        "Scene.flap": _flap_values(scene.flap),
        "files": {str(path): path.stat().st_size for path in fuzz_files(places, user_presets)},
        "user presets": {str(path): hash(content) for path, content in user_presets_files(user_presets).items()},
    }


def _changes(before: dict, after: dict) -> str:
    """What differs, by part of the snapshot and, in a part, by name."""
    changes = []
    for part, was in before.items():
        now = after[part]
        if was == now:
            continue
        if isinstance(was, dict):
            names = sorted(name for name in was.keys() | now.keys() if was.get(name) != now.get(name))
            changes.append(f"{part} changed: {', '.join(map(str, names))}"[:300])
        else:
            changes.append(f"{part} changed: {was!r} -> {now!r}"[:300])
    return "; ".join(changes)


def draw_ui(panels) -> None:
    """Flap's panels, its preset menu, its part of the status bar and the fitness plot's
    geometry (in a 1000 × 800 px viewport: background mode has no GPU), as Blender draws them."""
    draw_all()
    menu = bpy.types.FLAP_MT_presets
    menu.draw(Drawn(menu), bpy.context)
    panels.status_bar.draw_status(Drawn(bpy.types.STATUSBAR_HT_header), bpy.context)
    run = panels.run_summary.summary(bpy.context)
    if run is not None and run.history:
        _box, area = panels.fitness_plot.box_in_region(1000, 800, 1.0)
        panels.fitness_plot.plot_geometry(run.history, area)


def _printed_traceback(capfd) -> str | None:
    err = capfd.readouterr().err
    return _last_line(err[err.index("Traceback"):]) if "Traceback" in err else None


# --- the tests ------------------------------------------------------------------------


@pytest.fixture
def fuzzed(extension_module, places, monkeypatch):
    """Run from the fuzz's folder; remove the files it made, put the user's presets back."""
    write_places(places)
    monkeypatch.chdir(places / "cwd")
    presets = importlib.import_module(f"{extension_module}.blender.presets")
    live_run = importlib.import_module(f"{extension_module}.blender.live_run")
    user_presets = presets.user_presets_dir()
    made_before, presets_before = fuzz_files(places, user_presets), user_presets_files(user_presets)
    yield user_presets, live_run
    if live_run.current() is not None:
        live_run.cancel()
    for path in fuzz_files(places, user_presets) - made_before:
        path.unlink()
    for path in user_presets_files(user_presets).keys() - presets_before.keys():
        path.unlink()
    for path, content in presets_before.items():
        if not path.is_file() or path.read_bytes() != content:
            path.write_bytes(content)


def test_the_fuzz_covers_every_flap_operator():
    assert sorted(dir(bpy.ops.flap)) == sorted(OPERATORS)


def executions(operator: str) -> tuple[str, ...]:
    """Executed, and invoked if it has an invoke of its own (else Blender executes it anyway)."""
    cls = getattr(bpy.types, getattr(bpy.ops.flap, operator).get_rna_type().identifier)
    return ("EXEC_DEFAULT", "INVOKE_DEFAULT") if hasattr(cls, "invoke") else ("EXEC_DEFAULT",)


@pytest.mark.parametrize("operator", OPERATORS)
@pytest.mark.parametrize("context", CONTEXTS)
def test_every_call_finishes_or_is_refused_cleanly_changing_nothing(context, operator, runs, places, fuzzed,
                                                                    extension_module, capfd):
    user_presets, live_run = fuzzed
    panels = importlib.import_module(f"{extension_module}.panels")  # its parts imported with it
    flap_dir = str(Path(importlib.import_module(extension_module).__file__).parent)
    faults = []
    build(context, runs, places)
    capfd.readouterr()
    for label, arguments in argument_sets(operator, places).items():
        for execution in executions(operator):
            found = []
            before = snapshot(places, user_presets)
            finished, raised = call(operator, execution, arguments, flap_dir)
            if raised is not None:
                found.append(raised)
            if not finished and (changes := _changes(before, snapshot(places, user_presets))):
                found.append(f"did not finish but {changes}")
            try:
                draw_ui(panels)
            except Exception as error:
                first = str(error).splitlines()[0] if str(error) else ""
                found.append(f"then a draw raised {type(error).__name__}: {first[:200]}")
            if live_run.current() is not None:  # a run started in a child process: not left running
                cancelled, cancel_raised = call("cancel", "EXEC_DEFAULT", {}, flap_dir)
                if cancel_raised is not None or not cancelled:
                    found.append(f"then flap.cancel: {cancel_raised or 'did not finish'}")
            if (printed := _printed_traceback(capfd)) is not None and printed != raised:  # not Blender's echo
                found.append(f"printed {printed}")
            faults += [Fault(context, operator, execution, label, what) for what in found]
            if finished:
                build(context, runs, places)
                capfd.readouterr()
    if faults:
        pytest.fail("\n".join(map(str, faults)), pytrace=False)
