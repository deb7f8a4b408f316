"""A scripted session in Blender's real UI: Flap's sidebar tab, observed and photographed.

    xvfb-run blender --python tests/ui/sidebar_scenario.py -- OUT_DIR

Started by tests/ui/test_sidebar.py in the real Blender (under Xvfb), with the user's
preferences, in which the installed Flap is enabled: nothing here enables it. Driven by
bpy.app.timers, as the UI runs its event loop:

1. add the paper creature (`flap.add_creature`) and inspect it (`flap.inspect`), as the
   buttons would, in the 3D viewport's context;
2. open the viewport's sidebar (N panel) on the Flap tab and let Blender redraw it, while a
   hook on each Flap panel's draw counts the draws and records the buttons it makes;
3. photograph the screen (`xwd -root`, as `bpy.ops.screen.screenshot` gives black under
   Xvfb) to OUT_DIR/sidebar.png and .ppm (the test reads the pixels from the .ppm), then
   again on the sidebar's View tab (sidebar_view_tab.ppm);
4. back on the Flap tab, Evolve Flight as its button calls it (invoked in the sidebar), with a
   heartbeat timer of the scenario's own and a redraw counter on the viewport; orbit the
   viewport meanwhile; photograph the run (evolving.png); press Esc (simulated key events:
   Blender runs with --enable-event-simulate) and time how soon the run stops;
5. bake the champion as its button does (flown in a child process, the heartbeat kept), play
   the animation, photograph the flight (baked.png); bake again and press Esc at once; then
   Load Example Champion in an emptied scene and photograph its flight path (example.png);
6. save the file, open it again, bake, press Ctrl+Z and Ctrl+Shift+Z (the issue's abort
   after undo in a reopened file);
7. write what was seen to OUT_DIR/observations.json and quit.

Any error is recorded in the observations (never only printed), and Blender still quits.
"""

import json
import re
import sys
import time
from pathlib import Path

import addon_utils
import bpy

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the checkout: its tools/
from tools import ui_screen  # noqa: E402
from tools.ui_screen import view3d  # noqa: E402

OUT = Path(sys.argv[sys.argv.index("--") + 1])
MODULE = "bl_ext.user_default.flap"
CATEGORY = "Flap"
STEP = 0.5  # s between steps: Blender redraws in between
DRAWS_WANTED = 2  # draws of the main panel seen before the photograph (the last one complete)
DEADLINE = 400.0  # s from the first step, a guard for a stuck step (the test's own timeout is 600 s): a
# loaded machine took the scenario past 150 s, and the last bake was judged before it ended

observations = {"errors": [], "draws": {}, "buttons": {}, "props": {}, "steps": []}
started = time.monotonic()


def note(step):
    observations["steps"].append(f"{time.monotonic() - started:.1f} s: {step}")


class RecordingLayout:
    """Stands for a panel's UILayout: every call goes to the real layout (so Blender draws
    exactly what the panel's own draw makes) and operator buttons and properties are
    recorded; sub-layouts (row, column, box, split…) are wrapped in turn."""

    def __init__(self, layout, panel):
        self._layout, self._panel = layout, panel

    def __getattr__(self, name):
        attr = getattr(self._layout, name)
        if not callable(attr):
            return attr

        def call(*args, **kwargs):
            result = attr(*args, **kwargs)
            if name == "operator":
                operator = args[0] if args else kwargs["operator"]
                text = kwargs.get("text")
                label = text if text is not None else _operator_label(operator)
                observations["buttons"][self._panel].append([operator, label])
            elif name in ("prop", "prop_search"):
                observations["props"][self._panel].append(args[1] if len(args) > 1 else kwargs["property"])
            if isinstance(result, bpy.types.UILayout):
                return RecordingLayout(result, self._panel)
            return result

        return call

    def __setattr__(self, name, value):
        if name.startswith("_"):
            object.__setattr__(self, name, value)
        else:
            setattr(self._layout, name, value)


class RecordingPanel:
    """`self` for a panel's draw: its attributes, but the recording layout."""

    def __init__(self, panel, name):
        self._panel, self.layout = panel, RecordingLayout(panel.layout, name)

    def __getattr__(self, name):
        return getattr(self._panel, name)


def _operator_label(idname):
    category, name = idname.split(".")
    return getattr(getattr(bpy.ops, category), name).get_rna_type().name


def flap_panels():
    """The panel classes of category Flap that Blender has (registered by the extension)."""
    return sorted((cls for cls in bpy.types.Panel.__subclasses__()
                   if getattr(cls, "bl_category", None) == CATEGORY), key=lambda cls: cls.__name__)


