"""Fields checked by declaration: what each setting or file field may hold, written once beside it.

Every reader (presets, champions, stored runs, checkpoints, creature specs) describes its
fields with these kinds and refuses a value the same way: naming the field, what would be
valid and what it found. JSON is where values come from, so JSON's words are used: a
boolean is `true` or `false` (never the text "no"), a number is never a boolean.
"""

import json
import math
import numbers
from collections.abc import Collection, Mapping
from dataclasses import dataclass, fields, is_dataclass
from typing import Protocol

from .errors import FlapError, SettingError


class Kind(Protocol):
    """What a field may hold."""

    def problem(self, value: object) -> str | None:
        """None if `value` is valid, else what is wrong ("must be ..., not ...")."""


def check(value: object, kind: Kind, what: str, error: type[FlapError] = SettingError) -> None:
    """Refuse `value` with `error` naming `what` (e.g. "Setting 'duration'") if `kind` does not accept it."""
    wrong = kind.problem(value)
    if wrong is not None:
        raise error(f"{what} {wrong}")


def check_settings(settings: object, kinds: Mapping[str, Kind]) -> None:
    """Each field of a settings dataclass by its kind, as "Setting 'name' must be ..."."""
    assert is_dataclass(settings) and {f.name for f in fields(settings)} == set(kinds), "every field has a kind"
    for name, kind in kinds.items():
        check(getattr(settings, name), kind, f"Setting '{name}'")


def shown(value: object) -> str:
    """A value as a JSON file would show it (text quoted, tuples as lists), cut short."""
    if isinstance(value, str):
        text = f"'{value}'"
    else:
        try:
            text = json.dumps(_as_json(value))
        except (TypeError, ValueError):
            text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _as_json(value: object) -> object:
    if isinstance(value, (list, tuple)):
        return [_as_json(item) for item in value]
    if isinstance(value, Mapping):
        return {str(key): _as_json(item) for key, item in value.items()}
    return value


def number_text(value: float) -> str:
    """A number as a message shows it: 3,600 or 1e+308."""
    if float(value).is_integer() and abs(value) < 1e15:
        return f"{int(value):,}"
    return f"{value:g}"


def _wrong(wanted: str, value: object) -> str:
    return f"must be {wanted}, not {shown(value)}"


@dataclass(frozen=True)
class Limit:
    """A bound on what Flap will try, with why: far above every shipped preset and recorded run."""

    value: float
    reason: str


@dataclass(frozen=True)
class Number:
    """An int or a float (never a boolean), finite unless `finite` is False, within its bounds."""

    minimum: float = -math.inf
    maximum: float = math.inf
    above: bool = False  # the minimum itself excluded
    below: bool = False  # the maximum itself excluded
    whole: bool = False
    finite: bool = True  # False: any float, ±Infinity and NaN too (what a file may record, not a setting)
    limit: Limit | None = None  # a maximum with its reason

    def __post_init__(self) -> None:
        if self.limit is not None:
            object.__setattr__(self, "maximum", self.limit.value)

    def accepts(self, value: object) -> bool:
        kind = numbers.Integral if self.whole else numbers.Real
        if isinstance(value, bool) or not isinstance(value, kind):
            return False
        number = float(value)
        if not self.finite:
            return True
        if not math.isfinite(number):
            return False
        low = number > self.minimum if self.above else number >= self.minimum
        high = number < self.maximum if self.below else number <= self.maximum
        return low and high

    @property
    def wanted(self) -> str:
        if self.whole:
            text = "a whole number"
        elif self.minimum == 0 and self.above:
            text = "a positive number"
        elif self.minimum == 0:
            text = "zero or a positive number"
        else:
            text = "a finite number" if self.finite else "a number"
        bounds = []
        if self.minimum > -math.inf and not (self.minimum == 0 and not self.whole):
            bounds.append(f"{'above' if self.above else 'at least'} {number_text(self.minimum)}")
        if self.maximum < math.inf:
            bounds.append(f"{'below' if self.below else 'at most'} {number_text(self.maximum)}")
        return text + (" of " if bounds else "") + " and ".join(bounds)

    def problem(self, value: object) -> str | None:
        if self.accepts(value):
            return None
        beyond = self.limit is not None and Number(self.minimum, above=self.above, whole=self.whole).accepts(value)
        return _wrong(self.wanted, value) + (f" (the limit: {self.limit.reason})" if beyond and self.limit else "")


