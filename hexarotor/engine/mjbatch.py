"""MuJoCo's batch (mjBatch, `mujoco/mjbatch.h`) through its C API: the state rows of many simulations of one model,
and its thread pool, on which the engine runs a compiled function per block of vehicles (`mjb_apply`).

`mujoco.batch.Batch` wraps the same batch but hands out neither its pointer nor `mjb_apply`. With `apply` a whole
control step (the step kernel of a block of vehicles, then their physics) runs on the batch's threads, the caller's
included: no thread of ours, no second hand-over a step, and each block's rows stay in one core's cache between the
kernel and MuJoCo (1-s flights of 256 x500s on two cores: 5.91–6.01 against 6.16–6.34 µs a vehicle-step with the
kernel on threads of ours beside `Batch.step`; docs/architecture.md). The physics inside such a function is what
`Batch.step` does per simulation: load the row into the thread's MjData (`mj_setState`, mjSTATE_INTEGRATION), `mj_step`,
save it back (`mj_getState`) — bit for bit the same.
"""

import ctypes
import functools
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
from numba import cfunc, types

#: A state row: mj_stateSize(m, mjSTATE_INTEGRATION), in mj_getState order (the batch's rows).
STATE_ROW = int(mujoco.mjtState.mjSTATE_INTEGRATION)
#: mjfBatchFunc(const mjModel* m, mjData* d, int sim, void* arg), the pointers as integers (same ABI).
APPLY_SIGNATURE = types.void(types.intp, types.intp, types.int32, types.intp)
#: The state fields `bind` gives, by their MjData names.
STATE_FIELDS = {"qpos": mujoco.mjtState.mjSTATE_QPOS, "qvel": mujoco.mjtState.mjSTATE_QVEL,
                "ctrl": mujoco.mjtState.mjSTATE_CTRL, "qfrc_applied": mujoco.mjtState.mjSTATE_QFRC_APPLIED,
                "xfrc_applied": mujoco.mjtState.mjSTATE_XFRC_APPLIED, "act": mujoco.mjtState.mjSTATE_ACT,
                "time": mujoco.mjtState.mjSTATE_TIME}


_APPLY_FUNCTIONS: dict = {}


def apply_function(function) -> object:
    """`function(model, data, id, argument)` (numba-compilable Python) as the C function mjb_apply calls (its
    `.address`), compiled or loaded from numba's cache at its first use, once a process. (A generated module may
    have been pruned from the cache folder since its import: then it is compiled without a cache.)"""
    compiled = _APPLY_FUNCTIONS.get(function)
    if compiled is None:
        try:
            compiled = cfunc(APPLY_SIGNATURE, nogil=True, cache=True)(function)
        except RuntimeError as error:  # numba's "cannot cache function …: no locator available for file …"
            if "cannot cache" not in str(error):
                raise
            compiled = cfunc(APPLY_SIGNATURE, nogil=True)(function)
        _APPLY_FUNCTIONS[function] = compiled
    return compiled


class _Config(ctypes.Structure):
    _fields_ = [("nthread", ctypes.c_int), ("persistent", ctypes.c_ubyte)]


def _library() -> ctypes.CDLL:
    """libmujoco as the mujoco package loaded it (ctypes releases the GIL during every call)."""
    library = ctypes.CDLL(str(Path(mujoco.__file__).parent / f"libmujoco.so.{mujoco.__version__}"))
    pointer, integer = ctypes.c_void_p, ctypes.c_int
    for name, result, arguments in (
            ("mjb_defaultConfig", None, [ctypes.POINTER(_Config)]),
            ("mjb_makeBatch", pointer, [pointer, integer, ctypes.POINTER(_Config), ctypes.c_char_p, integer]),
            ("mjb_deleteBatch", None, [pointer]),
            ("mjb_nstate", integer, [pointer]),
            ("mjb_nthread", integer, [pointer]),
            ("mjb_state", pointer, [pointer]),
            ("mjb_stateComponent", pointer, [pointer, integer, ctypes.POINTER(integer)]),
            ("mjb_step", integer, [pointer, pointer, integer, integer, integer]),
            ("mjb_forward", integer, [pointer, pointer, integer, integer]),
            ("mjb_reset", integer, [pointer, pointer, integer, pointer, integer]),
            ("mjb_apply", integer, [pointer, pointer, integer, pointer, pointer, integer]),
            ("mjb_status", ctypes.POINTER(integer), [pointer]),
            ("mjb_error", ctypes.c_char_p, [pointer, integer])):
        function = getattr(library, name)
        function.restype, function.argtypes = result, arguments
    return library


_LIBRARY: ctypes.CDLL | None = None


def library() -> ctypes.CDLL:
    """libmujoco's batch functions, typed (loaded once a process)."""
    global _LIBRARY
    if _LIBRARY is None:
        _LIBRARY = _library()
    return _LIBRARY


class SimulationError(RuntimeError):
    """MuJoCo raised an error in some simulations of a batch call (they kept their state from before it)."""


class _Owner:
    """Owns MuJoCo's batch and frees it (with its threads) when the last holder is gone: the MjBatch and every
    array of its rows hold this object, and it holds neither (no cycle, which NumPy arrays would hide from the
    garbage collector)."""

    def __init__(self, library: ctypes.CDLL, batch: int) -> None:
        self.library, self.batch = library, batch

    def __del__(self) -> None:
        if self.batch:
            self.library.mjb_deleteBatch(self.batch)
            self.batch = None


