"""A small declarative validator for the TOML scenario files: every key typed, ranged and documented.

Errors are raised as ScenarioError with one line naming the file, the key and what is allowed.
"""

import math
from dataclasses import dataclass
from typing import Any

REQUIRED = object()
#: Largest integer accepted anywhere (TOML integers are unbounded; a float holds up to about 1.8e308).
MAX_INTEGER = 2**63 - 1
#: Longest flight (s): about 116 simulated days, far beyond any study, short of a run that never ends.
MAX_DURATION = 1e7
#: Longest piece of a bad value quoted in a message.
SHOWN_LENGTH = 60


def _shown(value: Any) -> str:
    """A bad value for a one-line message: its repr, shortened (control characters are escaped by repr)."""
    text = repr(value)
    return text if len(text) <= SHOWN_LENGTH else text[: SHOWN_LENGTH - 1] + "…"


def _element(spec: "Field") -> "Field":
    """The spec of one element of a list field: a number with the list's range."""
    return Field("number", low=spec.low, high=spec.high, low_open=spec.low_open, high_open=spec.high_open,
                 allow_inf=spec.allow_inf)


class ScenarioError(ValueError):
    """Bad scenario input; str(error) is the one-line message for the user."""


@dataclass(frozen=True)
class Field:
    """One key. kind: number, integer, string, bool, vector (`length` numbers; `scalar_ok` broadcasts one),
    numbers (a list of numbers), vectors (a list of `length`-vectors), strings (a list of strings), rotors (rotor
    numbers 1…N of the vehicle, the Validator's `rotor_count`, or "all"), number_or_numbers (one number or a list),
    table (a sub-table with its own `fields`)."""

    kind: str
    default: Any = REQUIRED
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    length: int = 3
    scalar_ok: bool = False
    unit: str = ""
    doc: str = ""
    #: True where +inf is a meaningful value (e.g. a fault's `end`: never); NaN and −inf are always refused.
    allow_inf: bool = False
    #: kind "table": the sub-table's keys, as (name, Field) pairs (its default None: the sub-table is absent).
    fields: tuple[tuple[str, "Field"], ...] = ()

    def describe(self) -> str:
        """What is allowed, in words."""
        if self.kind == "string" and self.choices:
            return "one of " + ", ".join(f'"{c}"' for c in self.choices)
        base = {
            "number": "a number",
            "integer": "an integer",
            "string": "a string",
            "bool": "true or false",
            "vector": f"a list of {self.length} numbers" + (" or one number" if self.scalar_ok else ""),
            "numbers": "a list of numbers",
            "vectors": f"a list of lists of {self.length} numbers",
            "rows": "a list of lists of numbers, one per rotor",
            "strings": "a list of strings",
            "rotors": '"all" or a list of rotor numbers 1 to N (N: the airframe\'s rotors)',
            "number_or_numbers": "a number or a list of numbers",
            "table": "a table",
        }[self.kind]
        return base + self._range_text()

    def _range_text(self) -> str:
        if self.low is None and self.high is None:
            return ""
        low, high = self._bound(self.low), self._bound(self.high)
        if self.high is None:
            return f" {'>' if self.low_open else '≥'} {low}"
        if self.low is None:
            return f" {'<' if self.high_open else '≤'} {high}"
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f" in {left}{low}, {high}{right}"

    def _bound(self, value: float | None) -> str:
        """A range bound as written: an integer key's exactly (2⁶³ − 1, not 9.22337e+18), a number's with %g."""
        if value is None:
            return ""
        return str(int(value)) if self.kind == "integer" and float(value).is_integer() else f"{value:g}"


