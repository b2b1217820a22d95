"""Pair-loop drivers: the only `prange` loops of the SPH solver.  They hold no physics: each
visits the neighbours of every particle through the cell lists and sums the pair terms it was
given (sph/terms.py, sph/kernels.py): the kernel shape as function arguments (sph.jit.specialise
fixes them so the compiled driver is cached, one per kernel shape), the other terms as their
index in terms.VISCOSITY_TERMS, CLUMP_TERMS, PRESSURE_TERMS, DIFFUSION_TERMS (a branch per pair,
the same for all, so one compiled driver serves every choice).

Continuity and momentum visit each fluid–fluid pair once (the half stencil of
cell_list.half_segment) and add the term to both particles.  The scatter to the partner is
race-free without buffers: the grid's slabs along axis 0 (Grid.slabs) are processed in two
colours, and a particle's half stencil reaches only its own slab and the next, so slabs of one
colour never write the same particle.  Each slab is summed serially in a fixed order, so the
result does not depend on the number of threads.  Fluid–wall pairs and the wall extrapolation
are gathers (the particle being updated owns the sum).

Sets: f = fluid particles (updated), w = fixed/moving boundary ("wall") particles; the walls of
external blocks (structure particles placed by the DEM) also take the reaction, gathered per
wall particle by wall_reaction.
Cell lists: `cell_f` (cell of each fluid particle), `(start_f, order_f)` and `(start_w, order_w)`
on one Grid (`ncell`, `periodic`, `split`, `row_offsets`, `half_offsets`, `parts`, `slabs`: see
cell_list.py) and `period` (three entries, 0 = not periodic).
"""
import math

import numba

from sph.cell_list import cell_coords, half_segment, neighbour_row, slab_groups
from sph.jit import cached_driver, driver, kernel
from sph.terms import (adami_pair, adami_wall_pressure, anticlump_coefficient, continuity_pair, diffusion_choice,
                        momentum_pair, no_slip_velocity, pressure_over_rho2, tait_density, tait_pressure)


@kernel
def position(x, i):
    """(x_i0, x_i1, x_i2) of an (N, dim) array, 0 for the missing third component in 2D."""
    if x.shape[1] == 3:
        return x[i, 0], x[i, 1], x[i, 2]
    return x[i, 0], x[i, 1], 0.0


@kernel
def separation_from(a0, a1, a2, y, j, p0, p1, p2):
    """(a - y_j) with minimum image on periodic axes (period p_k > 0, 0 = not periodic);
    returns (d0, d1, d2, r²).  The periods are scalars so the compiler keeps them in registers
    (an array read inside a loop that also writes arrays is reloaded every iteration)."""
    d0 = a0 - y[j, 0]
    if p0 > 0.0:
        d0 -= p0 * math.floor(d0 / p0 + 0.5)
    d1 = a1 - y[j, 1]
    if p1 > 0.0:
        d1 -= p1 * math.floor(d1 / p1 + 0.5)
    d2 = 0.0
    if y.shape[1] == 3:
        d2 = a2 - y[j, 2]
        if p2 > 0.0:
            d2 -= p2 * math.floor(d2 / p2 + 0.5)
    return d0, d1, d2, d0 * d0 + d1 * d1 + d2 * d2


@kernel
def difference_from(a0, a1, a2, w, j):
    """a - w_j for an (N, dim) array w; third component 0 in 2D."""
    if w.shape[1] == 3:
        return a0 - w[j, 0], a1 - w[j, 1], a2 - w[j, 2]
    return a0 - w[j, 0], a1 - w[j, 1], 0.0


