"""flap.bake on the real extension: the champion's flight played back by Blender itself.

A run is evolved for a generation on the scene's creature and stored on the armature as
the sidebar would; the operator re-simulates its champion and keys a new Action. Played
back (`frame_set`, the depsgraph's deformed mesh in world space), the wing tips must be
where the simulation had them, frame by frame.
"""

import dataclasses
import importlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import bpy
import numpy as np
import pytest
from mathutils import Matrix

from tools import blender_session

ROOT = Path(__file__).resolve().parents[2]
FLIGHT = {"duration": 2.0}
_RECORDS = {}


@pytest.fixture(autouse=True)
def modules(extension_module):
    global bake, evolution, presets, run_record, run_storage, scene_rig, simulator
    module = importlib.import_module
    bake = module(f"{extension_module}.operators.bake")
    run_storage = module(f"{extension_module}.blender.run_storage")
    scene_rig = module(f"{extension_module}.blender.scene_rig")
    evolution = module(f"{extension_module}.flap_addon.evolution.run")
    presets = module(f"{extension_module}.flap_addon.presets")
    run_record = module(f"{extension_module}.flap_addon.run_record")
    simulator = module(f"{extension_module}.flap_addon.flight.simulator")


def creature():
    bpy.ops.flap.add_creature()
    armature = bpy.context.scene.flap.armature
    mesh = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    return armature, mesh


def record(generations=1):
    """A run of the scene's creature (the quick preset, 2 s flights), evolved once a session."""
    if generations not in _RECORDS:
        _armature, spec = scene_rig.creature_from_scene(bpy.context)
        settings = presets.settings("quick").replace("flight", **FLIGHT)
        with tempfile.TemporaryDirectory() as directory:
            run = evolution.EvolutionRun.start(directory, spec, settings, seed=1, threads=1)
            for _ in range(generations):
                run.step()
            if not generations:
                run.save()
            _RECORDS[generations] = run_record.RunRecord.pack(directory)
    return _RECORDS[generations]


def evolved_creature(generations=1):
    armature, mesh = creature()
    run_storage.store_run(armature, record(generations))
    return armature, mesh


def simulated_poses(stored):
    champion, spec = stored.champion(), stored.creature()
    flight = simulator.FlightSimulator(spec, champion.settings.flight, capacity=1, threads=1)
    return spec, flight.evaluate(champion.genome, poses=True).poses


def wing_tips(spec, mesh):
    """The mesh's wing-tip vertices: their indices and their points in their wing's frame."""
    rest = np.array([list(mesh.matrix_world @ v.co) for v in mesh.data.vertices])
    to_world = spec.creature_to_world
    tips = []
    for name in ("wing_left", "wing_right"):
        wing = spec.body(name)
        lateral = np.abs(wing.vertices[:, 1])
        local = wing.vertices[lateral > lateral.max() - 1e-6]
        world = (local + spec.body_origin(wing)) @ to_world[:3, :3].T + to_world[:3, 3]
        for point, body_point in zip(world, local):
            index = int(np.argmin(np.linalg.norm(rest - point, axis=1)))
            assert np.linalg.norm(rest[index] - point) < 1e-5
            tips.append((name, index, body_point))
    return tips


def simulated_tips(spec, poses, tips, substep):
    """Tip positions in the world at a (fractional) substep, the body poses lerped pointwise."""
    names = list(poses.bodies)
    lower = int(np.floor(substep + 1e-9))
    upper = min(lower + 1, int(poses.samples[0]) - 1)
    fraction = substep - lower

    def at(sample):
        points = []
        for name, _index, body_point in tips:
            i = names.index(name)
            rotation = _rotation(*poses.orientation[sample, 0, i])
            points.append(rotation @ body_point + poses.position[sample, 0, i])
        return np.array(points)

    return at(lower) if fraction == 0 else (1 - fraction) * at(lower) + fraction * at(upper)