class Validator:
    """Checks tables against field specs; `where` is the file name used in messages."""

    def __init__(self, where: str, rotor_count: int = 6) -> None:
        self.where = where
        #: N, the rotors of the vehicle a "rotors" key may name (1…N).
        self.rotor_count = rotor_count

    def fail(self, key: str, message: str) -> None:
        """Raise the one-line error for `key`."""
        raise ScenarioError(f"{self.where}: {key}: {message}")

    def table(self, value: Any, key: str) -> dict:
        """A TOML table (or an empty one when missing)."""
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.fail(key, f"must be a table ([{key}]), got {type(value).__name__}")
        return value

    def section(
        self, table: dict, prefix: str, fields: dict[str, Field], tables: tuple[str, ...] = (),
        also_allowed: tuple[str, ...] = (),
    ) -> dict[str, Any]:
        """Validate `table` against `fields`: unknown keys rejected (naming the allowed keys, `also_allowed` —
        keys read elsewhere, such as a plug-in table's `type` — and `tables`), defaults filled in."""
        for name in table:
            if name not in fields:
                allowed = ", ".join((*also_allowed, *fields))
                if tables:
                    allowed += ("; tables: " if allowed else "tables: ") + ", ".join(f"[{t}]" for t in tables)
                reason = f"unknown key (allowed here: {allowed})" if allowed else "unknown key (this table takes none)"
                self.fail(f"{prefix}{_shown(name)[1:-1]}", reason)
        values = {}
        for name, spec in fields.items():
            key = f"{prefix}{name}"
            if name not in table:
                if spec.default is REQUIRED:
                    self.fail(key, f"missing; must be {spec.describe()}")
                values[name] = spec.default
            else:
                values[name] = self.value(table[name], key, spec)
        return values

    def _number(self, value: Any, key: str, spec: Field) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"must be {spec.describe()}, got {_shown(value)}")
        if isinstance(value, int) and abs(value) > MAX_INTEGER:  # TOML integers are unbounded; floats are not
            self.fail(key, f"{_shown(value)} is out of range; must be {spec.describe()}")
        if not math.isfinite(value) and not (spec.allow_inf and value == math.inf):
            self.fail(key, f"must be a finite number{' or inf' if spec.allow_inf else ''}, got {value!r}")
        low_bad = spec.low is not None and (value <= spec.low if spec.low_open else value < spec.low)
        high_bad = spec.high is not None and (value >= spec.high if spec.high_open else value > spec.high)
        if low_bad or high_bad:
            self.fail(key, f"{_shown(value)} is out of range; must be {spec.describe()}")
        return float(value)

    def _list(self, value: Any, key: str, spec: Field, length: int | None = None) -> list:
        if not isinstance(value, list) or (length is not None and len(value) != length):
            self.fail(key, f"must be {spec.describe()}, got {_shown(value)}")
        return value

    def value(self, value: Any, key: str, spec: Field) -> Any:
        """One checked value, converted (numbers to float, vectors to tuples of floats)."""
        kind = spec.kind
        if kind == "number":
            return self._number(value, key, spec)
        if kind == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                self.fail(key, f"must be {spec.describe()}, got {_shown(value)}")
            self._number(value, key, spec)  # range checks; the integer itself is kept exact (seeds beyond 2⁵³)
            return value
        if kind == "string":
            if not isinstance(value, str) or (spec.choices and value not in spec.choices):
                self.fail(key, f"must be {spec.describe()}, got {_shown(value)}")
            return value
        if kind == "bool":
            if not isinstance(value, bool):
                self.fail(key, f"must be {spec.describe()}, got {_shown(value)}")
            return value
        if kind == "vector":
            if spec.scalar_ok and isinstance(value, int | float) and not isinstance(value, bool):
                return (self._number(value, key, spec),) * spec.length
            items = self._list(value, key, spec, spec.length)
            return tuple(self._number(v, f"{key}[{i}]", _element(spec)) for i, v in enumerate(items))
        if kind == "numbers":
            items = self._list(value, key, spec)
            return tuple(self._number(v, f"{key}[{i}]", _element(spec)) for i, v in enumerate(items))
        if kind == "vectors":
            items = self._list(value, key, spec)
            vector = Field("vector", length=spec.length, low=spec.low, high=spec.high)
            return tuple(self.value(v, f"{key}[{i}]", vector) for i, v in enumerate(items))
        if kind == "rows":
            items = self._list(value, key, spec)
            row = Field("numbers", low=spec.low, high=spec.high)
            return tuple(self.value(v, f"{key}[{i}]", row) for i, v in enumerate(items))
        if kind == "number_or_numbers":
            if isinstance(value, list):
                return tuple(self._number(v, f"{key}[{i}]", _element(spec)) for i, v in enumerate(value))
            return self._number(value, key, spec)
        if kind == "strings":
            items = self._list(value, key, spec)
            for i, item in enumerate(items):
                if not isinstance(item, str):
                    self.fail(f"{key}[{i}]", f"must be a string, got {_shown(item)}")
            return tuple(items)
        if kind == "rotors":
            count = self.rotor_count
            if value == "all":
                return tuple(range(1, count + 1))
            if not isinstance(value, list) or not value:
                self.fail(key, f'must be "all" or a list of rotor numbers 1 to {count}, got {_shown(value)}')
            rotors = []
            for i, rotor in enumerate(value):
                if isinstance(rotor, bool) or not isinstance(rotor, int) or not 1 <= rotor <= count:
                    self.fail(f"{key}[{i}]", f"must be a rotor number 1 to {count} (the vehicle has {count} rotors), "
                                             f"got {_shown(rotor)}")
                if rotor in rotors:
                    self.fail(f"{key}[{i}]", f"rotor {rotor} is listed twice")
                rotors.append(rotor)
            return tuple(rotors)
        if kind == "table":
            if not isinstance(value, dict):
                self.fail(key, f"must be a table ([{key}]), got {_shown(value)}")
            return self.section(value, f"{key}.", dict(spec.fields))
        raise AssertionError(kind)


def read_toml(text: str, where: str, what: str) -> dict[str, Any]:
    """The TOML document of a `what` ("scenario", "campaign") file's `text` (a UTF-8 byte-order mark, as some
    editors write, is dropped), or a one-line ScenarioError naming `where`."""
    import tomllib

    try:
        return tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{where}: not valid TOML: {error}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: not a {what}: arrays or tables nested too deeply") from None
