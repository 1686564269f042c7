"""The JSON summary of a run: what was flown, how it ended, its events and metrics."""

from dataclasses import asdict

from hexarotor.engine.result import RunResult
from hexarotor.io.json_text import finite_or_none
from hexarotor.plugins.registry import options_for
from hexarotor.scenario.parse import OPEN_LOOP, Scenario

#: 2: `allocation_settings` (the flown allocator's own keys) replaces `adaptation_gain`; `events_omitted` added.
#: 3: `controller` and `controller_settings` (the flown controller and its keys) added.
#: 4: airframe, airframe_file, rotor_count. 5: crashed, crash; an open-loop flight's allocation is `open_loop` (no
#: settings); a key whose default the plug-in derives from the vehicle shows the value flown, not null.
SCHEMA_VERSION = 5


def flown_settings(stage: str, name: str, options: dict, built: object | None) -> dict:
    """A plug-in's keys as flown: the scenario's values (defaults where not given), and where a default is derived
    from the vehicle (None in the table) the value the built plug-in derived, if it says (`derived_settings()`)."""
    values = options_for(stage, name, options)
    derived = getattr(built, "derived_settings", None)
    if callable(derived):
        resolved = derived()
        values = {key: resolved.get(key, value) if value is None else value for key, value in values.items()}
        # what a plug-in reports beyond its keys (px4: the mixer geometry, every PX4 parameter and its source)
        values.update({key: value for key, value in resolved.items() if key not in values})
    return values


def run_summary(scenario: Scenario, result: RunResult, simulation: object | None = None) -> dict:
    """JSON-ready summary (non-finite numbers become null); `simulation` (the flown Simulation) gives the values of
    keys the plug-ins derived."""
    open_loop = scenario.controller == OPEN_LOOP
    return finite_or_none({
        "schema_version": SCHEMA_VERSION,
        "scenario": scenario.name,
        "scenario_file": str(scenario.path) if scenario.path else None,
        "airframe": scenario.airframe.name,
        "airframe_file": scenario.airframe.source or None,
        "rotor_count": scenario.rotor_count,
        "controller": scenario.controller,
        "controller_settings": flown_settings("controller", scenario.controller, scenario.controller_options,
                                              getattr(simulation, "controller", None)),
        "allocation": scenario.flown_allocation,
        "allocation_settings": {} if open_loop else flown_settings(
            "allocation", scenario.allocation, scenario.allocation_options, getattr(simulation, "allocator", None)),
        "seed": scenario.seed,
        "duration_s": scenario.duration,
        "simulated_s": result.sim_time_s,
        "steps": result.steps,
        "wall_time_s": result.wall_time_s,
        "status": result.status,
        "diverged": result.diverged,
        "crashed": result.crashed,
        # a crash on the floor: time (s), reason, impact speed (m/s), tilt (deg), the rotor that struck, in words
        "crash": result.crash,
        "events": [asdict(e) for e in result.events],
        "events_omitted": dict(sorted(result.events_omitted.items())),
        "metrics": result.metrics.to_json(),
    })
