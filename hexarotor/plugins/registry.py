"""The plug-in registry: every swappable stage of a flight (controller, allocation, position and attitude
reference, disturbance, sensors, fault model) is a set of named plug-ins, each declaring its scenario keys
(units, defaults, docs) and how to build it. The scenario schema, the scenario README's tables and the
simulation setup all read these declarations; the core knows no plug-in by name.

Adding a plug-in is one file (its implementation) and one `register(...)` call (see hexarotor/plugins/builtin.py
and docs/architecture.md).
"""

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from hexarotor.scenario.schema import Field
from hexarotor.vehicle import VehicleProperties

#: The stages and the scenario table that selects each one's plug-in with its `type` key.
STAGES: dict[str, str] = {
    "controller": "controller",
    "allocation": "allocation",
    "reference": "reference",
    "attitude": "attitude",
    "disturbance": "disturbance",
    "sensors": "sensors",
    "fault": "faults",  # each [[faults]] entry selects its fault model with `type`
}


@dataclass(frozen=True)
class BuildContext:
    """What a plug-in may be built from: the vehicle as the controller knows it (m, J, B, thrust limits, from the
    compiled model) and the control period (s)."""

    vehicle: VehicleProperties
    control_period: float


@dataclass(frozen=True)
class Plugin:
    """One plug-in of a stage: its scenario `type` name, a one-line summary for the docs, its own keys, and
    `build(values, context)` giving the object the simulation flies (values: every key, validated, SI units;
    context: None for references and disturbances, which need no vehicle)."""

    stage: str
    name: str
    summary: str
    build: Callable[[Mapping[str, Any], BuildContext], Any]
    fields: Mapping[str, Field] = field(default_factory=dict)


_REGISTRY: dict[str, dict[str, Plugin]] = {stage: {} for stage in STAGES}


def register(plugin: Plugin) -> Plugin:
    """Add `plugin` to its stage. A name may be registered once; a key shared by two plug-ins of one stage must
    mean the same (the same Field), since a scenario table may hold the keys of several (see `options_fields`)."""
    if plugin.stage not in _REGISTRY:
        raise ValueError(f"unknown stage {plugin.stage!r} (stages: {', '.join(STAGES)})")
    stage = _REGISTRY[plugin.stage]
    if plugin.name in stage:
        raise ValueError(f"{plugin.stage} plug-in {plugin.name!r} is registered twice")
    if "type" in plugin.fields:
        raise ValueError(f"{plugin.stage} plug-in {plugin.name!r}: `type` is reserved for choosing the plug-in")
    for other in stage.values():
        for key, spec in plugin.fields.items():
            if key in other.fields and other.fields[key] != spec:
                raise ValueError(f"{plugin.stage} key {key!r} means different things in {other.name!r} and "
                                 f"{plugin.name!r}")
    stage[plugin.name] = plugin
    return plugin


def plugins(stage: str) -> dict[str, Plugin]:
    """The registered plug-ins of `stage`, by name, in registration order."""
    return dict(_REGISTRY[stage])


def plugin(stage: str, name: str) -> Plugin:
    """One plug-in; KeyError if it is not registered."""
    return plugins(stage)[name]


def options_fields(stage: str) -> dict[str, Field]:
    """Every key any plug-in of `stage` declares: a scenario's table may set the keys of plug-ins other than the one
    it selects, so that `compare` flies each with its own settings."""
    merged: dict[str, Field] = {}
    for registered in plugins(stage).values():
        merged.update(registered.fields)
    return merged


def options_for(stage: str, name: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """The values of plug-in `name`'s own keys, from a table's `options` (defaults where not given)."""
    return {key: options.get(key, spec.default) for key, spec in plugin(stage, name).fields.items()}


class OptionError(ValueError):
    """A plug-in's keys that are each valid but do not fit together: `key` names the one to fix."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}")
        self.key = key
        self.reason = reason

