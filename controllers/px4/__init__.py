"""PX4's multicopter control loops, computed as PX4 computes them, one module per loop; each names the PX4 file and
release it follows. Plain numba functions on flat arrays (no MuJoCo, no testbed): the replay of a flight log
(hexarotor.px4.replay) and the engine's controller call the same code."""
