"""The DEM engine: state, contact laws, neighbour lists, the step loop. No knowledge of soil tests."""

import numba

# The engine launches a few parallel regions per time step; OpenMP starts one in about 2 µs, TBB
# in about 15 µs on two threads, which would cost several per cent of a step. Prefer OpenMP where
# numba has it; the user's own NUMBA_THREADING_LAYER still wins.
if numba.config.THREADING_LAYER == "default":
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]

from .kernels import FASTMATH  # noqa: E402  (the floating-point rules of every kernel, for kernels outside the engine)

__all__ = ["FASTMATH"]
