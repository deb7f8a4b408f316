"""A flight is the same bits on every CPU: portable exp and sin, and no BLAS in the flight.

The example champion once reached its target on one machine and missed it on another
with the same numpy and MuJoCo: numpy's AVX-512 exp and sin, and OpenBLAS's kernels for
the drag products, each rounded their own way. Here the flight is flown again in child
processes that make numpy and OpenBLAS take their other paths on this machine, and must
come out identical.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from flap_addon import presets
from flap_addon.evolution.child_run import child_environment
from flap_addon.evolution.run import builtin_creature
from flap_addon.flight import portable_math
from flap_addon.flight.simulator import FlightSimulator

RNG = np.random.default_rng(2026)
QUICK = presets.settings("quick")


def ulps(got, want):
    return np.abs(got - want) / np.spacing(np.abs(want))


@pytest.mark.parametrize("low, high", [(-1.0, 1.0), (-40.0, 40.0), (-745.0, 709.0)])
def test_exp_is_within_an_ulp_of_the_c_library(low, high):
    x = RNG.uniform(low, high, 20000)
    assert ulps(portable_math.exp(x), np.array([math.exp(v) for v in x])).max() <= 1.0


@pytest.mark.parametrize("low, high, bound", [(-1e-3, 1e-3, 0.0), (-10.0, 10.0, 1.0), (-2000.0, 2000.0, 1.0),
                                              (-1.6e6, 1.6e6, 2.0)])
def test_sin_is_within_its_ulps_of_the_c_library(low, high, bound):
    x = RNG.uniform(low, high, 20000)
    assert ulps(portable_math.sin(x), np.array([math.sin(v) for v in x])).max() <= bound


def test_the_edges_are_numpys():
    with np.errstate(over="ignore"):
        got = portable_math.exp(np.array([0.0, 1.0, 710.0, 1e300, np.inf, -746.0, -np.inf, np.nan]))
    assert got[0] == 1.0 and got[1] == 2.7182818284590455  # fdlibm's (Java's StrictMath's), 1 ulp above e
    assert (got[2:5] == np.inf).all() and (got[5:7] == 0.0).all() and np.isnan(got[7])
    assert portable_math.exp(-744.0) == math.exp(-744.0) > 0.0  # a subnormal, rounded once
    sine = portable_math.sin(np.array([0.0, math.pi / 2, math.pi, -math.pi / 2, np.inf, -np.inf, np.nan]))
    assert sine[0] == 0.0 and sine[1] == 1.0 and sine[3] == -1.0 and abs(sine[2]) < 1.3e-16
    assert np.isnan(sine[4:]).all()


FLIGHTS = """
import json, sys
import numpy as np
from flap_addon import presets
from flap_addon.creature.spec import CreatureSpec
from flap_addon.flight import controller as networks
from flap_addon.flight.simulator import FlightSimulator
spec = CreatureSpec.load(sys.argv[1])
quick = presets.settings("quick")
results = []
for controller, drag in (("paper", "substep"), ("paper", "held"), ("modulated", "substep")):
    flight = quick.replace("flight", duration=1.0, controller=controller, drag=drag).flight
    length = networks.genome_length(flight.hidden_units, controller, networks.input_count(flight))
    genomes = np.random.default_rng(5).uniform(-3, 3, (3, length))
    flown = FlightSimulator(spec, flight, capacity=3, threads=1).evaluate(genomes, trace=True)
    results.append([flown.fitness.tolist(), flown.trace["head"][-1].tolist(), flown.trace["target_angles"][-1].tolist()])
print(json.dumps(results))
"""


def other_paths_of_this_machine() -> dict[str, str]:
    """Environment variables that send numpy and OpenBLAS down other code paths here:
    every optional SIMD extension numpy found turned off, and OpenBLAS's oldest kernels."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__  # numpy 2
    except ImportError:
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__  # numpy 1
    found = [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]
    return {"NPY_DISABLE_CPU_FEATURES": ",".join(found), "OPENBLAS_CORETYPE": "Prescott"}


def fly_in_a_child(spec_path, extra_environment):
    environment = child_environment() | extra_environment
    done = subprocess.run([sys.executable, "-c", FLIGHTS, str(spec_path)], env=environment, capture_output=True,
                          text=True, timeout=300, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_flight_is_the_same_bits_down_every_code_path_of_this_machine(tmp_path):
    spec_path = builtin_creature(QUICK).save(tmp_path / "creature.npz")
    as_usual = fly_in_a_child(spec_path, {})
    assert fly_in_a_child(spec_path, other_paths_of_this_machine()) == as_usual
    paper = QUICK.replace("flight", duration=1.0).flight  # and as in this process
    assert FlightSimulator(builtin_creature(QUICK), paper, 3, threads=1).evaluate(
        np.random.default_rng(5).uniform(-3, 3, (3, 418))).fitness.tolist() == as_usual[0][0]