@driver
def continuity_rate(xf, vf, rhat_f, m_f, vol_f, cell_f, start_f, order_f,
                    xw, vw, m_w, start_w, order_w,
                    ncell, periodic, split, row_offsets, half_offsets, parts, slabs, bounds, period, h, f_scale, kdfq,
                    diffusion, diff_coef, rho0, b, inv_gamma, g, eta2, drho, eps_f, rho_f):
    """drho[i] = dρ̂_i/dt [kg/(m^d s)]: eq. 42 over fluid and wall neighbours, plus the chosen
    density-diffusion term among fluid particles (vol_f = m/ρ̂, precomputed).  The diffusion
    smooths the fluid density ρ = ρ̂/ε (rho_f, eps_f = ε), entering dρ̂_i/dt as ε_i D_i: diffusing ρ̂
    itself would fill the dip ε ρ0 that solids make in ρ̂ and raise the pressure next to them
    (measured: fluid pushed out of a ring h_c wide around a settling disc).  With ε = 1 this is
    the plain term, bit for bit.
    Fluid pairs are visited once (half stencil) and added to both particles; see the module
    docstring for why this is race-free and independent of the thread count.  bounds: scratch
    of (number of threads + 1) entries for the per-thread slab groups."""
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    p0, p1, p2 = period[0], period[1], period[2]
    g0, g1, g2 = g[0], g[1], g[2]
    n_seg = 2 + half_offsets.shape[0] * parts
    for colour in range(2):
        slab_groups(start_f, slabs, colour, bounds)
        for grp in numba.prange(bounds.size - 1):
            for t in range(bounds[grp], bounds[grp + 1]):
                sl = colour + 2 * t
                if colour == 0:
                    # first writes to slabs sl and sl + 1 happen here: clear them (no extra pass)
                    for k in range(start_f[slabs[sl]], start_f[slabs[min(sl + 2, slabs.size - 1)]]):
                        drho[order_f[k]] = 0.0
                for k in range(start_f[slabs[sl]], start_f[slabs[sl + 1]]):
                    i = order_f[k]
                    acc = 0.0
                    ci = cell_f[i]
                    xi0, xi1, xi2 = position(xf, i)
                    vi0, vi1, vi2 = position(vf, i)
                    rhat_i = rhat_f[i]
                    eps_i = eps_f[i]
                    rho_i = rho_f[i]
                    m_i = m_f[i]
                    vol_i = vol_f[i]
                    q0, q1, ql = cell_coords(ci, ncell)
                    base = ci - ql
                    for seg in range(n_seg):
                        k_lo, k_hi = half_segment(seg, k, q0, q1, ql, base, start_f, ncell, periodic, split,
                                                  half_offsets, parts)
                        for kk in range(k_lo, k_hi):
                            j = order_f[kk]
                            d0, d1, d2, r2 = separation_from(xi0, xi1, xi2, xf, j, p0, p1, p2)
                            if r2 >= support2:
                                continue
                            fij = f_scale * kdfq(math.sqrt(r2) * inv_h)
                            u0, u1, u2 = difference_from(vi0, vi1, vi2, vf, j)
                            div = fij * (u0 * d0 + u1 * d1 + u2 * d2)
                            gx = g0 * d0 + g1 * d1 + g2 * d2
                            fr2 = fij * r2
                            rho_j = rho_f[j]
                            acc += continuity_pair(m_f[j], div) + eps_i * diffusion_choice(
                                diffusion, rho_i, rho_j, vol_f[j], fr2, r2, gx, diff_coef, rho0, b, inv_gamma, eta2)
                            drho[j] += continuity_pair(m_i, div) + eps_f[j] * diffusion_choice(
                                diffusion, rho_j, rho_i, vol_i, fr2, r2, -gx, diff_coef, rho0, b, inv_gamma, eta2)
                    for s in range(row_offsets.shape[0] * parts):
                        c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts)
                        if c < 0:
                            continue
                        for kk in range(start_w[c], start_w[c1]):
                            j = order_w[kk]
                            d0, d1, d2, r2 = separation_from(xi0, xi1, xi2, xw, j, p0, p1, p2)
                            if r2 >= support2:
                                continue
                            fij = f_scale * kdfq(math.sqrt(r2) * inv_h)
                            u0, u1, u2 = difference_from(vi0, vi1, vi2, vw, j)
                            acc += continuity_pair(m_w[j], fij * (u0 * d0 + u1 * d1 + u2 * d2))
                    drho[i] += acc


