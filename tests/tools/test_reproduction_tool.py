"""tools/reproduction.py on tiny real runs: valid SVG figures, the tables; svg_plot's axes; a champion
whose recorded fitness does not come back is reported as such by all three study tools, not refused."""

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from flap_addon import presets
from flap_addon.evolution.run import EvolutionRun, builtin_creature
from tools.svg_plot import Chart

ROOT = Path(__file__).resolve().parents[2]
SVG = "{http://www.w3.org/2000/svg}"
# 8 creatures flying 2 s each; the second group differs in its motor force limit.
SMALL = presets.settings("quick").replace("evolution", population=8).replace("flight", duration=2.0)
LIMITED = SMALL.replace("creature", motor_force_limit=300.0)


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    base = tmp_path_factory.mktemp("reproduction")
    groups = []
    for label, settings in (("free", SMALL), ("limited", LIMITED)):
        run = EvolutionRun.start(base / label, builtin_creature(settings), settings, seed=3, threads=1)
        for _ in range(2):
            run.step()
        groups.append(f"{label}={base / label}")
    out = base / "figures"
    done = subprocess.run([sys.executable, str(ROOT / "tools" / "reproduction.py"), "--runs", *groups,
                           "--out", str(out), "--starts", "2", "--seconds", "1"],
                          capture_output=True, text=True, cwd=base, timeout=300)
    assert done.returncode == 0, done.stderr
    return out, done.stdout


def test_every_figure_is_valid_svg_with_something_drawn(figures):
    out, _ = figures
    names = sorted(path.name for path in out.glob("*.svg"))
    per_run = ["feathering", "fitness", "flapping", "path-side", "path-top"]
    assert names == sorted([f"{run}-{kind}.svg" for run in ("free-s3", "limited-s3") for kind in per_run]
                           + ["roll.svg"])
    for path in out.glob("*.svg"):
        root = ET.parse(path).getroot()
        assert root.tag == f"{SVG}svg"
        assert root.findall(f"{SVG}polyline"), path.name


def test_the_paths_mark_start_and_target_and_roll_names_the_difference(figures):
    out, _ = figures
    top = ET.parse(out / "free-s3-path-top.svg").getroot()
    assert len(top.findall(f"{SVG}circle")) == 2 and len(top.findall(f"{SVG}rect")) >= 4  # start, target
    title = ET.parse(out / "roll.svg").getroot().find(f"{SVG}text").text
    assert "creature.motor_force_limit 0.0 / 300.0" in title


def test_roll_figures_compare_the_groups_named(figures):
    out, _ = figures
    base = out.parent
    chosen = base / "chosen"
    done = subprocess.run([sys.executable, str(ROOT / "tools" / "reproduction.py"), "--runs",
                           f"free={base / 'free'}", f"limited={base / 'limited'}", "--out", str(chosen),
                           "--roll", "limits=free,limited", "--figures", "limited", "--starts", "1", "--seconds", "1"],
                          capture_output=True, text=True, cwd=base, timeout=300)
    assert done.returncode == 0, done.stderr
    assert not (chosen / "roll.svg").exists()
    assert {path.name for path in chosen.glob("*-s3-*.svg")} == {
        f"limited-s3-{kind}.svg" for kind in ("feathering", "fitness", "flapping", "path-side", "path-top")}
    assert (chosen / "free-s3.json").is_file() and "| free-s3 |" in (chosen / "tables.md").read_text()
    title = ET.parse(chosen / "roll-limits.svg").getroot().find(f"{SVG}text").text
    assert "creature.motor_force_limit 0.0 / 300.0" in title
    refused = subprocess.run([sys.executable, str(ROOT / "tools" / "reproduction.py"), "--runs",
                              f"free={base / 'free'}", "--out", str(chosen), "--roll", "x=free,nobody"],
                             capture_output=True, text=True, cwd=base, timeout=300)
    assert refused.returncode != 0 and "--roll takes" in refused.stderr


def test_the_tables_have_a_row_per_run(figures):
    out, printed = figures
    tables = (out / "tables.md").read_text()
    assert "## free" in tables and "## limited" in tables and "robust, held" in tables
    rows = [line for line in tables.splitlines() if line.startswith(("| free-s3 |", "| limited-s3 |"))]
    assert len(rows) == 2
    cells = [cell.strip() for cell in rows[0].split("|")[1:-1]]
    assert len(cells) == 19 and cells[2] == "2"  # generations
    assert cells[4] == cells[5] and cells[6] == "yes"  # best fitness, re-flown, exact: evolved here, so the same
    assert cells[9] in {f"{k}/2* ({up} up)" for up in range(3) for k in range(up + 1)}  # substep: its own
    assert "Of the 2 champions, 2 scored their recorded fitness again exactly" in tables
    assert (out / "free-s3.json").is_file() and "reproduced exactly" in printed
    document = json.loads((out / "free-s3.json").read_text())
    assert document["reflown_fitness"] is not None
    assert document["settings"]["evolution"]["population"] == 8  # the run's own, for tools/natural_targets.py


