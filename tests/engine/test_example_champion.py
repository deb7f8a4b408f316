"""The champion shipped in presets/champions/: real flight from its start and perturbed ones."""

import json

import numpy as np

from flap_addon import robustness
from flap_addon.evolution import builtin_creature
from flap_addon.presets import PRESETS_DIR, Settings
from flap_addon.simulator import FlightSimulator

EXAMPLE = PRESETS_DIR / "champions" / "example.json"


def test_the_example_champion_flies_to_the_target_from_its_start_and_ten_perturbed_ones():
    champion = json.loads(EXAMPLE.read_text(encoding="utf-8"))
    settings = Settings.from_dict(champion["settings"])
    assert settings.flight.drag == "substep"  # the default, physically sound drag rule
    starts = np.concatenate([np.zeros((1, 6)), robustness.perturbed_starts(10, seed=0)])
    simulator = FlightSimulator(builtin_creature(settings), settings.flight, capacity=len(starts), threads=1)
    flown = simulator.evaluate(np.repeat(np.array(champion["genome"])[None], len(starts), axis=0), starts=starts)
    if champion["versions"]["numpy"] == np.__version__:  # another numpy rounds otherwise: chaos grows it
        assert flown.fitness[0] == champion["fitness"]  # the recorded flight, exactly
    assert flown.airborne.all(), flown.steps  # above the 10 m floor for the whole 20 s
    assert (flown.closest < 3.0).all(), flown.closest
