"""A champion's robustness on real MuJoCo: exact reproduction, perturbed starts, the other
drag rule; the flight measures and history milestones on synthetic data; JSON and the CLI."""

import json
import math

import numpy as np
import pytest

from flap_addon import cli, presets
from flap_addon.creature.allometry import natural_wingbeat
from flap_addon.errors import SettingError
from flap_addon.evolution.champion import Champion
from flap_addon.evolution.run import EvolutionRun, builtin_creature
from flap_addon.evolution.trials import trial_starts
from flap_addon.flight.vacuum import vacuum_drift
from flap_addon.run_record import RunRecord
from flap_addon.study import robustness
from flap_addon.study.replay import describe, load_champion_file, replay

# Small and short: 8 creatures flying 2 s each, drag recomputed every substep.
SMALL = presets.settings("quick").replace("evolution", population=8).replace("flight", duration=2.0)


@pytest.fixture(scope="module")
def spec():
    return builtin_creature(SMALL)


def evolved(directory, spec, settings, generations=2):
    run = EvolutionRun.start(directory, spec, settings, seed=5, threads=1)
    for _ in range(generations):
        run.step()
    return directory


@pytest.fixture(scope="module")
def run_directory(tmp_path_factory, spec):
    return evolved(tmp_path_factory.mktemp("run"), spec, SMALL)


@pytest.fixture(scope="module")
def assessed(run_directory):
    return robustness.assess(run_directory, starts=3, seed=2)


def test_a_zero_perturbation_reproduces_the_recorded_fitness_exactly(run_directory):
    champion = json.loads((run_directory / "champion.json").read_text())
    result = robustness.assess(run_directory, starts=2, position_jitter=0.0, velocity_jitter=0.0)
    assert result.reproduced and result.recorded_fitness == champion["fitness"]
    own = result.flight("recorded", "substep") + result.flight("perturbed", "substep")
    assert len(own) == 3 and all(flight.fitness == champion["fitness"] for flight in own)


def test_a_run_trained_on_several_starts_is_reproduced_by_their_aggregate(tmp_path, spec):
    settings = SMALL.replace("evolution", start_trials=2, trial_fitness="min")
    directory = evolved(tmp_path, spec, settings, generations=1)
    result = robustness.assess(directory, starts=0)
    assert result.reproduced and result.recorded().fitness >= result.recorded_fitness
    assert result.training_flights == 2 and "min of 2 flights, reproduced exactly" in robustness.describe(result)
    assert [f.condition for f in result.flights] == ["recorded", "recorded"]
    champion, flown = replay(directory)
    assert "from its plain start alone; its recorded " in describe(champion, flown)
    assert f"{champion.fitness!r} is the min of 2 training flights" in describe(champion, flown)


def test_the_other_drag_rule_is_flown_too(run_directory, assessed):
    assert assessed.drag == "substep"
    assert {(f.condition, f.drag) for f in assessed.flights} == {
        (condition, drag) for condition in ("recorded", "perturbed") for drag in ("held", "substep")}
    _, held = replay(run_directory, drag="held")
    assert assessed.recorded("held").fitness == held.fitness[0]
    assert assessed.recorded("held").fitness != assessed.recorded().fitness


def test_perturbed_starts_are_the_seeds_own_within_the_jitter_and_not_the_training_ones(assessed):
    starts = robustness.perturbed_starts(10, seed=2)
    assert np.array_equal(starts, robustness.perturbed_starts(10, seed=2))
    assert not np.array_equal(starts, robustness.perturbed_starts(10, seed=3))
    assert np.abs(starts[:, :3]).max() <= 0.01 and np.abs(starts[:, 3:]).max() <= 0.1
    assert np.abs(starts[:, :3]).max() > 0.005 and np.abs(starts[:, 3:]).max() > 0.05
    training = trial_starts(SMALL.evolution.__class__(start_trials=11), seed=2)[1:]
    assert not np.isin(starts, training).any()
    flown = [f.start for f in assessed.flight("perturbed", "held")]
    assert np.array_equal(flown, robustness.perturbed_starts(3, seed=2))
    assert np.array_equal(flown, [f.start for f in assessed.flight("perturbed", "substep")])
    assert assessed.recorded().start == [0.0] * 6


def test_counts_and_measures_of_the_recorded_flight(assessed):
    for drag in ("held", "substep"):
        k, n = assessed.robust_count(drag)
        perturbed = assessed.flight("perturbed", drag)
        assert n == 3 and k == sum(f.airborne and f.closest < 3.0 for f in perturbed)
    recorded, measures = assessed.recorded(), assessed.measures
    if recorded.airborne:
        assert measures.time_above_floor == pytest.approx(2.0) and measures.aloft == 1.0
    else:
        assert measures.time_above_floor < 2.0 and measures.aloft < 1.0
    assert measures.roll_range[0] <= measures.roll_range[1] and measures.pitch_range[0] <= measures.pitch_range[1]
    assert assessed.generations == 2 and assessed.wall_seconds > 0


