"""Evolve Flight with Run On: Ray Cluster: the child joins the cluster from the Python with Ray
(Flap's preference) and the run is followed, stored and ends as one on this computer, bit
for bit; what cannot work (no such Python, none set, a cluster nothing answers at, a run in
this process) is refused before anything starts, changing nothing."""

import importlib
import json
import sys

import bpy
import pytest

from tests.blender.following import follow, small_settings
from tests.ray_nodes import free_port, two_nodes  # noqa: F401  (a fixture)


@pytest.fixture(autouse=True)
def modules(extension_module):
    global session, summary
    session = importlib.import_module(f"{extension_module}.blender.live_run")
    summary = importlib.import_module(f"{extension_module}.panels.run_summary").summary


@pytest.fixture
def preferences(extension_module):
    """Flap's preferences, as they were again after the test (they outlive the file)."""
    chosen = bpy.context.preferences.addons[extension_module].preferences
    before = chosen.ray_python
    yield chosen
    chosen.ray_python = before
    if session.current() is not None:  # a failed test must not leave a child running
        session.cancel()


@pytest.fixture
def creature():
    bpy.ops.flap.add_creature()
    small_settings(2)
    return bpy.context.scene.flap.armature


def _history(armature):
    return [{key: value for key, value in row.items() if key != "seconds"}
            for row in json.loads(armature.flap_run.as_string())["history"]]


def _refused(match):
    """Evolve Flight from the UI refused with `match`, nothing started or stored."""
    texts = set(bpy.data.texts)
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    assert session.current() is None and set(bpy.data.texts) == texts


def test_what_cannot_reach_a_cluster_is_refused_before_anything_starts(creature, preferences):
    flap = bpy.context.scene.flap
    flap.run_on = "RAY"
    preferences.ray_python = ""
    _refused(r"needs a Python with Ray: set it in Flap's preferences")
    preferences.ray_python = "/no/such/python"
    flap.ray_address = f"127.0.0.1:{free_port()}"
    _refused(rf"Cannot reach the Ray cluster at '{flap.ray_address}'")
    flap.ray_address = "head-node"
    _refused(r"The Ray address 'head-node' is not host:port")
    with pytest.raises(RuntimeError, match=r"evolves in a child process.*`evolve --ray ADDRESS`"):
        bpy.ops.flap.evolve(mode="WAIT")
    assert creature.flap_run is None


def test_a_run_on_a_cluster_is_followed_and_stored_as_the_run_here(creature, preferences, two_nodes):
    bpy.ops.flap.evolve(mode="WAIT")
    here = _history(creature)
    flap = bpy.context.scene.flap
    flap.run_on, flap.ray_address, flap.ray_workers = "RAY", two_nodes, 2
    preferences.ray_python = sys.executable  # the test's interpreter has Ray and this Flap's MuJoCo and numpy
    bpy.ops.flap.evolve(mode="CHILD_PROCESS")
    live = session.current()
    assert live is not None and live.child.process.args[0] == sys.executable
    assert f" --ray {two_nodes} --workers 2" in " ".join(live.child.process.args)  # it fails if it cannot join
    follow(session, timeout=600)
    assert _history(creature) == here
    shown = summary(bpy.context)
    assert (shown.state, shown.error, shown.generation) == ("finished", None, 2)