@driver
def wall_extrapolation(rows, xw, vw, aw, cell_w, xf, vf, rho_f, p_f, start_f, order_f,
                       ncell, periodic, split, row_offsets, parts, period, h, w_scale, kf, g, rho0, b, inv_gamma,
                       p_w, vfluid_w, wsum_w, rho_w, pr_w, vslip_w, p_back):
    """Adami et al. 2012 boundary state of each wall particle w from its fluid neighbours:
    p_w = [Σ_f p_f W_wf + (g - a_w)·Σ_f ρ_f x_wf W_wf] / Σ_f W_wf    [Pa]
    vfluid_w = Σ_f v_f W_wf / Σ_f W_wf (Shepard-smoothed fluid velocity) [m/s]
    wsum_w = Σ_f W_wf (0 for a wall particle out of reach of any fluid).
    p_w is clipped at 0 (no adhesion).  Then, per wall particle: ρ_w from p_w − p_back by the inverse
    Tait law, pr_w = p_w/ρ_w², and the no-slip velocity vslip_w = 2 v_w - vfluid_w (v_w where
    no fluid is in reach).  Only the wall particles `rows` are computed (all of them in a serial
    run; those within reach of a rank's fluid in a distributed one)."""
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    p0, p1, p2 = period[0], period[1], period[2]
    dim = xw.shape[1]
    for r in numba.prange(rows.size):
        w = rows[r]
        ws = 0.0
        ps = 0.0
        v0 = 0.0
        v1 = 0.0
        v2 = 0.0
        cw = cell_w[w]
        xw0, xw1, xw2 = position(xw, w)
        ga0 = g[0] - aw[w, 0]
        ga1 = g[1] - aw[w, 1]
        ga2 = 0.0
        if dim == 3:
            ga2 = g[2] - aw[w, 2]
        q0, q1, ql = cell_coords(cw, ncell)
        for s in range(row_offsets.shape[0] * parts):
            c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts)
            if c < 0:
                continue
            for k in range(start_f[c], start_f[c1]):
                j = order_f[k]
                d0, d1, d2, r2 = separation_from(xw0, xw1, xw2, xf, j, p0, p1, p2)
                if r2 >= support2:
                    continue
                wwf = w_scale * kf(math.sqrt(r2) * inv_h)
                ws += wwf
                ps += adami_pair(p_f[j], rho_f[j], ga0, ga1, ga2, d0, d1, d2) * wwf
                v0 += vf[j, 0] * wwf
                v1 += vf[j, 1] * wwf
                if dim == 3:
                    v2 += vf[j, 2] * wwf
        wsum_w[w] = ws
        p_w[w] = adami_wall_pressure(ps, ws)
        if ws > 0.0:
            vfluid_w[w, 0] = v0 / ws
            vfluid_w[w, 1] = v1 / ws
            if dim == 3:
                vfluid_w[w, 2] = v2 / ws
        else:
            for d in range(dim):
                vfluid_w[w, d] = 0.0
        rho_w[w] = tait_density(p_w[w] - p_back, rho0, b, inv_gamma)
        pr_w[w] = pressure_over_rho2(p_w[w], rho_w[w])
        for d in range(dim):
            vslip_w[w, d] = no_slip_velocity(vw[w, d], vfluid_w[w, d], ws)


