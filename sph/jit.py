"""One place for numba compilation flags.

Every compiled function in sphdem is decorated here:

- `kernel`: a small pure function on one pair or one particle (physics terms, kernels);
  inlined (numba IR) into the drivers that call it.
- `driver`: a loop over particles (the only place `prange` appears).  Drivers take the physics
  terms as first-class function arguments, so each composition of terms is specialised once per
  process (numba cannot cache a function specialised on another function object).
- `serial`: a compiled helper without threading (counting sort, small reductions); cached.

Environment switches:
- ``SPHDEM_NO_CACHE=1``  compile afresh (no on-disk cache), e.g. to measure cold start;
- ``SPHDEM_SERIAL=1``    compile drivers without ``parallel=True`` (debugging, profiling).
"""
import os

import numba

CACHE = os.environ.get("SPHDEM_NO_CACHE", "0") != "1"
PARALLEL = os.environ.get("SPHDEM_SERIAL", "0") != "1"


def kernel(fn):
    """Compile a pure one-pair / one-particle function, inlined into its callers at numba-IR
    level (measured: an out-of-line call per pair costs ~5x the pair arithmetic)."""
    return numba.njit(cache=CACHE, nogil=True, inline="always")(fn)


def driver(fn):
    """Compile a particle-loop driver (parallel unless SPHDEM_SERIAL=1)."""
    return numba.njit(cache=False, parallel=PARALLEL, nogil=True)(fn)


def cached_driver(fn):
    """Compile a parallel driver that takes no function arguments (cacheable)."""
    return numba.njit(cache=CACHE, parallel=PARALLEL, nogil=True)(fn)


def serial(fn):
    """Compile a serial helper (counting sorts, small reductions)."""
    return numba.njit(cache=CACHE, nogil=True)(fn)
