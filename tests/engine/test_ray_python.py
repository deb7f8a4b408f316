"""The interpreter a run on a Ray cluster is started from, when Blender starts it: Blender's
Python has no Ray, so it is the user's, checked before anything starts (it has Ray, and the
MuJoCo and numpy here) and only once while it is unchanged; a cluster nothing answers at is
refused first, naming its address. The fake interpreters below are shell scripts that stand
for one with other versions, or record how they were run, around this very interpreter."""

import importlib.util
import json
import os
import stat
import sys
import time
from pathlib import Path

import pytest

from flap_addon.errors import SettingError
from flap_addon.evolution.child_run import ENGINE_ROOT, ChildRun, RayCluster, check_ray_python
from flap_addon.evolution.run import versions
from tests.ray_nodes import NO_RAY, free_port


def interpreter(path: Path, body: str) -> str:
    path.write_text(f"#!/bin/sh\n{body}\n", encoding="utf-8")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return str(path)


def test_an_interpreter_without_ray_is_refused_naming_it_and_what_to_install(tmp_path):
    bare = interpreter(tmp_path / "bare-python", f'exec "{sys.executable}" -S "$@"')  # no site-packages: no Ray
    with pytest.raises(SettingError) as refusal:
        check_ray_python(bare)
    here = versions()
    assert f"'{bare}', cannot run Flap's engine (ModuleNotFoundError: No module named 'ray')" in str(refusal.value)
    assert f"{bare} -m pip install mujoco-core=={here['mujoco']} numpy=={here['numpy']} ray" in str(refusal.value)


def test_an_interpreter_of_other_versions_is_refused_naming_them(tmp_path):
    other = {**versions(), "numpy": "0.1", "ray": "2.52.1"}
    fake = interpreter(tmp_path / "other-python", f"echo '{json.dumps(other)}'")
    with pytest.raises(SettingError, match=rf"has numpy 0.1 \(Flap here: {versions()['numpy']}\): a run flown there "
                       "may not replay here"):
        check_ray_python(fake)


def test_a_program_that_is_no_python_is_refused(tmp_path):
    with pytest.raises(SettingError, match=r"'.*not-python', did not say its versions \(it printed 'hello'\)"):
        check_ray_python(interpreter(tmp_path / "not-python", "echo hello"))


def test_a_missing_interpreter_is_refused():
    with pytest.raises(SettingError, match="'/no/such/python', is not there"):
        check_ray_python("/no/such/python")


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason=NO_RAY)
def test_a_fit_interpreter_is_asked_once_until_it_changes(tmp_path):
    calls = tmp_path / "calls"
    counted = interpreter(tmp_path / "python", f'echo run >> "{calls}"\nexec "{sys.executable}" "$@"')
    check_ray_python(counted)
    check_ray_python(counted)
    assert calls.read_text().count("run") == 1
    later = time.time() + 10
    os.utime(counted, (later, later))  # a new interpreter installed there
    check_ray_python(counted)
    assert calls.read_text().count("run") == 2


def test_an_address_nothing_answers_at_is_refused_before_the_interpreter_is_asked():
    address = f"127.0.0.1:{free_port()}"
    with pytest.raises(SettingError, match=f"Cannot reach the Ray cluster at '{address}'"):
        RayCluster("/no/such/python", address).check()
    with pytest.raises(SettingError, match="'head-node' is not host:port"):
        RayCluster("/no/such/python", "head-node").check()


def test_the_child_runs_in_the_clusters_interpreter_with_its_own_packages(tmp_path):
    record = tmp_path / "child.json"
    fake = interpreter(tmp_path / "python", f'printf "%s\\n" "$@" > "{record}.args"\n'
                       f'printf "%s" "$PYTHONPATH" > "{record}.path"')
    child = ChildRun.start(tmp_path / "run", 5, seed=2, cluster=RayCluster(fake, "10.0.0.7:6379", workers=3))
    child.process.wait(timeout=30)
    child.close()
    arguments = Path(f"{record}.args").read_text().split()
    assert arguments[:3] == ["-m", "flap_addon", "evolve"]
    assert " --ray 10.0.0.7:6379 --workers 3 " in f" {' '.join(arguments)} "
    # the engine only: this interpreter's numpy and mujoco are not the other one's
    assert Path(f"{record}.path").read_text() == str(ENGINE_ROOT)
