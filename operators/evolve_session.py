"""The evolution going on in this Blender (at most one), and what the panel shows of it.

STUB: the interface the panels use; the run itself is being written.
"""

from .run_storage import stored_record


def current():
    """The live run, or None."""
    return None


def summary(context) -> dict | None:
    """What the Results panel, the plot and the status bar show for the scene's creature.

    Keys: armature (name), running (bool), state (str: "running", "finished", "cancelled",
    or a failure's explanation), generation (finished generations), generations (the goal),
    best, mean, worst (of the newest generation; best is the best so far), failures (all
    generations), elapsed (s), eta (s or None), history (list of history rows: dicts with
    generation, best, mean, worst, seconds, failures, airborne, closest, champion_airborne).
    None when the creature has no run.
    """
    from .scene_rig import find_armature
    from ..flap_addon.errors import FlapError
    try:
        armature = find_armature(context)
        record = stored_record(armature)
    except FlapError:
        return None
    if record is None or not record["history"]:
        return None
    history = record["history"]
    last = history[-1]
    return {"armature": armature.name, "running": False, "state": "finished",
            "generation": len(history), "generations": record.get("generations") or len(history),
            "best": last["best"], "mean": last["mean"], "worst": last["worst"],
            "failures": sum(row["failures"] for row in history),
            "elapsed": sum(row["seconds"] for row in history), "eta": None, "history": history}
