"""Numbers as text for people: a value that rounds to zero is shown without a sign of its own."""


def fixed(value: float, spec: str) -> str:
    """`value` formatted with `spec`, a value that rounds to zero shown without a sign of its own ("0.00" or
    "+0.00", never "-0.00")."""
    text = format(value, spec)
    return format(0.0, spec) if text.strip().lstrip("+-").strip("0.") == "" else text