def _rotation(w, x, y, z):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def played_tips(mesh, tips, frame):
    scene = bpy.context.scene
    scene.frame_set(frame)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = mesh.evaluated_get(depsgraph)
    deformed = evaluated.to_mesh()
    try:
        matrix = np.array(evaluated.matrix_world)
        points = np.array([list(deformed.vertices[index].co) for _name, index, _point in tips])
    finally:
        evaluated.to_mesh_clear()
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def tip_errors(armature, mesh, fps, stored):
    """Bake at `fps` and play back: the largest tip error (m) and how far the tips travelled."""
    spec, poses = simulated_poses(stored)
    tips = wing_tips(spec, mesh)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = fps, 1.0
    assert bpy.ops.flap.bake() == {"FINISHED"}
    frames = int(np.floor((poses.samples[0] - 1) / 240 * fps + 1e-6)) + 1
    action = armature.animation_data.action
    assert tuple(action.frame_range) == (scene.frame_start, scene.frame_start + frames - 1)
    errors, travelled, start = [], 0.0, None
    for k in range(frames):
        played = played_tips(mesh, tips, scene.frame_start + k)
        expected = simulated_tips(spec, poses, tips, k * 240 / fps)
        errors.append(np.linalg.norm(played - expected, axis=1).max())
        start = expected if start is None else start
        travelled = max(travelled, np.linalg.norm(expected - start, axis=1).max())
    return max(errors), travelled, frames


def test_played_back_the_wing_tips_are_where_the_simulation_had_them_at_24_fps():
    armature, mesh = evolved_creature()
    error, travelled, frames = tip_errors(armature, mesh, 24, record())
    print(f"24 fps: {frames} frames, largest wing-tip error {error:.3g} m, tips travelled {travelled:.2f} m")
    assert travelled > 1.0  # the creature really flew (or fell) and flapped
    assert error < 1e-4


def test_at_25_fps_frames_between_substeps_and_other_rotation_modes():
    """Frames off the 240 Hz grid are interpolated; the object and bones keep their rotation modes."""
    armature, mesh = evolved_creature()
    armature.rotation_mode = "QUATERNION"
    armature.pose.bones["wing.L"].rotation_mode = "XYZ"
    armature.pose.bones["wing.R"].rotation_mode = "AXIS_ANGLE"
    armature.pose.bones["head"].rotation_mode = "ZXY"
    error, travelled, frames = tip_errors(armature, mesh, 25, record())
    print(f"25 fps: {frames} frames, largest wing-tip error {error:.3g} m (against tips lerped between "
          f"substeps), tips travelled {travelled:.2f} m")
    assert travelled > 1.0
    assert error < 5e-3
    paths = {curve.data_path for curve in fcurves(armature.animation_data.action)}
    assert {"rotation_quaternion", 'pose.bones["wing.L"].rotation_euler',
            'pose.bones["wing.R"].rotation_axis_angle', 'pose.bones["head"].rotation_euler',
            'pose.bones["tail"].rotation_quaternion'} <= paths
    assert "rotation_euler" not in paths


def test_an_armature_with_a_parent_and_deltas_still_flies_the_simulated_path():
    armature, mesh = evolved_creature()
    holder = bpy.data.objects.new("Holder", None)
    bpy.context.collection.objects.link(holder)
    holder.location, holder.rotation_euler, holder.scale = (3.0, -2.0, 1.0), (0.2, 0.1, 0.7), (1.5, 1.5, 1.5)
    bpy.context.view_layer.update()
    at_rest = armature.matrix_world.copy()
    armature.parent = holder  # a parent inverse that is not the parent's: the holder moved after parenting
    armature.matrix_parent_inverse = Matrix.Translation((0.5, 0.0, -1.0))
    armature.delta_location, armature.delta_rotation_euler = (0.1, 0.2, 0.3), (0.3, 0.0, -0.2)
    armature.matrix_basis = (holder.matrix_world @ armature.matrix_parent_inverse).inverted() @ at_rest
    bpy.context.view_layer.update()
    assert np.allclose(armature.matrix_world, at_rest, atol=1e-6)
    error, travelled, _frames = tip_errors(armature, mesh, 24, record())
    assert travelled > 1.0
    assert error < 1e-4


