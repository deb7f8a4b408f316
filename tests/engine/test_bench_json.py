"""`bench --json`: every ratio the bench promises, each consistent with the times written beside it.

The bench is flown at a test's size (8 creatures, a quarter of a second, three rounds, no
profile, scaling or gait searches): the same cases, interleaved the same way, as
`bench --quick` and `bench`. Nothing here judges a time, absolute or relative; the targets'
verdicts are only checked to be there.
"""

import json
import math
import statistics

import mujoco
import pytest

from flap_addon.cli import main
from flap_addon.flight import compiled_aero
from flap_addon.study.bench import RATIOS, TARGETS, BenchSize, run_bench

# Issue 15's keys; the bench may write more (RATIOS documents each).
PROMISED = ("held_same_flights", "substep_same_flights", "substep_constant_controls", "held_constant_controls",
            "compiled_same_flights", "compiled_constant_controls", "natural_vs_default", "natural_compiled_vs_default")
TEST_SIZE = BenchSize(rounds=3, duration=0.25, population=8, quick=True, details=False)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    compiled_aero.load()  # built by `make kernel` before the tests, as test_compiled_aero.py needs it
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    returned = run_bench(TEST_SIZE, path)
    return json.loads(path.read_text(encoding="utf-8")), returned


def positive(value) -> bool:
    return isinstance(value, float) and math.isfinite(value) and value > 0


def test_every_promised_ratio_is_there_finite_and_positive(written):
    result, _ = written
    assert set(PROMISED) <= set(result["ratios"]) == set(RATIOS) == set(result["ratio_definitions"])
    assert all(positive(result["ratios"][key]) for key in RATIOS), result["ratios"]


def test_each_ratio_is_the_median_of_its_rounds_ratios(written):
    """The bench divides case by case within each round and takes the median over rounds (with
    three rounds, not the ratio of the medians); both cases were timed in the same rounds."""
    result, _ = written
    times, medians = result["times"], result["medians"]
    assert set(times) == set(medians) == {name for names in result["groups"].values() for name in names}
    for name, rounds in times.items():
        assert len(rounds) == TEST_SIZE.rounds and all(positive(seconds) for seconds in rounds)
        assert medians[name] == statistics.median(rounds)
    group = {name: group for group, names in result["groups"].items() for name in names}
    for key, (case, divisor) in result["ratio_definitions"].items():
        assert (case, divisor) == RATIOS[key] and group[case] == group[divisor]
        per_round = [a / b for a, b in zip(times[case], times[divisor])]
        assert result["ratios"][key] == pytest.approx(statistics.median(per_round), rel=1e-12)
        assert min(per_round) <= result["ratios"][key] <= max(per_round)


def test_the_targets_machine_mujoco_and_kernel_are_recorded(written):
    result, returned = written
    assert json.loads(json.dumps(returned)) == result  # what run_bench returns is what it wrote
    assert set(result["targets"]) == set(TARGETS) and set(TARGETS) <= set(RATIOS)
    for key, target in result["targets"].items():
        assert target["at_most"] == TARGETS[key] and target["met"] == (result["ratios"][key] <= TARGETS[key])
    machine = result["machine"]
    assert isinstance(machine["threads"], int) and machine["threads"] > 0
    assert machine["cpu"] is None or machine["cpu"].strip()
    assert result["mujoco"] == mujoco.__version__
    kernel = result["kernel"]
    assert kernel["unavailable"] is None and kernel["description"] == compiled_aero.description()
    assert kernel["library"] == compiled_aero.load().path.name and kernel["vector_width"] in (2, 4)
    assert all(result["bit_identical_replays"].values())  # the recorded calls are all of each flight


@pytest.mark.parametrize("where", ["missing/bench.json", "."], ids=["no-folder", "a-folder"])
def test_bench_refuses_a_json_path_it_cannot_write_before_any_flight(tmp_path, capsys, where):
    assert main(["bench", "--quick", "--json", str(tmp_path / where)]) == 2
    assert "--json" in capsys.readouterr().err
