"""Particle-loop drivers of the reference DEM (the only prange loops here).  Every loop gathers
into the particle it owns: a contact or bond is evaluated from both sides with mirrored
arithmetic (dem_adapters/reference/terms.py), so no particle writes another's row, the result
does not depend on the thread count, and action equals reaction exactly.

Contact histories live in per-particle slots: partner id (>= 0 a particle, -(w+1) wall w) and
the shear spring force on the owner.  Each step reads last step's slots and writes new ones
(double buffer), so a contact that opens forgets its history and a new one starts from zero.
"""
import math

import numba

from dem_adapters.reference.terms import (bond_stresses, bond_update, cross, effective_mass, linear_contact,
                                          rotate_into_plane)
from sph.cell_list import cell_coords, neighbour_row
from sph.pair_loops import position        # row i of an (N, dim) array as 3 components
from sph.jit import cached_driver, kernel


@kernel
def series(a, b):
    """Springs in series, a b / (a + b); 0 if both are 0 (e.g. no shear stiffness)."""
    if a + b <= 0.0:
        return 0.0
    return a * b / (a + b)


@kernel
def find_slot(partner_old, n_old, i, pid):
    """Slot of partner `pid` among particle i's previous contacts, or -1."""
    for s in range(n_old[i]):
        if partner_old[i, s] == pid:
            return s
    return -1


@kernel
def pair_arms(ri, rj, ov, n0, n1, n2):
    """Arms from each centre to the contact point, which sits in the middle of the overlap
    (or of the gap, for a stretched bond): a_i = (r_i - ov/2) n, a_j = -(r_j - ov/2) n."""
    si = ri - 0.5 * ov
    sj = -(rj - 0.5 * ov)
    return si * n0, si * n1, si * n2, sj * n0, sj * n1, sj * n2


@kernel
def contact_velocity(v0, v1, v2, w, i, a0, a1, a2):
    """Velocity of the material point at arm a from particle i's centre: v_i + ω_i × a."""
    c0, c1, c2 = cross(w[i, 0], w[i, 1], w[i, 2], a0, a1, a2)
    return v0 + c0, v1 + c1, v2 + c2


