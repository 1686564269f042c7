"""Writing TOML: scenario documents as text that `tomllib` reads back to the same values (floats by their
shortest round-trip repr), for the scenarios a campaign samples. Only what scenarios use: strings, booleans,
integers, floats (inf included), arrays of those, tables and arrays of tables."""

import math
from typing import Any


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            raise ValueError("NaN has no place in a scenario")
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
        return f'"{escaped}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_scalar(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _key(name: str) -> str:
    return name if name and all(c.isalnum() or c in "_-" for c in name) else _scalar(name)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def dumps(document: dict[str, Any]) -> str:
    """TOML text of `document` (plain values first, then tables, then arrays of tables, each in its order)."""
    lines: list[str] = []

    def body(table: dict[str, Any], path: str) -> None:
        for name, value in table.items():
            if not isinstance(value, dict) and not _is_table_array(value):
                lines.append(f"{_key(name)} = {_scalar(value)}")
        for name, value in table.items():
            if isinstance(value, dict):
                lines.extend(["", f"[{path}{_key(name)}]"])
                body(value, f"{path}{_key(name)}.")
        for name, value in table.items():
            if _is_table_array(value):
                for entry in value:
                    lines.extend(["", f"[[{path}{_key(name)}]]"])
                    body(entry, f"{path}{_key(name)}.")

    body(document, "")
    return "\n".join(lines).lstrip("\n") + "\n"