def hook_draws():
    for cls in flap_panels():
        cls.draw = counted_draw(cls.__name__, cls.draw)


def counted_draw(name, draw):
    """`draw` that counts its calls and, up to the DRAWS_WANTED-th, records the buttons and
    properties it makes (those of the last such draw are kept).

    Takes exactly (self, context): Blender passes as many arguments as the function
    declares (default arguments included, left unset: a crash)."""

    def counted(self, context):
        info = observations["draws"].setdefault(name, {"count": 0, "slowest": 0.0})
        info["count"] += 1
        info.update(area=context.area.type, region=context.region.type)
        if info["count"] <= DRAWS_WANTED:
            observations["buttons"][name], observations["props"][name] = [], []
            return draw(RecordingPanel(self, name), context)
        began = time.perf_counter()
        try:
            return draw(self, context)
        finally:
            info["slowest"] = max(info["slowest"], time.perf_counter() - began)

    return counted


def rect(region):
    return {"x": region.x, "y": region.y, "width": region.width, "height": region.height}


def step_setup():
    note("setup")
    observations["blender"] = bpy.app.version_string
    observations["extension_enabled"] = addon_utils.check(MODULE)[1]
    observations["flap_panels"] = {cls.__name__: {"registered": cls.is_registered,
                                                  "parent": getattr(cls, "bl_parent_id", ""),
                                                  "space": cls.bl_space_type, "region": cls.bl_region_type}
                                   for cls in flap_panels()}
    hook_draws()
    window, area, main, _sidebar = view3d()
    bpy.data.objects.remove(bpy.data.objects["Cube"])  # the start file's cube would hide the creature
    with bpy.context.temp_override(window=window, area=area, region=main):
        observations["add_creature"] = sorted(bpy.ops.flap.add_creature())
        observations["inspect"] = sorted(bpy.ops.flap.inspect())
        for obj in bpy.context.scene.objects:
            obj.select_set(obj.parent == bpy.context.active_object or obj == bpy.context.active_object)
        bpy.ops.view3d.view_selected()
    observations["inspection"] = [line.text for line in bpy.context.scene.flap.inspection]
    area.spaces.active.show_region_ui = True
    area.tag_redraw()


def step_open_tab():
    _window, area, _main, sidebar = view3d()
    # Until the opened sidebar has drawn once it has no tabs: its category reads
    # "UNSUPPORTED", and Blender 4.3 crashes when one is assigned then.
    if sidebar.active_panel_category == "UNSUPPORTED" and time.monotonic() - started < DEADLINE:
        area.tag_redraw()
        return STEP
    note("open the Flap tab")
    observations["sidebar_tabs_before"] = {"active": sidebar.active_panel_category, "tabs": tabs(sidebar)}
    sidebar.active_panel_category = CATEGORY
    sidebar.tag_redraw()


def tabs(region):
    """The region's tabs (panel categories) as Blender lists them: the enum's items are made
    at run time from the categories drawn, and an unknown name is refused with the list."""
    try:
        region.active_panel_category = "no such tab"
    except TypeError as error:
        found = re.search(r"not found in \((.*)\)", str(error))
        return re.findall(r"'([^']*)'", found.group(1)) if found else [str(error)]
    raise AssertionError("an unknown tab was accepted")


def step_wait_for_draws():
    window, area, _main, sidebar = view3d()
    count = observations["draws"].get("FLAP_PT_creature", {}).get("count", 0)
    if count < DRAWS_WANTED and time.monotonic() - started < DEADLINE:
        area.tag_redraw()
        return STEP
    note(f"main panel drawn {count} times")
    observations["sidebar"] = {"shown": area.spaces.active.show_region_ui, "tabs": tabs(sidebar),
                               "active_category": sidebar.active_panel_category, **rect(sidebar)}
    observations["viewport"] = rect(area)
    observations["window"] = {"x": window.x, "y": window.y, "width": window.width, "height": window.height}
    with bpy.context.temp_override(window=window):
        bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=1)


photo_times = []  # (start, end) of each photograph: the scenario's own pause, not Flap's


def photograph(*names):
    began = time.monotonic()
    ui_screen.photograph(*(OUT / name for name in names))
    photo_times.append((began, time.monotonic()))


def step_photograph():
    note("photograph")
    photograph("sidebar.png", "sidebar.ppm")
    observations["screenshot"] = "sidebar.png"


def step_other_tab():
    """The View tab, photographed too: the test compares, so the sidebar's pixels are seen
    to change with its tab (the Flap tab's are its own)."""
    note("open the View tab")
    window, area, _main, sidebar = view3d()
    sidebar.active_panel_category = "View"
    area.tag_redraw()
    with bpy.context.temp_override(window=window):
        bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=1)


