"""How heavy a creature is, and whether that is a weight wings can carry.

Four models (CreatureSettings.mass_model):
- "density": every solid and sheet at `density` (the study: balsa, 100 kg/m³). A 4 m game
  monster so weighs 130-300 kg, with a wing loading of 830-2,270 N/m², where flying animals
  span roughly 5-250.
- "total": the creature weighs `total_mass`, spread over its bodies as the density would.
- "animal": the mass of a bird with wings of this planform, from the regression over birds
  S = 0.16 m² · (M / 1 kg)^0.72 (Rayner 1988, "Form and function in avian flight", Current
  Ornithology 5, as quoted by Norberg 1990, "Vertebrate Flight"), inverted: M = (S / 0.16 m²)^(1/0.72).
  Checked against real birds: a 0.35 kg pigeon's 0.063 m² gives 0.27 kg, a 10 kg swan's
  0.65 m² 7.0 kg, a 28 g sparrow's 0.009 m² 18 g: a little light, so a little easy to fly,
  and the wing loading is a bird's, 62·M^0.28 N/m², whatever the rig's shape. (Not the span:
  these game rigs' wings are narrow, and a bird of their span would load them at 300 N/m².)
- "auto" (Flap's default preset): the density's mass, but no heavier than a wing loading of
  AUTO_WING_LOADING, a pigeon's: what this simulation's flapping carries. Measured on the
  game rigs, 50 generations of the default preset each: at the bird regression's 150-175 N/m²
  none of four stayed up 20 s, at 121-122 N/m² all three did, at 60 N/m² two of the four
  that had not flew within 30 generations, and at 60 N/m² with the wings at 5% (below) all
  seven stayed up (docs/runs/rigs). The paper creature (22 N/m²) keeps its density.
The fractions between the bodies are the density's in every model, but that a model that sets
the mass gives each wing at least 5% of it (`factors`).
"""

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import SettingError
from .mass_properties import MassProperties
from .portable_linalg import dot
from .spec import BodySpec

MASS_MODELS = ("density", "total", "animal", "auto")
WING_AREA_PER_MASS = 0.16  # m² of wing at 1 kg (Rayner 1988)
WING_AREA_EXPONENT = 0.72
STANDARD_GRAVITY = 9.80665  # m/s², for a wing loading in N/m²
FLYING_WING_LOADING = (5.0, 250.0)  # N/m²: from small insects and bats to swans and bustards
LIGHTEST_WING = 0.05  # each wing's least share of the whole where a mass model sets the mass (measured: factors)
AUTO_WING_LOADING = 60.0  # N/m²: a rock pigeon's is 54 (0.35 kg on 0.063 m² of wing)


def animal_mass(wing_area: float) -> float:
    """kg: the mass of a bird with this much wing (m², planform)."""
    return float((wing_area / WING_AREA_PER_MASS) ** (1.0 / WING_AREA_EXPONENT))


def target_mass(model: str, total_mass: float, wing_area: float, density_mass: float) -> float | None:
    """The creature's mass under the model; None where the density's mass stands."""
    if model == "density":
        return None
    if model == "total":
        if not total_mass > 0:
            raise SettingError(f"Mass model 'total' needs a total mass above 0 kg, not {total_mass:g}: set the "
                               "creature's Total Mass, or choose the mass model 'animal' or 'density'")
        return total_mass
    if model == "animal":
        return animal_mass(wing_area)
    if model == "auto":
        carried = AUTO_WING_LOADING * wing_area / STANDARD_GRAVITY
        return None if density_mass <= carried else carried
    raise SettingError(f"Unknown mass model '{model}': the models are {', '.join(MASS_MODELS)}")


def factors(masses: dict[str, float], target: float) -> dict[str, float]:
    """Per body, what to multiply its density's mass by for the creature to weigh `target`:
    one factor for all, but a wing under LIGHTEST_WING of the whole is raised to it (the torso
    and the rest give the difference). A game rig's thin wings on a solid trunk are 2% of it:
    so light for their area that the drag, explicit in the step, sets them ringing (8 of 40
    random controllers failed, 5 of them exploding, on Alpaking at 60 N/m²)."""
    total = sum(masses.values())
    wings = {role: mass for role, mass in masses.items() if role.startswith("wing") and mass > 0}
    raised = {role: max(mass / total, LIGHTEST_WING) * target / mass for role, mass in wings.items()}
    rest = total - sum(wings.values())
    rest_target = target - sum(raised[role] * mass for role, mass in wings.items())
    return {role: raised.get(role, rest_target / rest if rest > 0 else 0.0) for role in masses}


def scaled(properties: MassProperties, factor: float) -> MassProperties:
    """The same body at `factor` times its density."""
    return MassProperties(mass=properties.mass * factor, com=properties.com, inertia=properties.inertia * factor,
                          volume=properties.volume)


def planform_area(area_vectors: NDArray[np.float64], closed: NDArray[np.bool_], up: NDArray[np.float64]) -> float:
    """m²: the shadow on the plane normal to `up` of triangles given by their doubled-area
    vectors; a solid's top and bottom cast one shadow."""
    shadow = 0.5 * np.abs(dot(area_vectors, up))
    return float(shadow[~closed].sum() + 0.5 * shadow[closed].sum())


def wing_loading(bodies: "Sequence[BodySpec]") -> tuple[float, float]:
    """(N/m², m²): the creature's weight over its wings' planform, and that planform."""
    area = sum(planform_area(2 * body.surface.normals * body.surface.areas[:, None], body.surface.closed,
                             np.array([0.0, 0.0, 1.0])) for body in bodies if body.name.startswith("wing"))
    weight = sum(body.mass for body in bodies) * STANDARD_GRAVITY
    return (weight / area if area > 0 else math.inf), area


def wing_loading_warning(loading: float) -> str | None:
    low, high = FLYING_WING_LOADING
    if low <= loading <= high:
        return None
    side = "above" if loading > high else "below"
    return (f"Wing loading {loading:.3g} N/m² is {side} flying animals' {low:g}-{high:g} N/m²: "
            + ("the wings cannot carry this weight; choose the mass model 'animal' or a lower total mass or density"
               if loading > high else "the creature is lighter than any flier: raise its mass"))
