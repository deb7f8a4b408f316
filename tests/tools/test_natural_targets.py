"""tools/natural_targets.py on hand-made robustness results: the controller's wingbeat limits, what
pins a wingbeat, each target met or missed by one run and by a group, the tables."""

import copy
import json
import math

import pytest

from tools import natural_targets as nt

NATURAL = 1.4  # Hz


def settings(controller="modulated", wingbeat_range=(0.5, 2.0), population=40):
    return {"flight": {"controller": controller, "wingbeat_range": list(wingbeat_range), "control_step": 1 / 60,
                       "duration": 20.0, "drag": "substep"},
            "evolution": {"population": population}}


def flight(condition="recorded", drag="substep", airborne=True, closest=1.0):
    return {"condition": condition, "drag": drag, "start": [0.0] * 6, "fitness": 1000.0, "airborne": airborne,
            "closest": closest, "failed": False, "reached": closest < 3.0}


def result(seed=1, **changes):
    """A run that meets every target; `changes` replace measures (by name) or top-level keys."""
    values = {"run": f"runs/x-s{seed}", "seed": seed, "generations": 100, "wall_seconds": 600.0,
              "champion_generation": 90, "recorded_fitness": 1000.0, "reproduced": True, "training_flights": 1,
              "trial_fitness": "mean", "drag": "substep", "perturbation_seed": 0,
              "flights": [flight(), flight(drag="held", airborne=False, closest=50.0)]
              + [flight("perturbed") for _ in range(10)],
              "measures": {"wingbeat_hz": 1.4, "natural_wingbeat_hz": NATURAL, "roll_range": [-10.0, 10.0],
                           "pitch_range": [-5.0, 20.0], "upright": 0.99, "inverted": 0.0, "time_above_floor": 20.0,
                           "arrival": 8.0, "turns": 0.1, "vacuum_drift": 0.1},
              "to_fitness": {"generation": 10, "seconds": 60.0}, "to_reach": {"generation": 40, "seconds": 240.0},
              "robust": {"substep": [9, 10], "held": [0, 10]}, "reflown_fitness": 1000.0, "settings": settings()}
    for key, value in changes.items():
        if key in values["measures"]:
            values["measures"][key] = value
        else:
            values[key] = value
    return values


def targets(**changes):
    values = result(**changes)
    return nt.run_targets("x-s1", values, nt.settings_of(values, None)).meets()


def test_the_controllers_wingbeat_limits():
    low, high = nt.wingbeat_limits(settings("paper")["flight"], NATURAL)
    assert low == 0.0 and high == pytest.approx(9.549, abs=1e-3)  # o0 <= 1 rad a 1/60 s step
    assert nt.wingbeat_limits(settings(wingbeat_range=(0, 0))["flight"], NATURAL) == (1.0, 9.5)
    assert nt.wingbeat_limits(settings()["flight"], NATURAL) == pytest.approx((0.7, 2.8))


def test_a_wingbeat_within_two_percent_of_a_limit_is_pinned_and_a_zero_limit_pins_nothing():
    assert nt.pinned(9.55, (0.0, 9.5493)) and nt.pinned(0.71, (0.7, 2.8)) and nt.pinned(2.75, (0.7, 2.8))
    assert not nt.pinned(0.72, (0.7, 2.8)) and not nt.pinned(0.0, (0.0, 9.55)) and not nt.pinned(math.nan, (0.7, 2.8))


def test_a_run_that_meets_every_target():
    assert targets() == dict.fromkeys(nt.TARGETS, True)