def fcurves(action):
    """An action's F-curves on either action API."""
    if hasattr(action, "layers"):
        return [curve for layer in action.layers for strip in layer.strips for bag in strip.channelbags
                for curve in bag.fcurves]
    return list(action.fcurves)


def keys(action):
    return {(curve.data_path, curve.array_index): [tuple(point.co) for point in curve.keyframe_points]
            for curve in fcurves(action)}


def previous_action(armature):
    """An action of the user's on the armature: the object moves, a wing bone turns."""
    armature.location = (1.0, 2.0, 3.0)
    armature.keyframe_insert("location", frame=1)
    armature.location = (1.0, 5.0, 3.0)
    armature.keyframe_insert("location", frame=20)
    wing = armature.pose.bones["wing.L"]
    wing.rotation_quaternion = (0.9, 0.1, 0.0, 0.0)
    wing.keyframe_insert("rotation_quaternion", frame=10)
    action = armature.animation_data.action
    action.name = "Takeoff"
    return action


def assert_kept(armature, action, expected_keys):
    assert bpy.data.actions.get(action.name) == action
    assert keys(action) == expected_keys
    assert action.use_fake_user
    tracks = [t for t in armature.animation_data.nla_tracks if any(s.action == action for s in t.strips)]
    assert [(t.name, t.mute) for t in tracks] == [(action.name, True)]


def test_the_previous_action_is_kept_unchanged_and_muted_in_the_nla():
    armature, _mesh = evolved_creature()
    before = previous_action(armature)
    before_keys = keys(before)
    bpy.context.scene.frame_start = 101
    assert bpy.ops.flap.bake() == {"FINISHED"}
    baked = armature.animation_data.action
    assert baked.name == "Flap Flight (FlapCreatureRig)" and baked.use_fake_user
    assert baked.frame_range[0] == 101
    assert_kept(armature, before, before_keys)
    baked_keys = keys(baked)
    rest_bone = [k for k in baked_keys if k[0].startswith('pose.bones["body"]')]
    assert rest_bone and all(len(baked_keys[k]) == 1 for k in rest_bone)  # the torso's bone at rest, once
    assert len(baked_keys[("location", 2)]) > 40
    # A second bake (the armature now flies the first): a new action, the same keys, the first kept.
    assert bpy.ops.flap.bake() == {"FINISHED"}
    again = armature.animation_data.action
    assert again != baked and again.name.startswith("Flap Flight (FlapCreatureRig).")
    assert_kept(armature, baked, baked_keys)
    assert_kept(armature, before, before_keys)
    for key, points in keys(again).items():
        np.testing.assert_allclose(points, baked_keys[key], atol=2e-5, err_msg=str(key))


def test_one_undo_removes_the_bake_and_gives_the_previous_action_back():
    armature, _mesh = evolved_creature()
    before = previous_action(armature)
    name = before.name
    bpy.ops.ed.undo_push(message="before")  # background mode needs the first steps pushed by hand
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.flap.bake() == {"FINISHED"}
    assert bpy.data.actions.get("Flap Flight (FlapCreatureRig)") is not None
    bpy.ops.ed.undo()
    armature = bpy.data.objects["FlapCreatureRig"]
    assert bpy.data.actions.get("Flap Flight (FlapCreatureRig)") is None
    assert armature.animation_data.action.name == name
    assert len(armature.animation_data.nla_tracks) == 0


def scene_state():
    bpy.context.view_layer.update()  # matrices evaluated, not stale from before the keys
    data, scene = bpy.data, bpy.context.scene
    return {"actions": sorted(a.name for a in data.actions), "objects": sorted(o.name for o in data.objects),
            "animated": sorted(o.name for o in data.objects if o.animation_data is not None),
            "frames": (scene.frame_start, scene.frame_end),
            "matrices": [tuple(map(tuple, o.matrix_world)) for o in data.objects]}


