"""tools/gait_census.py's balance experiment on a real rig's creature (Alpaking, as its natural run keeps it): the centre of mass moves
the asked share of the way over the wings' centre of area, along the creature's forward axis only,
by the torso alone."""

from pathlib import Path

import numpy as np
import pytest

from flap_addon.creature import wing_sweep
from flap_addon.creature.spec import CreatureSpec
from tools import gait_census

ROOT = Path(__file__).resolve().parent.parent.parent
CREATURE = ROOT / "docs" / "runs" / "natural" / "alpaking-natural-s1" / "creature.npz"


@pytest.mark.parametrize("fraction", [1.0, 0.5, -0.1])
def test_balance_moves_the_centre_of_mass_that_share_of_the_way_over_the_wings(fraction):
    spec = CreatureSpec.load(CREATURE)
    moved = gait_census.balanced(spec, fraction)
    offset, above = wing_sweep.centre_offset(spec.bodies)
    assert offset < -0.03
    assert wing_sweep.centre_offset(moved.bodies) == pytest.approx(((1 - fraction) * offset, above), abs=1e-12)
    torso, moved_torso = spec.body(gait_census.TORSO), moved.body(gait_census.TORSO)
    np.testing.assert_array_equal(moved_torso.com[1:], torso.com[1:])
    assert moved.total_mass == spec.total_mass
    for old, new in zip(spec.bodies, moved.bodies):
        if new.name != gait_census.TORSO:
            assert new is old

