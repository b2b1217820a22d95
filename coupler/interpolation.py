"""Local averaging between SPH fluid particles (f) and DEM solid particles (p): the gather drivers
of the coupling step (PAPER.md §1 eqs. 18, 21; §5 eqs. 47–48) and the class that binds them to a
grid and a kernel.

Both sets live on one `sph.cell_list.Grid` built for interaction radius 2 h_c (h_c = coupling
smoothing length) with one `CellList` per set.  The kernel is `sph.kernels.Kernel(name, dim, h_c)`:
W(r) = w_scale·f(q), ∇_i W_ij = f_scale·dfq(q)·(x_i − x_j), q = r/h_c < 2; periodic axes use the
minimum image through the grid's `period` (as sph/pair_loops.py).

Every driver is a gather: one thread owns one particle and sums over the other set's neighbours,
so there is no scatter and the result does not depend on the thread count.

- `fluid_voidage`   ε_f at fluid particles from the solids' volumes (eq. 18);
- `solid_sampling`  at each solid: the Shepard denominator S_p, ε_p and ū_f (eq. 21) and the
                    fluid pressure gradient ∇p (a normalised SPH gradient, for buoyancy/pressure
                    forces);
- `spread_impulse`  the fluid's share of the impulses the solids received (eqs. 47–48), with the
                    same weights V_f W_fp / S_p, so the exchange conserves momentum to round-off.
"""
import math

import numba
import numpy as np

from sph.cell_list import cell_coords, neighbour_row
from sph.jit import driver, kernel, specialise
from sph.pair_loops import position, separation_from


@kernel
def voidage_from_solid_sum(solid_sum, eps_min):
    """Fluid voidage (eq. 18): ε = clip(1 − Σ_p V_p W(x − x_p, h_c), ε_min, 1) (dimensionless);
    solid_sum = Σ_p V_p W [dimensionless: m^d · 1/m^d]."""
    return min(max(1.0 - solid_sum, eps_min), 1.0)


@kernel
def gradient_normalisation(s):
    """Kernel-gradient normalisation s_p = −(1/d) Σ_f V_f (x_p − x_f)·∇_p W_pf (dimensionless; 1 in
    the bulk), floored at 0.25 so a particle at the free surface, where only part of the kernel is
    filled, does not divide by ~0."""
    return max(s, 0.25)


@driver
def fluid_voidage(xf, cell_f, xs, vol_s, start_s, order_s,
                  ncell, periodic, split, row_offsets, parts, period, h, w_scale, kf, eps_min, eps_f):
    """eps_f[i] = ε_i = clip(1 − Σ_p V_p W(x_i − x_p, h_c), ε_min, 1) (eq. 18, dimensionless) for
    every fluid particle i, gathered over the solids p (vol_s = V_p [m^d]: volume in 3D, area per
    unit thickness in 2D)."""
    n = xf.shape[0]
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    p0, p1, p2 = period[0], period[1], period[2]
    for i in numba.prange(n):
        acc = 0.0
        xi0, xi1, xi2 = position(xf, i)
        q0, q1, ql = cell_coords(cell_f[i], ncell)
        for s in range(row_offsets.shape[0] * parts):
            c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts)
            if c < 0:
                continue
            for k in range(start_s[c], start_s[c1]):
                j = order_s[k]
                d0, d1, d2, r2 = separation_from(xi0, xi1, xi2, xs, j, p0, p1, p2)
                if r2 >= support2:
                    continue
                acc += vol_s[j] * w_scale * kf(math.sqrt(r2) * inv_h)
        eps_f[i] = voidage_from_solid_sum(acc, eps_min)


