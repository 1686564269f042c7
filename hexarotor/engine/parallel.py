"""The step kernel of a batch over contiguous shares of its vehicles, one share per thread.

MuJoCo's `Batch.step` steps the vehicles on all of the batch's threads, but the step kernel (sense → … → log row)
is one numba call: on its own it would leave every core but one idle for ≈1 µs a vehicle at every control step. The
kernel releases the GIL (`nogil`) and each vehicle reads and writes only its own rows, so its shares can run at
once on views of the same arrays: the results are bit for bit those of one call, whatever the number of threads.
"""

import threading

#: Fewest vehicles a share gets: below this, handing a share to another thread (≈20 µs) costs more than it saves.
MIN_SHARE = 32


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

    def wait(self) -> int:
        """The result of the last call submitted (its exception raised here)."""
        while True:
            self.done.acquire()
            ticket, result, error = self.answer
            if ticket == self.ticket:
                break
        if error is not None:
            raise error
        return result

    def close(self) -> None:
        """End the thread once its current call, if any, has returned."""
        self.work = None
        self.start.release()
        self.thread.join()


class SplitKernel:
    """`step_batch(k, t, dt, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, slot, noise, events)` of the
    engine, called on each share of the vehicles on its own thread (the first share on the calling one). The
    per-vehicle arrays are fixed at construction (their views are taken once); each call passes only the step.
    `close()` ends the threads."""

    def __init__(self, kernel, threads: int, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, noise,
                 events) -> None:
        self.kernel = kernel
        self.parts = [(ints[s], work[s], layout, qpos[s], qvel[s], ctrl[s], xfrc[s], qfrc[s], chunk[s], noise[s],
                       events[s]) for s in shares(ints.shape[0], threads)]
        self.threads = [_ShareThread(self._call) for _ in self.parts[1:]]

    def __call__(self, k: int, t: float, dt: float, slot: int) -> int:
        """Step k of every share; returns what one call over all vehicles returns (events · ACTIVE_BASE + active)."""
        for thread, part in zip(self.threads, self.parts[1:], strict=True):
            thread.submit(part, k, t, dt, slot)
        failure = None
        try:
            result = self._call(self.parts[0], k, t, dt, slot)
        except BaseException as error:  # (a Ctrl-C included) raised once every share is done
            failure, result = error, 0
        for thread in self.threads:  # every share done before the caller goes on: none still writes the rows
            try:
                result += thread.wait()
            except Exception as error:
                failure = failure or error
        if failure is not None:
            raise failure
        return result

    def _call(self, part, k: int, t: float, dt: float, slot: int) -> int:
        ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, noise, events = part
        return self.kernel(k, t, dt, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, slot, noise, events)

    def close(self) -> None:
        """End the share threads (after the flight)."""
        for thread in self.threads:
            thread.close()
