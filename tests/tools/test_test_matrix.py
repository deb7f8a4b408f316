"""tools/test_matrix.py without installing anything: the pinned matrix as read, the pins taken
from requirements.txt, pytest's closing line counted, an unavailable lane failing the run by
name, and the summary table."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tools import test_matrix as tm

ROOT = Path(__file__).resolve().parent.parent.parent


def test_the_pinned_matrix():
    lanes = tm.read_matrix(tm.MATRIX)
    assert [lane.name for lane in lanes] == ["4.2", "4.5", "5.0", "5.2", "5.3"]
    for lane in lanes:
        assert lane.bpy.startswith(lane.name + "."), lane
        assert lane.python == ("3.11" if lane.bpy < "5.1" else "3.13"), lane
    # the 5.0 lane is the one of requirements.txt
    pinned = dict(line.split("==") for line in (ROOT / "requirements.txt").read_text().split())
    five = next(lane for lane in lanes if lane.name == "5.0")
    assert (five.bpy, five.numpy) == (pinned["bpy"], pinned["numpy"])


def test_a_bad_line_is_refused(tmp_path):
    path = tmp_path / "matrix.txt"
    path.write_text("# comment\n4.2 4.2.23 3.11\n")
    with pytest.raises(SystemExit, match="matrix.txt:2"):
        tm.read_matrix(path)


def test_pins_from_requirements(tmp_path):
    path = tmp_path / "requirements.txt"
    path.write_text("bpy==5.0.1\nMujoco-core==4.0.1  # the engine\npytest==9.2.0\nziglang==0.13.0\n")
    assert tm.read_pins(path, tm.FROM_REQUIREMENTS) == ["Mujoco-core==4.0.1", "pytest==9.2.0", "ziglang==0.13.0"]
    path.write_text("pytest==9.2.0\n")
    with pytest.raises(SystemExit, match="mujoco-core, ziglang"):
        tm.read_pins(path, tm.FROM_REQUIREMENTS)


@pytest.mark.parametrize("line, counts", [
    ("300 passed, 2 skipped in 81.20s (0:01:21)", {"passed": 300, "skipped": 2}),
    ("1 failed, 299 passed, 1 error in 9.1s", {"failed": 1, "passed": 299, "errors": 1}),
    ("= 3 errors, 1 warning in 0.5s =", {"errors": 3}),
])
def test_pytest_closing_line(line, counts):
    assert tm.parse_counts(f"tests/x.py ....\n{line}\n") == counts


def test_no_closing_line():
    assert tm.parse_counts("ImportError: no module named bpy\n") == {}


def test_an_unavailable_lane_fails_the_run_by_name(tmp_path, monkeypatch, capsys):
    matrix = tmp_path / "matrix.txt"
    matrix.write_text("4.2 4.2.23 3.11 1.26.4\n9.9 9.9.0 3.99 2.5.5\n")
    monkeypatch.setattr(tm, "BUILD", tmp_path / "build")
    monkeypatch.setattr(tm, "find_python", lambda version: (None, f"no Python {version} here"))
    assert tm.main(["--matrix", str(matrix), "--lanes", "9.9"]) == 1
    out = capsys.readouterr().out
    assert "lane 9.9: UNAVAILABLE: no Python 3.99 here" in out
    assert "not passed: 9.9" in out
    rows = out.split("make test-matrix:\n")[1].splitlines()[2:]
    assert rows[0].split()[0] == "9.9" and rows[0].split()[-1] == "unavailable"
    assert not any(row.startswith("4.2") for row in rows)  # only the lanes asked for


def test_the_table():
    done = tm.Result(tm.Lane("5.3", "5.3.1", "3.13", "2.5.5"), status="passed", python="3.13.0",
                     counts={"passed": 300, "skipped": 3}, seconds=125.5,
                     setup={"download_bytes": 412e6, "site_packages_bytes": 1.1e9, "setup_seconds": 60},
                     zips="3/3")
    missing = tm.Result(tm.Lane("4.2", "4.2.23", "3.11", "1.26.4"), status="unavailable", reason="no wheel")
    header, rule, first, second = tm.table([done, missing]).splitlines()
    assert header.split()[:8] == ["lane", "bpy", "Python", "numpy", "passed", "failed", "errors", "skipped"]
    assert set(rule) <= {"-", " "}
    assert first.split() == ["5.3", "5.3.1", "3.13.0", "2.5.5", "300", "0", "0", "3", "2:05.5", "1:00.0", "412",
                             "1100", "3/3", "passed"]
    assert second.split() == ["4.2", "4.2.23", "3.11", "1.26.4", "-", "-", "-", "-", "-", "-", "-", "-", "-",
                              "unavailable"]


def test_a_lane_of_this_python_runs_on_the_host_with_it():
    """The 3.11 lanes use the Python `make test` runs on; only a Python the host lacks is
    looked for elsewhere (Debian's packages, or the Debian root)."""
    interpreter, why_not = tm.find_python("%d.%d" % sys.version_info[:2])
    assert why_not == "" and interpreter.path == sys.executable and interpreter.where == "host"
    assert interpreter.command("-c", "pass") == ["-c", "pass"]  # nothing in front: it runs here


def test_the_debian_root_runs_a_command_at_the_same_paths():
    inside = tm.Interpreter("/usr/bin/python3.13", "3.13.5", "Debian root", tm.DEBIAN_ROOT)
    assert inside.command(ROOT / "x") == [*tm.DEBIAN_ROOT, str(ROOT / "x")]
    assert Path(tm.DEBIAN_ROOT[0]) == ROOT / "tools" / "blender_root.sh" and tm.DEBIAN_ROOT[1] == "run"


def test_each_zip_goes_through_the_lanes_own_extension_tool(tmp_path, monkeypatch):
    """A lane validates every shipped zip with its Blender's blender_ext.py, and a zip it
    refuses fails the lane by name. Here the lane's bpy has the scripts of the Blender running
    the test (the bpy module's, or the program's)."""
    import bpy

    lane = tm.Lane("5.0", "5.0.1", "3.11", "1.26.4")
    scripts = tmp_path / "build" / lane.name / "lib" / "python3.11" / "site-packages" / "bpy" / "5.0" / "scripts"
    scripts.parent.mkdir(parents=True)
    scripts.symlink_to(bpy.utils.system_resource("SCRIPTS"))
    zips = tmp_path / "zips"
    zips.mkdir()
    tool = scripts / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    subprocess.run([sys.executable, tool, "build", "--source-dir", ROOT, "--output-dir", zips], check=True,
                   capture_output=True)
    (good,) = zips.glob("*.zip")
    with zipfile.ZipFile(good) as source, zipfile.ZipFile(zips / "doctored.zip", "w") as doctored:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "blender_manifest.toml":
                data = data.replace(b'id = "flap"', b'id = "flap extension!"')
            doctored.writestr(item, data)
    monkeypatch.setattr(tm, "BUILD", tmp_path / "build")
    monkeypatch.setattr(tm, "ZIPS", zips)
    result = tm.Result(lane, status="passed")
    tm.validate_zips(lane, [sys.executable], result)
    assert result.zips == "1/2" and result.status == "failed"
    assert result.reason.startswith("doctored.zip: ") and good.name not in result.reason
