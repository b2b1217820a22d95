"""Local averaging between SPH fluid particles (f) and DEM solid particles (p): the pair sums of
the coupling step (PAPER.md §1 eqs. 18, 21; §5 eqs. 47–48) and the class that binds them to a
grid and a kernel.

Both sets live on one `sph.cell_list.Grid` built for interaction radius 2 h_c (h_c = coupling
smoothing length) with one `CellList` per set.  The kernel is `sph.kernels.Kernel(name, dim, h_c)`:
W(r) = w_scale·f(q), ∇_i W_ij = f_scale·dfq(q)·(x_i − x_j), q = r/h_c < 2; periodic axes use the
minimum image through the grid's `period` (as sph/pair_loops.py).

The solid–fluid pairs within 2 h_c are found once per coupling step, from the solids' side
(`fill_pairs`: one thread per solid, a row of slots per solid holding its fluid neighbours and
f(q) in cell order), and every sum of the step runs over that list:

- `voidage_from_pairs`  ε_f at fluid particles from the solids' volumes (eq. 18);
- `sample_from_pairs`   at each solid: the Shepard denominator S_p, ε_p and ū_f (eq. 21) and the
                        fluid pressure gradient ∇p (for buoyancy);
- `spread_from_pairs`   the fluid's share of the impulses the solids received (eqs. 47–48), with
                        the same weights V_f W_fp / S_p, so the exchange conserves momentum to
                        round-off.
Only fluid particles within reach of a solid are touched, so the cost scales with the solids,
not with the fluid (the gather over every fluid particle this replaced was most of the coupling
time of the two-phase dam break).  The two fluid-side sums are scatters taken serially in the
list's order and the solid-side ones are one thread per solid, so no result depends on the thread
count.
"""
import math

import numba
import numpy as np

from sph.cell_list import cell_coords, neighbour_row
from sph.jit import driver, kernel, serial, specialise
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
def fill_pairs(xs, cell_s, xf, start_f, order_f, xw, vol_w, start_w, order_w, ncell, periodic, split, row_offsets,
               parts, period, h, w_scale, kf, counts, pair_f, pair_w, wall_s):
    """Row p of the pair list, slots p·cap .. p·cap + counts[p] (cap = pair_f.size / N_s): the
    fluid neighbours j of solid p within 2 h (pair_f) and the kernel shape f(q), q = |x_p − x_j|/h
    (pair_w, dimensionless: W = w_scale f), in cell order.  counts[p] is the number of neighbours
    even where it exceeds cap (then only cap are stored and the caller must grow the rows).
    In the same pass over the neighbour cells: wall_s[p] = Σ_w V_w W_pw over the boundary
    particles w (volumes vol_w [m^d], cell list start_w, order_w on the same grid): the share of
    the kernel support walls fill (wet_fraction_of_open_support).  Returns max_p counts[p]."""
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    p0, p1, p2 = period[0], period[1], period[2]
    cap = pair_f.size // xs.shape[0]
    for p in numba.prange(xs.shape[0]):
        slot = p * cap
        end = slot + cap
        n = 0
        ws = 0.0
        xp0, xp1, xp2 = position(xs, p)
        q0, q1, ql = cell_coords(cell_s[p], ncell)
        for s in range(row_offsets.shape[0] * parts):
            c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts)
            if c < 0:
                continue
            for k in range(start_f[c], start_f[c1]):
                j = order_f[k]
                d0, d1, d2, r2 = separation_from(xp0, xp1, xp2, xf, j, p0, p1, p2)
                if r2 < support2:
                    if slot < end:
                        pair_f[slot] = j
                        pair_w[slot] = kf(math.sqrt(r2) * inv_h)
                        slot += 1
                    n += 1
            for k in range(start_w[c], start_w[c1]):
                j = order_w[k]
                d0, d1, d2, r2 = separation_from(xp0, xp1, xp2, xw, j, p0, p1, p2)
                if r2 < support2:
                    ws += vol_w[j] * kf(math.sqrt(r2) * inv_h)
        counts[p] = n
        wall_s[p] = w_scale * ws
    most = 0
    for p in range(xs.shape[0]):
        most = max(most, counts[p])
    return most


