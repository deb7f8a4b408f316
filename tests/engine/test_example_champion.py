"""The champion shipped in presets/champions/: natural flight (docs/natural-flight.md) to the
target from its start and perturbed ones."""

import numpy as np

from flap_addon.evolution.champion import Champion
from flap_addon.evolution.run import builtin_creature
from flap_addon.evolution.trials import reproduces
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.flight.vacuum import HONEST_DRIFT
from flap_addon.study import robustness

STARTS = np.concatenate([np.zeros((1, 6)), robustness.perturbed_starts(10, seed=0)])  # its own and 10 perturbed


def shipped():
    champion = Champion.example()
    return champion, champion.settings


def fly(champion, settings, drag):
    flight = settings.replace("flight", drag=drag).flight
    simulator = FlightSimulator(builtin_creature(settings), flight, capacity=len(STARTS), threads=1)
    return simulator.evaluate(np.repeat(champion.genome[None], len(STARTS), axis=0), starts=STARTS)


def test_the_example_champion_flies_to_the_target_from_its_start_and_ten_perturbed_ones():
    champion, settings = shipped()
    assert settings.flight.drag == "substep"  # the physically sound drag rule
    if champion.document["versions"]["numpy"] == np.__version__:  # another numpy rounds otherwise: chaos grows it
        assert reproduces(champion, builtin_creature(settings))  # the recorded fitness, exactly
    flown = fly(champion, settings, "substep")
    assert flown.airborne.all(), flown.steps  # above the 10 m floor for the whole 20 s
    assert (flown.closest < 3.0).all(), flown.closest


def test_the_example_champion_meets_every_natural_flight_target():
    """Issue 14's targets of one champion: upright, never on its back, a bird's wingbeat, and
    honest (its centre of mass in free fall when flown without air)."""
    champion, settings = shipped()
    measures = robustness.measure_champion(champion, builtin_creature(settings))
    assert measures.upright >= robustness.UPRIGHT_SHARE and measures.inverted == 0.0
    low, high = robustness.WINGBEAT_BAND
    assert low <= measures.wingbeat_hz / measures.natural_wingbeat_hz <= high
    assert measures.vacuum_drift < HONEST_DRIFT and robustness.shortcomings(measures) == ()
