"""The champion's flight quality, measured once when a champion arrives, kept on Scene.flap.

Is the flight one to render? Whether it stays up the whole flight, its upright share, its
wingbeat against the creature's natural one and its drift from free fall in vacuum, measured
by the engine (`RunRecord.flight_quality`: the champion flown once more and once in vacuum,
a second or two for a 20 s flight) when an evolution ends, in this process or in a child
(`live_run`), and when Load Example Champion stores its champion. The Results panel shows them beside fitness while the scene's creature's
run still holds the champion they were measured of (`champion_key`).
"""

import math


UNKNOWN = -1.0  # a measure that could not be taken (no NaN or inf is stored in Blender data)


def known(value: float, otherwise: float = UNKNOWN) -> float:
    """`value` if it is a finite number, else `otherwise`: what a float property may hold."""
    return value if math.isfinite(value) else otherwise


def champion_key(text, record) -> str | None:
    """Which champion of which run: the run's Text and the champion's generation and fitness
    (None without a Text or before the first generation)."""
    document = record.champion_document
    if text is None or document is None:
        return None
    return f"{text.name}: generation {document['generation']}, fitness {document['fitness']!r}"


def measure_flight(armature, record) -> None:
    """The flight quality of `record`'s champion (stored on `armature`) into Scene.flap of every
    scene the armature is in. Never raises (the live run's timer calls it): a champion that
    cannot be measured leaves none shown, and says why."""
    if armature is None:  # deleted during the run
        return
    scenes = list(armature.users_scene)
    for scene in scenes:
        scene.flap.flight_quality_of = ""
    key = champion_key(armature.flap_run, record)
    if key is None:
        return
    try:
        measures, poor = record.flight_quality()
        for scene in scenes:
            settings = scene.flap
            settings.flight_aloft = known(measures.aloft, 0.0)
            settings.flight_upright = known(measures.upright, 0.0)
            settings.flight_wingbeat = known(measures.wingbeat_hz)
            settings.flight_natural_wingbeat = known(measures.natural_wingbeat_hz)
            settings.flight_vacuum_drift = known(measures.vacuum_drift)
            settings.flight_poor = set(poor)
            settings.flight_quality_of = key
    except Exception as error:  # anything at all: the run or the example stays stored, unmeasured
        print(f"Flap: the flight quality of the champion of '{armature.name}' could not be measured "
              f"({type(error).__name__}: {error})", flush=True)