@cached_driver
def contact_forces(x, v, w, radius, mass, pid, kn, ks, beta_n, beta_s, mu,
                   cell, start, order, ncell, periodic, row_offsets, parts,
                   wall_o, wall_e1, wall_e2, wall_len, wall_v, wall_mu,
                   partner_old, shear_old, n_old, partner_new, shear_new, n_new,
                   dt, force, torque, overflow):
    """Linear contacts (eqs. 9–17) of every particle with its neighbours and the walls.
    Pair stiffness: springs in series, kn_i kn_j / (kn_i + kn_j) (a wall is rigid: kn_i);
    friction min(μ_i, μ_j); damping ratio the mean.  Writes force, torque (overwriting) and the
    new contact slots; overflow[i] = 1 if i had more contacts than slots."""
    n = x.shape[0]
    cap = partner_new.shape[1]
    for i in numba.prange(n):
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        nc = 0
        overflow[i] = 0
        xi0, xi1, xi2 = position(x, i)
        vi0, vi1, vi2 = position(v, i)
        ri = radius[i]
        q0, q1, ql = cell_coords(cell[i], ncell)
        for s in range(row_offsets.shape[0] * parts):
            c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, 1, row_offsets, parts)
            if c < 0:
                continue
            for k in range(start[c], start[c1]):
                j = order[k]
                if j == i:
                    continue
                xj0, xj1, xj2 = position(x, j)
                d0 = xj0 - xi0
                d1 = xj1 - xi1
                d2 = xj2 - xi2
                rsum = ri + radius[j]
                dist2 = d0 * d0 + d1 * d1 + d2 * d2
                if dist2 >= rsum * rsum:
                    continue
                if nc == cap:
                    overflow[i] = 1
                    continue
                dist = math.sqrt(dist2)
                ov = rsum - dist
                n0 = d0 / dist
                n1 = d1 / dist
                n2 = d2 / dist
                ai0, ai1, ai2, aj0, aj1, aj2 = pair_arms(ri, radius[j], ov, n0, n1, n2)
                ci0, ci1, ci2 = contact_velocity(vi0, vi1, vi2, w, i, ai0, ai1, ai2)
                vj0, vj1, vj2 = position(v, j)
                cj0, cj1, cj2 = contact_velocity(vj0, vj1, vj2, w, j, aj0, aj1, aj2)
                r0 = ci0 - cj0
                r1 = ci1 - cj1
                r2 = ci2 - cj2
                vn = r0 * n0 + r1 * n1 + r2 * n2
                kn_p = series(kn[i], kn[j])
                ks_p = series(ks[i], ks[j])
                m_eff = effective_mass(mass[i], mass[j])
                beta = 0.5 * (beta_n[i] + beta_n[j])
                beta_t = 0.5 * (beta_s[i] + beta_s[j])
                slot = find_slot(partner_old, n_old, i, pid[j])
                fs0 = 0.0
                fs1 = 0.0
                fs2 = 0.0
                if slot >= 0:
                    fs0, fs1, fs2 = rotate_into_plane(shear_old[i, slot, 0], shear_old[i, slot, 1],
                                                      shear_old[i, slot, 2], n0, n1, n2)
                fn, fs0, fs1, fs2, ft0, ft1, ft2 = linear_contact(
                    ov, vn, r0 - vn * n0, r1 - vn * n1, r2 - vn * n2, fs0, fs1, fs2, kn_p, ks_p,
                    2.0 * beta * math.sqrt(m_eff * kn_p), 2.0 * beta_t * math.sqrt(m_eff * ks_p),
                    min(mu[i], mu[j]), dt)
                F0 = -fn * n0 + ft0
                F1 = -fn * n1 + ft1
                F2 = -fn * n2 + ft2
                f0 += F0
                f1 += F1
                f2 += F2
                m0, m1, m2 = cross(ai0, ai1, ai2, F0, F1, F2)
                t0 += m0
                t1 += m1
                t2 += m2
                partner_new[i, nc] = pid[j]
                shear_new[i, nc, 0] = fs0
                shear_new[i, nc, 1] = fs1
                shear_new[i, nc, 2] = fs2
                nc += 1
        for wl in range(wall_o.shape[0]):
            # closest point of the (finite) wall to the centre
            e0 = xi0 - wall_o[wl, 0]
            e1 = xi1 - wall_o[wl, 1]
            e2 = xi2 - wall_o[wl, 2]
            s1 = e0 * wall_e1[wl, 0] + e1 * wall_e1[wl, 1] + e2 * wall_e1[wl, 2]
            s1 = min(max(s1, -wall_len[wl, 0]), wall_len[wl, 0])
            s2 = e0 * wall_e2[wl, 0] + e1 * wall_e2[wl, 1] + e2 * wall_e2[wl, 2]
            s2 = min(max(s2, -wall_len[wl, 1]), wall_len[wl, 1])
            d0 = wall_o[wl, 0] + s1 * wall_e1[wl, 0] + s2 * wall_e2[wl, 0] - xi0
            d1 = wall_o[wl, 1] + s1 * wall_e1[wl, 1] + s2 * wall_e2[wl, 1] - xi1
            d2 = wall_o[wl, 2] + s1 * wall_e1[wl, 2] + s2 * wall_e2[wl, 2] - xi2
            dist2 = d0 * d0 + d1 * d1 + d2 * d2
            if dist2 >= ri * ri or dist2 == 0.0:
                continue
            if nc == cap:
                overflow[i] = 1
                continue
            dist = math.sqrt(dist2)
            ov = ri - dist
            n0 = d0 / dist
            n1 = d1 / dist
            n2 = d2 / dist
            si = ri - 0.5 * ov
            ci0, ci1, ci2 = contact_velocity(vi0, vi1, vi2, w, i, si * n0, si * n1, si * n2)
            r0 = ci0 - wall_v[wl, 0]
            r1 = ci1 - wall_v[wl, 1]
            r2 = ci2 - wall_v[wl, 2]
            vn = r0 * n0 + r1 * n1 + r2 * n2
            slot = find_slot(partner_old, n_old, i, -(wl + 1))
            fs0 = 0.0
            fs1 = 0.0
            fs2 = 0.0
            if slot >= 0:
                fs0, fs1, fs2 = rotate_into_plane(shear_old[i, slot, 0], shear_old[i, slot, 1],
                                                  shear_old[i, slot, 2], n0, n1, n2)
            fn, fs0, fs1, fs2, ft0, ft1, ft2 = linear_contact(
                ov, vn, r0 - vn * n0, r1 - vn * n1, r2 - vn * n2, fs0, fs1, fs2, kn[i], ks[i],
                2.0 * beta_n[i] * math.sqrt(mass[i] * kn[i]), 2.0 * beta_s[i] * math.sqrt(mass[i] * ks[i]),
                min(mu[i], wall_mu[wl]), dt)
            F0 = -fn * n0 + ft0
            F1 = -fn * n1 + ft1
            F2 = -fn * n2 + ft2
            f0 += F0
            f1 += F1
            f2 += F2
            m0, m1, m2 = cross(si * n0, si * n1, si * n2, F0, F1, F2)
            t0 += m0
            t1 += m1
            t2 += m2
            partner_new[i, nc] = -(wl + 1)
            shear_new[i, nc, 0] = fs0
            shear_new[i, nc, 1] = fs1
            shear_new[i, nc, 2] = fs2
            nc += 1
        n_new[i] = nc
        force[i, 0] = f0
        force[i, 1] = f1
        if x.shape[1] == 3:
            force[i, 2] = f2
        torque[i, 0] = t0
        torque[i, 1] = t1
        torque[i, 2] = t2


