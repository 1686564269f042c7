"""The batched engine: a vehicle's log is bit for bit the one it flies alone, whatever else is in its batch (other
faults, allocators, references, seeds), the batch's size and its thread count; a vehicle that diverges stops on
its own while the others fly on."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import KeepLog, scenario_from
from numba import njit

from hexarotor.controllers.kernel import KernelSpec
from hexarotor.engine import BatchFlight
from hexarotor.faults.schedule import Fault, FaultSchedule
from hexarotor.physics.sensors import GaussianSensors
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario

BASE = load_scenario("circle_fault").with_duration(1.5)
ALLOCATIONS = ("nominal", "adaptive", "oracle")


def variant(i: int):
    """Vehicle i of a mixed batch: its own allocator, fault, initial position and sensor-noise seed."""
    rng = np.random.default_rng(i)
    fault = Fault((int(rng.integers(1, 7)),), (float(rng.uniform(0.5, 1.0)),), float(rng.uniform(0.1, 1.0)))
    scenario = replace(BASE.with_allocation(ALLOCATIONS[i % 3]), faults=FaultSchedule.of([fault]), seed=i,
                       initial_position=tuple(rng.normal(0.0, 0.2, 3)),
                       sensors=GaussianSensors((0.001,) * 3 + (0.0,) * 9 if i % 2 else (0.0,) * 12))
    return scenario


def fly(scenarios, threads: int = 1):
    sinks = [[KeepLog()] for _ in scenarios]
    results = BatchFlight([build_simulation(s) for s in scenarios], threads=threads).run(sinks)
    return results, [s[0] for s in sinks]


def same(a: KeepLog, b: KeepLog) -> bool:
    return np.array_equal(a.log.data, b.log.data, equal_nan=True) and (
        [(e.time_s, e.kind, e.message) for e in a.events] == [(e.time_s, e.kind, e.message) for e in b.events])


@pytest.fixture(scope="module")
def alone():
    return {i: fly([variant(i)])[1][0] for i in (0, 1, 2, 5, 30)}


def test_a_vehicle_flies_the_same_alone_and_in_a_mixed_batch(alone) -> None:
    _, logs = fly([variant(i) for i in range(32)])
    for i, log in alone.items():
        assert same(log, logs[i]), i


def test_the_thread_count_changes_nothing(alone) -> None:
    _, logs = fly([variant(i) for i in range(8)], threads=2)
    for i in (0, 1, 2, 5):
        assert same(alone[i], logs[i]), i


def test_a_batch_of_256_flies_each_vehicle_as_alone(alone) -> None:
    # Two threads: MuJoCo's threads step blocks of 16 vehicles at once, kernel and physics
    # (hexarotor.engine.mjbatch); one vehicle of a late block diverges, which only its block's events report.
    scenarios = [replace(variant(i), duration=0.3) for i in range(256)]
    scenarios[200] = replace(scenarios[200], divergence_limit=1e-4)
    results, logs = fly(scenarios, threads=2)
    for i in (0, 5, 30, 128, 255, 200):
        short_results, short_logs = fly([scenarios[i]])
        assert same(short_logs[0], logs[i]), i
        # the metrics too: a batch adds its chunks on MuJoCo's threads (195 rows a vehicle, the last 105 here)
        assert short_results[0].metrics == results[i].metrics, i
    assert results[200].status == "diverged" and logs[200].log.data.shape[0] < 300
    assert all(log.log.data.shape[0] == 300 for i, log in enumerate(logs) if i != 200)


def test_compare_is_one_batch_with_the_logs_of_three_single_runs() -> None:
    _, together = fly([BASE.with_allocation(a) for a in ALLOCATIONS])
    for allocation, log in zip(ALLOCATIONS, together, strict=True):
        assert same(fly([BASE.with_allocation(allocation)])[1][0], log), allocation


def test_a_diverging_vehicle_stops_alone() -> None:
    lose_two = scenario_from('duration = 1.5\n[simulation]\ndivergence_limit = 0.2\n[initial]\nposition = [0, 0, 1]\n'
                             '[reference]\ntype = "hover"\nposition = [0, 0, 1]\n[allocation]\ntype = "nominal"\n'
                             '[[faults]]\nrotors = [1, 2]\neffectiveness = 0.0\nstart = 0.2\n')
    healthy = BASE.with_allocation("adaptive")
    results, logs = fly([healthy, lose_two, healthy])
    assert [r.status for r in results] == ["completed", "diverged", "completed"]
    assert results[1].steps < 1500 and results[0].steps == results[2].steps == 1500
    assert same(logs[0], logs[2]) and same(logs[0], fly([healthy])[1][0])
    assert logs[1].log.data.shape[0] == results[1].steps
    assert [e.kind for e in results[1].events][-2:] == ["diverged", "run_end"]


def test_vehicles_of_different_durations_each_fly_their_own() -> None:
    results, logs = fly([BASE.with_duration(0.4), BASE.with_duration(1.0)])
    assert [r.steps for r in results] == [400, 1000]
    assert np.array_equal(logs[0].log.data, logs[1].log.data[:400], equal_nan=True)


def test_a_batch_refuses_vehicles_of_different_physics() -> None:
    heavy = replace(BASE, vehicle=replace(BASE.vehicle, mass=3.0))
    with pytest.raises(ValueError, match="share their model's physics"):
        BatchFlight([build_simulation(BASE), build_simulation(heavy)])


def test_numba_stepping_a_batch_of_one_is_the_python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    # A batch of one calls MuJoCo's mj_step by its C symbol from numba (hexarotor.engine.run_steps). That relies on
    # libmujoco's symbols being loadable, which the bindings do not promise: if this fails, the fast path is gone.
    from hexarotor.engine import codegen as engine

    noisy = replace(variant(1), duration=12.0)  # noise, a fault, saturation: every reason to return to Python
    fast = fly([noisy])[1][0]
    assert engine.FAST_SINGLE, "libmujoco's symbols could not be loaded: a batch of one steps from Python"
    monkeypatch.setattr(engine, "FAST_SINGLE", False)
    slow = fly([noisy])[1][0]
    assert same(fast, slow) and fast.log.data.shape[0] == 12000


def test_a_fault_is_reported_in_a_batch_when_the_kernel_has_nothing_to_say() -> None:
    """A mild fault on a calm hover (no saturation, no other kernel event at its time): the batch reports its start
    and end at their times, as the vehicle flown alone does."""
    calm = scenario_from('duration = 0.6\n[initial]\nposition = [0, 0, 1]\n[reference]\ntype = "hover"\n'
                         'position = [0, 0, 1]\n[allocation]\ntype = "nominal"\n')
    faulty = scenario_from('duration = 0.6\n[initial]\nposition = [0, 0, 1]\n[reference]\ntype = "hover"\n'
                           'position = [0, 0, 1]\n[allocation]\ntype = "nominal"\n'
                           '[[faults]]\nrotors = [2]\neffectiveness = 0.95\nstart = 0.2\nend = 0.4\n')
    results, logs = fly([calm, faulty, calm])
    _, alone = fly([faulty])
    assert same(alone[0], logs[1])
    kinds = [e.kind for e in results[1].events]
    assert "saturation_start" not in kinds and sum(k.startswith("fault") for k in kinds) >= 2, kinds


def test_the_final_window_rms_is_over_the_last_five_seconds_of_each_log() -> None:
    """final_position_rms_m against the logs themselves: all rows of a run shorter than the window, the last 5000
    of a longer one, in one batch (whose window ring is sized by its longest run)."""
    from hexarotor.engine.metrics import FINAL_WINDOW

    for durations, rows in (((0.4, 0.7), (400, 700)), ((0.4, FINAL_WINDOW + 1.0), (400, 5000))):
        results, logs = fly([BASE.with_duration(d) for d in durations])
        for result, keep, count in zip(results, logs, rows, strict=True):
            assert keep.log.data.shape[0] >= count
            error = keep.log.position[-count:] - keep.log.reference_position[-count:]
            expected = np.sqrt(np.mean(np.sum(error * error, axis=1)))
            assert result.metrics.final_position_rms_m == pytest.approx(expected, rel=1e-12), durations


@njit(cache=True)
def raising_sensors_kernel(true_state, draws, p, measured_out) -> None:
    """A sensor stage kernel with a plug-in's bug: it raises when p[0] is not 0."""
    if p[0] != 0.0:
        raise ValueError("a plug-in's bug")
    for i in range(12):
        measured_out[i] = true_state[i]


