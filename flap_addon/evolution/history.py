"""history.csv: one row a generation of a run, written and read back exactly."""

import csv
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..schema import COUNT, REAL, Record

HISTORY_COLUMNS = ("generation", "best", "mean", "worst", "seconds", "failures", "airborne", "closest",
                   "champion_airborne")
_COUNTS = {"generation", "failures", "airborne", "champion_airborne"}
HistoryRow = dict[str, float]  # a row by HISTORY_COLUMNS: the counts are ints, the rest floats
# A row as a checkpoint's header or a stored run holds it (JSON): every column, the counts whole.
HISTORY_ROW = Record({column: COUNT if column in _COUNTS else REAL for column in HISTORY_COLUMNS}, name="a history row")


@dataclass(frozen=True)
class GenerationStats:
    generation: int
    best: float
    mean: float
    worst: float
    seconds: float
    failures: int
    airborne: int  # creatures flown this generation that stayed up the whole duration
    closest: float  # smallest head-to-target distance of any creature flown this generation, m
    champion_airborne: int  # 1 once the best so far stays up the whole duration

    def line(self) -> str:
        return (f"generation {self.generation:5d}  best {self.best:10.1f}  mean {self.mean:10.1f}  "
                f"worst {self.worst:10.1f}  {self.seconds:6.2f} s  failures {self.failures}")


def history_csv(rows: Sequence[Mapping[str, float]]) -> str:
    """history.csv's text: a header, then a row a generation (floats as repr, so exact)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(HISTORY_COLUMNS)
    for row in rows:
        writer.writerow([row[column] for column in HISTORY_COLUMNS])
    return text.getvalue()


def read_history(path: Path | str) -> list[HistoryRow]:
    """history.csv as rows of numbers (floats as written: repr, so exact)."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as stream:
        rows = list(csv.DictReader(stream))
    return [{column: (int if column in _COUNTS else float)(row[column]) for column in HISTORY_COLUMNS}
            for row in rows]
