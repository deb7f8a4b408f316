"""tools/gait_census.py's balance experiment on a real rig's creature (Alpaking, as its natural run keeps it): the centre of mass moves
the asked share of the way over the wings' centre of area, along the creature's forward axis only,
by the torso alone."""

from pathlib import Path

import numpy as np
import pytest

from flap_addon.creature.spec import CreatureSpec
from tools import gait_census

ROOT = Path(__file__).resolve().parent.parent.parent
CREATURE = ROOT / "docs" / "runs" / "natural" / "alpaking-natural-s1" / "creature.npz"


@pytest.mark.parametrize("fraction", [1.0, 0.5, -0.1])
def test_balance_moves_the_centre_of_mass_that_share_of_the_way_over_the_wings(fraction):
    spec = CreatureSpec.load(CREATURE)
    before, wings = gait_census.centre_of_mass(spec), gait_census.wings_centre_of_area(spec)
    moved = gait_census.balanced(spec, fraction)
    after = gait_census.centre_of_mass(moved)
    assert after[0] == pytest.approx(before[0] + fraction * (wings[0] - before[0]), abs=1e-12)
    np.testing.assert_array_equal(after[1:], before[1:])
    assert moved.total_mass == spec.total_mass
    assert gait_census.wings_centre_of_area(moved) == pytest.approx(wings, abs=0)
    for old, new in zip(spec.bodies, moved.bodies):
        if new.name != gait_census.TORSO:
            assert new is old