class _Rows:
    """The state rows of a batch as NumPy sees them (`__array_interface__`), holding its owner."""

    def __init__(self, owner: _Owner, address: int, shape: tuple[int, int]) -> None:
        self.owner = owner
        self.__array_interface__ = {"data": (address, False), "shape": shape, "typestr": "<f8", "version": 3}


class MjBatch:
    """`count` simulations of a copy of `model` on `threads` threads (the caller's included), one state row each
    (`state`, (count, nstate), live). MuJoCo's batch is freed once neither this object nor any view of its rows is
    left."""

    def __init__(self, model: mujoco.MjModel, count: int, threads: int) -> None:
        self._library = library()
        config = _Config()
        self._library.mjb_defaultConfig(ctypes.byref(config))
        config.nthread, config.persistent = max(1, int(threads)), 0
        error = ctypes.create_string_buffer(1000)
        batch = self._library.mjb_makeBatch(model._address, int(count), ctypes.byref(config), error, 1000)
        if not batch:
            raise SimulationError(f"MuJoCo could not make a batch of {count}: {error.value.decode()}")
        self._owner = _Owner(self._library, batch)
        self._batch = batch
        self.model = model
        self.count = int(count)
        self.threads = self._library.mjb_nthread(self._batch)
        self.width = self._library.mjb_nstate(self._batch)
        address = self._library.mjb_state(self._batch)
        self._address = address
        # The rows as an array whose base holds the owner: MuJoCo's memory lives as long as any view of it.
        self.state = np.asarray(_Rows(self._owner, address, (self.count, self.width)))

    def offset(self, component: int) -> tuple[int, int]:
        """(column, width) of a state component (one mjtState bit) in a row."""
        size = ctypes.c_int()
        address = self._library.mjb_stateComponent(self._batch, int(component), ctypes.byref(size))
        if not address:
            raise ValueError(f"state component {component} is not part of the batch's rows")
        return (address - self._address) // 8, size.value

    def bind(self, name: str) -> np.ndarray:
        """A live (count, …) view of a state field, shaped as mujoco.batch's (see STATE_FIELDS; time is (count,),
        xfrc_applied (count, nbody, 6))."""
        if name not in STATE_FIELDS:
            raise ValueError(f"a batch's rows hold only the state fields {sorted(STATE_FIELDS)}, not {name!r}")
        column, size = self.offset(STATE_FIELDS[name])
        view = self.state[:, column:column + size]
        if name == "time":
            return view[:, 0]
        return view.reshape(self.count, -1, 6) if name == "xfrc_applied" else view

    def _check(self, failed: int, what: str, calls: int | None = None) -> None:
        """SimulationError if `failed` of the call's `calls` (simulations, or ids of an apply) raised in MuJoCo."""
        if failed:
            status = self._library.mjb_status(self._batch)
            ids = [i for i in range(self.count) if status[i]]
            first = ids[0] if ids else 0
            message = self._library.mjb_error(self._batch, first).decode()
            of = f"{failed} of {self.count} simulations" if calls is None else f"{failed} of its {calls} calls"
            raise SimulationError(f"MuJoCo raised during {what}, in {of} (at simulation {first}: {message})")

    def step(self, substeps: int = 1) -> None:
        """`substeps` mj_step of every simulation."""
        self._check(self._library.mjb_step(self._batch, None, 0, int(substeps), 0), "a step")

    def forward(self) -> None:
        """mj_forward of every simulation."""
        self._check(self._library.mjb_forward(self._batch, None, 0, int(mujoco.mjtStage.mjSTAGE_ACC)), "forward")

    def reset(self) -> None:
        """Every simulation to the model's defaults (no stage computed)."""
        self._check(self._library.mjb_reset(self._batch, None, 0, None, int(mujoco.mjtStage.mjSTAGE_NONE)), "reset")

    def applier(self, ids: np.ndarray, function: int, argument: int, what: str) -> Callable[[], None]:
        """A call of function(model, data, id, argument) — a C function at address `function` — for each of `ids`
        (int32 simulation indices, C-contiguous, kept alive by the call) on the batch's threads, the state not saved
        back (the function writes the rows); `what` names it in MuJoCo's errors. Everything but the call is
        prepared here: a batch makes one a control step. (MuJoCo loads simulation id's row into the thread's MjData
        before each call: a function that writes other rows should be handed ids whose rows are its own.)"""
        if ids.dtype != np.int32 or not ids.flags.c_contiguous or ids.ndim != 1:
            raise ValueError("apply's ids must be a C-contiguous int32 vector")
        if ids.size and not (0 <= ids.min() and ids.max() < self.count):
            raise ValueError(f"apply's ids must be simulation indices below {self.count}")
        call = functools.partial(self._library.mjb_apply, self._batch, ids.ctypes.data, ids.shape[0], function,
                                 argument, 0)
        check = self._check

        calls = ids.shape[0]

        def apply(ids=ids) -> None:
            failed = call()
            if failed:
                check(failed, what, calls)

        return apply
