"""Which fixed wingbeats keep a creature up, per frequency: why a rig flies, or does not.

    .venv/bin/python tools/gait_census.py CREATURE.npz [CREATURE.npz ...] [--preset natural]
        [--wingbeats MULTIPLE ...] [--balance FRACTION]

Flies the gait grid of `gait_seeds` (flap_addon.evolution.gaits: 432 constant-output networks
at each wingbeat, multiples of the creature's natural wingbeat: the preset's `gait_wingbeats`,
or `--wingbeats`; docs/natural-flight.md's tables are of 0.95, 1.2 and 1.45) once each from
the plain start under the preset's flight settings, and prints per frequency how many stay
airborne the whole flight and the best fitness. A rig none of whose wingbeats stays up cannot
be evolved from the gait seeds; one that stays up only at the top frequency is short of lift
at its allometric wingbeat, and its champions will press the controller's ceiling.

`--balance FRACTION` first moves the torso's centre of mass along the creature's forward
axis by FRACTION of the way that puts the whole creature's centre of mass over its wings'
centre of area (1: right over it): an experiment on what balance does, not a creature
Flap builds (the point may lie outside the torso, where no mass of it can be).
"""

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from flap_addon import presets  # noqa: E402  (needs the root on sys.path)
from flap_addon.creature import wing_sweep  # noqa: E402
from flap_addon.creature.spec import CreatureSpec  # noqa: E402
from flap_addon.evolution import gaits  # noqa: E402
from flap_addon.flight.task import FlightSettings  # noqa: E402

TORSO = "body"


def balanced(spec: CreatureSpec, fraction: float) -> CreatureSpec:
    """`spec` with its torso's centre of mass moved forward or back (creature x) so that the
    creature's comes `fraction` of the way to over its wings' centre of area."""
    shortfall, _above = wing_sweep.centre_offset(spec.bodies)
    torso = spec.body(TORSO)
    com = torso.com.copy()
    com[0] += fraction * shortfall * spec.total_mass / torso.mass
    return dataclasses.replace(spec, bodies=tuple(dataclasses.replace(body, com=com) if body.name == TORSO else body
                                                  for body in spec.bodies))


def census(spec: CreatureSpec, flight: FlightSettings,
           wingbeats: Sequence[float]) -> list[tuple[float, int, int, float]]:
    """Per multiple of the natural wingbeat: (multiple, airborne, flown, best fitness)."""
    search = gaits.search_gaits(spec, flight, wingbeats, threads=1)
    rows = []
    for multiple in wingbeats:
        chosen = search.multiples == multiple
        rows.append((multiple, int(search.airborne[chosen].sum()), int(chosen.sum()),
                     float(search.fitness[chosen].max())))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("creatures", nargs="+", type=Path, help="creature .npz files (tools/rig_creature.py)")
    parser.add_argument("--preset", default="natural", help="whose flight settings (default natural)")
    parser.add_argument("--wingbeats", type=float, nargs="+",
                        help="the grid's wingbeats, multiples of the natural one (default: the preset's)")
    parser.add_argument("--balance", type=float, default=0.0,
                        help="move the centre of mass this fraction of the way over the wings first")
    args = parser.parse_args(argv)
    settings = presets.settings(args.preset)
    wingbeats = args.wingbeats or settings.evolution.gait_wingbeats
    for path in args.creatures:
        spec = CreatureSpec.load(path)
        offset, above = wing_sweep.centre_offset(spec.bodies)
        if args.balance:
            spec = balanced(spec, args.balance)
        where = f"{offset:.2f} m ahead of" if offset >= 0 else f"{-offset:.2f} m behind"
        pitch = max(math.degrees(wing_sweep.plate_pitch(spec.body(name))) for name in wing_sweep.WINGS)
        print(f"{path.name}: wings' centre of area {where} the centre of mass and {above:.2f} m above it, "
              f"their plates pitched {pitch:.1f}° nose up"
              + (f" (swept {math.degrees(spec.wing_sweep):.1f}° forward)" if spec.wing_sweep else "")
              + (f", the mass moved {args.balance:g} of the way under it" if args.balance else ""))
        for multiple, airborne, flown, best in census(spec, settings.flight, wingbeats):
            print(f"  {multiple:g}× natural: airborne {airborne}/{flown}, best fitness {best:,.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