@serial
def voidage_from_pairs(order_s, counts, pair_f, pair_w, vol_s, w_scale, eps_min, eps_f):
    """eps_f[i] = ε_i = clip(1 − Σ_p V_p W(x_i − x_p, h_c), ε_min, 1) (eq. 18, dimensionless) for
    every fluid particle (1 where no solid is in reach), summed over the pair list (vol_s = V_p
    [m^d]: volume in 3D, area per unit thickness in 2D).  eps_f holds Σ V_p W while summing.
    The solids are taken in cell order (order_s of their cell list), so each fluid particle
    adds its terms in the order a gather over its neighbour cells would."""
    eps_f[:] = 0.0
    cap = pair_f.size // max(counts.size, 1)
    for t in range(order_s.size):
        p = order_s[t]
        vs = vol_s[p] * w_scale
        for k in range(p * cap, p * cap + counts[p]):
            eps_f[pair_f[k]] += vs * pair_w[k]
    for i in range(eps_f.size):
        eps_f[i] = voidage_from_solid_sum(eps_f[i], eps_min)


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


@kernel
def fallback_gradient(xp0, xp1, xp2, k0, k1, pair_f, xf, vol_f, p_f, p_ref, pbar, p0, p1, p2, h, f_scale, kdfq,
                      dim):
    """The kernel-gradient estimate of ∇p at a solid with too few fluid neighbours for the
    least-squares fit (sample_from_pairs), over its pair-list slots k0 .. k1:
    Σ_f V_f (p_f − p̄) ∇_p W_pf / s_p, s_p = gradient_normalisation(−(1/d) Σ_f V_f (x_p − x_f)·∇_p W_pf)
    [Pa/m]; p̄ relative to p_ref."""
    inv_h = 1.0 / h
    gp0 = 0.0         # Σ V (p_f − p_ref) ∇W
    gp1 = 0.0
    gp2 = 0.0
    g0 = 0.0          # Σ V ∇W
    g1 = 0.0
    g2 = 0.0
    sr = 0.0          # Σ V (x_p − x_f)·∇W
    for k in range(k0, k1):
        j = pair_f[k]
        d0, d1, d2, r2 = separation_from(xp0, xp1, xp2, xf, j, p0, p1, p2)
        vg = vol_f[j] * f_scale * kdfq(math.sqrt(r2) * inv_h)      # V_f ∇_p W_pf = vg · (x_p − x_f)
        dp = p_f[j] - p_ref
        gp0 += vg * dp * d0
        gp1 += vg * dp * d1
        gp2 += vg * dp * d2
        g0 += vg * d0
        g1 += vg * d1
        g2 += vg * d2
        sr += vg * r2
    inv_s = 1.0 / gradient_normalisation(-sr / dim)
    return (gp0 - pbar * g0) * inv_s, (gp1 - pbar * g1) * inv_s, (gp2 - pbar * g2) * inv_s


@driver
def sample_from_pairs(xs, xf, vf, vol_f, eps_f, p_f, counts, pair_f, pair_w, period, h, w_scale, f_scale, kdfq,
                      wet_s, eps_s, u_s, gradp_s):
    """The fluid seen by each solid p, summed over its row of the pair list (V_f = vol_f =
    m_f/ρ̂_f [m^d], W_pf = w_scale pair_w):
      wet_s[p]   = S_p = Σ_f V_f W_pf  (Shepard denominator: ≈ 1 inside the fluid, 0 out of reach)
      eps_s[p]   = ε_p = Σ_f V_f ε_f W_pf / S_p             (eq. 21, dimensionless)
      u_s[p]     = ū_f = Σ_f V_f u_f W_pf / S_p             (eq. 21, m/s)
      gradp_s[p] = ∇p [Pa/m]: the slope G of the kernel-weighted least-squares fit
                   p_f ≈ a + G·(x_f − x_p) (weights V_f W_pf): C G = Σ_f V_f W_pf (x_f − x̄)(p_f − p̄),
                   C = Σ_f V_f W_pf (x_f − x̄)(x_f − x̄)ᵀ, x̄, p̄ the Shepard means.  Exact for a
                   linear pressure field wherever C is regular (in the bulk, at a free surface and
                   next to a wall alike; a kernel-gradient sum is off by a few % at points of a
                   lattice that are not symmetry points, which for buoyancy is a spurious force of a
                   few % of the weight).  With fewer neighbours than that (C near singular) a
                   second pass takes the kernel-gradient estimate (fallback_gradient).
    The pressures are summed relative to p_ref = the pressure of the first fluid neighbour met,
    which makes a constant offset cancel exactly rather than to round-off.
    Where S_p = 0 (no fluid in reach): wet 0, ε_p 1, ū_f 0, ∇p 0."""
    n = xs.shape[0]
    dim = xs.shape[1]
    p0, p1, p2 = period[0], period[1], period[2]
    cap = pair_f.size // max(n, 1)
    for p in numba.prange(n):
        ws = 0.0          # Σ V W
        es = 0.0          # Σ V ε W
        u0 = 0.0          # Σ V u W
        u1 = 0.0
        u2 = 0.0
        pw = 0.0          # Σ V (p_f − p_ref) W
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
        k0 = p * cap
        for k in range(k0, k0 + counts[p]):
            j = pair_f[k]
            d0, d1, d2, r2 = separation_from(xp0, xp1, xp2, xf, j, p0, p1, p2)
            if not found:
                p_ref = p_f[j]
                found = True
            vw = vol_f[j] * w_scale * pair_w[k]
            dp = p_f[j] - p_ref
            ws += vw
            es += vw * eps_f[j]
            u0 += vw * vf[j, 0]
            u1 += vw * vf[j, 1]
            if dim == 3:
                u2 += vw * vf[j, 2]
            pw += vw * dp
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
            ok, e0, e1, e2 = least_squares_slope(ws, m0, m1, m2, c00, c01, c02, c11, c12, c22, pw, b0, b1, b2,
                                                 dim)
            if not ok:
                e0, e1, e2 = fallback_gradient(xp0, xp1, xp2, k0, k0 + counts[p], pair_f, xf, vol_f, p_f,
                                               p_ref, pw * inv_ws, p0, p1, p2, h, f_scale, kdfq, dim)
            gradp_s[p, 0] = e0
            gradp_s[p, 1] = e1
            if dim == 3:
                gradp_s[p, 2] = e2
        else:
            eps_s[p] = 1.0
            for d in range(dim):
                u_s[p, d] = 0.0
                gradp_s[p, d] = 0.0


