"""The batched engine: many vehicles flown in lockstep, each control step one call that runs the generated step
kernel and then the physics of every vehicle, block by block on MuJoCo's threads.

    layout.py   where everything lives in the per-vehicle rows, generated from the rotor count N
    codegen.py  the generated step kernel (dispatch over the batch's plug-in kernels) and its cache
    mjbatch.py  MuJoCo's batch through its C API: the state rows, its thread pool (mjb_apply)
    frame.py    the step's arrays by address, for the compiled function run on that pool
    flight.py   BatchFlight: binding MuJoCo, the flight loop, chunks to sinks, events, results
"""

from hexarotor.engine.flight import BatchFlight

__all__ = ["BatchFlight"]