def step_photograph_other():
    note("photograph the View tab")
    _window, _area, _main, sidebar = view3d()
    observations["other_tab"] = sidebar.active_panel_category
    photograph("sidebar_view_tab.ppm")


RUN_SETTINGS = {"preset": "quick", "population": 16, "duration": 5.0, "generations": 1000, "seed": 2}
HEARTBEAT = 0.05  # s: the scenario's own timer, which must keep firing during the run
BASELINE = 4.0  # s of orbiting with no run, first
GENERATIONS_SEEN = 4  # before the photograph and Esc
heartbeat = {"beats": [], "on": False}
redraws = {"count": 0}


def session():
    import importlib
    return importlib.import_module(f"{MODULE}.blender.live_run")


def shown_summary():
    """What the Results panel shows of the run (its history left out)."""
    import importlib
    shown = importlib.import_module(f"{MODULE}.panels.run_summary").summary(bpy.context)
    if shown is None:
        return {}
    return {name: getattr(shown, name) for name in ("armature", "state", "error", "running", "generation",
                                                       "generations", "best", "mean", "worst", "failures",
                                                       "elapsed", "eta")}


def beat():
    if not heartbeat["on"]:
        return None
    heartbeat["beats"].append(time.monotonic())
    return HEARTBEAT


def count_redraw():
    redraws["count"] += 1


def largest_gap(beats):
    """The longest wait between heartbeats, the scenario's own photographs left out."""
    gap, at = max((b - a, a) for a, b in zip(beats, beats[1:])
                  if not any(a < end and b > begin for begin, end in photo_times))
    note(f"largest heartbeat gap {gap:.3f} s from {at - started:.2f} s")
    return gap


def orbit():
    window, area, main, _sidebar = view3d()
    with bpy.context.temp_override(window=window, area=area, region=main):
        bpy.ops.view3d.view_orbit(angle=0.15, type="ORBITLEFT")


def step_first_run():
    """A first, one-generation run (in this process): the creature has a history, so the
    fitness plot draws from here on, and its first draw (shader compilation, slow under
    software OpenGL) is not timed in the steps below."""
    note("a one-generation run first")
    flap = bpy.context.scene.flap
    for name, value in RUN_SETTINGS.items():
        setattr(flap, name, value)
    flap.generations = 1
    observations["first_run"] = sorted(bpy.ops.flap.evolve(mode="WAIT"))
    _window, area, _main, sidebar = view3d()
    sidebar.active_panel_category = CATEGORY
    area.tag_redraw()


def step_baseline():
    """The same heartbeat and orbiting with no run: what this machine's UI gives anyway."""
    if not heartbeat["on"]:
        note("baseline: orbit without a run")
        _window, _area, _main, sidebar = view3d()
        sidebar.active_panel_category = CATEGORY
        heartbeat.update(on=True, baseline_from=time.monotonic())
        bpy.app.timers.register(beat, first_interval=HEARTBEAT)
    orbit()
    if time.monotonic() - heartbeat["baseline_from"] < BASELINE:
        return 0.2
    observations["baseline"] = {"heartbeat_largest_gap": largest_gap(heartbeat["beats"]),
                                "heartbeats": len(heartbeat["beats"])}
    heartbeat["beats"] = []


def timed_ticks():
    """Flap's timer callback, timed: its share of the UI thread."""
    module = session()
    original = module.tick

    def tick():
        began = time.perf_counter()
        try:
            return original()
        finally:
            ticks.append(time.perf_counter() - began)

    module.tick = tick  # begin() registers the module's `tick`, looked up when called


ticks = []


def step_start_evolve():
    """Evolve Flight as its button calls it: invoked in the sidebar."""
    note("evolve flight")
    window, area, _main, sidebar = view3d()
    for name, value in RUN_SETTINGS.items():
        setattr(bpy.context.scene.flap, name, value)
    redraws["handle"] = bpy.types.SpaceView3D.draw_handler_add(count_redraw, (), "WINDOW", "POST_PIXEL")
    timed_ticks()
    with bpy.context.temp_override(window=window, area=area, region=sidebar):
        observations["evolve"] = sorted(bpy.ops.flap.evolve("INVOKE_DEFAULT"))
    observations["run"] = {"started": time.monotonic(), "redraws_before": redraws["count"]}


