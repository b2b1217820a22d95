"""Quasi-static loading of bonded structures in the reference DEM: clamps, end loads and a
dynamic-relaxation driver that runs the explicit engine to its static solution (used by the
cantilever and block tests; docs/theory.md, "Cantilever").

All functions take and return particle *ids* (stable under the engine's re-sorting) and write the
engine's arrays through `dem.index(ids)`.  Nothing here is on the per-step path of a scene.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from dem_adapters.reference.engine import FIX_ALL

SQRT3 = math.sqrt(3.0)


def hex_rows(x, radius):
    """Row number (0 at the bottom) of each centre of a 2D hexagonal lattice whose rows are
    √3 R apart (packing.hex_lattice_2d); x is (N, 2)."""
    x = np.asarray(x, float)
    return np.rint((x[:, 1] - x[:, 1].min()) / (SQRT3 * radius)).astype(np.int64)


def row_ends(ids, x, radius, side):
    """Ids of the last (side = "right") or first ("left") particle of every hexagonal row among
    `ids`, whose centres are x (N, 2), ordered by row."""
    rows = hex_rows(x, radius)
    pick = np.argmax if side == "right" else np.argmin
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', not {side!r}")
    out = []
    for r in np.unique(rows):
        members = np.flatnonzero(rows == r)
        out.append(ids[members[pick(x[members, 0])]])
    return np.array(out, dtype=np.int64)


def clamp(dem, ids):
    """Hold every degree of freedom of particles `ids` (velocity and spin kept at zero: FIX_ALL)."""
    rows = dem.index(ids)
    dem.p.fixed[rows] = FIX_ALL
    dem.p.v[rows] = 0.0
    dem.p.w[rows] = 0.0


def apply_load(dem, ids, total):
    """Prescribed load: the force vector `total` [N, per m of thickness in 2D] shared equally by
    particles `ids` (engine array f_applied; it stays on until changed)."""
    rows = dem.index(ids)
    dem.p.f_applied[rows] = np.asarray(total, float) / len(rows)


def work_conjugate_displacement(dem, ids, x0_by_id, direction):
    """Mean displacement of particles `ids` along the unit vector `direction`: the displacement
    whose product with an equally shared load is its work (x0_by_id: start positions by id)."""
    x = dem.by_id("x")
    return float(((x[ids] - x0_by_id[ids]) @ np.asarray(direction, float)).mean())


@dataclass
class Relaxation:
    """Result of relax_static: the probe's final value, its history (one sample per twentieth
    of the period), whether both convergence tests passed, and the work done."""
    value: float
    converged: bool
    periods: float
    steps: int
    change_per_period: float          # |probe(t) - probe(t - T)| / |probe(t)| at the end
    residual_amplitude: float         # max |v| / ω over |probe| at the end
    history: list = field(default_factory=list)


def relax_static(dem, dt, omega, probe, damping="mass", ratio=1.0, tol=1e-4, min_periods=1.0, max_periods=30.0):
    """Run the engine with dt [s] until the structure is at rest under its (constant) loads and
    return the static value of `probe` (a function of dem, e.g. a tip deflection) as a
    Relaxation.

    omega [rad/s] is an estimate of the structure's lowest angular frequency (T = 2π/ω).  The
    static solution does not depend on the damping used to reach it; two are offered:
      - "mass": mass-proportional viscous damping through the engine's implicit drag,
        β_i = 2 ζ ω m_i against a fluid at rest (ζ = `ratio`; 1 damps the lowest mode
        critically and every mode's envelope decays as exp(-ζ ω t));
      - "local": PFC's local damping with α = `ratio` (e.g. 0.7), the engine's local_damping.
    Both are removed again at the end (drag coefficients and local damping restored).
    Converged when, at least min_periods in, the probe changed by less than tol (relative) over
    the last period and the remaining motion is small, max |v| / ω < tol |probe|."""
    if damping not in ("mass", "local"):
        raise ValueError(f"damping must be 'mass' or 'local', not {damping!r}")
    period = 2.0 * math.pi / omega
    chunk = max(1, int(round(period / dt / 20)))
    beta_saved = dem.by_id("beta").copy()
    alpha_saved = dem.local_damping
    if damping == "mass":
        dem.p.beta[:] = 2.0 * ratio * omega * dem.p.mass
        dem.p.u_fluid[:] = 0.0
    else:
        dem.local_damping = ratio
    history = []
    steps0 = dem.step_count
    converged = False
    change = resid = math.inf
    try:
        while True:
            dem.advance(dt, chunk)          # chunk steps of dt in the compiled loop (= step(dt) x chunk)
            value = probe(dem)
            history.append(value)
            done = (dem.step_count - steps0) * dt / period
            if len(history) > 20 and done >= min_periods:
                change = abs(history[-1] - history[-21]) / abs(value)
                free = dem.p.fixed == 0
                resid = float(np.abs(dem.p.v[free]).max()) / omega / abs(value) if free.any() else 0.0
                if change < tol and resid < tol:
                    converged = True
                    break
            if done >= max_periods:
                break
    finally:
        dem.p.beta[:] = beta_saved[dem.p.id]
        dem.local_damping = alpha_saved
    return Relaxation(history[-1], converged, (dem.step_count - steps0) * dt / period, dem.step_count - steps0,
                      change, resid, history)
