"""Closed-loop speed as a ratio to raw MuJoCo stepping, both measured in the same process on the same model.

throughput_ratio = raw_step_us / closed_loop_step_us (per physics step): 1.0 would mean the controller,
allocator, fault injection and logging cost nothing; higher is better. Model builds are excluded from every
per-step figure (they are a per-run cost of ≈40 ms). recording_overhead = recorded /
closed-loop wall time − 1. Each figure is the best of `repeats` interleaved measurements (as timeit does): on a
shared 2-core machine the same run's wall time varies by tens of percent, and noise only ever adds time.
"""

import statistics
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco

from hexarotor.errors import UsageError
from hexarotor.scenario import load_scenario
from hexarotor.setup import build_model_for, build_simulation


@dataclass(frozen=True)
class BenchmarkResult:
    """Best of `repeats` interleaved measurements (µs per physics step)."""

    scenario: str
    allocation: str
    physics_steps: int
    repeats: int
    raw_step_us: float
    closed_loop_step_us: float
    throughput_ratio: float
    recorded_step_us: float | None = None
    recording_overhead: float | None = None
    recording_mb_per_sim_minute: float | None = None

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


def _recorded_run(scenario, folder: Path) -> tuple[float, float, int]:
    """Wall time (s, run plus closing the file), file size (bytes) and physics steps of one recorded run."""
    from hexarotor.recording import Recording

    path = folder / f"bench-{time.perf_counter_ns()}.rrd"
    simulation = build_simulation(scenario)  # the model build (≈40 ms) is not part of any per-step figure
    start = time.perf_counter()
    with Recording(scenario, [scenario.allocation], path=path) as recording:
        result = simulation.run([recording.run(scenario.allocation, simulation.model, scenario.control_rate)])
    elapsed = time.perf_counter() - start
    size = path.stat().st_size
    path.unlink()
    return elapsed, size, result.steps * simulation.substeps


def benchmark(
    scenario_name: str = "circle_fault", allocation: str = "adaptive", duration: float | None = None,
    repeats: int = 3, recording: bool = True,
) -> BenchmarkResult:
    """Time `repeats` closed-loop runs (of `duration` s, default the scenario's) and as many raw mj_step loops of
    the same length, interleaved; with `recording`, also as many runs recorded to a temporary .rrd file."""
    scenario = load_scenario(scenario_name).with_allocation(allocation)
    if duration is not None:
        scenario = scenario.with_duration(duration)
    build_simulation(scenario.with_duration(2.0 / scenario.control_rate)).run()  # compile/load the kernels first
    raw, closed, recorded, sizes = [], [], [], []
    steps = 0
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(repeats):
            simulation = build_simulation(scenario)  # not timed: the model build is not a per-step cost
            start = time.perf_counter()
            result = simulation.run()
            steps = result.steps * simulation.substeps
            if steps == 0:
                raise UsageError(f"{scenario.source}: the flight stops at its first step ({result.status}): "
                                 "nothing to time")
            closed.append((time.perf_counter() - start) / steps * 1e6)
            raw.append(_raw_step_us(scenario, steps))
            if recording:
                elapsed, size, _ = _recorded_run(scenario, Path(folder))
                recorded.append(elapsed / steps * 1e6)
                sizes.append(size)
    raw_us, closed_us = min(raw), min(closed)
    result = BenchmarkResult(scenario.name, allocation, steps, repeats, raw_us, closed_us, raw_us / closed_us)
    if not recording:
        return result
    recorded_us = min(recorded)
    megabytes_per_minute = statistics.median(sizes) / 1e6 / (scenario.duration / 60.0)
    return BenchmarkResult(**{**result.to_json(), "recorded_step_us": recorded_us,
                              "recording_overhead": recorded_us / closed_us - 1.0,
                              "recording_mb_per_sim_minute": megabytes_per_minute})