@kernel
def least_squares_slope(s0, m0, m1, m2, c00, c01, c02, c11, c12, c22, p0, b0, b1, b2, dim):
    """Slope G of the weighted linear fit p ≈ a + G·r from the moments S0 = Σ w, m = Σ w r,
    c = Σ w r rᵀ, P0 = Σ w p, b = Σ w r p: (c − m mᵀ/S0) G = b − m P0/S0 (the covariance
    system).  Returns (ok, G0, G1, G2); ok is False when the covariance is near singular
    (determinant below 1e-6 of (trace/dim)^dim: too few or collinear neighbours)."""
    inv = 1.0 / s0
    a00 = c00 - m0 * m0 * inv
    a01 = c01 - m0 * m1 * inv
    a11 = c11 - m1 * m1 * inv
    r0 = b0 - m0 * p0 * inv
    r1 = b1 - m1 * p0 * inv
    if dim == 2:
        det = a00 * a11 - a01 * a01
        tr = 0.5 * (a00 + a11)
        if tr <= 0.0 or det <= 1e-6 * tr * tr:
            return False, 0.0, 0.0, 0.0
        return True, (a11 * r0 - a01 * r1) / det, (a00 * r1 - a01 * r0) / det, 0.0
    a02 = c02 - m0 * m2 * inv
    a12 = c12 - m1 * m2 * inv
    a22 = c22 - m2 * m2 * inv
    r2 = b2 - m2 * p0 * inv
    k00 = a11 * a22 - a12 * a12
    k01 = a02 * a12 - a01 * a22
    k02 = a01 * a12 - a02 * a11
    det = a00 * k00 + a01 * k01 + a02 * k02
    tr = (a00 + a11 + a22) / 3.0
    if tr <= 0.0 or det <= 1e-6 * tr * tr * tr:
        return False, 0.0, 0.0, 0.0
    k11 = a00 * a22 - a02 * a02
    k12 = a01 * a02 - a00 * a12
    k22 = a00 * a11 - a01 * a01
    return (True, (k00 * r0 + k01 * r1 + k02 * r2) / det, (k01 * r0 + k11 * r1 + k12 * r2) / det,
            (k02 * r0 + k12 * r1 + k22 * r2) / det)