def test_the_result_is_plain_json(assessed):
    values = json.loads(assessed.to_json())
    assert len(values["flights"]) == 8 and values["robust"]["held"][1] == 3
    assert values["flights"][0]["reached"] == assessed.flights[0].reached
    assert set(values["measures"]) == {"wingbeat_hz", "natural_wingbeat_hz", "roll_range", "pitch_range", "upright",
                                       "inverted", "time_above_floor", "arrival", "turns", "vacuum_drift", "aloft"}


def test_not_finite_numbers_become_null():
    flight = robustness.AssessedFlight("recorded", "held", [0.0] * 6, -math.inf, False, math.inf, True)
    result = robustness.Robustness("r", 1, 0, 0.0, 0, 1.0, False, 1, "mean", "held", 0, [flight],
                                   robustness.FlightMeasures(math.nan, 1.7, (0.0, 1.0), (0.0, 1.0), 1.0, 0.0, 0.5,
                                                             math.nan, 0.0, math.inf, math.nan))
    values = json.loads(result.to_json())
    assert values["flights"][0]["fitness"] is None and values["flights"][0]["closest"] is None
    assert values["measures"]["wingbeat_hz"] is None and values["to_fitness"] is None
    assert values["measures"]["vacuum_drift"] is None and values["measures"]["natural_wingbeat_hz"] == 1.7


