"""Fluid probes: what a pressure sensor, a wave gauge and a load cell would read in an SPH run
(the MeasureTool quantities DualSPHysics and PySPH users know), from the fluid particles alone.

- Pressure at a point x: the kernel (Shepard) average of the particles' gauge pressure,
      p(x) = Σ_j p_j V_j W(x - x_j) / Σ_j V_j W(x - x_j),   V_j = m_j/ρ̂_j,
  so a sensor on a wall face, whose support the wall cuts in half, still reads the fluid beside
  it; 0 (air) where the kernel sum Σ_j V_j W is below DRY = 0.1, i.e. fewer than a few particles
  at the edge of the support, whose average would be one splash particle's pressure.
- Water level along a line: the kernel sum c(s) = Σ_j V_j W(s - x_j) (≈ 1 inside the fluid,
  ≈ 1/2 at its free surface) sampled every Δx/2 along the line; the level is the highest point
  where c crosses 1/2 (linear interpolation between samples), reported as its coordinate along
  the vertical axis [m]; NaN where the fluid reaches 1/2 nowhere on the line (a dry gauge).
- Force on a wall face (2D): F = ∫ p n ds over a segment, n the face's unit normal pointing out
  of the fluid (into the wall), the pressure probed at points Δx/2 apart (midpoint rule) [N/m:
  per metre of thickness, the columns' unit].

Periodic axes: the neighbours of a probe are searched without the periodic images, so a probe
within 2h of a periodic boundary misses the fluid across it.

Gauge pressure: the solver's pressure minus its background pressure (sph.background_pressure).
Units SI; 2D per metre of thickness.
"""
import math

import numpy as np

import numba

from sph.jit import driver, specialise

DRY = 0.1           # kernel sum below which a pressure probe reads air (0)


@driver
def kernel_sums(points, x, vol, p, kf, h, w_scale, out_c, out_pc):
    """For every probe point k: out_c[k] = Σ_j V_j W(|points_k - x_j|), out_pc[k] = Σ_j p_j V_j W
    over the particles j given (the caller passes those near the probe), W = w_scale kf(r/h)."""
    inv_h = 1.0 / h
    for k in numba.prange(points.shape[0]):
        c = 0.0
        pc = 0.0
        for j in range(x.shape[0]):
            r2 = 0.0
            for d in range(x.shape[1]):
                dd = points[k, d] - x[j, d]
                r2 += dd * dd
            q = math.sqrt(r2) * inv_h
            if q < 2.0:
                w = vol[j] * w_scale * kf(q)
                c += w
                pc += p[j] * w
        out_c[k] = c
        out_pc[k] = pc


class FluidProbes:
    """The probes of a scene (resolved `probes` entries) read from a FluidSolver."""

    def __init__(self, solver, probes):
        self.solver = solver
        self.probes = probes
        k = solver.kernel
        self._sums = specialise(kernel_sums, kf=k.f)
        self._kf = k.f
        dx = solver.cfg.dx
        self.samples = [self._sample_points(pr, 0.5 * dx) for pr in probes]

    def _sample_points(self, pr, spacing):
        if pr["type"] == "pressure":
            return np.asarray(pr["point"], float).reshape(1, -1)
        a, b = np.asarray(pr["start"], float), np.asarray(pr["end"], float)
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / spacing)) + 1)
        if pr["type"] == "force":                      # midpoints of n - 1 equal pieces
            s = (np.arange(n - 1) + 0.5) / (n - 1)
        else:
            s = np.linspace(0.0, 1.0, n)
        return a + s[:, None] * (b - a)

    def _sums_at(self, pts, f):
        s = self.solver
        k = s.kernel
        lo, hi = pts.min(axis=0) - k.support, pts.max(axis=0) + k.support
        near = np.all((f.x >= lo) & (f.x <= hi), axis=1)
        c, pc = np.zeros(pts.shape[0]), np.zeros(pts.shape[0])
        if near.any():
            gauge = f.p[near] - s.cfg.background_pressure
            self._sums(np.ascontiguousarray(pts), np.ascontiguousarray(f.x[near]), np.ascontiguousarray(f.vol[near]),
                       np.ascontiguousarray(gauge), self._kf, k.h, k.w_scale, c, pc)
        return c, pc

    def read(self):
        """The probes' values now: a flat list in the order of columns()."""
        out = []
        up = self.solver.cfg.dim - 1
        # the whole fluid in the solver's order (a distributed run gathers it: the same sums)
        fluid = self.solver.frame_sets()["fluid"]
        for pr, pts in zip(self.probes, self.samples):
            c, pc = self._sums_at(pts, fluid)
            pressure = np.divide(pc, c, out=np.zeros_like(c), where=c >= DRY)
            if pr["type"] == "pressure":
                out.append(float(pressure[0]))
            elif pr["type"] == "level":
                out.append(level_on_line(pts[:, up], c))
            else:
                n = np.asarray(pr["normal"], float)
                n = n / np.linalg.norm(n)
                length = float(np.linalg.norm(np.asarray(pr["end"], float) - np.asarray(pr["start"], float)))
                total = float(pressure.sum()) * length / pts.shape[0]
                out.extend(list(total * n))
        return out

    def columns(self):
        axes = "xyz"[:self.solver.cfg.dim]
        cols = []
        for pr in self.probes:
            if pr["type"] == "pressure":
                cols.append(f"pressure_{pr['name']}_Pa")
            elif pr["type"] == "level":
                cols.append(f"level_{pr['name']}_m")
            else:
                cols += [f"force_{pr['name']}_{a}_N_per_m" for a in axes]      # 2D only
        return cols


def level_on_line(height, c, threshold=0.5):
    """The highest height at which the kernel sum c (sampled at `height`, in order along the line)
    crosses `threshold` from below (going up), linearly interpolated; NaN when c never reaches
    it (a dry gauge).  [m]"""
    order = np.argsort(height)
    z, c = np.asarray(height, float)[order], np.asarray(c, float)[order]
    wet = c >= threshold
    if not wet.any():
        return math.nan
    top = int(np.flatnonzero(wet)[-1])
    if top == z.size - 1:
        return float(z[-1])
    c0, c1 = c[top], c[top + 1]
    return float(z[top] + (c0 - threshold) / (c0 - c1) * (z[top + 1] - z[top]))
