"""tools/gait_census.py's balance experiment on a real rig's creature (Alpaking, as its natural run keeps it): the centre of mass moves
the asked share of the way over the wings' centre of area, along the creature's forward axis only,
by the torso alone."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from flap_addon import presets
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



def test_the_census_flies_the_wingbeats_asked_for_else_the_presets(tmp_path, capsys):
    short = presets.settings("natural").replace("flight", duration=0.25)
    preset = tmp_path / "short.json"
    preset.write_text(json.dumps(short.to_dict()))
    counted = {}
    for asked in ([], ["--wingbeats", "1.3"]):
        assert gait_census.main([str(CREATURE), "--preset", str(preset), *asked]) == 0
        counted[len(asked)] = re.findall(r"^  ([\d.]+)× natural: airborne \d+/(\d+),", capsys.readouterr().out, re.M)
    assert counted[0] == [(f"{multiple:g}", "432") for multiple in short.evolution.gait_wingbeats]
    assert counted[2] == [("1.3", "432")]
