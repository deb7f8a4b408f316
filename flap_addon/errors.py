"""Typed errors for input the user can fix; the message names what is at fault."""

import math
from collections.abc import Callable


class FlapError(Exception):
    """A problem with the user's creature or settings, explained for the user."""


class RigError(FlapError):
    """The armature or one of its bones cannot make the creature."""


class MeshError(FlapError):
    """A skinned mesh cannot make the creature."""


class SettingError(FlapError):
    """A setting is out of range."""


class SpecError(FlapError):
    """A creature-spec file cannot be read."""


def require_positive(settings: object, *names: str) -> None:
    """Each named setting a finite number above zero, or a SettingError naming it."""
    _require(settings, names, lambda value: value > 0, "a positive number")


def require_non_negative(settings: object, *names: str) -> None:
    _require(settings, names, lambda value: value >= 0, "zero or positive")


def require_whole(settings: object, *names: str, minimum: int = 1) -> None:
    for name in names:
        value = getattr(settings, name)
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= minimum):
            raise SettingError(f"Setting '{name}' must be a whole number of at least {minimum}, not {value}")


def _require(settings: object, names: tuple[str, ...], holds: Callable[[float], bool], wanted: str) -> None:
    for name in names:
        value = getattr(settings, name)
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and holds(value)):
            raise SettingError(f"Setting '{name}' must be {wanted}, not {value}")