class RaisingSensors:
    draws = 0

    def __init__(self, fail: bool) -> None:
        self.fail = fail

    def kernel(self) -> KernelSpec:
        return KernelSpec(raising_sensors_kernel, np.array([1.0 if self.fail else 0.0]))


def test_a_compiled_plugin_that_raises_in_a_batch_is_reported_with_its_vehicles() -> None:
    """On MuJoCo's threads an exception cannot reach Python: the block that raised says so, and the batch raises
    naming its vehicles; flown alone, the plug-in's own exception comes through."""
    simulations = [replace(build_simulation(BASE.with_duration(0.05)), sensors=RaisingSensors(v == 20))
                   for v in range(40)]
    with pytest.raises(RuntimeError, match=r"control step 0 .* block\(s\) of vehicles 16–31 of the batch"):
        BatchFlight(simulations, threads=2).run()
    with pytest.raises(ValueError, match="a plug-in's bug"):
        BatchFlight([simulations[20]]).run()
    results = BatchFlight(simulations[:20], threads=2).run()  # the others fly
    assert all(r.status == "completed" for r in results)
    # However many blocks raise (their results must not be summed away), every one is named.
    for blocks in (3, 4):
        raising = [replace(simulations[0], sensors=RaisingSensors(True)) for _ in range(16 * blocks + 1)]
        with pytest.raises(RuntimeError, match="vehicles 0–15, 16–31, 32–47" + (", 48–63" if blocks == 4 else "")):
            BatchFlight(raising, threads=2).run()