@cached_driver
def bond_forces(x, v, w, radius, pid, index_of, bond_partner, bond_fn, bond_fs, bond_m,
                bond_kn, bond_ks, bond_area, bond_inertia, bond_polar, bond_radius,
                sigma_c, tau_c, moment_factor, dt, force, torque, bond_sigma, bond_tau, broken):
    """Linear parallel bonds (eqs. 35–38) of every particle; adds their force and moment.  A bond
    whose tensile stress exceeds sigma_c breaks in tension, else one whose shear stress exceeds
    tau_c breaks in shear (PAPER.md §4); both sides see the same stresses and drop the bond in
    the same step.  broken[i, b] = mode of a bond that broke now (0 otherwise; its force is no
    longer applied and the caller clears bond_partner); returns the number of slots that broke
    (each bond counts twice, once per side)."""
    n, nb = bond_partner.shape
    count = 0
    for i in numba.prange(n):
        xi0, xi1, xi2 = position(x, i)
        vi0, vi1, vi2 = position(v, i)
        ri = radius[i]
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        for b in range(nb):
            broken[i, b] = 0
            if bond_partner[i, b] < 0:
                continue
            j = index_of[bond_partner[i, b]]
            xj0, xj1, xj2 = position(x, j)
            d0 = xj0 - xi0
            d1 = xj1 - xi1
            d2 = xj2 - xi2
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            n0 = d0 / dist
            n1 = d1 / dist
            n2 = d2 / dist
            ov = ri + radius[j] - dist
            ai0, ai1, ai2, aj0, aj1, aj2 = pair_arms(ri, radius[j], ov, n0, n1, n2)
            ci0, ci1, ci2 = contact_velocity(vi0, vi1, vi2, w, i, ai0, ai1, ai2)
            vj0, vj1, vj2 = position(v, j)
            cj0, cj1, cj2 = contact_velocity(vj0, vj1, vj2, w, j, aj0, aj1, aj2)
            r0 = ci0 - cj0
            r1 = ci1 - cj1
            r2 = ci2 - cj2
            vn = r0 * n0 + r1 * n1 + r2 * n2
            fs0, fs1, fs2 = rotate_into_plane(bond_fs[i, b, 0], bond_fs[i, b, 1], bond_fs[i, b, 2], n0, n1, n2)
            fnb, fs0, fs1, fs2, m0, m1, m2 = bond_update(
                bond_fn[i, b], fs0, fs1, fs2, bond_m[i, b, 0], bond_m[i, b, 1], bond_m[i, b, 2],
                vn, r0 - vn * n0, r1 - vn * n1, r2 - vn * n2,
                w[i, 0] - w[j, 0], w[i, 1] - w[j, 1], w[i, 2] - w[j, 2], n0, n1, n2,
                bond_kn[i], bond_ks[i], bond_area[i], bond_inertia[i], bond_polar[i], dt)
            sigma, tau = bond_stresses(fnb, fs0, fs1, fs2, m0, m1, m2, n0, n1, n2, bond_area[i],
                                       bond_inertia[i], bond_polar[i], bond_radius[i], moment_factor)
            bond_sigma[i, b] = sigma
            bond_tau[i, b] = tau
            mode = 0
            if sigma > sigma_c[i]:
                mode = 1
            elif tau > tau_c[i]:
                mode = 2
            if mode > 0:
                # the caller logs the break and clears bond_partner (both sides break now)
                broken[i, b] = mode
                bond_fn[i, b] = 0.0
                for d in range(3):
                    bond_fs[i, b, d] = 0.0
                    bond_m[i, b, d] = 0.0
                count += 1
                continue
            bond_fn[i, b] = fnb
            bond_fs[i, b, 0] = fs0
            bond_fs[i, b, 1] = fs1
            bond_fs[i, b, 2] = fs2
            bond_m[i, b, 0] = m0
            bond_m[i, b, 1] = m1
            bond_m[i, b, 2] = m2
            F0 = fnb * n0 + fs0
            F1 = fnb * n1 + fs1
            F2 = fnb * n2 + fs2
            f0 += F0
            f1 += F1
            f2 += F2
            c0, c1, c2 = cross(ai0, ai1, ai2, F0, F1, F2)
            t0 += c0 + m0
            t1 += c1 + m1
            t2 += c2 + m2
        force[i, 0] += f0
        force[i, 1] += f1
        if x.shape[1] == 3:
            force[i, 2] += f2
        torque[i, 0] += t0
        torque[i, 1] += t1
        torque[i, 2] += t2
    return count


