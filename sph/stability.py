"""Run-time stability checks: a run that goes wrong stops with a diagnosis, not a NaN.

Checked every step on the fluid: non-finite position, velocity or density; density ρ/ρ0 outside
the allowed band; a particle outside the domain (non-periodic axes); a particle inside the wall
material of a boundary block, past the centres of its outer particle layer (it crossed a wall;
FluidSolver._wall_boxes_at).
"""
import numpy as np

import numba

from sph.jit import cached_driver, kernel, serial

OK, NONFINITE, DENSITY, ESCAPED, CROSSED = 0, 1, 2, 3, 4
REASONS = {
    NONFINITE: "non-finite position, velocity or density",
    DENSITY: "density outside the allowed band",
    ESCAPED: "particle left the domain",
    CROSSED: "particle crossed into a wall",
}


@kernel
def violation(i, x, v, ratio, lo, hi, period, box_lo, box_hi, band_lo, band_hi):
    """The first check fluid particle i fails (OK = 0 if none), with ratio = ρ̂_i/ε_i/ρ0: finite
    x, v and ratio; band_lo ≤ ratio ≤ band_hi; inside the domain on non-periodic axes; outside
    every wall-material box (box_lo, box_hi).  Returns at the first failed check."""
    dim = x.shape[1]
    # finite check without a call per value: any inf or NaN turns the sum of value * 0 into NaN
    probe = ratio * 0.0
    for d in range(dim):
        probe += x[i, d] * 0.0 + v[i, d] * 0.0
    if probe != 0.0:
        return NONFINITE
    if ratio < band_lo or ratio > band_hi:
        return DENSITY
    for d in range(dim):
        if period[d] == 0.0 and (x[i, d] < lo[d] or x[i, d] > hi[d]):
            return ESCAPED
    for b in range(box_lo.shape[0]):
        inside = True
        for d in range(dim):
            if not (box_lo[b, d] < x[i, d] < box_hi[b, d]):
                inside = False
                break
        if inside:
            return CROSSED
    return OK


@cached_driver
def kick_and_check(v, acc, half_dt, x, rhat, eps, rho0, band_lo, band_hi, lo, hi, period, box_lo, box_hi, flags):
    """The step's last kick v += half_dt · a (sph/integrator.py; half_dt = 0: none) and the check
    of the state it leaves, in one parallel pass: flags[i] = violation(i) (0 = fine); returns the
    number of flagged particles.  Why one pass: the check runs every step, and a parallel region
    of its own cost more than its arithmetic on small scenes (a thread wake-up per step); the
    kernel returns at the first failed check (half the time of a loop body carrying a flag through
    every test: 28 against 55 µs on 3200 particles, 1 thread)."""
    n, dim = v.shape
    count = 0
    for i in numba.prange(n):
        if half_dt != 0.0:
            for d in range(dim):
                v[i, d] += half_dt * acc[i, d]
        f = violation(i, x, v, rhat[i] / eps[i] / rho0, lo, hi, period, box_lo, box_hi, band_lo, band_hi)
        flags[i] = f
        if f != OK:
            count += 1
    return count


@serial
def extremes(rho, v, ext, at):
    """ext = [min ρ, max ρ, max |v|²] over the fluid in one pass, at = the rows where each is
    first reached (the run's extremes in summary.json are folded from these every step, so a new
    extreme is located without another pass).  A serial pass after the check
    (kick_check_and_extremes): folding it into
    the parallel check (kick_and_check) measured slower: numba's min/max reductions and per-thread
    chunks both doubled that pass."""
    n, dim = v.shape
    lo, hi, best = np.inf, -np.inf, 0.0
    i_lo = i_hi = i_best = 0
    for i in range(n):
        if rho[i] < lo:
            lo, i_lo = rho[i], i
        if rho[i] > hi:
            hi, i_hi = rho[i], i
        s = 0.0
        for d in range(dim):
            s += v[i, d] * v[i, d]
        if s > best:
            best, i_best = s, i
    ext[0], ext[1], ext[2] = lo, hi, best
    at[0], at[1], at[2] = i_lo, i_hi, i_best


@serial
def kick_check_and_extremes(v, acc, half_dt, x, rhat, eps, rho0, band_lo, band_hi, lo, hi, period, box_lo, box_hi,
                            flags, rho, ext, at):
    """kick_and_check, then `extremes` of the state it leaves (ext, at), in one compiled call:
    the extremes pass runs while ρ and v are still in the cache from the check (measured: the
    same pass called from Python after the step took 16-31 µs on 3200 particles against 7 µs,
    the step's kernels having evicted them).  Returns the number of flagged particles."""
    count = kick_and_check(v, acc, half_dt, x, rhat, eps, rho0, band_lo, band_hi, lo, hi, period, box_lo, box_hi,
                           flags)
    extremes(rho, v, ext, at)
    return count


class InstabilityError(RuntimeError):
    """The run became unstable; `diagnosis` is a dict with the reason, particles, limit, time."""

    def __init__(self, message, diagnosis):
        super().__init__(message)
        self.diagnosis = diagnosis
