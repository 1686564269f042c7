"""The plug-in tables of scenarios/README.md, generated from the registry's declarations, so that the documented
keys, units and defaults are the ones the validator uses.

    python -m hexarotor.scenario.schema_doc            # print the generated part
    python -m hexarotor.scenario.schema_doc --write    # replace it in scenarios/README.md (between the markers)
"""

import math
import sys
from importlib.resources import files
from pathlib import Path

from hexarotor.plugins.registry import STAGES, plugins
from hexarotor.scenario.parse import DEFAULT_TYPES, SHARED_OPTIONS
from hexarotor.scenario.schema import REQUIRED, Field

BEGIN = "<!-- begin: generated from the plug-in registry by `python -m hexarotor.scenario.schema_doc --write` -->"
END = "<!-- end: generated -->"

STAGE_TEXT = {
    "reference": "the position to track, world frame (**required**)",
    "attitude": "the attitude to track, ZYX Euler angles (position and attitude are independent)",
    "controller": "the control law: state and reference → desired wrench W_des and adaptation signal ξ",
    "allocation": "W_des and ξ → rotor thrusts (`--allocation` and `compare --allocations` choose the type)",
    "disturbance": "an external wrench on the vehicle (xfrc_applied)",
    "sensors": "what the controller measures of the true state",
    "fault": "rotor faults: an array of tables, `[[faults]]`, each choosing its fault model with `type`",
}
ORDER = ("reference", "attitude", "controller", "allocation", "disturbance", "sensors", "fault")


def _value(value: object) -> str:
    if value is REQUIRED:
        return "**required**"
    if value is None:
        return "the model's"
    if isinstance(value, float) and math.isinf(value):
        return "`inf`"
    if isinstance(value, tuple):
        return "[" + ", ".join(_value(v).strip("`") for v in value) + "]"
    if isinstance(value, str):
        return f'`"{value}"`'
    return f"{value:g}" if isinstance(value, float) else str(value)


def _kind(spec: Field) -> str:
    text = spec.describe()
    return f"{text}, {spec.unit}" if spec.unit else text


def stage_markdown(stage: str) -> str:
    """The section of one stage: its types, and every key of each with type, unit, default and meaning."""
    registered = plugins(stage)
    default = DEFAULT_TYPES.get(stage)
    table = f"[[{STAGES[stage]}]]" if stage == "fault" else f"[{STAGES[stage]}]"
    lines = [f"## `{table}` — {STAGE_TEXT[stage]}", ""]
    choice = f'`type` is one of {", ".join(f"`{name}`" for name in registered)}'
    lines.append(choice + (f' (default `"{default}"`).' if default else " (**required**)."))
    if stage in SHARED_OPTIONS:
        lines.append("The table may hold the keys of every type; each type uses its own (so that `compare` flies "
                     "each with its own settings).")
    lines += ["", "| type | what it is | key | type, unit | default | meaning |", "|---|---|---|---|---|---|"]
    for name, registered_plugin in registered.items():
        fields = []
        for key, spec in registered_plugin.fields.items():  # a sub-table's keys follow it, as `table.key`
            fields.append((key, spec))
            fields += [(f"{key}.{sub}", sub_spec) for sub, sub_spec in spec.fields]
        fields = fields or [("—", None)]
        for i, (key, spec) in enumerate(fields):
            first = (f'`"{name}"`', registered_plugin.summary) if i == 0 else ("", "")
            if spec is None:
                lines.append(f"| {first[0]} | {first[1]} | — | | | |")
            elif spec.kind == "table":
                lines.append(f"| {first[0]} | {first[1]} | `{key}` | a table | absent | {spec.doc} |")
            else:
                lines.append(f"| {first[0]} | {first[1]} | `{key}` | {_kind(spec)} | {_value(spec.default)} | "
                             f"{spec.doc} |")
    return "\n".join(lines)


def generated() -> str:
    """Every plug-in stage's section, between the markers."""
    return "\n\n".join([BEGIN, *(stage_markdown(stage) for stage in ORDER), END])


def replaced(text: str) -> str:
    """`text` (the README) with its generated part renewed."""
    start, end = text.index(BEGIN), text.index(END) + len(END)
    return text[:start] + generated() + text[end:]


def main(argv: list[str]) -> int:
    """Print the generated part, or with --write renew it in scenarios/README.md."""
    readme = Path(str(files("hexarotor.scenarios"))) / "README.md"  # the repository's file in a development install
    if argv == ["--write"]:
        readme.write_text(replaced(readme.read_text(encoding="utf-8")), encoding="utf-8")
        return 0
    print(generated())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
