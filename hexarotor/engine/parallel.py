"""The step kernel of a batch on several threads at once, the vehicles claimed in blocks by whichever thread is free.

MuJoCo's `Batch.step` steps the vehicles on all of the batch's threads, but the step kernel (sense → … → log row)
is one numba call: on its own it would leave every core but one idle for ≈1 µs a vehicle at every control step. The
kernel releases the GIL (`nogil`) and each vehicle reads and writes only its own rows, so threads can step
different vehicles at once: the results are bit for bit those of one call, whatever the number of threads and
whichever thread steps a vehicle. The vehicles are not split in fixed shares: a thread woken for a step starts
≈40 µs late on a shared machine (measured), and is sometimes preempted, so the calling thread would wait for it.
Instead every thread claims blocks of BLOCK vehicles one at a time (hexarotor.engine.claims) until none is left;
the caller waits only for the threads that claimed a block.
"""

import threading
import time

import numpy as np

from hexarotor.engine.claims import block_count, claim_word

#: Fewest vehicles a share gets: below this, handing a share to another thread (≈20 µs) costs more than it saves.
MIN_SHARE = 32
#: Vehicles a thread claims at once (≈20 µs of kernel): small enough to balance the threads, large enough that
#: claiming costs nothing.
BLOCK = 16
#: Longest wait (s) for a share thread after an error or a Ctrl-C in the caller: a thread holds a block for
#: ≈20 µs, so this only bounds the wait for one that never got its call (a Ctrl-C inside its hand-over).
ERROR_WAIT = 10.0


def shares(vehicles: int, threads: int) -> list[slice]:
    """Contiguous slices of `vehicles` for at most `threads` threads, none smaller than MIN_SHARE (one slice of all
    when the batch is too small to split)."""
    count = max(1, min(threads, vehicles // MIN_SHARE))
    bounds = [vehicles * i // count for i in range(count + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(count)]


class _ShareThread:
    """A thread that runs one share's kernel call whenever it is handed one, woken and answered through two
    semaphores (in a 256-vehicle batch as fast as a ThreadPoolExecutor's futures, interleaved A/B). Each call
    carries a ticket: an answer to an earlier call whose wait was interrupted is dropped, never taken for the current
    one, and a call is run once however often its semaphore was released."""

    def __init__(self, call) -> None:
        self.call = call
        self.work: tuple | None = None  # (ticket, arguments); None ends the thread
        self.answer: tuple = (0, 0, None)  # (ticket, result, error)
        self.ticket = 0
        self.start, self.done = threading.Semaphore(0), threading.Semaphore(0)
        self.thread = threading.Thread(target=self._loop, name="hexarotor-share", daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        ran = 0
        while True:
            self.start.acquire()
            work = self.work
            if work is None:
                return
            ticket, arguments = work
            if ticket == ran:  # released again for a call already run (the caller was interrupted): nothing to do
                continue
            ran = ticket
            try:
                self.answer = (ticket, self.call(*arguments), None)
            except BaseException as error:  # handed back to the caller's thread
                self.answer = (ticket, 0, error)
            self.done.release()

    def submit(self, *arguments) -> None:
        self.ticket += 1
        self.work = (self.ticket, arguments)
        self.start.release()

    def wait(self, timeout: float | None = None):
        """The result of the last call submitted (its exception raised here); None if `timeout` (s) passes first."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if not self.done.acquire(timeout=None if deadline is None else max(0.0, deadline - time.monotonic())):
                return None
            ticket, result, error = self.answer
            if ticket == self.ticket:
                break
        if error is not None:
            raise error
        return result

    def close(self) -> None:
        """End the thread once its current call, if any, has returned. (Released until it has ended: a Ctrl-C
        inside an earlier release, which is Python code, can leave a stale waiter that takes one wake-up.)"""
        self.work = None
        while self.thread.is_alive():
            self.start.release()
            self.thread.join(timeout=0.05)


class SplitKernel:
    """`step_batch(k, t, dt, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, slot, noise, events)` of the
    engine over all vehicles, on `threads` threads when the batch is large enough (hexarotor.engine.parallel.shares):
    `shared` (the generated module's `step_shared`) claims blocks of vehicles on the calling thread and on each
    share thread at once. The per-vehicle arrays are fixed at construction; each call passes only the step.
    `run()` runs any function that claims blocks the same way (the metrics' accumulation). `close()` ends the
    threads."""

    def __init__(self, kernel, threads: int, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, noise,
                 events, shared=None) -> None:
        self.kernel = kernel
        self.shared = shared
        self.rows = (ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk)
        self.noise, self.events = noise, events
        self.blocks = block_count(ints.shape[0], BLOCK)  # as the claiming functions count them
        self.claim = np.zeros(1, dtype=np.int64)
        self.ticket = 0
        count = len(shares(ints.shape[0], threads)) if shared is not None else 1
        self.threads = [_ShareThread(self._share) for _ in range(count - 1)]

    def __call__(self, k: int, t: float, dt: float, slot: int) -> int:
        """Step k of every vehicle; returns what one call over all vehicles returns (events · ACTIVE_BASE +
        active)."""
        if not self.threads:
            return self.kernel(k, t, dt, *self.rows, slot, self.noise, self.events)
        return self.run(self.shared, k, t, dt, *self.rows, slot, self.noise, self.events)

    def run(self, function, *arguments) -> int:
        """`function(claim, ticket, BLOCK, *arguments)` — a numba function that claims blocks of the vehicles with
        hexarotor.engine.claims.claim_block and returns (its result, its blocks) — on the calling thread and on
        each share thread at once; returns the results summed, once every block is done."""
        self.ticket += 1
        ticket = self.ticket
        failure = None
        try:
            self.claim[0] = claim_word(ticket)
            for thread in self.threads:
                thread.submit(ticket, function, arguments)
            result, stepped = self._share(ticket, function, arguments)
            if stepped == self.blocks:  # the threads woke too late to claim a block: nothing to wait for
                return result
            for thread in self.threads:  # every block done before the caller goes on: none still writes the rows
                try:
                    result += thread.wait()[0]
                except Exception as error:
                    failure = failure or error
        except BaseException:  # (a Ctrl-C included, wherever it lands) raised once no thread steps a vehicle
            self.claim[0] = 0  # no block of this step is claimed any more
            for thread in self.threads:
                work = thread.work
                # handed this step, and not yet answered it (its answer is in once answer holds its ticket)
                if work is not None and work[1][0] == ticket and thread.answer[0] != thread.ticket:
                    try:
                        thread.wait(timeout=ERROR_WAIT)
                    except Exception:
                        pass
            raise
        if failure is not None:
            raise failure
        return result

    def _share(self, ticket: int, function, arguments: tuple) -> tuple[int, int]:
        """The blocks one thread claims and runs: (their result, their count)."""
        return function(self.claim, ticket, BLOCK, *arguments)

    def close(self) -> None:
        """End the share threads (after the flight)."""
        for thread in self.threads:
            thread.close()
