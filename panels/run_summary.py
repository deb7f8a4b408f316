"""What the Results panel and the fitness plot show of a run: the live one, else the one
stored on the scene's creature, as one typed summary."""

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..blender import live_run
from ..blender.flight_quality import champion_key
from ..blender.run_storage import stored_record
from ..blender.scene_rig import find_armature
from ..flap_addon.errors import FlapError

# How a stored run can be when nothing went wrong (RunRecord.state); any other state is a
# failure's explanation, in words.
SOUND_STATES = ("finished", "cancelled", "stored", "champion")


@dataclass(frozen=True)
class RunSummary:
    """A run as the panels show it.

    `state` is "running", "finished", "cancelled", "stored" (a run to resume), "champion"
    (a champion without its run, e.g. the example), "failed" (the run ended badly) or
    "unreadable" (its Text is damaged); `error` says what went wrong for the last two.
    """

    armature: str  # its name
    state: str
    generations: int  # the goal; 0 for a champion without its run
    history: Sequence[dict[str, Any]]  # a row a generation (flap_addon's history columns)
    elapsed: float  # s
    eta: float | None = None  # s left, while running and once a generation is in
    error: str | None = None
    champion: str | None = None  # which champion it holds (flight_quality.champion_key); None while running
    preparing: str | None = None  # what a live run does before its first generation, in words
    warning: str | None = None  # RunRecord.gait_warning: its gait search found nothing that stays up

    @property
    def running(self) -> bool:
        return self.state == "running"

    @property
    def generation(self) -> int:
        """Generations finished."""
        return len(self.history)

    @property
    def best(self) -> float:
        """The newest generation's best: the best so far (the elites are kept)."""
        return self._newest("best")

    @property
    def mean(self) -> float:
        return self._newest("mean")

    @property
    def worst(self) -> float:
        return self._newest("worst")

    @property
    def failures(self) -> int:
        """Failed flights in all generations."""
        return sum(row["failures"] for row in self.history)

    def _newest(self, column: str) -> float:
        return self.history[-1][column] if self.history else math.nan


def summary(context) -> RunSummary | None:
    """The scene's creature's run (the live one while it runs), None when it has none."""
    try:
        armature = find_armature(context)
    except FlapError:
        armature = None
    live = live_run.current()
    if live is not None and (armature is None or armature.name == live.armature_name):
        return RunSummary(live.armature_name, "running", live.generations, live.history, live.elapsed, live.eta,
                          preparing=live.preparing,
                          warning=None if live.record is None else live.record.gait_warning)
    if armature is None:
        return None
    try:
        record = stored_record(armature)
    except FlapError as error:
        return RunSummary(armature.name, "unreadable", 0, [], 0.0, error=str(error))
    if record is None:
        return None
    history = record.history
    state, error = (record.state, None) if record.state in SOUND_STATES else ("failed", record.state)
    return RunSummary(armature.name, state, record.generations or len(history), history,
                      sum(row["seconds"] for row in history), error=error,
                      champion=champion_key(armature.flap_run, record), warning=record.gait_warning)
