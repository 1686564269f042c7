"""Closed-loop speed as a ratio to raw MuJoCo stepping, both measured in the same process on the same model.

throughput_ratio = raw_step_us / closed_loop_step_us (per physics step): 1.0 would mean the controller,
allocator, fault injection and logging cost nothing; higher is better.
"""

import statistics
import time
from dataclasses import asdict, dataclass

import mujoco

from hexarotor.scenario import load_scenario
from hexarotor.setup import build_model_for, build_simulation


@dataclass(frozen=True)
class BenchmarkResult:
    """Medians over `repeats` alternating measurements (µs per physics step)."""

    scenario: str
    allocation: str
    physics_steps: int
    repeats: int
    raw_step_us: float
    closed_loop_step_us: float
    throughput_ratio: float

    def to_json(self) -> dict:
        """Plain dict."""
        return asdict(self)


def _raw_step_us(scenario, steps: int) -> float:
    model = build_model_for(scenario)
    data = mujoco.MjData(model)
    data.ctrl[:] = 4.8
    step = mujoco.mj_step
    start = time.perf_counter()
    for _ in range(steps):
        step(model, data)
    return (time.perf_counter() - start) / steps * 1e6


def benchmark(
    scenario_name: str = "circle_fault", allocation: str = "adaptive", duration: float = 20.0, repeats: int = 3
) -> BenchmarkResult:
    """Time `repeats` closed-loop runs of `duration` s and as many raw mj_step loops of the same length."""
    scenario = load_scenario(scenario_name).with_allocation(allocation).with_duration(duration)
    build_simulation(scenario.with_duration(0.5)).run()  # compile/load the numba kernels first
    raw, closed = [], []
    steps = 0
    for _ in range(repeats):
        simulation = build_simulation(scenario)
        result = simulation.run()
        steps = result.steps * simulation.substeps
        closed.append(result.wall_time_s / steps * 1e6)
        raw.append(_raw_step_us(scenario, steps))
    raw_us, closed_us = statistics.median(raw), statistics.median(closed)
    return BenchmarkResult(scenario.name, allocation, steps, repeats, raw_us, closed_us, raw_us / closed_us)
