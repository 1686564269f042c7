"""The batched engine: many vehicles flown in lockstep, one generated numba call per control step for all of them,
then one physics step.

    layout.py   where everything lives in the per-vehicle rows, generated from the rotor count N
    codegen.py  the generated step kernel (dispatch over the batch's plug-in kernels) and its cache
    flight.py   BatchFlight: binding MuJoCo, the flight loop, chunks to sinks, events, results
"""

from hexarotor.engine.flight import BatchFlight

__all__ = ["BatchFlight"]
