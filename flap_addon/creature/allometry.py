"""A creature's natural wingbeat frequency, from its size as a bird of that size would beat.

Pennycuick's allometric relation (Modelling the Flying Bird, 2008), fitted to
birds' measured wingbeats: f = m^(3/8) · g^(1/2) · b^(-23/24) · S^(-1/3) · ρ^(-3/8), with m
the mass, b the span, S the wing area and ρ the air's density. The study's creature
(2.07 kg, 2.4 m, 0.9 m²) would beat at about 1.7 Hz; its champions buzz at 9.5.
"""

import math

from .mass_model import wing_loading
from .spec import CreatureSpec


def natural_wingbeat(spec: CreatureSpec, gravity: float, air_density: float) -> float:
    """Hz, in the simulated creature's own size (CreatureSpec.span: tip to tip at rest;
    the wing area: its planform, mass_model.wing_loading)."""
    _, area = wing_loading(spec.bodies)
    if not (area > 0 and spec.span > 0 and gravity > 0 and air_density > 0):
        return math.nan
    return float(spec.total_mass ** 0.375 * gravity ** 0.5 * spec.span ** (-23 / 24) * area ** (-1 / 3)
                 * air_density ** -0.375)