def step_orbit_while_running():
    """Orbit the viewport (as a user would meanwhile) until a few generations are in."""
    orbit()
    live = session().current()
    if live is not None and live.generation < GENERATIONS_SEEN and time.monotonic() - started < DEADLINE:
        return 0.2
    note(f"generation {live.generation if live else None} while orbiting")
    observations["run"]["generation_seen"] = live.generation if live else None


def step_scroll_to_results():
    """Scroll the sidebar down to the Evolve and Results panels, as a user would to watch."""
    window, area, _main, sidebar = view3d()
    with bpy.context.temp_override(window=window, area=area, region=sidebar):
        for _ in range(4):
            bpy.ops.view2d.scroll_down(page=True)


def step_photograph_running():
    note("photograph the run")
    photograph("evolving.png")


escaped = {}  # the live run Esc stops: its child is looked at once it has stopped


def step_escape():
    """Esc, as the keyboard sends it (Blender runs with --enable-event-simulate)."""
    note("press Esc")
    window, _area, _main, _sidebar = view3d()
    escaped["live"] = session().current()
    observations["run"]["escape"] = time.monotonic()
    window.event_simulate(type="ESC", value="PRESS")
    window.event_simulate(type="ESC", value="RELEASE")


def step_wait_cancelled():
    live = session().current()
    waited = time.monotonic() - observations["run"]["escape"]
    if live is not None and time.monotonic() - started < DEADLINE:
        return 0.01
    heartbeat["on"] = False
    bpy.types.SpaceView3D.draw_handler_remove(redraws["handle"], "WINDOW")
    run = observations["run"]
    beats = heartbeat["beats"]
    run.update(stopped_after_escape=waited if live is None else None, heartbeat_largest_gap=largest_gap(beats),
               heartbeats=len(beats), ticks=len(ticks), slowest_tick=max(ticks, default=None),
               tick_seconds=sum(ticks), child_returncode=escaped["live"].child.returncode if escaped["live"] else None,
               redraws_during_run=redraws["count"] - run["redraws_before"],
               summary=shown_summary())
    armature = bpy.context.scene.flap.armature
    run["stored_text"] = armature.flap_run.name if armature.flap_run else None
    stored = json.loads(armature.flap_run.as_string()) if armature.flap_run else {"history": []}
    run["generation_seconds"] = [row["seconds"] for row in stored["history"]]
    note(f"stopped {waited:.2f} s after Esc")


def bake_operator():
    import importlib
    return importlib.import_module(f"{MODULE}.operators.bake")


def invoke_bake():
    """Bake as its button calls it: invoked in the sidebar (flown in a child process)."""
    window, area, _main, sidebar = view3d()
    with bpy.context.temp_override(window=window, area=area, region=sidebar):
        return sorted(bpy.ops.flap.bake("INVOKE_DEFAULT"))


def baking():
    return bool(bake_operator()._flying) and time.monotonic() - started < DEADLINE


def action_names():
    return sorted(action.name for action in bpy.data.actions)


def step_bake():
    note("bake")
    heartbeat.update(on=True, beats=[])
    bpy.app.timers.register(beat, first_interval=HEARTBEAT)
    observations["bake"] = {"invoked": invoke_bake(), "started": time.monotonic()}


def step_wait_baked():
    bake = observations["bake"]
    if baking():
        orbit()
        return 0.05
    heartbeat["on"] = False
    armature = bpy.context.scene.flap.armature
    action = armature.animation_data.action if armature.animation_data else None
    bake.update(seconds=time.monotonic() - bake["started"], heartbeat_largest_gap=largest_gap(heartbeat["beats"]),
                action=action.name if action else None)
    note(f"baked in {bake['seconds']:.2f} s")


def step_play():
    note("play")
    window, area, main, _sidebar = view3d()
    with bpy.context.temp_override(window=window, area=area, region=main):
        armature = bpy.context.scene.flap.armature
        bpy.context.scene.frame_set(bpy.context.scene.frame_start)
        observations["play_start"] = list(armature.matrix_world.translation)
        bpy.ops.screen.animation_play()
    observations["play_started"] = time.monotonic()


def step_photograph_playing():
    if time.monotonic() - observations["play_started"] < 1.5:
        return 0.1
    window, area, main, _sidebar = view3d()
    scene = bpy.context.scene
    observations["play_frame"] = scene.frame_current
    observations["play_now"] = list(scene.flap.armature.matrix_world.translation)
    with bpy.context.temp_override(window=window, area=area, region=main):
        bpy.ops.screen.animation_cancel(restore_frame=False)
        bpy.ops.view3d.view_selected()
    note(f"played to frame {scene.frame_current}")


def step_photograph_baked():
    photograph("baked.png")


