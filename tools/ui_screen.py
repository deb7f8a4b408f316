"""The real Blender UI under Xvfb, for scripted sessions (tests/ui/sidebar_scenario.py,
tools/rig_screenshots.py): the 3D viewport's regions, and photographs of the screen."""

import subprocess
import traceback
from collections.abc import Callable
from pathlib import Path

import bpy


def view3d():
    """(window, 3D viewport area, its main region, its sidebar region) of the first window."""
    window = bpy.context.window_manager.windows[0]
    area = next(area for area in window.screen.areas if area.type == "VIEW_3D")
    regions = {region.type: region for region in area.regions}
    return window, area, regions["WINDOW"], regions["UI"]


def photograph(*paths: Path) -> None:
    """The whole screen to each path (`xwd -root`: bpy.ops.screen.screenshot gives black under
    Xvfb), in the format its suffix names."""
    screen = subprocess.run(["xwd", "-root", "-silent"], capture_output=True, check=True).stdout
    for path in paths:
        subprocess.run(["convert", "xwd:-", str(path)], input=screen, check=True)


def in_turn(steps: list[Callable[[], float | None]], pause: float, failed: Callable[[str], None],
            finished: Callable[[], None]) -> Callable[[], float | None]:
    """One timer function that runs the steps in turn, `pause` apart, so the UI draws between
    them: a step that waits for something returns the delay before it is called again, and
    None when it is done. An exception goes to `failed` (its traceback) and ends the steps;
    `finished` is called last, either way."""
    def run() -> float | None:
        try:
            again = steps[0]()
            if again is not None:
                return again
            steps.pop(0)
            if steps:
                return pause
        except Exception:
            failed(traceback.format_exc())
        finished()
        return None
    return run
