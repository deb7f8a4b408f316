"""The sweep here (its Ray form: tests/engine/test_farm.py): a normal run directory a seed,
the table of what each found, the best run copied beside them, and a sweep started again
going on where the last stopped."""

import csv

import pytest

from flap_addon import presets
from flap_addon.errors import SettingError
from flap_addon.evolution import sweep
from flap_addon.evolution.champion import Champion
from flap_addon.evolution.run import EvolutionRun, builtin_creature

SETTINGS = presets.settings("quick")


@pytest.mark.parametrize("text, seeds", [("1-4", [1, 2, 3, 4]), ("7", [7]), ("1,4,9", [1, 4, 9]),
                                         ("1-3,2,9", [1, 2, 3, 9]), (" 2 - 3 , 5", [2, 3, 5])])
def test_seeds_are_read_as_ranges_and_lists(text, seeds):
    assert sweep.parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "1-", "3-1", "a", "1;2", "-1"])
def test_other_seeds_are_refused_by_example(text):
    with pytest.raises(SettingError, match="--seeds takes seeds and ranges such as 1-32"):
        sweep.parse_seeds(text)


def test_a_sweep_leaves_runs_a_table_and_the_best_and_goes_on_where_it_stopped(tmp_path):
    creature, lines = builtin_creature(SETTINGS), []
    results = sweep.sweep(tmp_path, creature, SETTINGS, [1, 2], 2, threads=1, report=lines.append)
    assert [line.split(":")[0] for line in lines] == ["seed 1", "seed 2"]
    for result in results:  # each seed a run of its own, as evolve leaves it
        run = EvolutionRun.resume(sweep.seed_directory(tmp_path, result.seed), threads=1)
        assert run.generation == result.generations == 2 and run.champion.fitness == result.best
    with open(tmp_path / "sweep.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert [(int(row["seed"]), float(row["best"])) for row in rows] == [(r.seed, r.best) for r in results]
    best = max(results, key=lambda result: result.best)
    assert Champion.of_run(tmp_path / "best").document == Champion.of_run(
        sweep.seed_directory(tmp_path, best.seed)).document
    assert (tmp_path / "best" / "creature.npz").read_bytes() == (tmp_path / "seed-1" / "creature.npz").read_bytes()

    lines.clear()
    again = sweep.sweep(tmp_path, creature, SETTINGS, [1, 2, 3], 3, threads=1, report=lines.append)
    assert [result.generations for result in again] == [3, 3, 3] and len(lines) == 3
    straight = EvolutionRun.start(tmp_path / "straight", creature, SETTINGS, 1, threads=1)
    for _ in range(3):
        straight.step()
    assert again[0].best == straight.champion.fitness  # resumed, as an unbroken run
    lines.clear()
    sweep.sweep(tmp_path, creature, SETTINGS, [1], 3, threads=1, report=lines.append)
    assert lines == ["seed 1: 3 generations already"]
