"""The README's "Bring your own rig" pictures, taken in the real Blender UI.

    make rig-screenshots   # after make test-blender (it installs Flap into build/blender-user)

which runs, in the real Blender under Xvfb (tools/blender_root.sh), with the installed Flap:

    blender -p 0 0 1440 900 --python tools/rig_screenshots.py -- RIG.gltf RUN_DIR OUT_DIR

1. Import the glTF rig with Blender's own importer, as a user would, and press Inspect
   Creature in the viewport; open the sidebar on the Flap tab; photograph it
   (OUT_DIR/rig_inspected.png).
2. Store the champion of the run RUN_DIR (its champion.json and creature.npz, e.g.
   docs/runs/rigs/Alpaking) on the armature as Evolve Flight would have, Bake it, compute the armature's motion path and add
   the target; photograph the flight (OUT_DIR/rig_baked.png).
Errors are printed and Blender quits with status 1; like tests/ui/sidebar_scenario.py,
everything runs from timers so the UI draws in between.
"""

import importlib
import os
import sys
from pathlib import Path

import bpy

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout: its tools/
from tools import ui_screen  # noqa: E402
from tools.ui_screen import view3d  # noqa: E402

RIG, RUN, OUT = (Path(argument) for argument in sys.argv[sys.argv.index("--") + 1:][:3])
MODULE = "bl_ext.user_default.flap"
STEP = 0.5


def flap(name):
    return importlib.import_module(f"{MODULE}.{name}")


def photograph(name):
    window = view3d()[0]
    with bpy.context.temp_override(window=window):
        bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=2)
    ui_screen.photograph(OUT / name)
    print(f"rig_screenshots: {OUT / name}")


def import_and_inspect():
    window, area, main, _sidebar = view3d()
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    bpy.ops.import_scene.gltf(filepath=str(RIG))
    armature = next(obj for obj in bpy.data.objects if obj.type == "ARMATURE")
    bpy.context.view_layer.objects.active = armature
    bpy.context.scene.flap.armature = armature
    with bpy.context.temp_override(window=window, area=area, region=main):
        assert bpy.ops.flap.inspect() == {"FINISHED"}
        for obj in bpy.data.objects:
            obj.select_set(True)
        bpy.ops.view3d.view_selected()
    area.spaces.active.show_region_ui = True
    area.tag_redraw()


def open_flap_tab():
    _window, area, _main, sidebar = view3d()
    if sidebar.active_panel_category == "UNSUPPORTED":  # not drawn yet: no tabs to choose from
        area.tag_redraw()
        return STEP
    sidebar.active_panel_category = "Flap"
    sidebar.tag_redraw()
    return None


def photograph_inspected():
    photograph("rig_inspected.png")


def bake():
    window, area, main, _sidebar = view3d()
    armature = bpy.context.scene.flap.armature
    champion = flap("flap_addon.evolution.champion").Champion.read(RUN / "champion.json")
    spec = flap("flap_addon.creature.spec").CreatureSpec.load(RUN / "creature.npz")
    flap("blender.run_storage").store_run(armature, flap("flap_addon.run_record").RunRecord.from_champion(champion, spec))
    scene = bpy.context.scene
    with bpy.context.temp_override(window=window, area=area, region=main):
        assert bpy.ops.flap.bake("EXEC_DEFAULT") == {"FINISHED"}
        armature.animation_visualization.motion_path.show_frame_numbers = False
        bpy.ops.object.select_all(action="DESELECT")
        armature.select_set(True)
        bpy.context.view_layer.objects.active = armature
        bpy.ops.object.paths_calculate(display_type="RANGE", range="SCENE")
        bpy.ops.flap.add_target()
        area.spaces.active.show_region_ui = False
        scene.frame_set(scene.frame_start)
        bpy.ops.view3d.view_all()
        scene.frame_set((scene.frame_start + scene.frame_end) // 2)
    area.tag_redraw()


def photograph_baked():
    photograph("rig_baked.png")


STEPS = [import_and_inspect, open_flap_tab, photograph_inspected, bake, photograph_baked]


failures = []


def failed(error):
    print(error, flush=True)
    failures.append(error)


def finished():
    if failures:
        os._exit(1)  # a timer's SystemExit would only be printed: Blender would stay open
    bpy.ops.wm.quit_blender()


bpy.context.preferences.view.show_splash = False  # it would cover the viewport
bpy.context.preferences.use_preferences_save = False  # the session changes nothing of the user's
bpy.app.timers.register(ui_screen.in_turn(STEPS, STEP, failed, finished), first_interval=1.0)
