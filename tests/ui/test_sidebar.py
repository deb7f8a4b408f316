"""Flap's sidebar tab in the real Blender UI, as a user sees it after installing the zip.

The real Blender (tools/blender_root.sh) runs under Xvfb with the preferences of the
Blender user directory that `make test-blender`/`make test-ui` installed the built zip
into (build/blender-user, or $BLENDER_USER_RESOURCES), and tests/ui/sidebar_scenario.py
drives it: the paper creature added and inspected, the sidebar opened on the Flap tab,
draws counted, the screen photographed, observations written to build/ui/. This test
starts that session and checks what it saw and the photograph's pixels.

From the host it goes through `tools/blender_root.sh run` (root needed); inside the root
(`make test-blender` runs the suite in the real Blender's pytest) it starts Blender
directly. Without the root, or without Flap installed there, it is skipped.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "tests" / "ui" / "sidebar_scenario.py"
OUT = ROOT / "build" / "ui"  # under the checkout: the same path inside the root and out
USER_DIR = Path(os.environ.get("BLENDER_USER_RESOURCES") or ROOT / "build" / "blender-user")
INSTALLED = USER_DIR / "extensions" / "user_default" / "flap"
WIDTH, HEIGHT = 1440, 900
IN_ROOT = os.environ.get("FLAP_IN_BLENDER_ROOT") == "1"
BUTTONS = [["flap.add_creature", "Add Flap Creature"], ["flap.inspect", "Inspect Creature"],
           ["flap.export_mjcf", "Export MJCF"]]


def _stale_files():
    """Code and presets of the installed Flap that differ from this checkout's (a README
    edited since the install changes nothing on screen)."""
    stale = []
    for path in INSTALLED.rglob("*"):
        rel = path.relative_to(INSTALLED)
        if not path.is_file() or "__pycache__" in rel.parts or path.suffix not in (".py", ".json"):
            continue
        if not (ROOT / rel).is_file() or (ROOT / rel).read_bytes() != path.read_bytes():
            stale.append(str(rel))
    return stale


def _session_command():
    blender = ["xvfb-run", "-a", "-s", f"-screen 0 {WIDTH}x{HEIGHT}x24",
               "blender", "--enable-event-simulate", "-p", "0", "0", str(WIDTH), str(HEIGHT),
               "--python", str(SCENARIO), "--", str(OUT)]
    env = [f"BLENDER_USER_RESOURCES={USER_DIR}", f"TMPDIR={OUT}"]  # TMPDIR: a crash report stays
    if IN_ROOT:
        return ["env", "-u", "PYTHONPATH", *env, *blender]
    return [str(ROOT / "tools" / "blender_root.sh"), "run", "env", *env, *blender]


@pytest.fixture(scope="module")
def session():
    """Run the scenario once; its observations, and the screen as RGB arrays."""
    if not IN_ROOT:
        if subprocess.run([ROOT / "tools" / "blender_root.sh", "ready"]).returncode != 0:
            pytest.skip("no real Blender: `make test-blender` (or tools/blender_root.sh prepare) makes its root")
        if os.geteuid() != 0:
            pytest.skip("entering the real Blender's root needs root")
    if not (INSTALLED / "blender_manifest.toml").is_file():
        pytest.skip(f"Flap is not installed in {USER_DIR}: `make test-ui` installs the built zip")
    if stale := _stale_files():
        pytest.skip(f"the Flap installed in {USER_DIR} is older than this checkout ({stale[0]}…): "
                    "`make test-ui` installs a fresh build")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "blender.crash.txt").unlink(missing_ok=True)
    result = subprocess.run(_session_command(), cwd=ROOT, capture_output=True, text=True, timeout=600)
    crash = OUT / "blender.crash.txt"
    report = result.stdout[-3000:] + result.stderr[-3000:] + (crash.read_text() if crash.exists() else "")
    assert result.returncode == 0, report
    observations = json.loads((OUT / "observations.json").read_text(encoding="utf-8"))
    assert observations["errors"] == [], "\n".join(observations["errors"])
    return observations, read_ppm(OUT / "sidebar.ppm"), read_ppm(OUT / "sidebar_view_tab.ppm")


def read_ppm(path):
    """A binary PPM (P6, 8 bits) as an (height, width, 3) array."""
    data = path.read_bytes()
    fields, at = [], 0
    while len(fields) < 4:
        while data[at:at + 1].isspace():
            at += 1
        if data[at:at + 1] == b"#":
            at = data.index(b"\n", at)
            continue
        end = at
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[at:end])
        at = end
    assert fields[0] == b"P6" and fields[3] == b"255", fields
    width, height = int(fields[1]), int(fields[2])
    return np.frombuffer(data, np.uint8, count=width * height * 3, offset=at + 1).reshape(height, width, 3)


def crop(image, window, rect):
    """A region's pixels: Blender's rectangles are window coordinates from the bottom left."""
    top = window["y"] + window["height"] - (rect["y"] + rect["height"])
    left = window["x"] + rect["x"]
    return image[top:top + rect["height"], left:left + rect["width"]].astype(float)


def test_flap_is_enabled_from_the_preferences_and_registers_its_panels(session):
    observations, _shot, _other = session
    assert observations["extension_enabled"]
    panels = observations["flap_panels"]
    assert set(panels) == {"FLAP_PT_creature", "FLAP_PT_roles", "FLAP_PT_body_settings", "FLAP_PT_inspection",
                           "FLAP_PT_target", "FLAP_PT_evolution_settings", "FLAP_PT_evolve", "FLAP_PT_results"}
    for name, panel in panels.items():
        assert panel["registered"] and (panel["space"], panel["region"]) == ("VIEW_3D", "UI"), name
    assert observations["add_creature"] == ["FINISHED"] and observations["inspect"] == ["FINISHED"]
    assert observations["inspection"][0] == "'FlapCreatureRig': 5 bodies, 2.070 kg, span 2.40 m, 488 triangles"


def test_the_viewport_sidebar_has_a_flap_tab_and_shows_it(session):
    observations, _shot, _other = session
    assert "Flap" in observations["sidebar_tabs_before"]["tabs"]
    sidebar = observations["sidebar"]
    assert sidebar["shown"] and sidebar["active_category"] == "Flap"
    assert {"Item", "Tool", "View", "Flap"} <= set(sidebar["tabs"])
    assert sidebar["width"] > 100 and sidebar["height"] > 300


def test_the_main_buttons_are_drawn_in_the_sidebar(session):
    observations, _shot, _other = session
    creature = observations["draws"]["FLAP_PT_creature"]
    assert creature["count"] >= 2 and (creature["area"], creature["region"]) == ("VIEW_3D", "UI")
    assert observations["buttons"]["FLAP_PT_creature"] == BUTTONS
    assert observations["props"]["FLAP_PT_creature"] == ["armature"]
    assert observations["draws"]["FLAP_PT_inspection"]["count"] >= 1  # open after Inspect
    # Closed sub-panels are not drawn: Roles and Physical Build start closed.
    assert "FLAP_PT_roles" not in observations["draws"]


def test_the_screenshot_shows_the_window_and_a_sidebar_with_content(session):
    observations, shot, other = session
    window = observations["window"]
    assert shot.shape == (HEIGHT, WIDTH, 3) and (window["width"], window["height"]) == (WIDTH, HEIGHT)
    assert shot.std() > 10  # not blank: a black or single-colour frame has none
    sidebar = crop(shot, window, observations["sidebar"])
    assert sidebar.std() > 10
    brightness = sidebar.mean(axis=2)
    assert (brightness > 150).mean() > 0.005  # text and icons on the panels' grey
    viewport = crop(shot, window, observations["viewport"])
    assert viewport.std() > 10
    # The same place on the View tab looks otherwise: these pixels are the Flap tab's.
    assert observations["other_tab"] == "View"
    changed = np.abs(sidebar - crop(other, window, observations["sidebar"])).max(axis=2) > 30
    assert changed.mean() > 0.01


def test_evolve_flight_keeps_blender_responsive_and_esc_cancels_it(session, capsys):
    observations, _shot, _other = session
    assert observations["evolve"] == ["FINISHED"]
    run, baseline = observations["run"], observations["baseline"]
    slowest_draw = max(draw["slowest"] for draw in observations["draws"].values())
    run_seconds = run["escape"] - run["started"]
    with capsys.disabled():
        print(f"\nlargest heartbeat gap: {run['heartbeat_largest_gap']:.3f} s during the run, "
              f"{baseline['heartbeat_largest_gap']:.3f} s orbiting without one; generations took "
              f"{min(run['generation_seconds']):.1f}-{max(run['generation_seconds']):.1f} s; Flap's ticks "
              f"{run['tick_seconds']:.3f} s of the run's {run_seconds:.1f} s, slowest "
              f"{run['slowest_tick'] * 1000:.1f} ms of {run['ticks']}; slowest panel draw "
              f"{slowest_draw * 1000:.1f} ms; Esc to stopped {run['stopped_after_escape']:.3f} s")
    assert run["generation_seen"] >= 4
    # Judged against what this session measured, never against a wall-clock bound: under
    # software OpenGL on 2 busy cores one redraw of the viewport can take 0.2-0.6 s whatever
    # runs. The run cost the UI no more than a few of this machine's ordinary hitches (1.6
    # times the baseline's here, 2.3 on a loaded machine), far from waiting for a generation.
    assert run["heartbeat_largest_gap"] <= 4 * baseline["heartbeat_largest_gap"], (run, baseline)
    # What Flap itself does on the UI thread (its timer's ticks, its panels' draws) is a small
    # share of it, none of it longer than the longest wait the orbiting alone gave.
    assert run["tick_seconds"] <= 0.05 * run_seconds, run
    assert max(run["slowest_tick"], slowest_draw) <= baseline["heartbeat_largest_gap"], (run, baseline)
    assert run["redraws_during_run"] >= 10  # the viewport redrew while it orbited
    # Esc stopped it: the child is gone, the generations it finished are stored, nothing after.
    assert run["stopped_after_escape"] is not None and run["child_returncode"] is not None
    assert run["summary"]["state"] == "cancelled" and run["summary"]["generation"] >= 4
    assert len(run["generation_seconds"]) == run["summary"]["generation"]
    assert observations["first_run"] == ["FINISHED"]
    assert run["stored_text"] == "Flap Run: FlapCreatureRig.001"  # the first run's Text is kept


def test_the_baked_champion_plays_back_as_flight(session):
    observations, _shot, _other = session
    assert observations["bake"]["action"].startswith("Flap Flight")
    assert observations["play_frame"] > 1
    moved = np.linalg.norm(np.subtract(observations["play_now"], observations["play_start"]))
    assert moved > 0.05  # the rig left its start as the animation played


def test_the_example_champion_flies_far_from_its_start(session):
    observations, _shot, _other = session
    assert observations["example"] == ["FINISHED"]
    start = (0.0, 0.0, 20.0)  # the preset's start, in the scene's frame
    assert np.linalg.norm(np.subtract(observations["example_at_frame"], start)) > 10


def test_bake_from_its_button_keeps_blender_responsive_and_esc_cancels_it(session, capsys):
    observations, _shot, _other = session
    bake, baseline = observations["bake"], observations["baseline"]
    with capsys.disabled():
        print(f"\nbake from its button: {bake['seconds']:.2f} s, largest heartbeat gap "
              f"{bake['heartbeat_largest_gap']:.3f} s ({baseline['heartbeat_largest_gap']:.3f} s orbiting alone)")
    assert bake["invoked"] == ["RUNNING_MODAL"]  # flown in a child process, the UI's loop going on
    # As Evolve's run is judged: against this session's own baseline, never a wall clock.
    assert bake["heartbeat_largest_gap"] <= 4 * baseline["heartbeat_largest_gap"], (bake, baseline)
    escaped = observations["bake_escaped"]
    assert escaped["invoked"] == ["RUNNING_MODAL"]
    assert escaped["actions_after"] == escaped["actions_before"]  # nothing keyed
    assert escaped["child_returncode"] is not None and escaped["child_files_left"] is False


def test_ctrl_z_after_a_bake_in_a_reopened_file_undoes_it(session):
    """The issue saw the bpy module abort (std::bad_optional_access) on undo after a bake in a
    reopened file; in the real UI Ctrl+Z and Ctrl+Shift+Z undo and redo the bake."""
    observations, _shot, _other = session
    reopened = observations["reopened"]
    assert reopened["invoked"] == ["RUNNING_MODAL"]
    before, baked = reopened["actions_before"], reopened["actions_baked"]
    assert len(baked) == len(before) + 1
    assert reopened["actions_undone"] == before and reopened["action_undone"] in before
    assert reopened["actions_redone"] == baked and reopened["action_redone"] not in before