@serial
def spread_from_pairs(order_s, counts, pair_f, pair_w, m_f, vol_f, J_s, wet_s, w_scale, dv_f):
    """dv_f[i] = −Σ_p (V_i W_ip / S_p) J_p / m_i [m/s] (eqs. 47–48 in impulse form): fluid particle
    i takes its kernel-weighted share of the impulse J_p [N s] each solid p received from the fluid
    over the step, summed over the pair list.  S_p = wet_s[p] = Σ_f V_f W_fp is the denominator
    sample_from_pairs computed with the same V_f and W, so Σ_i m_i dv_i = −Σ_p J_p to round-off.
    Solids with S_p = 0 have no row (no fluid in reach, so they got no fluid force).  dv_f is
    overwritten (0 where no solid is in reach)."""
    dim = dv_f.shape[1]
    dv_f[:, :] = 0.0
    cap = pair_f.size // max(counts.size, 1)
    for t in range(order_s.size):                    # solids in cell order (voidage_from_pairs)
        p = order_s[t]
        if wet_s[p] <= 0.0:
            continue
        for k in range(p * cap, p * cap + counts[p]):
            share = w_scale * pair_w[k] / wet_s[p]   # W_ip / S_p [1/m^d]
            i = pair_f[k]
            for d in range(dim):
                dv_f[i, d] += share * J_s[p, d]
    for i in range(dv_f.shape[0]):
        c_i = -vol_f[i] / m_f[i]
        for d in range(dim):
            dv_f[i, d] *= c_i


@serial
def wet_fraction_of_open_support(wet_s, wall_s, out):
    """out[p] = S_p / max(1 − S^w_p, 0.25): the fluid's share of the part of the kernel support
    that walls do not fill (S_p = Σ_f V_f W the fluid's, S^w_p = Σ_w V_w W the walls'; both
    dimensionless).  1 for an immersed solid also where the wall cuts its kernel (a bead on the
    floor has S_p ≈ 0.8), S_p away from walls, and small for a solid with few fluid neighbours
    next to a wall.  The forces scale with min(out, 1); the spreading keeps S_p (it must sum to
    1 over the fluid).  The floor 0.25 keeps a solid pressed into a corner from dividing by ~0."""
    for p in range(wet_s.size):
        out[p] = wet_s[p] / max(1.0 - wall_s[p], 0.25)


@serial
def apply_velocity_change(v_f, dv_f, m_f, J_s, to_dem, from_fluid):
    """v_f += dv_f, and the momentum bookkeeping of the exchange [N s]: to_dem += Σ_p J_p,
    from_fluid += Σ_f m_f dv_f.  Returns the step's residual |Σ J + Σ m dv|_max / Σ|J| (0 without
    impulse), which is round-off when the spreading conserves momentum."""
    dim = v_f.shape[1]
    a = np.zeros(3)
    b = np.zeros(3)
    scale = 0.0
    for p in range(J_s.shape[0]):
        for d in range(dim):
            a[d] += J_s[p, d]
            scale += abs(J_s[p, d])
    for i in range(v_f.shape[0]):
        for d in range(dim):
            v_f[i, d] += dv_f[i, d]
            b[d] += m_f[i] * dv_f[i, d]
    worst = 0.0
    for d in range(dim):
        to_dem[d] += a[d]
        from_fluid[d] += b[d]
        worst = max(worst, abs(a[d] + b[d]))
    return worst / scale if scale > 0.0 else 0.0


