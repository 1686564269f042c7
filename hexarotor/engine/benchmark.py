"""Closed-loop speed as a ratio to raw MuJoCo stepping, both measured in the same process on the same model.

throughput_ratio = raw_step_us / closed_loop_step_us (per physics step): 1.0 would mean the controller,
allocator, fault injection and logging cost nothing; higher is better. recording_overhead = recorded /
closed-loop wall time − 1. batch_ratio = batch_raw_vehicle_step_us / batch_vehicle_step_us: a batch of copies of
the scenario against the open-loop `Batch.step` of the same model, size and threads. Model builds (≈40 ms a run)
are excluded from every per-step figure. Each figure is the best of `repeats` interleaved measurements (as timeit
does): on a shared 2-core machine the same run's wall time varies by tens of percent, and noise only ever adds
time.
"""

import os
import statistics
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import mujoco

from hexarotor.errors import UsageError
from hexarotor.scenario.build import build_model_for, build_simulation
from hexarotor.scenario.parse import load_scenario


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
    batch_size: int | None = None
    batch_threads: int | None = None
    batch_raw_vehicle_step_us: float | None = None
    batch_vehicle_step_us: float | None = None
    batch_ratio: float | None = None
    airframe: str = ""
    rotor_count: int = 0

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
    from hexarotor.io.recording import Recording

    path = folder / f"bench-{time.perf_counter_ns()}.rrd"
    simulation = build_simulation(scenario)  # the model build (≈40 ms) is not part of any per-step figure
    start = time.perf_counter()
    with Recording(scenario, [scenario.allocation], path=path) as recording:
        result = simulation.run([recording.run(scenario.allocation, simulation.model, scenario.control_rate,
                                               simulation.layout.sensor_columns)])
    elapsed = time.perf_counter() - start
    size = path.stat().st_size
    path.unlink()
    return elapsed, size, result.steps * simulation.substeps


def _batch_figures(scenario, size: int, threads: int, duration: float, repeats: int) -> dict:
    """µs per vehicle-step of `size` copies of the scenario flown as one batch on `threads` threads, and of the
    open-loop `Batch.step` of the same model, size and threads (controls at hover), best of `repeats` each."""
    from mujoco.batch import Batch

    from hexarotor.engine import BatchFlight

    flight_scenario = scenario.with_duration(duration)
    one = build_simulation(flight_scenario)
    BatchFlight([replace(one) for _ in range(size)], threads).run()  # compile/load the batch's kernel
    closed, raw = [], []
    steps = 0
    for _ in range(repeats):
        flight = BatchFlight([replace(one) for _ in range(size)], threads)  # shares one model: no build timed
        start = time.perf_counter()
        results = flight.run()
        elapsed = time.perf_counter() - start
        steps = sum(r.steps for r in results) * one.substeps
        closed.append(elapsed / steps * 1e6)
        batch = Batch(one.model, size, threads)
        batch.bind("ctrl")[:] = one.vehicle.hover_thrust()
        per_vehicle = steps // size
        start = time.perf_counter()
        for _ in range(per_vehicle):
            batch.step()
        raw.append((time.perf_counter() - start) / (per_vehicle * size) * 1e6)
    raw_us, closed_us = min(raw), min(closed)
    return {"batch_size": size, "batch_threads": threads, "batch_raw_vehicle_step_us": raw_us,
            "batch_vehicle_step_us": closed_us, "batch_ratio": raw_us / closed_us}


def benchmark(
    scenario_name: str = "circle_fault", allocation: str | None = "adaptive", duration: float | None = None,
    repeats: int = 3, recording: bool = True, batch_size: int = 256, batch_threads: int | None = None,
    batch_duration: float = 1.0, vehicle: str | None = None,
) -> BenchmarkResult:
    """Time `repeats` closed-loop runs (of `duration` s, default the scenario's) and as many raw mj_step loops of
    the same length, interleaved; with `recording`, also as many runs recorded to a temporary .rrd file; with
    `batch_size` > 0, a batch of that many copies flown for `batch_duration` s on `batch_threads` threads
    (default: the machine's cores) against the open-loop Batch.step of the same size and threads. `vehicle`: an
    airframe flown instead of the scenario's; `allocation` None: the scenario's own."""
    scenario = load_scenario(scenario_name, vehicle=vehicle)
    if allocation is not None:  # None: the scenario's own
        scenario = scenario.with_allocation(allocation)
    allocation = scenario.allocation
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
    figures = BenchmarkResult(scenario.name, allocation, steps, repeats, raw_us, closed_us,
                              raw_us / closed_us, airframe=scenario.airframe.name,
                              rotor_count=scenario.rotor_count).to_json()
    if recording:
        recorded_us = min(recorded)
        figures.update(recorded_step_us=recorded_us, recording_overhead=recorded_us / closed_us - 1.0,
                       recording_mb_per_sim_minute=statistics.median(sizes) / 1e6 / (scenario.duration / 60.0))
    if batch_size > 0:
        threads = batch_threads or os.cpu_count() or 1
        figures.update(_batch_figures(scenario, batch_size, threads, min(batch_duration, scenario.duration),
                                      repeats))
    return BenchmarkResult(**figures)
