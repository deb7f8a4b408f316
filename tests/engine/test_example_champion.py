"""The champion shipped in presets/champions/: real flight from its start and perturbed ones,
under the default per-substep drag, and it does not fall under the study's held drag either."""

import numpy as np

from flap_addon.evolution.champion import Champion
from flap_addon.evolution.run import builtin_creature
from flap_addon.evolution.trials import reproduces
from flap_addon.flight.simulator import FlightSimulator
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
    assert settings.flight.drag == "substep"  # the default, physically sound drag rule
    if champion.document["versions"]["numpy"] == np.__version__:  # another numpy rounds otherwise: chaos grows it
        assert reproduces(champion, builtin_creature(settings))  # the recorded fitness, exactly
    flown = fly(champion, settings, "substep")
    assert flown.airborne.all(), flown.steps  # above the 10 m floor for the whole 20 s
    assert (flown.closest < 3.0).all(), flown.closest


def test_the_example_champion_stays_up_under_held_drag_too():
    """Not a flight that only one drag rule's sampling carries: under the study's held drag
    it keeps flying from all but at most one of the same starts (from all 11 as re-flown on the
    portable build, from 10 before), though it does not reach the target there."""
    champion, settings = shipped()
    assert "held" in settings.evolution.trial_drags  # it was bred under both
    flown = fly(champion, settings, "held")
    assert flown.airborne.sum() >= len(STARTS) - 1, flown.steps
