"""What a campaign's flights read, pinned: the campaign file, its base scenario and every airframe its runs fly
(named by the base scenario, by a sweep of vehicle.airframe or by --vehicle; a shipped one too, which is read from
the installed package), each by its path and its content as parsed, in a canonical form (one `key → value` per
TOML key, values written alike whatever their layout). The flights fly the airframes read here, not the files as
they may be later; the manifest records the pins, and a resume compares them with the files as they are then:
a change that cannot alter a flight (a comment, the layout, the order of a table's keys, `2` for `2.0`, a
description) leaves the pin as it was, any other refuses the resume, naming the file and what differs.
"""

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hexarotor.scenario.schema import ScenarioError, read_toml
from hexarotor.vehicle.airframe import Airframe, parse_airframe, resolve_airframe, shipped_airframes

#: Top-level keys of each kind of file that no flight reads (a run's scenario gets its own name and description).
UNPINNED = {"campaign": ("description",), "scenario": ("name", "description"), "airframe": ("description",)}
#: Differences named in a refusal (the rest are counted).
SHOWN_CHANGES = 3
#: Longest value quoted in a refusal.
SHOWN_VALUE = 40
BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
#: What a refused resume can do.
REMEDY = "; put it back as it was, or fly the campaign as it is now into a new folder (--out)"


@dataclass(frozen=True)
class Input:
    """A file the campaign's flights read: what names it (`role`), where it was read, its canonical content."""

    role: str
    path: str
    content: tuple[tuple[str, str], ...]
    shipped: bool = False

    def to_json(self) -> dict[str, Any]:
        """The manifest's record of it."""
        return {"role": self.role, "path": self.path, "shipped": self.shipped, "content": dict(self.content)}


def literal(value: Any, alike: bool = False) -> str:
    """A TOML value written one way whatever its layout (a TOML value itself): floats exactly (repr), strings
    quoted, lists and inline tables item by item (keys sorted). `alike`: an integral float as the integer it equals
    (`2.0` as `2`, which every number key reads alike), for comparing."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        if alike and value.is_integer() and abs(value) < 2**53 and math.copysign(1.0, value) > 0:
            return str(int(value))
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(literal(v, alike) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {literal(v, alike)}" for k, v in sorted(value.items())) + "}"
    return value.isoformat() if hasattr(value, "isoformat") else repr(value)  # TOML's dates and times


def alike(written: str) -> str:
    """A literal as it compares (literal with `alike`): `2.0` and `2` are the same number to every key."""
    import tomllib

    try:
        return literal(tomllib.loads(f"v = {written}")["v"], alike=True)
    except (tomllib.TOMLDecodeError, KeyError, RecursionError):
        return written  # not a value this module wrote (a damaged manifest): compared as it is


def compared(content: dict[str, str]) -> dict[str, str]:
    """A pin's content as it compares (see alike)."""
    return {key: alike(value) for key, value in content.items()}


def _key(name: str) -> str:
    return name if BARE_KEY.fullmatch(name) else json.dumps(name, ensure_ascii=False)


def canonical(document: dict[str, Any], kind: str) -> tuple[tuple[str, str], ...]:
    """A parsed TOML document as sorted (dotted key, literal) pairs: `body.mass`, an array of tables item by item
    from 1 (`rotor[2].spin`), an empty table as nothing; without the top-level keys no flight reads (UNPINNED)."""
    flat: dict[str, str] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for name, item in value.items():
                walk(f"{prefix}.{_key(name)}" if prefix else _key(name), item)
        elif isinstance(value, list) and value and all(isinstance(item, dict) for item in value):
            for i, item in enumerate(value, start=1):
                walk(f"{prefix}[{i}]", item)
        else:
            flat[prefix] = literal(value)

    walk("", {k: v for k, v in document.items() if k not in UNPINNED[kind]})
    return tuple(sorted(flat.items()))


