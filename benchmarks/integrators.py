"""Which MuJoCo integrator at 1 ms is accurate enough? Each case is flown with RK4 at 0.1 ms (the reference) and with
Euler, implicitfast and RK4 at 1 ms, all with the controller at 1 kHz, so the logged rows align step by step.

    .venv/bin/python benchmarks/integrators.py

Prints, per case and integrator: the relative deviation of the headline metric from the reference, the largest
position deviation from the reference flight at any control step, and the wall time per control step (best of 3).
"""

import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from conftest import KeepLog

from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario, parse_scenario

FAST_ATTITUDE = """
name = "fast_attitude"
duration = 10.0
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[attitude]
type = "lissajous"
amplitude_deg = [20.0, 20.0, 60.0]
frequency = [0.5, 0.35, 0.25]
[allocation]
type = "nominal"
"""


def fly(scenario):
    keep = KeepLog()
    best = np.inf
    for _ in range(3):
        keep = KeepLog()
        simulation = build_simulation(scenario)
        start = time.perf_counter()
        result = simulation.run([keep])
        best = min(best, (time.perf_counter() - start) / max(result.steps, 1))
    return result, keep.log, best * 1e6


def main() -> None:
    # (case, headline metric, its unit and scale)
    cases = [(load_scenario("circle_fault"), "post_fault_position_rms_m", "mm", 1e3),
             (parse_scenario(FAST_ATTITUDE, "fast_attitude.toml"), "attitude_rms_deg", "deg", 1.0)]
    print("| case | integrator, step | headline metric | deviation from reference | max position deviation | "
          "max attitude deviation | µs per control step |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for case, metric, unit, scale in cases:
        reference, reference_log, cost = fly(replace(case, integrator="RK4", timestep=1e-4))
        expected = getattr(reference.metrics, metric)
        print(f"| {case.name} | RK4, 0.1 ms (reference) | {metric} {expected * scale:.4f} {unit} | — | — | — | "
              f"{cost:.1f} |")
        for integrator in ("Euler", "implicitfast", "RK4"):
            result, log, cost = fly(replace(case, integrator=integrator, timestep=1e-3))
            value = getattr(result.metrics, metric)
            deviation = abs(value - expected) / expected
            position = np.linalg.norm(log.position - reference_log.position, axis=1).max()
            attitude = np.degrees(np.abs(log.attitude - reference_log.attitude).max())
            print(f"| {case.name} | {integrator}, 1 ms | {value * scale:.4f} {unit} | {deviation:.3%} | "
                  f"{position * 1e3:.3f} mm | {attitude:.4f} deg | {cost:.1f} |", flush=True)


if __name__ == "__main__":
    main()
