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
        short_results, short_logs = fly([scenarios[i]])
        assert same(short_logs[0], logs[i]), i
        # the metrics too: a batch adds its chunks on both threads (195 rows a vehicle, then the last 105 on one)
        assert short_results[0].metrics == results[i].metrics, i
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


def _split(shared, vehicles: int):
    """A SplitKernel on two threads over `vehicles` rows, with a shared kernel of the test's (Python, calling the
    real claim_block)."""
    from hexarotor.engine.parallel import SplitKernel

    ints = np.zeros((vehicles, 3), dtype=np.int64)
    rows = [np.zeros((vehicles, 3)) for _ in range(9)]
    return SplitKernel(None, 2, ints, rows[0], np.zeros(3), *rows[1:9], shared=shared), ints


def test_the_threads_claim_every_block_once_and_a_threads_error_reaches_the_caller() -> None:
    """SplitKernel's threads claim blocks of vehicles until none is left: every vehicle stepped once a step, by
    either thread, the results summed; an exception in the share thread reaches the caller, and both fly on."""
    import threading
    import time

    from hexarotor.engine.claims import claim_block
    from hexarotor.engine.parallel import BLOCK, MIN_SHARE

    main = threading.get_ident()
    claimed = []

    def shared(claim, ticket, size, k, t, dt, ints, *rest):
        n = ints.shape[0]
        result = stepped = 0
        while (block := claim_block(claim, ticket, -(-n // size))) >= 0:
            claimed.append((k, threading.get_ident(), block))
            time.sleep(0.002)  # both threads get blocks
            if k == 1 and threading.get_ident() != main:
                raise FloatingPointError("share thread at step 1")
            ints[block * size:(block + 1) * size, 0] += 1
            result += 1000 + min(size, n - block * size)
            stepped += 1
        return result, stepped

    vehicles = 2 * MIN_SHARE + 5  # the last block short
    split, ints = _split(shared, vehicles)
    blocks = -(-vehicles // BLOCK)
    before = threading.active_count()
    assert split(0, 0.0, 0.001, 0) == 1000 * blocks + vehicles
    assert np.all(ints[:, 0] == 1)
    step0 = [(ident, block) for k, ident, block in claimed if k == 0]
    assert sorted(block for _, block in step0) == list(range(blocks)) and len({i for i, _ in step0}) == 2
    with pytest.raises(FloatingPointError, match="share thread at step 1"):
        split(1, 0.001, 0.001, 1)
    assert split(2, 0.002, 0.001, 2) == 1000 * blocks + vehicles
    split.close()
    assert threading.active_count() == before - 1


def test_a_late_thread_never_steps_a_vehicle_and_an_error_waits_for_the_other_thread() -> None:
    """A share thread that wakes after the caller claimed every block claims nothing, then or at a later step (the
    claim word holds the step's ticket); the caller raising (as a Ctrl-C does) waits until the share thread is done
    with the rows; close() ends the thread."""
    import threading
    import time

    from hexarotor.engine.claims import claim_block

    main = threading.get_ident()
    late, busy, stepped_by, entered = [True], [], [], []

    def until(condition) -> None:
        deadline = time.monotonic() + 5.0
        while not condition() and time.monotonic() < deadline:
            time.sleep(0.001)

    def shared(claim, ticket, size, k, t, dt, ints, *rest):
        n = ints.shape[0]
        mine = threading.get_ident() != main
        if mine:
            entered.append(k)
        elif k == 0:
            until(lambda: 0 in entered)  # the thread has taken step 0's call (not only a later one)
        if mine and late[0]:
            time.sleep(0.05)  # claims after the caller is done with the step, while the next one runs
        result = stepped = 0
        while (block := claim_block(claim, ticket, -(-n // size))) >= 0:
            stepped_by.append((k, mine))
            if mine and not late[0]:
                time.sleep(0.02)
                busy.append(k)
            elif not mine and k == 1:
                time.sleep(0.02)  # 80 ms for the step: the late thread's claims for step 0 come in the middle
            elif not mine and k == 3:
                until(lambda: (3, True) in stepped_by)  # the share thread has claimed a block
                raise KeyboardInterrupt
            ints[block * size:(block + 1) * size, 0] = k
            result += 1
            stepped += 1
        return result, stepped

    split, ints = _split(shared, 64)
    assert split(0, 0.0, 0.001, 0) == 4
    assert split(1, 0.001, 0.001, 1) == 4  # the caller's blocks slow: the thread of step 0 wakes during it
    time.sleep(0.15)  # the thread's late calls of steps 0 and 1 have run
    assert (0, True) not in stepped_by and np.all(ints[:, 0] == 1)  # (its call for step 1 may help with step 1)
    late[0] = False
    assert split(2, 0.002, 0.001, 2) == 4
    with pytest.raises(KeyboardInterrupt):
        split(3, 0.003, 0.001, 3)
    assert 3 in busy  # raised only once the share thread was done with its block
    assert split(4, 0.004, 0.001, 4) == 4 and np.all(ints[:, 0] == 4)
    split.close()
    split.close()
    assert not split.threads[0].thread.is_alive()


def test_two_threads_never_claim_the_same_block() -> None:
    """claim_block's compare-and-swap: two threads claiming a million blocks as fast as they can (numba, no GIL) get
    every block exactly once between them, 10 times over."""
    import threading

    from numba import njit

    from hexarotor.engine.claims import claim_block, claim_word

    @njit(nogil=True)
    def claim_all(claim, ticket, blocks, counts):
        got = 0
        while True:
            block = claim_block(claim, ticket, blocks)
            if block < 0:
                return got
            counts[block] += 1
            got += 1

    claim, blocks = np.zeros(1, dtype=np.int64), 1_000_000
    claim_all(claim, 0, 1, np.zeros(1, dtype=np.int64))  # compiled before the threads start
    both = threading.Barrier(2)
    for ticket in range(1, 11):
        claim[0] = claim_word(ticket)
        mine, theirs = np.zeros(blocks, dtype=np.int64), np.zeros(blocks, dtype=np.int64)
        other = threading.Thread(target=lambda t=ticket, out=theirs: both.wait() or claim_all(claim, t, blocks, out))
        other.start()
        both.wait()
        claim_all(claim, ticket, blocks, mine)
        other.join()
        assert np.all(mine + theirs == 1), ticket
    assert claim_block(claim, 9, blocks) == -1  # another step's ticket claims nothing


def test_a_share_thread_never_answers_for_an_earlier_call() -> None:
    """A call submitted and never waited for, close() before the thread took its call: wait() returns the answer of
    the last call, and close() ends the thread without error."""
    from hexarotor.engine.parallel import _ShareThread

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


def test_a_ctrl_c_at_any_line_of_a_threaded_step_raises_only_once_no_thread_holds_a_block() -> None:
    """KeyboardInterrupt injected (by a tracer) at each line of SplitKernel.run in turn: whichever line it lands on,
    it reaches the caller only once no share thread is inside a claimed block, and close() still ends the threads."""
    import inspect
    import sys
    import threading
    import time

    from hexarotor.engine.claims import claim_block
    from hexarotor.engine.parallel import SplitKernel

    n = 128
    rows = np.zeros((n, 1))
    split = SplitKernel(None, 2, np.zeros((n, 4)), *([rows] * 10), shared=lambda *a: (0, 0))
    busy, lock = [0], threading.Lock()

    def blocks(claim, ticket, size):
        stepped = 0
        while claim_block(claim, ticket, split.blocks) >= 0:
            stepped += 1
            if threading.current_thread() is not threading.main_thread():
                with lock:
                    busy[0] += 1
                time.sleep(0.002)
                with lock:
                    busy[0] -= 1
            else:
                time.sleep(0.001)  # the share thread wakes in time to claim blocks
        return 0, stepped

    lines, first = inspect.getsourcelines(SplitKernel.run)
    # (a line that is only a NOP, as `try:` is, is outside every handler's range, but a signal is never raised there)
    import dis

    nops = {i.positions.lineno for i in dis.get_instructions(SplitKernel.run) if i.opname == "NOP"} - {
        i.positions.lineno for i in dis.get_instructions(SplitKernel.run) if i.opname != "NOP"}
    caught = 0
    for target in sorted(set(range(first + 1, first + len(lines))) - nops):
        fired = []  # one Ctrl-C a call (a second one inside the handler is a case of its own)

        def tracer(frame, event, arg, target=target, fired=fired):
            if frame.f_code is SplitKernel.run.__code__:
                def local(frame, event, arg):
                    if event == "line" and frame.f_lineno == target and not fired:
                        fired.append(target)
                        raise KeyboardInterrupt
                    return local
                return local
            return None

        sys.settrace(tracer)
        try:
            split.run(blocks)
        except KeyboardInterrupt:
            caught += 1
            assert busy[0] == 0, f"raised at line {target - first} of run while a share thread held a block"
        finally:
            sys.settrace(None)
    assert caught >= 5
    closing = threading.Thread(target=split.close)
    closing.start()
    closing.join(timeout=10.0)
    assert not closing.is_alive()
