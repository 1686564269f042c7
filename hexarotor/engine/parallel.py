"""The step kernel of a batch over contiguous shares of its vehicles, one share per thread.

MuJoCo's `Batch.step` steps the vehicles on all of the batch's threads, but the step kernel (sense → … → log row)
is one numba call: on its own it would leave every core but one idle for ≈1 µs a vehicle at every control step. The
kernel releases the GIL (`nogil`) and each vehicle reads and writes only its own rows, so its shares can run at
once on views of the same arrays: the results are bit for bit those of one call, whatever the number of threads.
"""

from concurrent.futures import ThreadPoolExecutor

from hexarotor.engine.layout import ACTIVE_BASE

#: Fewest vehicles a share gets: below this, handing a share to another thread (≈20 µs) costs more than it saves.
MIN_SHARE = 32


def shares(vehicles: int, threads: int) -> list[slice]:
    """Contiguous slices of `vehicles` for at most `threads` threads, none smaller than MIN_SHARE (one slice of all
    when the batch is too small to split)."""
    count = max(1, min(threads, vehicles // MIN_SHARE))
    bounds = [vehicles * i // count for i in range(count + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(count)]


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
        self.pool = ThreadPoolExecutor(len(self.parts) - 1) if len(self.parts) > 1 else None

    def __call__(self, k: int, t: float, dt: float, slot: int) -> int:
        """Step k of every share; returns what one call over all vehicles returns (events · ACTIVE_BASE + active)."""
        if self.pool is None:
            return self._call(self.parts[0], k, t, dt, slot)
        futures = [self.pool.submit(self._call, part, k, t, dt, slot) for part in self.parts[1:]]
        produced, active = divmod(self._call(self.parts[0], k, t, dt, slot), ACTIVE_BASE)
        for future in futures:
            more, also = divmod(future.result(), ACTIVE_BASE)
            produced, active = produced + more, active + also
        return produced * ACTIVE_BASE + active

    def _call(self, part, k: int, t: float, dt: float, slot: int) -> int:
        ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, noise, events = part
        return self.kernel(k, t, dt, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, slot, noise, events)

    def close(self) -> None:
        """End the share threads (after the flight)."""
        if self.pool is not None:
            self.pool.shutdown(wait=True)