@driver
def solid_sampling(xs, cell_s, xf, vf, vol_f, eps_f, p_f, start_f, order_f,
                   ncell, periodic, split, row_offsets, parts, period, h, w_scale, f_scale, kf, kdfq,
                   wet_s, eps_s, u_s, gradp_s):
    """The fluid seen by each solid p, gathered over its fluid neighbours f (V_f = vol_f = m_f/ρ̂_f
    [m^d]):
      wet_s[p]   = S_p = Σ_f V_f W_pf  (Shepard denominator: ≈ 1 inside the fluid, 0 out of reach)
      eps_s[p]   = ε_p = Σ_f V_f ε_f W_pf / S_p             (eq. 21, dimensionless)
      u_s[p]     = ū_f = Σ_f V_f u_f W_pf / S_p             (eq. 21, m/s)
      gradp_s[p] = ∇p [Pa/m]: the slope G of the kernel-weighted least-squares fit
                   p_f ≈ a + G·(x_f − x_p) (weights V_f W_pf): C G = Σ_f V_f W_pf (x_f − x̄)(p_f − p̄),
                   C = Σ_f V_f W_pf (x_f − x̄)(x_f − x̄)ᵀ, x̄, p̄ the Shepard means.  Exact for a
                   linear pressure field wherever C is regular (in the bulk, at a free surface and
                   next to a wall alike; a kernel-gradient sum is off by a few % at points of a
                   lattice that are not symmetry points, which for buoyancy is a spurious force of a
                   few % of the weight).  With fewer neighbours than that (C near singular) the
                   kernel-gradient estimate Σ_f V_f (p_f − p̄_p) ∇_p W_pf / s_p is used, s_p =
                   max(−(1/d) Σ_f V_f (x_p − x_f)·∇_p W_pf, 0.25).
    The pressures are summed relative to p_ref = the pressure of the first fluid neighbour met,
    which makes a constant offset cancel exactly rather than to round-off.
    Where S_p = 0 (no fluid in reach): wet 0, ε_p 1, ū_f 0, ∇p 0."""
    n = xs.shape[0]
    dim = xs.shape[1]
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    p0, p1, p2 = period[0], period[1], period[2]
    for p in numba.prange(n):
        ws = 0.0          # Σ V W
        es = 0.0          # Σ V ε W
        u0 = 0.0          # Σ V u W
        u1 = 0.0
        u2 = 0.0
        pw = 0.0          # Σ V (p_f − p_ref) W
        gp0 = 0.0         # Σ V (p_f − p_ref) ∇W
        gp1 = 0.0
        gp2 = 0.0
        g0 = 0.0          # Σ V ∇W
        g1 = 0.0
        g2 = 0.0
        sr = 0.0          # Σ V (x_p − x_f)·∇W
        m0 = 0.0          # Σ V W r, r = x_f − x_p (first moments)
        m1 = 0.0
        m2 = 0.0
        c00 = 0.0         # Σ V W r rᵀ (second moments)
        c01 = 0.0
        c02 = 0.0
        c11 = 0.0
        c12 = 0.0
        c22 = 0.0
        b0 = 0.0          # Σ V W r (p_f − p_ref)
        b1 = 0.0
        b2 = 0.0
        p_ref = 0.0
        found = False
        xp0, xp1, xp2 = position(xs, p)
        q0, q1, ql = cell_coords(cell_s[p], ncell)
        for s in range(row_offsets.shape[0] * parts):
            c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts)
            if c < 0:
                continue
            for k in range(start_f[c], start_f[c1]):
                j = order_f[k]
                d0, d1, d2, r2 = separation_from(xp0, xp1, xp2, xf, j, p0, p1, p2)
                if r2 >= support2:
                    continue
                if not found:
                    p_ref = p_f[j]
                    found = True
                q = math.sqrt(r2) * inv_h
                vw = vol_f[j] * w_scale * kf(q)
                vg = vol_f[j] * f_scale * kdfq(q)      # V_f ∇_p W_pf = vg · (x_p − x_f)
                dp = p_f[j] - p_ref
                ws += vw
                es += vw * eps_f[j]
                u0 += vw * vf[j, 0]
                u1 += vw * vf[j, 1]
                if dim == 3:
                    u2 += vw * vf[j, 2]
                pw += vw * dp
                gp0 += vg * dp * d0
                gp1 += vg * dp * d1
                gp2 += vg * dp * d2
                g0 += vg * d0
                g1 += vg * d1
                g2 += vg * d2
                sr += vg * r2
                # r = x_f − x_p = −(d0, d1, d2)
                m0 -= vw * d0
                m1 -= vw * d1
                m2 -= vw * d2
                c00 += vw * d0 * d0
                c01 += vw * d0 * d1
                c02 += vw * d0 * d2
                c11 += vw * d1 * d1
                c12 += vw * d1 * d2
                c22 += vw * d2 * d2
                b0 -= vw * d0 * dp
                b1 -= vw * d1 * dp
                b2 -= vw * d2 * dp
        wet_s[p] = ws
        if ws > 0.0:
            inv_ws = 1.0 / ws
            eps_s[p] = es * inv_ws
            u_s[p, 0] = u0 * inv_ws
            u_s[p, 1] = u1 * inv_ws
            if dim == 3:
                u_s[p, 2] = u2 * inv_ws
            pbar = pw * inv_ws                         # p̄_p − p_ref
            ok, e0, e1, e2 = least_squares_slope(ws, m0, m1, m2, c00, c01, c02, c11, c12, c22, pw, b0, b1, b2,
                                                 dim)
            if not ok:
                inv_s = 1.0 / gradient_normalisation(-sr / dim)
                e0 = (gp0 - pbar * g0) * inv_s
                e1 = (gp1 - pbar * g1) * inv_s
                e2 = (gp2 - pbar * g2) * inv_s
            gradp_s[p, 0] = e0
            gradp_s[p, 1] = e1
            if dim == 3:
                gradp_s[p, 2] = e2
        else:
            eps_s[p] = 1.0
            for d in range(dim):
                u_s[p, d] = 0.0
                gradp_s[p, d] = 0.0


