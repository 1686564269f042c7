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
    """A thread that runs one share's kernel call whenever it is handed one: two locks, one to start it and one to
    say it is done (a lock's hand-over costs a fraction of a ThreadPoolExecutor's Future and queue; measured)."""

    def __init__(self, call) -> None:
        self.call, self.arguments, self.result, self.error = call, None, 0, None
        self.start, self.done = threading.Lock(), threading.Lock()
        self.start.acquire()
        self.done.acquire()
        self.thread = threading.Thread(target=self._loop, name="hexarotor-share", daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while True:
            self.start.acquire()
            if self.arguments is None:
                return
            try:
                self.result = self.call(*self.arguments)
            except BaseException as error:  # handed back to the caller's thread
                self.error = error
            self.done.release()

    def submit(self, *arguments) -> None:
        self.arguments = arguments
        self.start.release()

    def wait(self) -> int:
        self.done.acquire()
        if self.error is not None:
            error, self.error = self.error, None
            raise error
        return self.result

    def close(self) -> None:
        self.arguments = None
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
        result = self._call(self.parts[0], k, t, dt, slot)
        for thread in self.threads:
            result += thread.wait()
        return result

    def _call(self, part, k: int, t: float, dt: float, slot: int) -> int:
        ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, noise, events = part
        return self.kernel(k, t, dt, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, slot, noise, events)

    def close(self) -> None:
        """End the share threads (after the flight)."""
        for thread in self.threads:
            thread.close()
