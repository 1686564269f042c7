"""Strict JSON for everything the testbed writes: JSON has no Infinity or NaN, so those become null."""

import json
import math


def finite_or_none(value: object) -> object:
    """`value` with every non-finite float, at any depth of dicts, lists and tuples, replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    return value


def json_text(document: object) -> str:
    """Indented strict JSON of `document` (non-finite numbers as null), without a trailing newline."""
    return json.dumps(finite_or_none(document), indent=2, allow_nan=False)