@driver
def spread_impulse(xf, cell_f, m_f, vol_f, xs, J_s, wet_s, start_s, order_s,
                   ncell, periodic, split, row_offsets, parts, period, h, w_scale, kf, dv_f):
    """dv_f[i] = −Σ_p (V_i W_ip / S_p) J_p / m_i [m/s] (eqs. 47–48 in impulse form): fluid particle
    i takes its kernel-weighted share of the impulse J_p [N s] each solid p received from the fluid
    over the step, gathered over the solids.  S_p = wet_s[p] = Σ_f V_f W_fp is the denominator
    solid_sampling computed with the same V_f and W, so Σ_i m_i dv_i = −Σ_p J_p to round-off.
    Solids with S_p = 0 are skipped (no fluid in reach, so they got no fluid force).  dv_f is
    overwritten."""
    n = xf.shape[0]
    dim = xf.shape[1]
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    p0, p1, p2 = period[0], period[1], period[2]
    for i in numba.prange(n):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        xi0, xi1, xi2 = position(xf, i)
        q0, q1, ql = cell_coords(cell_f[i], ncell)
        for s in range(row_offsets.shape[0] * parts):
            c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts)
            if c < 0:
                continue
            for k in range(start_s[c], start_s[c1]):
                j = order_s[k]
                if wet_s[j] <= 0.0:
                    continue
                d0, d1, d2, r2 = separation_from(xi0, xi1, xi2, xs, j, p0, p1, p2)
                if r2 >= support2:
                    continue
                share = w_scale * kf(math.sqrt(r2) * inv_h) / wet_s[j]      # W_ip / S_p [1/m^d]
                a0 += share * J_s[j, 0]
                a1 += share * J_s[j, 1]
                if dim == 3:
                    a2 += share * J_s[j, 2]
        c_i = -vol_f[i] / m_f[i]
        dv_f[i, 0] = c_i * a0
        dv_f[i, 1] = c_i * a1
        if dim == 3:
            dv_f[i, 2] = c_i * a2


class Averaging:
    """The local-averaging drivers bound to one Grid and one coupling Kernel (h = h_c).

    Cell lists are `sph.cell_list.CellList` objects on `grid`, already updated for the positions
    passed (`.cell`, `.start`, `.order`).  Outputs are caller-owned arrays filled in place."""

    def __init__(self, grid, kernel, dim):
        if grid.dim != dim or kernel.dim != dim:
            raise ValueError(f"dimension mismatch: grid {grid.dim}, kernel {kernel.dim}, averaging {dim}")
        if np.any(grid.cell_size * grid.split < kernel.support * (1.0 - 1e-12)):
            raise ValueError(f"grid cells {grid.cell_size} x split {grid.split} are smaller than the coupling "
                             f"support 2 h_c = {kernel.support:.6g} m: neighbours would be missed")
        self.grid, self.kernel, self.dim = grid, kernel, dim
        g = grid
        self._grid_args = (g.ncell, g.periodic, g.split, g.row_offsets, g.parts, g.period)
        k = kernel
        self._voidage = specialise(fluid_voidage, kf=k.f)
        self._sample = specialise(solid_sampling, kf=k.f, kdfq=k.dfq)
        self._spread = specialise(spread_impulse, kf=k.f)

    def voidage(self, xf, cells_f, xs, vol_s, cells_s, eps_min, eps_f):
        """eps_f (N_f,) <- ε at the fluid particles (eq. 18)."""
        if xs.shape[0] == 0:
            eps_f[:] = 1.0
            return eps_f
        k = self.kernel
        self._voidage(xf, cells_f.cell, xs, vol_s, cells_s.start, cells_s.order, *self._grid_args,
                      k.h, k.w_scale, k.f, float(eps_min), eps_f)
        return eps_f

    def sample(self, xs, cells_s, xf, vf, vol_f, eps_f, p_f, cells_f, wet_s, eps_s, u_s, gradp_s):
        """At the solids: wet_s = S_p, eps_s = ε_p, u_s = ū_f (eq. 21), gradp_s = ∇p."""
        k = self.kernel
        self._sample(xs, cells_s.cell, xf, vf, vol_f, eps_f, p_f, cells_f.start, cells_f.order,
                     *self._grid_args, k.h, k.w_scale, k.f_scale, k.f, k.dfq, wet_s, eps_s, u_s, gradp_s)

    def spread(self, xf, cells_f, m_f, vol_f, xs, cells_s, J_s, wet_s, dv_f):
        """dv_f (N_f, dim) <- the fluid's share −(V_f W_fp / S_p) J_p / m_f of the solids'
        impulses (eqs. 47–48); wet_s from `sample` at the same positions and volumes."""
        if xs.shape[0] == 0:
            dv_f[:] = 0.0
            return dv_f
        k = self.kernel
        self._spread(xf, cells_f.cell, m_f, vol_f, xs, J_s, wet_s, cells_s.start, cells_s.order,
                     *self._grid_args, k.h, k.w_scale, k.f, dv_f)
        return dv_f