def text_input(role: str, path: str, text: str, kind: str) -> Input:
    """The pin of a campaign or scenario file's text (already read as valid TOML by its own parse)."""
    return Input(role, path, canonical(read_toml(text, path, kind), kind))


def airframe_reference(value: Any, folder: Path | None) -> Any:
    """An airframe as a run's scenario names it: a shipped name as it is, a file as an absolute path (a run's TOML
    is parsed from text and printed by --scenario, far from the file that named it); a value that is neither is
    left for the run's own parse to name."""
    if not isinstance(value, str) or value in shipped_airframes():
        return value
    try:
        return str(resolve_airframe(value, folder).resolve())
    except ScenarioError:
        return value


def pin_airframe(reference: str, role: str) -> tuple[Airframe, Input]:
    """The airframe a run names (`reference`: a shipped name or an absolute path, airframe_reference), validated,
    and its pin, both from one reading of the file (ScenarioError naming the file and its key)."""
    path = resolve_airframe(reference, None)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: cannot read: {error}") from None
    airframe = parse_airframe(text, str(path), path.stem)
    shipped = shipped_airframes().get(reference) == path
    return airframe, Input(role, str(path), canonical(read_toml(text, str(path), "airframe"), "airframe"), shipped)


def _shown(value: str | None) -> str:
    if value is None:
        return "(none)"
    return value if len(value) <= SHOWN_VALUE else value[: SHOWN_VALUE - 1] + "…"


def differences(before: dict[str, str], after: dict[str, str]) -> list[str]:
    """`key old → new` for every key whose value differs as it compares (a key one side lacks: `(none)`), in key
    order."""
    old, new = compared(before), compared(after)
    return [f"{key} {_shown(before.get(key))} → {_shown(after.get(key))}"
            for key in sorted(set(before) | set(after)) if old.get(key) != new.get(key)]


def _file(record: dict[str, Any], then: str | None = None) -> str:
    """The file a pin describes, for a message; `then`: the path it was read from when the campaign started, if
    another."""
    role, path = record["role"], record["path"]
    if record.get("shipped"):
        return f"the shipped airframe {Path(path).stem} ({role}; another hexarotor version?)"
    was = f"; the campaign started with {then}" if then else ""
    if role == "campaign":
        return f"the campaign file {path}" + (f" ({was[2:]})" if was else "")
    if role == "base":
        return f"the base scenario {path}" + (f" ({was[2:]})" if was else "")
    return f"the airframe {path} ({role}{was})"


def changes(recorded: list[dict[str, Any]], current: tuple[Input, ...]) -> str | None:
    """Why the files the manifest pinned (`recorded`) are not those the campaign reads now, in one line: the first
    file that differs and what differs in it, or None when they are the same."""
    before = {r["role"]: r for r in recorded}
    now = {i.role: i.to_json() for i in current}
    roles = [*before, *(r for r in now if r not in before)]
    # The campaign file and the base scenario first (they name the rest), then --vehicle's airframe. (Whether
    # --vehicle was given, and which, is the manifest's `vehicle`, compared before the pins: shards._resume_problem.)
    roles.sort(key=lambda role: {"campaign": 0, "base": 1, "--vehicle": 2}.get(role, 3))
    for role in roles:
        old, new = before.get(role), now.get(role)
        if old is not None and new is not None and not differences(old["content"], new["content"]):
            continue
        if new is None:
            return (f"{_file(old)} was read when the campaign started and is not now (the campaign file or the base "
                    f"scenario names other files){REMEDY}")
        if old is None:
            return f"{_file(new)} is read now but was not when the campaign started{REMEDY}"
        found = differences(old["content"], new["content"])
        more = len(found) - SHOWN_CHANGES
        listed = ", ".join(found[:SHOWN_CHANGES]) + (f" and {more} more" if more > 0 else "")
        then = None if old["path"] == new["path"] else old["path"]
        return f"{_file(new, then)} has changed since the campaign started: {listed}{REMEDY}"
    return None