@cached_driver
def kick(v, w, force, torque, mass, inertia, fixed, gravity, f_fluid, f_applied, beta, u_fluid, h, impulse, planar,
         alpha):
    """Half kick of the velocity-form leapfrog: v += h (F/m + g), ω += h T/I [rad/s].  The drag
    β (u_f - v) is taken implicitly, v ← (v + h (F/m + g + β u_f/m)) / (1 + h β/m), so it is
    stable for any β (small particles); impulse += h (f_fluid + β (u_f - v_new)) is what the
    fluid gave; f_applied is a prescribed load.  alpha: PFC's local (non-viscous) damping,
    each component of the unbalanced force reduced by α |F| against the velocity (0: none;
    for quasi-static loading).
    fixed: bit d (1, 2, 4) holds velocity component d, bit 3 (8) the spin, at their current
    values (kinematic supports and grips; 15 = all)."""
    n, dim = v.shape
    for i in numba.prange(n):
        fx = fixed[i]
        inv_m = 1.0 / mass[i]
        denom = 1.0 + h * beta[i] * inv_m
        for d in range(dim):
            if (fx >> d) & 1:
                continue
            fd = force[i, d] + f_fluid[i, d] + f_applied[i, d] + mass[i] * gravity[d]
            if alpha > 0.0 and v[i, d] != 0.0:
                fd -= alpha * abs(fd) * math.copysign(1.0, v[i, d])
            vd = (v[i, d] + h * (fd + beta[i] * u_fluid[i, d]) * inv_m) / denom
            v[i, d] = vd
            impulse[i, d] += h * (f_fluid[i, d] + beta[i] * (u_fluid[i, d] - vd))
        if (fx >> 3) & 1:
            continue
        for d in range(3):
            if planar and d < 2:
                continue
            td = torque[i, d]
            if alpha > 0.0 and w[i, d] != 0.0:
                td -= alpha * abs(td) * math.copysign(1.0, w[i, d])
            w[i, d] += h * td / inertia[i]


@cached_driver
def drift(x, v, dt):
    """x += dt v."""
    n, dim = x.shape
    for i in numba.prange(n):
        for d in range(dim):
            x[i, d] += dt * v[i, d]


@cached_driver
def index_by_id(pid, index_of):
    """index_of[pid[i]] = i (ids are 0 .. N-1)."""
    for i in numba.prange(pid.size):
        index_of[pid[i]] = i


@cached_driver
def stiffness_bound(mass, inertia, radius, kn, ks, n_contacts, bond_partner, bond_kn, bond_ks, bond_area,
                    min_contacts, omega2):
    """omega2[i] = Gershgorin bound on the squared angular frequencies of particle i's springs:
    Σ 2 (k_n + k_s)/m + Σ 2 k_s R²/I over its contacts (at least min_contacts of its own
    stiffness) and bonds [1/s²]; the stable leapfrog step is 2/√max(omega2)."""
    n, nb = bond_partner.shape
    for i in numba.prange(n):
        nc = max(n_contacts[i], min_contacts)
        kt = nc * (kn[i] + ks[i])
        kr = nc * ks[i]
        for b in range(nb):
            if bond_partner[i, b] >= 0:
                kt += bond_area[i] * (bond_kn[i] + bond_ks[i])
                kr += bond_area[i] * bond_ks[i]
        omega2[i] = 2.0 * kt / mass[i] + 2.0 * kr * radius[i] * radius[i] / inertia[i]


@cached_driver
def worst_overlap(x, radius, cell, start, order, ncell, periodic, row_offsets, parts, rel, partner):
    """rel[i] = largest overlap of particle i with another, over the smaller radius (0 if none);
    partner[i] = that particle's row (-1 if none)."""
    n = x.shape[0]
    for i in numba.prange(n):
        best = 0.0
        who = -1
        xi0, xi1, xi2 = position(x, i)
        q0, q1, ql = cell_coords(cell[i], ncell)
        for s in range(row_offsets.shape[0] * parts):
            c, c1 = neighbour_row(q0, q1, ql, s, ncell, periodic, 1, row_offsets, parts)
            if c < 0:
                continue
            for k in range(start[c], start[c1]):
                j = order[k]
                if j == i:
                    continue
                xj0, xj1, xj2 = position(x, j)
                d = math.sqrt((xj0 - xi0) ** 2 + (xj1 - xi1) ** 2 + (xj2 - xi2) ** 2)
                ov = (radius[i] + radius[j] - d) / min(radius[i], radius[j])
                if ov > best:
                    best = ov
                    who = j
        rel[i] = best
        partner[i] = who