def test_the_command_prints_a_table_and_writes_json(run_directory, tmp_path, capsys):
    out = tmp_path / "robust.json"
    assert cli.main(["robustness", str(run_directory), "--starts", "1", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "reproduced exactly" in printed and "perturbed x1, held" in printed and "Hz" in printed
    assert json.loads(out.read_text())["robust"]["substep"][1] == 1
    assert cli.main(["robustness", str(tmp_path / "none")]) == 2


@pytest.mark.parametrize("hertz", [0.7, 3.7, 9.3])
def test_the_wingbeat_of_a_sine_with_ripple(hertz):
    time = np.arange(1, 1201) / 60.0
    angle = 0.3 + 0.8 * np.sin(2 * np.pi * hertz * time + 0.4) + 0.02 * np.sin(2 * np.pi * 29 * time)
    assert robustness.wingbeat_frequency(time, angle) == pytest.approx(hertz, rel=2e-3)


def test_no_wingbeat_without_two_cycles():
    time = np.arange(1, 121) / 60.0
    assert math.isnan(robustness.wingbeat_frequency(time, np.full(120, 0.5)))
    assert math.isnan(robustness.wingbeat_frequency(time, np.sin(2 * np.pi * 0.5 * time)))


def test_roll_is_unwrapped_through_a_whole_turn():
    angle = np.linspace(0.0, 3 * np.pi, 200)  # a turn and a half about the forward (x) axis
    quaternions = np.column_stack([np.cos(angle / 2), np.sin(angle / 2), np.zeros(200), np.zeros(200)])
    roll, pitch = robustness.roll_pitch(quaternions)
    assert roll == pytest.approx(np.degrees(angle), abs=1e-9) and np.abs(pitch).max() < 1e-9
    time = np.arange(1, 51) / 60.0
    flight = robustness.RecordedFlight(time, np.zeros((50, 3)), np.zeros((50, 4)), np.zeros((50, 4)),
                                       np.arange(200) / 240.0, quaternions, roll, pitch)
    measures = robustness.measure(flight, 1 / 60, target=(40.0, 40.0, 40.0), control_steps=200)
    assert measures.roll_range == pytest.approx((0.0, 540.0))
    assert measures.time_above_floor == pytest.approx(50 / 60) and measures.aloft == 0.25  # 50 steps of 200
    assert math.isnan(measures.arrival) and measures.turns == 0.0  # it stayed at the origin
    assert measures.inverted == pytest.approx(0.5, abs=0.01)  # from 1/4 to 3/4 of a turn, and past 5/4
    assert measures.upright == pytest.approx(1 / 3, abs=0.01)  # under 60° from upright: 180° of the 540
    assert math.isnan(measures.natural_wingbeat_hz) and math.isnan(measures.vacuum_drift)  # not given


def history(best, closest, airborne, seconds=2.0):
    return [{"generation": g, "best": b, "closest": c, "champion_airborne": a, "seconds": seconds}
            for g, (b, c, a) in enumerate(zip(best, closest, airborne))]


def test_milestones_from_a_synthetic_history():
    rows = history(best=[10, 6000, 6700, 9000, 9000], closest=[40, 2.0, 5, 2.5, 1.0], airborne=[0, 0, 1, 1, 1])
    to_fitness, to_reach = robustness.milestones(rows)
    assert to_fitness == robustness.Milestone(2, 6.0)  # 6,700 reached: counts
    assert to_reach == robustness.Milestone(3, 8.0)  # generation 1 came near but its champion fell
    assert robustness.milestones(rows, fitness=1e6, reach=0.5) == (None, None)
    assert robustness.milestones([]) == (None, None)
    without_column = [{k: v for k, v in row.items() if k != "champion_airborne"} for row in rows]
    assert robustness.milestones(without_column)[1] is None


def test_the_recorded_flight_has_the_torso_every_substep(run_directory, assessed):
    flight, (_, replayed) = assessed.recorded_flight, replay(run_directory)
    steps = len(flight.time)
    assert len(flight.body_time) == 4 * steps + 1 and flight.body_time[4] == pytest.approx(flight.time[0])
    assert np.array_equal(flight.head, replayed.trace["head"][:steps, 0])
    assert flight.roll[0] == pytest.approx(0.0, abs=1e-9)  # the start is level
    roll, pitch = robustness.roll_pitch(replayed.trace["orientation"][:steps, 0])
    assert np.allclose(np.mod(flight.roll[4::4] - roll + 180, 360) - 180, 0.0, atol=1e-9)
    assert np.allclose(flight.pitch[4::4], pitch, atol=1e-9)


def test_a_path_circling_left_twice_then_arriving():
    time = np.arange(1, 1201) / 60.0  # 20 s: two anticlockwise circles of 10 s, radius 5 m
    angle = 2 * np.pi * time / 10.0
    head = np.column_stack([5 * np.sin(angle), 5 - 5 * np.cos(angle), np.full(1200, 20.0)])
    head[:, 0] += 0.05 * np.sin(2 * np.pi * 9 * time)  # a wingbeat's wobble
    # 19 chords of 1 s, 36° apart: 18 changes of heading, 1.8 turns
    assert robustness.path_turns(time, head) == pytest.approx(1.8, abs=0.01)
    assert robustness.path_turns(time, head[:, [1, 0, 2]]) == pytest.approx(-1.8, abs=0.01)  # mirrored: right
    still = np.zeros((1200, 4))
    flight = robustness.RecordedFlight(time, head, still, still, time, np.tile([1.0, 0, 0, 0], (1200, 1)),
                                       np.zeros(1200), np.zeros(1200))
    measures = robustness.measure(flight, 1 / 60, target=(0.0, 10.0, 20.0))  # the far side of the circle
    # 10·cos(θ/2) m from it at angle θ: within 3 m past θ = 2·acos(0.3), at 10 s · θ / 2π
    assert measures.arrival == pytest.approx(10 * 2 * np.arccos(0.3) / (2 * np.pi), abs=0.05)


def test_the_wingbeat_is_read_off_the_wing_that_flaps():
    """A champion may all but rest one wing: its servo's ripple is no wingbeat."""
    time = np.arange(1, 601) / 60.0
    angles = np.zeros((600, 4))
    angles[:, 0] = 0.05 * np.sin(2 * np.pi * 14 * time)  # the right wing trembles
    angles[:, 1] = 1.2 * np.sin(2 * np.pi * 7.5 * time)  # the left one beats
    flight = robustness.RecordedFlight(time, np.zeros((600, 3)), angles, angles, time,
                                       np.tile([1.0, 0, 0, 0], (600, 1)), np.zeros(600), np.zeros(600))
    assert robustness.measure(flight, 1 / 60, target=(40.0, 40.0, 40.0)).wingbeat_hz == pytest.approx(7.5, rel=2e-3)


# The example champion, cut to 2 s, as a champion file: its creature is the built-in one.
SHORT_EXAMPLE = Champion.example().settings.replace("flight", duration=2.0)


def champion_file(path, creature="FlapCreatureRig"):
    """The example champion's genome under SHORT_EXAMPLE, as a champion file naming `creature`."""
    example = Champion.example()
    Champion.new(example.genome, example.fitness, example.generation, SHORT_EXAMPLE, example.seed, creature=creature,
                 airborne=True, closest=1.0, versions={}).write(path)
    return path


@pytest.fixture(scope="module")
def example_file(tmp_path_factory):
    return champion_file(tmp_path_factory.mktemp("champion") / "short.json")


@pytest.fixture(scope="module")
def example_assessed(example_file):
    return robustness.assess(example_file, starts=0)


def test_the_flight_quality_measures_of_an_evolved_champion(example_assessed):
    measures, spec = example_assessed.measures, builtin_creature(SHORT_EXAMPLE)
    assert 0.0 <= measures.upright <= 1.0 and measures.upright + measures.inverted <= 1.0
    flight, genome = SHORT_EXAMPLE.flight, Champion.example().genome
    assert measures.natural_wingbeat_hz == natural_wingbeat(spec, flight.gravity, flight.air_density)
    assert 1.0 < measures.natural_wingbeat_hz < 3.0  # a 2 kg creature of 2.4 m: a bird's 1.7 Hz
    assert measures.wingbeat_hz > 0.0  # it flaps: measured, not nan
    assert math.isfinite(measures.vacuum_drift) and measures.vacuum_drift >= 0.0
    assert measures.vacuum_drift == vacuum_drift(spec, flight, genome)[0]
    flown = robustness.measure_champion(Champion.read(example_assessed.run), spec)  # flying its flight again
    assert repr(flown) == repr(measures)  # exactly (repr: a nan arrival equals itself)


def test_a_champion_file_is_assessed_as_a_run_directory_holding_it(tmp_path, example_file, example_assessed):
    directory = tmp_path / "run"
    directory.mkdir()
    champion_file(directory / "champion.json")
    builtin_creature(SHORT_EXAMPLE).save(directory / "creature.npz")
    from_directory = robustness.assess(directory, starts=0).to_dict()
    from_file = example_assessed.to_dict()
    assert from_file.pop("run") == str(example_file) and from_directory.pop("run") == str(directory)
    assert from_file == from_directory
    assert "a champion without its run's history" in robustness.describe(example_assessed)
    assert "a champion file has no history.csv" in robustness.describe(example_assessed)


def test_a_champion_file_is_flown_on_the_creature_beside_it(tmp_path):
    path = champion_file(tmp_path / "bird.json", creature="Bird")
    with pytest.raises(SettingError, match=r"'.*bird\.json' was evolved on creature 'Bird', which is not built in, "
                       r"and there is no creature\.npz beside it"):
        load_champion_file(path)
    builtin = builtin_creature(SHORT_EXAMPLE)
    light = builtin_creature(SHORT_EXAMPLE.replace("creature", density=50.0))  # the study's shape, half its mass
    light.save(tmp_path / "creature.npz")
    with pytest.raises(SettingError, match="the creature.npz beside it is 'FlapCreatureRig'"):
        load_champion_file(path)  # not the Bird's
    champion, flown = load_champion_file(champion_file(tmp_path / "paper.json"))
    assert flown.total_mass == pytest.approx(light.total_mass) and flown.total_mass < 0.6 * builtin.total_mass
    assert champion.settings == SHORT_EXAMPLE


def test_the_command_takes_a_champion_file(example_file, tmp_path, capsys):
    out = tmp_path / "robust.json"
    assert cli.main(["robustness", str(example_file), "--starts", "0", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "upright" in printed and "against a natural" in printed and "vacuum drift" in printed
    measures = json.loads(out.read_text())["measures"]
    assert {"upright", "natural_wingbeat_hz", "vacuum_drift"} <= set(measures)
    assert json.loads(out.read_text())["generations"] == 0
    assert cli.main(["robustness", str(champion_file(tmp_path / "bird.json", creature="Bird"))]) == 2
    assert "bird.json' was evolved on creature 'Bird'" in capsys.readouterr().err


def quality(upright=0.97, wingbeat=1.6, natural=1.7, drift=0.03, aloft=1.0):
    return robustness.FlightMeasures(wingbeat, natural, (0.0, 1.0), (0.0, 1.0), upright, 0.0, 2.0, math.nan, 0.0,
                                     drift, aloft)


def test_a_flight_to_render_is_upright_beats_near_its_natural_wingbeat_and_does_not_drift():
    assert robustness.shortcomings(quality()) == ()
    assert robustness.shortcomings(quality(upright=0.94)) == ("upright",)
    assert robustness.shortcomings(quality(wingbeat=0.8)) == ("wingbeat",)  # under half of 1.7
    assert robustness.shortcomings(quality(wingbeat=2.6)) == ("wingbeat",)  # over 1.5 times 1.7
    assert robustness.shortcomings(quality(wingbeat=2.5, upright=0.95)) == ()
    assert robustness.shortcomings(quality(drift=0.51)) == ("vacuum_drift",)
    assert robustness.shortcomings(quality(wingbeat=math.nan, drift=math.inf)) == ("wingbeat", "vacuum_drift")
    assert robustness.shortcomings(quality(aloft=0.11)) == ("aloft",)  # upright and honest, but down in 2 s
    assert robustness.shortcomings(quality(aloft=math.nan)) == ("aloft",)


def test_the_stored_champions_flight_quality_is_its_robustness_measures(example_file, example_assessed):
    record = RunRecord.from_champion(Champion.read(example_file), builtin_creature(SHORT_EXAMPLE))
    measures, poor = record.flight_quality()
    assert repr(measures) == repr(example_assessed.measures) and poor == robustness.shortcomings(measures)
    poor_here = ", ".join(poor)
    assert (f"not one to render ({poor_here})" if poor else "one to render") in robustness.describe(example_assessed)