@driver
def momentum_rate(xf, vf, rho_f, m_f, pr_f, mu, cell_f, start_f, order_f,
                  xw, vslip_w, rho_w, m_w, pr_w, start_w, order_w,
                  ncell, periodic, split, row_offsets, half_offsets, parts, slabs, bounds, period, h, f_scale, kf, kdfq,
                  viscosity, clump, inv_f_dp, clump_n, clump_neg, clump_pos,
                  alpha_c_h, eta2, g, ext_acc, acc, n_pairs, rhat_f, pressure):
    """acc[i] = dv_i/dt [m/s²], eq. 43: pressure with the anti-clump term (eq. 45), the chosen
    viscosity (eq. 44 or an option), gravity g and an external acceleration (coupling reactions,
    eq. 47).  Wall particles enter with their extrapolated pressure and, for viscosity, with the
    no-slip velocity vslip_w = 2 v_wall - vfluid_w (Adami et al. 2012).  n_pairs[i] counts the
    neighbours inside the support (for interactions-per-second figures).
    Per-particle inputs precomputed once per step: rho = ρ̂/ε, pr = p/ρ̂² (pair_loops.particle_state);
    rhat_f = ρ̂ and the pressure form `pressure` (terms.PRESSURE_TERMS: density | volume; walls
    enter with ρ̂_w = ρ_w).
    Fluid pairs are visited once: the terms are evaluated per unit neighbour mass (C_ij) and
    a_i += m_j C_ij, a_j -= m_i C_ij, so fluid-fluid momentum is conserved to round-off."""
    dim = xf.shape[1]
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    p0, p1, p2 = period[0], period[1], period[2]
    n_seg = 2 + half_offsets.shape[0] * parts
    for colour in range(2):
        slab_groups(start_f, slabs, colour, bounds)
        for grp in numba.prange(bounds.size - 1):
            for t in range(bounds[grp], bounds[grp + 1]):
                sl = colour + 2 * t
                if colour == 0:
                    # first writes to slabs sl and sl + 1 happen here: clear them (no extra pass)
                    for k in range(start_f[slabs[sl]], start_f[slabs[min(sl + 2, slabs.size - 1)]]):
                        i = order_f[k]
                        for d in range(dim):
                            acc[i, d] = 0.0
                        n_pairs[i] = 0
                for k in range(start_f[slabs[sl]], start_f[slabs[sl + 1]]):
                    i = order_f[k]
                    a0 = g[0] + ext_acc[i, 0]
                    a1 = g[1] + ext_acc[i, 1]
                    a2 = 0.0
                    if dim == 3:
                        a2 = g[2] + ext_acc[i, 2]
                    npair = 0
                    m_i = m_f[i]
                    rho_i = rho_f[i]
                    pr_i = pr_f[i]
                    rhat_i = rhat_f[i]
                    clump_i = anticlump_coefficient(pr_i, clump_neg, clump_pos)
                    ci = cell_f[i]
                    xi0, xi1, xi2 = position(xf, i)
                    vi0, vi1, vi2 = position(vf, i)
                    q0, q1, ql = cell_coords(ci, ncell)
                    base = ci - ql
                    for seg in range(n_seg):
                        k_lo, k_hi = half_segment(seg, k, q0, q1, ql, base, start_f, ncell, periodic, split,
                                                  half_offsets, parts)
                        for kk in range(k_lo, k_hi):
                            j = order_f[kk]
                            d0, d1, d2, r2 = separation_from(xi0, xi1, xi2, xf, j, p0, p1, p2)
                            if r2 >= support2:
                                continue
                            npair += 1
                            n_pairs[j] += 1
                            q = math.sqrt(r2) * inv_h
                            u0, u1, u2 = difference_from(vi0, vi1, vi2, vf, j)
                            cw, cv = momentum_pair(q, r2, u0 * d0 + u1 * d1 + u2 * d2, 1.0, pr_i, pr_f[j], rhat_i,
                                                   rhat_f[j], rho_i, rho_f[j],
                                                   clump_i + anticlump_coefficient(pr_f[j], clump_neg, clump_pos),
                                                   mu, f_scale, kf, kdfq, pressure, viscosity, clump, inv_f_dp,
                                                   clump_n, eta2, alpha_c_h)
                            c0 = cw * d0 + cv * u0
                            c1 = cw * d1 + cv * u1
                            m_j = m_f[j]
                            a0 += m_j * c0
                            a1 += m_j * c1
                            acc[j, 0] -= m_i * c0
                            acc[j, 1] -= m_i * c1
                            if dim == 3:
                                c2 = cw * d2 + cv * u2
                                a2 += m_j * c2
                                acc[j, 2] -= m_i * c2
                    # wall neighbours: gathered over the full stencil (walls take no reaction here)
                    for s in range(row_offsets.shape[0] * parts):
                        c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts)
                        if c < 0:
                            continue
                        for kk in range(start_w[c], start_w[c1]):
                            j = order_w[kk]
                            d0, d1, d2, r2 = separation_from(xi0, xi1, xi2, xw, j, p0, p1, p2)
                            if r2 >= support2:
                                continue
                            npair += 1
                            q = math.sqrt(r2) * inv_h
                            u0, u1, u2 = difference_from(vi0, vi1, vi2, vslip_w, j)
                            cw, cv = momentum_pair(q, r2, u0 * d0 + u1 * d1 + u2 * d2, m_w[j], pr_i, pr_w[j], rhat_i,
                                                   rho_w[j], rho_i, rho_w[j],
                                                   clump_i + anticlump_coefficient(pr_w[j], clump_neg, clump_pos),
                                                   mu, f_scale, kf, kdfq, pressure, viscosity, clump, inv_f_dp,
                                                   clump_n, eta2, alpha_c_h)
                            a0 += cw * d0 + cv * u0
                            a1 += cw * d1 + cv * u1
                            a2 += cw * d2 + cv * u2
                    acc[i, 0] += a0
                    acc[i, 1] += a1
                    if dim == 3:
                        acc[i, 2] += a2
                    n_pairs[i] += npair


