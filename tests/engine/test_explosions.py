"""Explosions are failures: a body faster than FlightSettings.speed_limit ends its creature.

The issue's case: a game rig's head was thrown ~80 m in one 1/60 s control step (74,000
m/s) below the floor, without MuJoCo resetting it; scored as "reached the floor", it
became the champion and was baked. Here the paper creature is made to explode the same
way by stiffening its servos or its neck beyond what RK4 at 1/240 s holds, and every
flight is compared with the same flight under a bound no simulation reaches (1e12 m/s).
"""

import dataclasses
import json
import tempfile

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.animation.bake import BakeError, bake_motion
from flap_addon.errors import SettingError
from flap_addon.evolution.ga import FAILED
from flap_addon.evolution.run import EvolutionRun, builtin_creature
from flap_addon.evolution.trials import Trials
from flap_addon.flight import controller
from flap_addon.flight.simulator import FlightSimulator
from flap_addon.run_record import RunRecord

# The paper creature (the study's density: its spec does not change with the default mass
# model), 5 s flights with drag every substep, as the quick preset flies.
SETTINGS = presets.settings("paper").replace("flight", drag="substep", duration=5.0)
PAPER = builtin_creature(SETTINGS)
GENOMES = np.random.default_rng(1).uniform(-3, 3, (40, controller.genes(SETTINGS.flight)))
UNBOUNDED = 1e12  # m/s: never reached, so the bound never acts
_FLOWN: dict[tuple[str, float], object] = {}


def stiff_servos(factor=5.0):
    """Wing servos `factor` times as stiff as the builder makes them: the servo mode rings
    beyond what the explicit step holds, and some controllers blow the creature up."""
    return dataclasses.replace(PAPER, servos=tuple(dataclasses.replace(s, kp=s.kp * factor) for s in PAPER.servos))


def stiff_neck():
    """A torso of 1% of its mass and inertia under a neck 100 times as stiff: the issue's
    rig (a 21 g torso under a 140 kg head), every creature thrown or reset at once."""
    bodies = tuple(dataclasses.replace(b, mass=b.mass * 0.01, inertia=b.inertia * 0.01) if b.name == "body" else b
                   for b in PAPER.bodies)
    joints = tuple(dataclasses.replace(j, stiffness=j.stiffness * 100) if j.name.startswith("head") else j
                   for j in PAPER.joints)
    return dataclasses.replace(PAPER, bodies=bodies, joints=joints)


CREATURES = {"paper": PAPER, "stiff servos": stiff_servos(), "stiff neck": stiff_neck()}


def flown(creature, speed_limit=None):
    """GENOMES flown on a creature under the default bound (None) or another, traced (cached)."""
    key = (creature, speed_limit)
    if key not in _FLOWN:
        flight = SETTINGS.flight if speed_limit is None else dataclasses.replace(SETTINGS.flight,
                                                                                 speed_limit=speed_limit)
        simulator = FlightSimulator(CREATURES[creature], flight, capacity=len(GENOMES), threads=1)
        _FLOWN[key] = simulator.evaluate(GENOMES, trace=True)
    return _FLOWN[key]


def test_the_bound_is_the_speed_of_sound_and_a_setting_stored_without_it_takes_it():
    assert SETTINGS.flight.speed_limit == 340.0
    document = json.loads(json.dumps(SETTINGS.to_dict()))
    del document["flight"]["speed_limit"]  # a run stored before the setting existed
    assert presets.RunSettings.from_dict(document).flight.speed_limit == 340.0
    for wrong in (0.0, -1.0, float("inf")):
        with pytest.raises(SettingError, match="speed_limit"):
            SETTINGS.replace("flight", speed_limit=wrong)


def test_an_explosion_is_a_failure_counted_as_one_that_would_have_scored_as_a_fall():
    bounded, free = flown("stiff servos"), flown("stiff servos", UNBOUNDED)
    exploded = bounded.exploded
    assert 1 <= exploded.sum() < len(GENOMES) and not free.exploded.any()
    assert bounded.failed[exploded].all() and (bounded.fitness[exploded] == FAILED).all()
    # The issue's case: without the bound, thrown below the floor in one control step, scored as a fall.
    thrown = exploded & ~free.failed
    assert thrown.any() and np.isfinite(free.fitness[thrown]).all() and not free.airborne[thrown].any()
    for creature in np.flatnonzero(thrown):
        step = int(bounded.steps[creature])  # the control step it exploded in (all before it flown)
        head = np.concatenate([[SETTINGS.flight.start], free.trace["head"][:, creature]])  # from its start
        jump = float(np.linalg.norm(head[step + 1] - head[step]))
        assert jump / SETTINGS.flight.control_step > SETTINGS.flight.speed_limit
        assert head[step + 1, 2] <= SETTINGS.flight.floor
    # Everything else flies bit for bit as without the bound.
    for field in ("fitness", "failed", "steps", "closest"):
        assert np.array_equal(getattr(bounded, field)[~exploded], getattr(free, field)[~exploded]), field
    # The run counts it among its failures: the trials a generation is scored by.
    trials = Trials(CREATURES["stiff servos"], SETTINGS, seed=1, capacity=len(GENOMES), threads=1).evaluate(GENOMES)
    assert np.array_equal(trials.failed, bounded.failed) and (trials.fitness[exploded] == FAILED).all()