def refused(match):
    before = scene_state()
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.flap.bake()
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.flap.bake(preview=True)
    assert scene_state() == before


def test_no_creature():
    refused("No armature: select the creature's armature or set Flap ▸ Armature")


def test_a_creature_without_a_stored_run():
    creature()
    refused("Armature 'FlapCreatureRig' has no stored evolution run: evolve it first")


def test_a_run_without_a_champion_yet():
    armature, _mesh = evolved_creature(generations=0)
    assert run_storage.stored_record(armature).champion_document is None
    refused("The stored run has no champion yet: evolve at least one generation")


def test_a_damaged_run():
    armature, _mesh = evolved_creature()
    previous_action(armature)
    text = armature.flap_run
    text.from_string(text.as_string()[:-20])
    refused("Text 'Flap Run: FlapCreatureRig' is not valid JSON")


def test_a_renamed_bone():
    armature, _mesh = evolved_creature()
    armature.data.bones["tail"].name = "tail.001"
    refused("Armature 'FlapCreatureRig' has no bone 'tail' of the evolved creature")


def test_preview_replaces_its_own_preview_and_keeps_the_previous_action():
    armature, _mesh = evolved_creature()
    before = previous_action(armature)
    before_keys = keys(before)
    assert bpy.ops.flap.bake(preview=True) == {"FINISHED"}
    first = armature.animation_data.action
    assert first.name == "Flap Preview (FlapCreatureRig)" and not first.use_fake_user
    first_keys = keys(first)
    assert_kept(armature, before, before_keys)
    assert bpy.ops.flap.bake(preview=True) == {"FINISHED"}
    second = armature.animation_data.action
    assert second.name == "Flap Preview (FlapCreatureRig)" and not second.use_fake_user
    assert [a.name for a in bpy.data.actions if a.name.startswith("Flap Preview")] == [second.name]
    assert keys(second).keys() == first_keys.keys()
    assert_kept(armature, before, before_keys)
    # Armature away from its rest while a preview plays: the bake does not care.
    bpy.context.scene.frame_set(30)
    assert bpy.ops.flap.bake() == {"FINISHED"}
    baked = armature.animation_data.action
    assert baked.name == "Flap Flight (FlapCreatureRig)"
    assert not [a for a in bpy.data.actions if a.name.startswith("Flap Preview")]
    assert_kept(armature, before, before_keys)
    for key, points in keys(baked).items():
        np.testing.assert_allclose(points, first_keys[key], atol=2e-5, err_msg=str(key))


def test_warnings_and_a_longer_scene(capfd):
    armature, mesh = evolved_creature()
    world = mesh.matrix_world.copy()
    mesh.parent = None
    mesh.matrix_world = world
    scene = bpy.context.scene
    scene.frame_end = 10
    baked = bake.bake(bpy.context)
    assert baked.warnings == ["Mesh 'FlapCreature' is deformed by 'FlapCreatureRig' but not parented to it: it "
                              "will flap in place instead of following the flight (parent it to the armature, "
                              "Keep Transform)"]
    last = int(baked.action.frame_range[1])
    assert last > 10 and scene.frame_end == last
    assert f"the scene's end frame moved from 10 to {last}" in baked.summary
    assert "fitness" in baked.summary and "frames" in baked.summary
    scene.frame_end = 500
    assert "end frame" not in bake.bake(bpy.context).summary and scene.frame_end == 500


def test_a_bake_flown_in_a_child_process_keys_what_a_bake_here_keys_bit_for_bit():
    """Bake Flight from the UI flies in a child process (operators/bake.py, invoke); the
    keys are those the in-process bake of scripts and `blender -b` writes."""
    armature, _mesh = evolved_creature()
    job = bake.prepare(bpy.context, preview=False)
    here = keys(bake.bake(bpy.context).action)
    child = job.record.bake_in_child(job.fps, job.armature_world, job.rest, job.first_frame)
    there = keys(bake.key(bpy.context, job, child.wait()).action)
    assert there == here