@dataclass(frozen=True)
class Flag:
    """A JSON boolean: `true` or `false`."""

    def problem(self, value: object) -> str | None:
        return None if isinstance(value, bool) else _wrong("true or false", value)


@dataclass(frozen=True)
class Text:
    """A string, one of `choices` when they are given."""

    choices: tuple[str, ...] = ()

    def problem(self, value: object) -> str | None:
        if isinstance(value, str) and (not self.choices or value in self.choices):
            return None
        return _wrong(f"one of {', '.join(self.choices)}" if self.choices else "text", value)


@dataclass(frozen=True)
class Nullable:
    """`null` (None) or a value of `kind`."""

    kind: Kind

    def problem(self, value: object) -> str | None:
        wrong = None if value is None else self.kind.problem(value)
        return None if wrong is None else f"{wrong} (or null)"


@dataclass(frozen=True)
class Listing:
    """A list (or tuple) of items of one kind: `length` of them if given, all different if `distinct`."""

    item: Kind
    length: int | None = None
    distinct: bool = False
    wanted: str = "a list"

    def problem(self, value: object) -> str | None:
        if not isinstance(value, (list, tuple)) or (self.length is not None and len(value) != self.length):
            return _wrong(self.wanted, value)
        for at, item in enumerate(value):
            wrong = self.item.problem(item)
            if wrong is not None:
                return f"item {at} {wrong}"
        if self.distinct and len(set(value)) != len(value):
            return _wrong(f"{self.wanted}, each once", value)
        return None


@dataclass(frozen=True)
class Record:
    """A JSON object with these fields (`optional` ones may be missing; `open`: others allowed)."""

    fields: Mapping[str, Kind]
    optional: Collection[str] = ()
    open: bool = False
    name: str = "an object"  # what it is, as a refusal names it

    def problem(self, value: object) -> str | None:
        if not isinstance(value, Mapping):
            shape = f"an object of fields {', '.join(self.fields)}"
            return _wrong(shape if self.name == "an object" else f"{self.name} ({shape})", value)
        missing = [name for name in self.fields if name not in value and name not in self.optional]
        if missing:
            return f"lacks part of {self.name}: field(s) {', '.join(missing)}"
        unknown = sorted(str(name) for name in value if name not in self.fields)
        if unknown and not self.open:
            return f"has unknown field(s) {', '.join(unknown)}"
        for name, kind in self.fields.items():
            if name in value:
                wrong = kind.problem(value[name])
                if wrong is not None:
                    return f"field '{name}' {wrong}"
        return None


@dataclass(frozen=True)
class Anything:
    """Any JSON value of one of `types` (e.g. an object whose content its reader checks)."""

    types: tuple[type, ...] = (dict,)
    wanted: str = "an object"

    def problem(self, value: object) -> str | None:
        return None if isinstance(value, self.types) else _wrong(self.wanted, value)


FINITE = Number()
POSITIVE = Number(0, above=True)
NON_NEGATIVE = Number(0)
REAL = Number(finite=False)
COUNT = Number(0, whole=True)
TEXT = Text()
OBJECT = Anything()
TEXTS = Listing(TEXT, wanted="a list of text")
NUMBERS = Listing(REAL, wanted="a list of numbers")
POINT = Listing(FINITE, length=3, wanted="three finite numbers (x, y, z)")


@dataclass(frozen=True)
class Fixed:
    """Exactly `value` (a format's name, say)."""

    value: object

    def problem(self, value: object) -> str | None:
        same = value == self.value and type(value) is type(self.value)
        return None if same else _wrong(shown(self.value), value)


def sequence_fields(kinds: Mapping[str, Kind]) -> frozenset[str]:
    """The fields whose kind is a list (a JSON list is read into them as a tuple)."""
    return frozenset(name for name, kind in kinds.items() if isinstance(kind, Listing))
