"""The JSON summary of a run: what was flown, how it ended, its events and metrics."""

from dataclasses import asdict

from hexarotor.engine.result import RunResult
from hexarotor.io.json_text import finite_or_none
from hexarotor.plugins.registry import options_for
from hexarotor.scenario.parse import Scenario

#: 2: `allocation_settings` (the flown allocator's own keys) replaces `adaptation_gain`; `events_omitted` added.
#: 3: `controller` and `controller_settings` (the flown controller and its keys) added.
SCHEMA_VERSION = 4  # 4: airframe, airframe_file, rotor_count


def run_summary(scenario: Scenario, result: RunResult) -> dict:
    """JSON-ready summary (non-finite numbers become null)."""
    return finite_or_none({
        "schema_version": SCHEMA_VERSION,
        "scenario": scenario.name,
        "scenario_file": str(scenario.path) if scenario.path else None,
        "airframe": scenario.airframe.name,
        "airframe_file": scenario.airframe.source or None,
        "rotor_count": scenario.rotor_count,
        "controller": scenario.controller,
        "controller_settings": options_for("controller", scenario.controller, scenario.controller_options),
        "allocation": scenario.allocation,
        "allocation_settings": options_for("allocation", scenario.allocation, scenario.allocation_options),
        "seed": scenario.seed,
        "duration_s": scenario.duration,
        "simulated_s": result.sim_time_s,
        "steps": result.steps,
        "wall_time_s": result.wall_time_s,
        "status": result.status,
        "diverged": result.diverged,
        "events": [asdict(e) for e in result.events],
        "events_omitted": dict(sorted(result.events_omitted.items())),
        "metrics": result.metrics.to_json(),
    })