class Averaging:
    """The local-averaging sums bound to one Grid and one coupling Kernel (h = h_c).

    `find_pairs(xs, cells_s, xf, cells_f)` builds the solid–fluid pair list for the current
    positions (cell lists `sph.cell_list.CellList` on `grid`, already updated for them); the
    other methods sum over the last list, so call it again whenever a position changes.
    Outputs are caller-owned arrays filled in place."""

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
        self._fill = specialise(fill_pairs, kf=k.f)
        self._sample = specialise(sample_from_pairs, kdfq=k.dfq)
        self.cap = 0                             # pair slots per solid (grown to the largest count)
        self.counts = np.zeros(0, dtype=np.int64)
        self._order_s = np.zeros(0, dtype=np.int32)
        self.wall_support = np.zeros(0)
        self._no_walls = np.zeros(g.ncells + 1, dtype=np.int32)     # an empty wall cell list
        self._pair_f = np.zeros(0, dtype=np.int64)
        self._pair_w = np.zeros(0)

    def _rows(self, ns):
        """The pair arrays as ns rows of `cap` slots (views of the kept buffers)."""
        return self._pair_f[:ns * self.cap], self._pair_w[:ns * self.cap]

    def find_pairs(self, xs, cells_s, xf, cells_f, walls=None):
        """The pair list of solids xs and fluid xf (module docstring): row p holds the fluid
        neighbours of solid p.  Rows have a fixed number of slots, grown by a quarter beyond
        the largest count whenever a solid has more neighbours (then the pass is repeated), so
        memory is about N_s × the most neighbours a solid has × 16 bytes.  walls = (x_w, V_w,
        cells_w) of the boundary particles, or None: `wall_support` is then Σ_w V_w W_pw (0
        without walls)."""
        ns = xs.shape[0]
        if self.counts.size != ns:
            self.counts = np.zeros(ns, dtype=np.int64)
            self.wall_support = np.zeros(ns)
        self._order_s = cells_s.order.copy()        # the fluid-side sums take the solids in cell order
        if ns == 0 or xf.shape[0] == 0:
            self.counts[:] = 0
            self.wall_support[:] = 0.0
            return
        k = self.kernel
        if walls is None:
            xw, vol_w, start_w, order_w = xf[:0], np.zeros(0), self._no_walls, self._no_walls[:0]
        else:
            xw, vol_w, cells_w = walls
            start_w, order_w = cells_w.start, cells_w.order
        while True:
            pf, pw = self._rows(ns)
            most = self._fill(xs, cells_s.cell, xf, cells_f.start, cells_f.order, xw, vol_w, start_w, order_w,
                              *self._grid_args, k.h, k.w_scale, k.f, self.counts, pf, pw, self.wall_support)
            if most <= self.cap:
                return
            self.cap = int(1.25 * most) + 4
            if self._pair_f.size < ns * self.cap:
                self._pair_f = np.zeros(ns * self.cap, dtype=np.int64)
                self._pair_w = np.zeros(ns * self.cap)

    def voidage(self, vol_s, eps_min, eps_f):
        """eps_f (N_f,) <- ε at the fluid particles (eq. 18), 1 out of the solids' reach."""
        pf, pw = self._rows(self.counts.size)
        voidage_from_pairs(self._order_s, self.counts, pf, pw, vol_s, self.kernel.w_scale, float(eps_min), eps_f)
        return eps_f

    def sample(self, xs, xf, vf, vol_f, eps_f, p_f, wet_s, eps_s, u_s, gradp_s):
        """At the solids: wet_s = S_p, eps_s = ε_p, u_s = ū_f (eq. 21), gradp_s = ∇p."""
        k = self.kernel
        pf, pw = self._rows(self.counts.size)
        self._sample(xs, xf, vf, vol_f, eps_f, p_f, self.counts, pf, pw, self.grid.period,
                     k.h, k.w_scale, k.f_scale, k.dfq, wet_s, eps_s, u_s, gradp_s)

    def spread(self, m_f, vol_f, J_s, wet_s, dv_f):
        """dv_f (N_f, dim) <- the fluid's share −(V_f W_fp / S_p) J_p / m_f of the solids'
        impulses (eqs. 47–48), 0 out of the solids' reach; wet_s from `sample` with the same
        volumes."""
        pf, pw = self._rows(self.counts.size)
        spread_from_pairs(self._order_s, self.counts, pf, pw, m_f, vol_f, J_s, wet_s, self.kernel.w_scale, dv_f)
        return dv_f