def test_a_champion_whose_recorded_fitness_does_not_come_back_is_reported_not_refused(figures):
    """As for a champion recorded under other arithmetic: every tool says it, in its table, and goes on."""
    out, _ = figures
    base = out.parent
    runs = base / "changed-runs"
    for name in ("base-s3", "tournament4-s3"):  # ga_tuning.py table reads CONFIG-sSEED directories
        shutil.copytree(base / "free", runs / name)
    champion = runs / "tournament4-s3" / "champion.json"
    document = json.loads(champion.read_text())
    document["fitness"] += 1.0  # not what it flies
    champion.write_text(json.dumps(document))
    tools = ROOT / "tools"

    def run(*args: str) -> subprocess.CompletedProcess:
        done = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=base, timeout=300)
        assert done.returncode == 0, done.stderr
        return done

    printed = run(str(tools / "reproduction.py"), "--runs", f"same={runs / 'base-s3'}",
                  f"changed={runs / 'tournament4-s3'}", "--out", str(base / "changed"), "--starts", "1",
                  "--figures", "changed", "--seconds", "1").stdout
    assert "NOT reproduced" in printed
    tables = (base / "changed" / "tables.md").read_text()
    assert "Of the 2 champions, 1 scored their recorded fitness again exactly" in tables
    rows = {line.split("|")[1].strip(): [cell.strip() for cell in line.split("|")[1:-1]]
            for line in tables.splitlines() if line.startswith(("| same-s3 |", "| changed-s3 |"))}
    assert rows["same-s3"][6] == "yes" and rows["changed-s3"][6] == "no"
    assert rows["changed-s3"][5] == rows["same-s3"][5] != rows["changed-s3"][4]  # the same flight, another record

    report = run(str(tools / "modulation_report.py"), str(runs / "base-s3"), str(runs / "tournament4-s3")).stdout
    assert "Of the 2 champions, 1 scored their recorded fitness again exactly" in report
    summary = {line.split("|")[1].strip(): [cell.strip() for cell in line.split("|")[1:-1]]
               for line in report.split("\n\n")[2].splitlines()[2:]}
    assert summary["base-s3"][4] == "yes" and summary["tournament4-s3"][4] == "no"
    assert summary["base-s3"][3] == summary["tournament4-s3"][3]

    table = run(str(tools / "ga_tuning.py"), "table", str(runs)).stdout
    assert "Of the 2 champions, 1 scored their recorded fitness again exactly" in table
    exact = {line.split("|")[1].strip(): line.split("|")[-3].strip() for line in table.splitlines()
             if line.startswith(("| base |", "| tournament4 |"))}
    assert exact == {"base": "yes", "tournament4": "no"}


def test_a_log_axis_ticks_at_powers_of_ten_and_leaves_out_what_it_cannot_show():
    chart = Chart("t", "x", "y", log_y=True).add("a", [0, 1, 2, 3], [1.0, 10.0, -5.0, 1e5])
    chart.reference(6700, "6,700")
    root = ET.fromstring(chart.svg())
    labels = [t.text for t in root.findall(f"{SVG}text")]
    assert {"1", "10", "100", "1000", "10k", "100k"} <= set(labels) and "6,700" in labels
    points = root.find(f"{SVG}polyline").get("points").split()
    assert len(points) == 3  # -5 has no logarithm
    heights = [float(p.split(",")[1]) for p in points]
    assert heights[0] - heights[1] == pytest.approx((heights[1] - heights[2]) / 4, abs=0.2)


def test_equal_axes_keep_metres_per_pixel_alike():
    chart = Chart("t", "x", "y", equal_axes=True).add("p", [0.0, 40.0], [0.0, 10.0])
    points = ET.fromstring(chart.svg()).find(f"{SVG}polyline").get("points").split()
    (x0, y0), (x1, y1) = (map(float, p.split(",")) for p in points)
    assert (x1 - x0) == pytest.approx(4 * (y0 - y1), rel=0.01)


def test_a_roll_title_of_groups_differing_in_many_settings_names_the_groups():
    from types import SimpleNamespace

    from tools.reproduction import settings_difference

    runs = [SimpleNamespace(group="natural", settings=presets.settings("natural").to_dict()),
            SimpleNamespace(group="default", settings=presets.settings("default").to_dict())]
    title = settings_difference(runs, ["natural", "default"])
    assert title.startswith("natural / default (") and title.endswith(" settings differ)")
    assert int(title.split("(")[1].split()[0]) > 2