def test_a_creature_that_stays_under_the_bound_flies_bit_for_bit_as_without_it():
    bounded, free = flown("paper"), flown("paper", UNBOUNDED)
    assert not bounded.exploded.any() and not bounded.failed.any()
    for field in ("fitness", "failed", "steps", "closest"):
        assert np.array_equal(getattr(bounded, field), getattr(free, field)), field
    for field in bounded.trace:
        assert np.array_equal(bounded.trace[field], free.trace[field]), field


def test_a_bound_changes_nothing_of_a_flight_before_it_acts_on_every_body():
    """A bound the paper creature's flapping reaches (20 m/s) ends some flights, and changes
    not a bit of any flight before then."""
    limited, free = flown("paper", 20.0), flown("paper", UNBOUNDED)
    ended = limited.exploded
    assert ended.any() and not ended.all()
    assert (limited.steps[ended] <= free.steps[ended]).all()
    assert np.array_equal(limited.fitness[~ended], free.fitness[~ended])
    for creature in np.flatnonzero(ended):
        before = int(limited.steps[creature])  # control steps flown before the one it exploded in
        for field in ("head", "com", "angles", "fitness"):
            assert np.array_equal(limited.trace[field][:before, creature], free.trace[field][:before, creature])


def test_the_exploded_champion_of_the_issue_is_now_a_failure_and_never_baked():
    """Every creature of the stiff neck fails or explodes. Without the bound the run's
    champion was an explosion scored as reaching the floor; with it, every creature is a
    counted failure and the bake refuses, whether from the run or from its genome."""
    def one_generation(speed_limit):
        settings = SETTINGS.replace("flight", speed_limit=speed_limit)
        with tempfile.TemporaryDirectory() as directory:
            run = EvolutionRun.start(directory, CREATURES["stiff neck"], settings, seed=1, threads=1)
            stats = run.step()
            return stats, run.champion, RunRecord.pack(directory)

    stats, champion, _record = one_generation(UNBOUNDED)
    assert stats.failures < 40 and champion.fitness == 0.0 and not champion.airborne  # the issue
    stats, champion, record = one_generation(SETTINGS.flight.speed_limit)
    assert stats.failures == 40 and champion.fitness == FAILED
    rest = {bone: np.eye(4) for bone in PAPER.root_bones().values()}
    with pytest.raises(BakeError, match="failed in the simulation, as every creature flown so far did"):
        record.bake(24, np.asarray(PAPER.creature_to_world), rest)
    with pytest.raises(BakeError, match="failed in the simulation, as every creature flown so far did"):
        record.bake_in_child(24, np.asarray(PAPER.creature_to_world), rest)
    thrown = np.flatnonzero(flown("stiff servos").exploded & ~flown("stiff servos", UNBOUNDED).failed)[0]
    with pytest.raises(BakeError, match="exploded in the simulation: after 6 control steps a body moved faster "
                                        r"than 340 m/s \(the flight's speed_limit\)"):
        bake_motion(CREATURES["stiff servos"], SETTINGS, GENOMES[thrown], 24, np.asarray(PAPER.creature_to_world),
                    rest)


def test_a_champion_of_a_creature_that_sometimes_explodes_is_one_that_did_not():
    with tempfile.TemporaryDirectory() as directory:
        run = EvolutionRun.start(directory, CREATURES["stiff servos"], SETTINGS.replace("evolution", population=40),
                                 seed=1, threads=1)
        assert np.array_equal(run.ga.ask(), GENOMES)  # generation 0 is the genomes flown above
        stats = run.step()
    bounded = flown("stiff servos")
    assert stats.failures == bounded.failed.sum() and bounded.exploded.sum() >= 1
    assert run.champion.fitness == bounded.fitness.max() > FAILED
    assert not bounded.exploded[int(np.argmax(bounded.fitness))]