@driver
def wall_reaction(ext_wall, ext_radius, xw, vslip_w, rho_w, m_w, pr_w, cell_w,
                  xf, vf, rho_f, m_f, pr_f, mu, start_f, order_f,
                  ncell, periodic, split, row_offsets, parts, period, h, f_scale, kf, kdfq,
                  viscosity, clump, inv_f_dp, clump_n, clump_neg, clump_pos, alpha_c_h, eta2,
                  force, n_inside, rhat_f, pressure):
    """Newton's third law for external ("structure") wall particles (PAPER.md §4): for each
    wall particle w = ext_wall[e], the force of the fluid on it [N, per unit thickness in 2D]
    force[e] = -Σ_i m_i a_(i<-w), where a_(i<-w) is exactly the fluid–wall pair term that
    momentum_rate adds to fluid particle i for neighbour w (pressure with the anti-clump term,
    eqs. 43/45, and the chosen viscosity with vslip_w): the same expressions on the same inputs
    in the same order, so Σ_e force[e] = -Σ_i m_i Σ_w a_(i<-w) up to the order of summation.
    Call it right after momentum_rate (same ρ, p/ρ̂², wall state and velocities).
    n_inside[e] counts the fluid particles closer than ext_radius[e] [m] (must be <= 2h: only
    the kernel stencil is searched).  A gather: each e is written by one thread only."""
    dim = xw.shape[1]
    support2 = 4.0 * h * h
    inv_h = 1.0 / h
    p0, p1, p2 = period[0], period[1], period[2]
    for e in numba.prange(ext_wall.size):
        w = ext_wall[e]
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        count = 0
        rad2 = ext_radius[e] * ext_radius[e]
        m_ww = m_w[w]
        rho_ww = rho_w[w]
        pr_ww = pr_w[w]
        clump_w = anticlump_coefficient(pr_ww, clump_neg, clump_pos)
        xw0, xw1, xw2 = position(xw, w)
        q0, q1, ql = cell_coords(cell_w[w], ncell)
        for s in range(row_offsets.shape[0] * parts):
            c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts)
            if c < 0:
                continue
            for kk in range(start_f[c], start_f[c1]):
                i = order_f[kk]
                xi0, xi1, xi2 = position(xf, i)
                # x_i - x_w exactly as momentum_rate forms it (same operands, same rounding)
                d0, d1, d2, r2 = separation_from(xi0, xi1, xi2, xw, w, p0, p1, p2)
                if r2 < rad2:
                    count += 1
                if r2 >= support2:
                    continue
                q = math.sqrt(r2) * inv_h
                pr_i = pr_f[i]
                vi0, vi1, vi2 = position(vf, i)
                u0, u1, u2 = difference_from(vi0, vi1, vi2, vslip_w, w)
                # the fluid–wall term momentum_rate adds to i, on the same inputs in the same order
                cw, cv = momentum_pair(q, r2, u0 * d0 + u1 * d1 + u2 * d2, m_ww, pr_i, pr_ww, rhat_f[i], rho_ww,
                                       rho_f[i], rho_ww, anticlump_coefficient(pr_i, clump_neg, clump_pos) + clump_w,
                                       mu, f_scale, kf, kdfq, pressure, viscosity, clump, inv_f_dp, clump_n, eta2,
                                       alpha_c_h)
                m_i = m_f[i]
                f0 -= m_i * (cw * d0 + cv * u0)
                f1 -= m_i * (cw * d1 + cv * u1)
                f2 -= m_i * (cw * d2 + cv * u2)
        force[e, 0] = f0
        force[e, 1] = f1
        if dim == 3:
            force[e, 2] = f2
        n_inside[e] = count


# ---------------------------------------------------------------- per-particle drivers
@cached_driver
def particle_state(rhat, drho, dt, eps, m, rho0, b, gamma, p, rho, pr, vol, p_back=0.0, rho_floor=0.0):
    """Advance the density, ρ̂ += dt dρ̂/dt (dt = 0: leave it), then the per-particle quantities
    of the step: p = Tait(ρ̂/ε) + p_back (eq. 46 with an optional background pressure [Pa] for
    flows without a free surface), ρ = ρ̂/ε, pr = p/ρ̂², vol = m/ρ̂ [m^d].
    rho_floor [kg/m^d] > 0 (sph.tension: clip): the fluid density ρ is held at or above it, and ρ̂
    with it (ρ̂ = ε ρ_floor), so the pressure never falls below p(ρ_floor) = 0 — a free-surface
    fluid carries no tension (sph.terms.tension_floor)."""
    for i in numba.prange(rhat.size):
        if dt != 0.0:
            rhat[i] += dt * drho[i]
        rho[i] = rhat[i] / eps[i]
        if rho[i] < rho_floor:
            rho[i] = rho_floor
            rhat[i] = eps[i] * rho_floor
        p[i] = tait_pressure(rho[i], rho0, b, gamma) + p_back
        pr[i] = pressure_over_rho2(p[i], rhat[i])
        vol[i] = m[i] / rhat[i]
