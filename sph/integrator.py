"""Kick-drift-kick time integration (velocity Verlet) for WCSPH.

One step from t^n to t^{n+1} = t^n + Δt, with a^n known:

    v^{n+1/2} = v^n + Δt/2 a^n                         (kick)
    x^{n+1}   = x^n + Δt v^{n+1/2}                      (drift; wrap periodic axes)
    ρ̂^{n+1}  = ρ̂^n + Δt D(x^{n+1}, v^{n+1/2})          (continuity, eq. 42, after the drift)
    a^{n+1}   = A(x^{n+1}, ρ̂^{n+1}, v^{n+1/2})          (momentum, eq. 43)
    v^{n+1}   = v^{n+1/2} + Δt/2 a^{n+1}                 (kick)

Why this scheme: positions and the pressure–velocity pair are updated in the staggered,
symplectic order (ρ̂ from the new positions and the half-step velocity, then the force from the
new density), which keeps the acoustic modes of weak compressibility neutrally stable up to the
CFL limit without the artificial damping a forward or predictor-corrector step needs; it is
second-order for the conservative part and time-reversible for fixed Δt (Verlet), it costs one
neighbour search and two pair loops per step, and the state at the end of a step (x, v, ρ̂, a) is
all a restart needs for a bit-for-bit continuation.  The viscous term sees v^{n+1/2} (first order
in the viscous part, the usual choice in explicit SPH).
"""
import math

import numba

from sph.jit import cached_driver


@cached_driver
def kick_drift(x, v, acc, half_dt, dt, lo, period):
    """v += half_dt · acc, then x += dt · v wrapped on periodic axes (the first two lines of
    the step in one pass over the particles; the last kick is fused with the stability check,
    sph/stability.py kick_and_check)."""
    n, dim = x.shape
    for i in numba.prange(n):
        for d in range(dim):
            v[i, d] += half_dt * acc[i, d]
            xi = x[i, d] + dt * v[i, d]
            if period[d] > 0.0:
                xi = lo[d] + (xi - lo[d]) - period[d] * math.floor((xi - lo[d]) / period[d])
            x[i, d] = xi


@cached_driver
def max_norm(v):
    """max_i |v_i| (no temporaries; 0 for an empty set)."""
    n, dim = v.shape
    best = 0.0
    for i in numba.prange(n):
        s = 0.0
        for d in range(dim):
            s += v[i, d] * v[i, d]
        best = max(best, s)
    return math.sqrt(best)