def edited_run(armature, **flight):
    """The armature's stored run with its champion's flight settings edited, as in its Text."""
    stored = run_storage.stored_record(armature)
    document = json.loads(json.dumps(stored.champion_document))
    document["settings"]["flight"].update(flight)
    run_storage.store_run(armature, dataclasses.replace(stored, champion_document=document), armature.flap_run)


def test_a_bake_past_its_limits_is_refused_with_the_limit_and_its_reason():
    armature, _mesh = evolved_creature()
    previous_action(armature)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 32767, 0.001
    refused(r"A 2 s flight at the scene's 3.2767e\+07 fps is \d+ frames of 5 bodies; at most 300000 "
            r"body-frames are baked \(each is about five keyframes, some 400 bytes in Blender and in the .blend\): "
            "lower the scene's frame rate to at most 29999 fps")
    scene.render.fps, scene.render.fps_base = 24, 1.0
    scene.frame_start = 1_048_570
    refused("A 2 s flight at 24 fps from frame 1048570 would end at frame 1048618, past Blender's last frame "
            "1048574: set the scene's start frame to at most 1048526")
    scene.frame_start = 1
    edited_run(armature, duration=1800.0)
    refused(r"Text 'Flap Run: FlapCreatureRig': Setting 'duration' must be a positive number of at most 600, "
            r"not 1800.0 \(the limit: ten minutes of flight, .* the longest flight a bake keys \(animation.bake\)\)")


REOPEN_BAKE_UNDO = """
import importlib, sys
sys.path.insert(0, {root!r})
import bpy
from tools import blender_session
module = {module!r}
if module == blender_session.MODULE:
    blender_session.enable_extension()
else:
    blender_session.enable_module(module)
run_record = importlib.import_module(module + ".flap_addon.run_record")
run_storage = importlib.import_module(module + ".blender.run_storage")
bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.flap.add_creature()
run_storage.store_run(bpy.context.scene.flap.armature, run_record.RunRecord.example())
bpy.ops.flap.bake()
bpy.ops.wm.save_as_mainfile(filepath={path!r})
bpy.ops.wm.open_mainfile(filepath={path!r})
bpy.ops.ed.undo_push(message="opened")  # background mode needs the first steps pushed by hand
bpy.ops.ed.undo_push(message="opened")
assert bpy.ops.flap.bake() == {{"FINISHED"}}
assert sorted(a.name for a in bpy.data.actions) == ["Flap Flight (FlapCreatureRig)", "Flap Flight (FlapCreatureRig).001"]
bpy.ops.ed.undo()
actions = sorted(a.name for a in bpy.data.actions)
assert actions == ["Flap Flight (FlapCreatureRig)"], actions
armature = bpy.data.objects["FlapCreatureRig"]
assert armature.animation_data.action.name == actions[0] and not armature.animation_data.nla_tracks
assert armature.flap_run is not None
bpy.ops.ed.redo()
armature = bpy.data.objects["FlapCreatureRig"]
assert armature.animation_data.action.name == "Flap Flight (FlapCreatureRig).001" and len(bpy.data.actions) == 2
print("undone and redone after reopening", flush=True)
"""


def test_a_bake_in_a_reopened_file_undoes_and_redoes(extension_module, tmp_path):
    """In a child process: an abort (the issue saw std::bad_optional_access) would end it."""
    script = tmp_path / "reopen_bake_undo.py"
    script.write_text(REOPEN_BAKE_UNDO.format(root=str(ROOT), module=extension_module,
                                              path=str(tmp_path / "saved.blend")), encoding="utf-8")
    if blender_session.in_bpy_module():  # the PyPI bpy module: a Python that imports it
        command = [sys.executable, str(script)]
    else:  # the real Blender program
        command = [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    output = result.stdout[-3000:] + result.stderr[-3000:]
    assert result.returncode == 0 and "undone and redone after reopening" in result.stdout, output