def test_a_batchs_mujoco_memory_and_threads_are_freed_after_each_run() -> None:
    """Each run of a batch makes MuJoCo's batch anew: the one before it, its threads and memory, is freed."""
    import gc
    import os

    flight = BatchFlight([build_simulation(BASE.with_duration(0.01)) for _ in range(20)], threads=2)
    flight.run()
    gc.collect()
    threads = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else None
    for _ in range(6):
        flight.run()
    gc.collect()
    if threads is not None:
        assert len(os.listdir("/proc/self/task")) <= threads


def test_the_batch_rows_step_as_mujocos_own_batch_and_outlive_it() -> None:
    """MjBatch (MuJoCo's mjBatch through its C API): reset and steps bit for bit those of mujoco.batch.Batch; the
    state fields as live views (xfrc_applied per body); a derived field refused; the rows alive while viewed."""
    import gc
    import weakref

    from mujoco.batch import Batch

    from hexarotor.engine.mjbatch import MjBatch

    model = build_simulation(BASE).model
    ours, theirs = MjBatch(model, 5, 2), Batch(model, 5, 2)
    ours.reset()
    theirs.reset(stage=0)
    controls = np.linspace(1.0, 6.0, 5 * model.nu).reshape(5, model.nu)
    for batch in (ours, theirs):
        batch.bind("ctrl")[:] = controls
        batch.bind("qfrc_applied")[:, 3] = 0.01
        batch.bind("xfrc_applied")[:, 1, 2] = 2.0
    ours.step(3)
    theirs.step(nstep=3)
    for name in ("qpos", "qvel", "act", "time"):
        assert np.array_equal(ours.bind(name), theirs.bind(name)), name
    assert not np.array_equal(ours.bind("qpos"), np.zeros_like(ours.bind("qpos")))
    assert ours.bind("xfrc_applied").shape == (5, model.nbody, 6)
    with pytest.raises(ValueError, match="only the state fields"):
        ours.bind("xpos")
    qpos = ours.bind("qpos")
    expected = qpos.copy()
    owner = weakref.ref(ours._owner)
    del ours
    gc.collect()
    assert np.array_equal(qpos, expected) and owner() is not None  # the rows are alive while viewed
    del qpos
    gc.collect()
    assert owner() is None  # and freed with the last view