@pytest.mark.parametrize("changes, missed", [
    ({"flights": [flight(airborne=False), flight(drag="held")]}, "reaches"),  # the run's own drag's flight fell
    ({"flights": [flight(closest=3.0), flight(drag="held")]}, "reaches"),
    ({"champion_generation": 100}, "reaches"),  # found after the 100 generations
    ({"upright": 0.94}, "upright"),
    ({"inverted": 0.001}, "upright"),
    ({"upright": None}, "upright"),  # not known: not met
    ({"wingbeat_hz": 2.2}, "wingbeat"),  # 1.57 x natural
    ({"wingbeat_hz": 0.71}, "wingbeat"),  # 0.51 x, but pinned at the range's 0.5 x
    ({"wingbeat_hz": None}, "wingbeat"),  # it did not beat
    ({"robust": {"substep": [7, 10], "held": [10, 10]}}, "perturbed"),  # only the run's own drag counts
    ({"vacuum_drift": 0.5}, "vacuum"),
])
def test_each_target_missed(changes, missed):
    met = targets(**changes)
    assert [name for name, good in met.items() if not good] == [missed]


def test_the_paper_controller_pinned_at_its_top():
    values = result(wingbeat_hz=9.5, natural_wingbeat_hz=7.0, settings=settings("paper"))
    run = nt.run_targets("x-s1", values, values["settings"])
    assert run.pinned and not run.meets()["wingbeat"] and run.limits_hz[1] == pytest.approx(9.549, abs=1e-3)


def runs(reaching, upright=5, count=5):
    made = []
    for seed in range(1, count + 1):
        changes = {}
        if seed > reaching:
            changes["flights"] = [flight(closest=10.0)]
        if seed > upright:
            changes["upright"] = 0.5
        values = result(seed, **changes)
        made.append(nt.run_targets(f"g-s{seed}", values, values["settings"]))
    return made


def test_a_group_reaches_with_four_seeds_of_five_and_is_upright_only_when_every_seed_is():
    assert nt.group_meets(runs(4))["reaches"] == (4, True)
    assert nt.group_meets(runs(3))["reaches"] == (3, False)
    assert nt.group_meets(runs(5, upright=4))["upright"] == (4, False)
    assert nt.group_meets(runs(2, count=2))["reaches"] == (2, True)
    assert nt.group_meets(runs(1, count=2))["reaches"] == (1, False)


def test_group_labels_drop_the_seed():
    assert nt.group_label("alpaking-natural-s3") == "alpaking-natural"
    assert nt.group_label("paper-default-s12''") == "paper-default"
    assert nt.group_label("no-seed") == "no-seed"


def test_the_tables_have_a_row_per_group_and_per_run():
    text = nt.markdown([("good", runs(5)), ("poor", runs(3, upright=4))], "tools/natural_targets.py ...")
    good = next(line for line in text.splitlines() if line.startswith("| good |"))
    poor = next(line for line in text.splitlines() if line.startswith("| poor |"))
    assert "5/5 ✓ (to d < 3: gen 40)" in good and good.endswith("| ✓ |")
    assert "| 3/5 ✗" in poor and "| 4/5 ✗ |" in poor and poor.endswith("| ✗ |")
    assert "| 99% / 50% |" in poor and "1.00 (1.00-1.00), 0 pinned" in good and "| 9 / 9 of 10 |" in good
    assert sum(line.startswith("| g-s") for line in text.splitlines()) == 10


def test_the_command_line_groups_a_folder_by_name(tmp_path, capsys):
    for name in ("a-natural-s1", "a-natural-s2", "a-default-s1"):
        (tmp_path / f"{name}.json").write_text(json.dumps(result()))
    without = copy.deepcopy(result())
    del without["settings"]  # a file written before reproduction kept them: read from its run
    run = tmp_path / "run"
    run.mkdir()
    without["run"] = str(run)
    (run / "champion.json").write_text(json.dumps({"settings": {"evolution": {"population": 40}}}))
    (tmp_path / "b-paper-s1.json").write_text(json.dumps(without))
    assert nt.main(["--folder", str(tmp_path), "--out", str(tmp_path / "targets.md")]) == 0
    text = (tmp_path / "targets.md").read_text()
    assert [line.split(" | ")[0] for line in text.splitlines() if line.startswith("| a-") or line.startswith("| b-")] \
        == ["| a-default", "| a-natural", "| b-paper", "| a-default-s1", "| a-natural-s1", "| a-natural-s2",
            "| b-paper-s1"]
