"""What was found in a rig, as lines a person reads (panel, operator report, demo)."""

import numpy as np
from numpy.typing import NDArray

from ..flight import compiled_aero
from ..rig import ROLE_LABELS
from .mass_model import FLYING_WING_LOADING, wing_loading
from .spec import CreatureSpec


def _vector(v: NDArray[np.float64]) -> str:
    """Components to two decimals, a rounding of zero shown as +0.00 (not -0.00, whose sign
    is only the last bit of some sum)."""
    return "(" + ", ".join(f"{round(float(x), 2) + 0.0:+.2f}" for x in v) + ")"


def headline(spec: CreatureSpec) -> str:
    return (f"'{spec.name}': {len(spec.bodies)} bodies, {spec.total_mass:.3f} kg, "
            f"span {spec.span:.2f} m, {spec.triangle_count} triangles")


def summary_lines(spec: CreatureSpec) -> list[str]:
    found_by = spec.source.get("found_by", {})
    lines = [headline(spec)]
    for body in spec.bodies:
        bones = ", ".join(body.bones)
        how = f" [{found_by[body.name]}]" if body.name in found_by else ""
        lines.append(f"{ROLE_LABELS[body.name]}: {bones}{how} — {body.surface.count} triangles, "
                     f"{body.mass:.3f} kg, {body.mass / spec.total_mass:.1%} ({body.mass_model})")
    rotation = spec.creature_to_world[:3, :3]
    lines.append(f"Flight frame: forward {_vector(rotation[:, 0])}, up {_vector(rotation[:, 2])}, "
                 f"right {_vector(-rotation[:, 1])} (forward from {spec.source.get('forward_from', '?')})")
    loading, wing_area = wing_loading(spec.bodies)
    low, high = FLYING_WING_LOADING
    lines.append(f"Wing loading: {loading:.3g} N/m² ({spec.total_mass:.3g} kg over {wing_area:.3g} m² of wings; "
                 f"flying animals {low:g}-{high:g})")
    lines.extend(f"Decided: {decision}" for decision in spec.source.get("decisions", ()))
    dropped = ", ".join(f"{count} {reason}" for reason, count in spec.dropped.items() if count)
    lines.append(f"Dropped: {dropped or 'nothing'}")
    lines.extend(f"Warning: {warning}" for warning in spec.warnings)
    lines.append(compiled_aero.description())
    return lines
