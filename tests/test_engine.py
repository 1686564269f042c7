"""The batched engine: a vehicle's log is bit for bit the one it flies alone, whatever else is in its batch (other
faults, allocators, references, seeds), the batch's size and its thread count; a vehicle that diverges stops on
its own while the others fly on."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import KeepLog, scenario_from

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
    # Two threads: the step kernel runs vehicles 0–127 and 128–255 at once (hexarotor.engine.parallel); one of the
    # second share diverges, which only the kernel's events of that share report.
    scenarios = [replace(variant(i), duration=0.3) for i in range(256)]
    scenarios[200] = replace(scenarios[200], divergence_limit=1e-4)
    results, logs = fly(scenarios, threads=2)
    for i in (0, 5, 30, 128, 255, 200):
        short = fly([scenarios[i]])[1][0]
        assert same(short, logs[i]), i
    assert results[200].status == "diverged" and logs[200].log.data.shape[0] < 300
    assert all(log.log.data.shape[0] == 300 for i, log in enumerate(logs) if i != 200)


def test_the_kernel_shares_cover_the_batch_in_order() -> None:
    from hexarotor.engine.parallel import MIN_SHARE, shares

    for vehicles, threads in ((1, 2), (MIN_SHARE * 2 - 1, 2), (MIN_SHARE * 2, 2), (256, 2), (1000, 3), (256, 64)):
        parts = shares(vehicles, threads)
        covered = [v for part in parts for v in range(vehicles)[part]]
        assert covered == list(range(vehicles)), (vehicles, threads)
        assert len(parts) <= threads and (len(parts) == 1 or all(p.stop - p.start >= MIN_SHARE for p in parts))
    assert len(shares(256, 2)) == 2 and len(shares(MIN_SHARE * 2 - 1, 2)) == 1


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


def test_a_share_thread_hands_back_its_result_and_its_error() -> None:
    """SplitKernel's second share runs on its own thread: its result is added to the first share's, an exception
    it raises reaches the caller, and the thread flies on (and ends at close())."""
    import threading

    from hexarotor.engine.parallel import MIN_SHARE, SplitKernel

    calls = []

    def kernel(k, t, dt, ints, *rest):
        calls.append((threading.get_ident(), ints.shape[0]))
        if k == 1 and ints[0, 0] == 1:
            raise FloatingPointError("share 2 at step 1")
        return int(ints[0, 0]) * 10 + ints.shape[0]

    n = 2 * MIN_SHARE + 1
    ints = np.zeros((n, 2), dtype=np.int64)
    ints[MIN_SHARE:, 0] = 1
    rows = [np.zeros((n, 3)) for _ in range(9)]
    split = SplitKernel(kernel, 2, ints, rows[0], np.zeros(3), *rows[1:6], rows[6], rows[7], rows[8])
    before = threading.active_count()
    assert split(0, 0.0, 0.001, 0) == MIN_SHARE + 10 + MIN_SHARE + 1
    with pytest.raises(FloatingPointError, match="share 2 at step 1"):
        split(1, 0.001, 0.001, 1)
    assert split(2, 0.002, 0.001, 2) == 2 * MIN_SHARE + 11
    assert len({ident for ident, _ in calls}) == 2 and sorted({size for _, size in calls}) == [MIN_SHARE,
                                                                                              MIN_SHARE + 1]
    split.close()
    assert threading.active_count() == before - 1


def test_a_share_thread_never_answers_for_an_earlier_step() -> None:
    """The first share raising while the second still runs (as a Ctrl-C does), a call submitted and never waited
    for, close() before the thread took its call: the next call still returns its own step's result, and close()
    ends the thread without error."""
    import time

    from hexarotor.engine.parallel import MIN_SHARE, SplitKernel, _ShareThread

    finished = []

    def kernel(k, t, dt, ints, *rest):
        if ints[0, 0] == 1:
            time.sleep(0.02)  # the second share is still busy when the first one raises
            finished.append(k)
        elif k == 1:
            raise KeyboardInterrupt
        return 1000 * k + int(ints[0, 0])

    n = 2 * MIN_SHARE
    ints = np.zeros((n, 2), dtype=np.int64)
    ints[MIN_SHARE:, 0] = 1
    rows = [np.zeros((n, 3)) for _ in range(9)]
    split = SplitKernel(kernel, 2, ints, rows[0], np.zeros(3), *rows[1:9])
    assert split(0, 0.0, 0.001, 0) == 1
    with pytest.raises(KeyboardInterrupt):
        split(1, 0.001, 0.001, 1)
    assert finished == [0, 1]  # raised only once the other share was done with the rows
    assert split(2, 0.002, 0.001, 2) == 4001 and split(3, 0.003, 0.001, 3) == 6001
    split.close()

    calls = []
    thread = _ShareThread(lambda step: calls.append(step) or step)
    thread.submit(1)  # never waited for
    thread.submit(2)
    assert thread.wait() == 2
    assert calls in ([1, 2], [2])  # call 1 was taken over by call 2, or run and its answer dropped
    thread.submit(3)
    thread.close()  # before or while it runs call 3
    thread.close()
    assert not thread.thread.is_alive() and calls.count(3) <= 1
