"""tools/replay_champions.py on real runs: a champion that flies its recorded fitness again is
exact, one whose record was changed is not, and the count says so."""

import json
import shutil
from pathlib import Path

from tools import replay_champions

ROOT = Path(__file__).resolve().parent.parent.parent
RUN = ROOT / "docs" / "runs" / "natural" / "paper-natural-s1"  # compiled kernel, two flights


def test_exact_and_changed_champions_are_told_apart(tmp_path, capsys):
    shutil.copytree(RUN, tmp_path / "runs" / "kept")
    shutil.copytree(RUN, tmp_path / "runs" / "edited")
    record = tmp_path / "runs" / "edited" / "champion.json"
    document = json.loads(record.read_text())
    recorded = document["fitness"]
    document["fitness"] = recorded * (1 + 1e-15)  # the last bits, as another MuJoCo moves them
    record.write_text(json.dumps(document))
    assert replay_champions.main([str(tmp_path / "runs"), "--json", str(tmp_path / "rows.json")]) == 0
    rows = {row["run"]: row for row in json.loads((tmp_path / "rows.json").read_text())}
    assert rows["kept"]["exact"] and rows["kept"]["replayed"] == recorded
    assert not rows["edited"]["exact"] and rows["edited"]["replayed"] == recorded
    assert 0 < rows["edited"]["relative_change"] < 1e-14
    assert {row["kernel"] for row in rows.values()} == {"compiled"}
    assert "1 of 2 champions replay their recorded fitness exactly" in capsys.readouterr().out