EXAMPLE_FRAME = 200  # mid-flight of the example champion


def step_example_champion():
    """Load Example Champion in a new empty scene: real flight, a motion path to show it."""
    note("load example champion")
    window, area, main, _sidebar = view3d()
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    with bpy.context.temp_override(window=window, area=area, region=main):
        observations["example"] = sorted(bpy.ops.flap.load_example_champion())
        armature = bpy.context.scene.flap.armature
        scene = bpy.context.scene
        armature.animation_visualization.motion_path.show_frame_numbers = False
        bpy.ops.object.paths_calculate(display_type="RANGE", range="SCENE")
        scene.flap.preset = "natural"  # the example's: Add Target puts the Empty where it flies to
        bpy.ops.flap.add_target()
        area.spaces.active.show_region_ui = False  # the whole viewport for the flight
        scene.frame_set(scene.frame_start)
        bpy.ops.view3d.view_all()  # the creature at its start and the target: the flight between
        scene.frame_set(EXAMPLE_FRAME)
        observations["example_at_frame"] = list(armature.matrix_world.translation)
    area.tag_redraw()


def step_photograph_example():
    photograph("example.png")


def press(key, **modifiers):
    """A key as the keyboard sends it (Blender runs with --enable-event-simulate)."""
    window = view3d()[0]
    window.event_simulate(type=key, value="PRESS", **modifiers)
    window.event_simulate(type=key, value="RELEASE", **modifiers)


def step_bake_and_escape():
    """Bake again and press Esc at once: the bake stops, nothing keyed."""
    note("bake, then Esc")
    observations["bake_escaped"] = {"actions_before": action_names(), "invoked": invoke_bake()}
    escaped["bake"] = bake_operator()._flying[0]._child if bake_operator()._flying else None
    press("ESC")


def step_wait_bake_escaped():
    if baking():
        return 0.05
    child = escaped["bake"]
    observations["bake_escaped"].update(actions_after=action_names(),
                                        child_returncode=child.process.returncode if child else None,
                                        child_files_left=child.path.exists() if child else None)


REOPENED = "reopened.blend"


def step_save_and_reopen():
    """Save the file with its stored run and open it again, as a user would the next day."""
    note("save and reopen")
    path = str(OUT / REOPENED)
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)


def step_bake_reopened():
    note("bake in the reopened file")
    observations["reopened"] = {"actions_before": action_names(), "invoked": invoke_bake()}


def step_wait_baked_reopened():
    if baking():
        return 0.05
    observations["reopened"]["actions_baked"] = action_names()
    press("Z", ctrl=True)  # Ctrl+Z: undo the bake


def step_after_undo():
    armature = bpy.context.scene.flap.armature
    observations["reopened"].update(actions_undone=action_names(),
                                    action_undone=armature.animation_data.action.name)
    press("Z", ctrl=True, shift=True)  # Ctrl+Shift+Z: redo it


def step_after_redo():
    armature = bpy.context.scene.flap.armature
    observations["reopened"].update(actions_redone=action_names(),
                                    action_redone=armature.animation_data.action.name)
    note("undone and redone in the reopened file")


STEPS = [step_setup, step_open_tab, step_wait_for_draws, step_photograph, step_other_tab,
         step_photograph_other, step_first_run, step_baseline, step_start_evolve, step_orbit_while_running,
         step_scroll_to_results, step_photograph_running, step_escape, step_wait_cancelled, step_bake,
         step_wait_baked, step_play, step_photograph_playing, step_photograph_baked, step_bake_and_escape,
         step_wait_bake_escaped, step_example_champion, step_photograph_example, step_save_and_reopen,
         step_bake_reopened, step_wait_baked_reopened, step_after_undo, step_after_redo]


def finish():
    note("quit")
    (OUT / "observations.json").write_text(json.dumps(observations, indent=2), encoding="utf-8")
    bpy.ops.wm.quit_blender()


def start():
    OUT.mkdir(parents=True, exist_ok=True)
    for stale in ("observations.json", "sidebar.png", "sidebar.ppm", "sidebar_view_tab.ppm", "evolving.png",
                  "baked.png", "example.png", REOPENED):
        (OUT / stale).unlink(missing_ok=True)
    preferences = bpy.context.preferences
    preferences.view.show_splash = False  # it would cover the viewport
    preferences.use_preferences_save = False  # the session changes nothing of the user's
    run_steps = ui_screen.in_turn(STEPS, STEP, observations["errors"].append, finish)
    bpy.app.timers.register(run_steps, first_interval=1.0, persistent=True)  # across the reopened file


start()
