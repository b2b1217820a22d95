"""Particle-loop drivers of the reference DEM (the only prange loops here).

Contacts scatter: each pair of the neighbour list (neighbours.py) is evaluated once, by its
owner, and the force goes to both particles with opposite signs, so action equals reaction
exactly.  The scatter is race-free and its sums are taken in one fixed order for any number of
threads: owners are visited slab by slab in two colours (neighbours.py, "Scatter order"), as in
the SPH pair loops (sph/pair_loops.py).  Walls gather into the particle they act on; each bond
is evaluated once, by its lower-id side, and its partner gathers the exact negatives (bond_forces).

Histories live in per-particle slots: the shear spring of each listed pair in its owner's slot
(updated in place, zeroed while the pair is apart, so a contact that opens forgets it), the
shear spring of each wall contact in a wall slot (wall index + 1, 0 = free), bonds in bond slots.
Units SI; 2D forces, masses and inertias per metre of thickness.
"""
import math
from collections import namedtuple

import numba
import numpy as np

from dem_adapters.base import STRUCTURE
from dem_adapters.reference.terms import (bond_stresses, bond_update, bonded_to, cross, linear_contact,
                                          rotate_into_plane)
from sph.cell_list import cell_coords, neighbour_row, slab_groups
from sph.pair_loops import position        # row i of an (N, dim) array as 3 components
from sph.jit import cached_driver, kernel, serial

TOUCH_TOLERANCE = 1e-6     # stiffness_bound: relative gap below which an unbonded pair counts as a contact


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


@kernel
def wall_point(xi0, xi1, xi2, wall_o, wall_e1, wall_e2, wall_len, wl):
    """Vector from the centre x_i to the closest point of finite wall wl [m] and its length²."""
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
    return d0, d1, d2, d0 * d0 + d1 * d1 + d2 * d2


@kernel
def near_wall(xi0, xi1, xi2, ri, wall_o, wall_n, wl):
    """False if the centre is at least r_i from the plane of wall wl (unit normal wall_n[wl]; 0:
    no plane, always True): the plane distance bounds the distance to the wall from below."""
    h = ((xi0 - wall_o[wl, 0]) * wall_n[wl, 0] + (xi1 - wall_o[wl, 1]) * wall_n[wl, 1]
         + (xi2 - wall_o[wl, 2]) * wall_n[wl, 2])
    return h * h < ri * ri


@kernel
def wall_contact(i, wl, d0, d1, d2, dist2, fs0, fs1, fs2, vi0, vi1, vi2, ri, w, mass, kn, ks,
                 beta_n, beta_s, mu, wall_v, wall_mu, dt, no_pull):
    """Linear contact (eqs. 9–17) of particle i with wall wl (rigid, infinite mass: the particle's
    own stiffness, mass and damping ratio; friction min(μ_i, μ_wall)) at the closest point
    x_i + d, |d|² = dist2 < r_i²; fs: the shear spring carried from the last step [N].
    Returns (force (3) [N], torque (3) [N m], new shear spring (3))."""
    dist = math.sqrt(dist2)
    n0 = d0 / dist
    n1 = d1 / dist
    n2 = d2 / dist
    fs0, fs1, fs2 = rotate_into_plane(fs0, fs1, fs2, d0, d1, d2, dist2)
    ov = ri - dist
    si = ri - 0.5 * ov
    # contact-point velocity relative to the wall: v_i + ω_i × (s_i n) - v_wall
    c0, c1, c2 = cross(w[i, 0], w[i, 1], w[i, 2], n0, n1, n2)
    r0 = vi0 + si * c0 - wall_v[wl, 0]
    r1 = vi1 + si * c1 - wall_v[wl, 1]
    r2 = vi2 + si * c2 - wall_v[wl, 2]
    vn = r0 * n0 + r1 * n1 + r2 * n2
    fn, fs0, fs1, fs2, ft0, ft1, ft2 = linear_contact(
        ov, vn, r0 - vn * n0, r1 - vn * n1, r2 - vn * n2, fs0, fs1, fs2, kn[i], ks[i],
        2.0 * beta_n[i] * math.sqrt(mass[i] * kn[i]), 2.0 * beta_s[i] * math.sqrt(mass[i] * ks[i]),
        min(mu[i], wall_mu[wl]), dt, no_pull)
    F0 = -fn * n0 + ft0
    F1 = -fn * n1 + ft1
    F2 = -fn * n2 + ft2
    m0, m1, m2 = cross(n0, n1, n2, F0, F1, F2)
    return F0, F1, F2, si * m0, si * m1, si * m2, fs0, fs1, fs2


@kernel
def holds_wall(wall_slot, i, wl):
    """True if one of particle i's wall slots holds wall wl's contact."""
    for s in range(wall_slot.shape[1]):
        if wall_slot[i, s] == wl + 1:
            return True
    return False


@kernel
def first_free(wall_slot, i):
    """Particle i's first free wall slot, or -1."""
    for s in range(wall_slot.shape[1]):
        if wall_slot[i, s] == 0:
            return s
    return -1


@kernel
def wall_contacts(i, xi0, xi1, xi2, vi0, vi1, vi2, ri, w, mass, kn, ks, beta_n, beta_s, mu,
                  wall_o, wall_n, wall_e1, wall_e2, wall_len, wall_v, wall_mu, wall_slot, wall_shear, dt, no_pull):
    """Wall contacts of particle i, their shear springs kept in i's wall slots (wall index + 1,
    0 = free): first the contacts it holds (updated, or released when they opened, which forgets
    the history), then new ones (a free slot, zero history).  Returns (force (3) [N], torque (3)
    [N m], contacts, 1 if a new contact found no free slot)."""
    f0 = 0.0
    f1 = 0.0
    f2 = 0.0
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    nc = 0
    full = 0
    for s in range(wall_slot.shape[1]):
        wl = wall_slot[i, s] - 1
        if wl < 0:
            continue
        d0, d1, d2, dist2 = wall_point(xi0, xi1, xi2, wall_o, wall_e1, wall_e2, wall_len, wl)
        if dist2 >= ri * ri or dist2 == 0.0:
            wall_slot[i, s] = 0
            continue
        F0, F1, F2, m0, m1, m2, fs0, fs1, fs2 = wall_contact(
            i, wl, d0, d1, d2, dist2, wall_shear[i, s, 0], wall_shear[i, s, 1], wall_shear[i, s, 2],
            vi0, vi1, vi2, ri, w, mass, kn, ks, beta_n, beta_s, mu, wall_v, wall_mu, dt, no_pull)
        wall_shear[i, s, 0] = fs0
        wall_shear[i, s, 1] = fs1
        wall_shear[i, s, 2] = fs2
        f0 += F0
        f1 += F1
        f2 += F2
        t0 += m0
        t1 += m1
        t2 += m2
        nc += 1
    for wl in range(wall_o.shape[0]):
        if not near_wall(xi0, xi1, xi2, ri, wall_o, wall_n, wl):
            continue
        d0, d1, d2, dist2 = wall_point(xi0, xi1, xi2, wall_o, wall_e1, wall_e2, wall_len, wl)
        if dist2 >= ri * ri or dist2 == 0.0 or holds_wall(wall_slot, i, wl):
            continue
        s = first_free(wall_slot, i)
        if s < 0:
            full = 1
            continue
        F0, F1, F2, m0, m1, m2, fs0, fs1, fs2 = wall_contact(
            i, wl, d0, d1, d2, dist2, 0.0, 0.0, 0.0,
            vi0, vi1, vi2, ri, w, mass, kn, ks, beta_n, beta_s, mu, wall_v, wall_mu, dt, no_pull)
        wall_slot[i, s] = wl + 1
        wall_shear[i, s, 0] = fs0
        wall_shear[i, s, 1] = fs1
        wall_shear[i, s, 2] = fs2
        f0 += F0
        f1 += F1
        f2 += F2
        t0 += m0
        t1 += m1
        t2 += m2
        nc += 1
    return f0, f1, f2, t0, t1, t2, nc, full


@kernel
def pair_contacts(i, x, v, w, radius, rows, params, slots, shear, force, torque, n_contacts, dt, no_pull):
    """Linear contacts (eqs. 9–17) of owner i with the partners in its neighbour-list slots:
    adds -F and a_j × (-F) to each partner's force and torque (and counts the contact) and
    returns the sums on i (force (3) [N], torque (3) [N m], contacts).  Pair (i, j), normal n
    from i to j, arms a_i = s_i n, a_j = -s_j n with s = r - ov/2 (pair_arms): the contact point
    of i moves relative to j's at v_i - v_j + (s_i ω_i + s_j ω_j) × n.  A pair that is apart has
    its shear spring zeroed (the contact opened: it forgets its history).  params: the pair's
    terms.pair_parameters, per slot."""
    dim = x.shape[1]
    xi0, xi1, xi2 = position(x, i)
    vi0, vi1, vi2 = position(v, i)
    wi0 = w[i, 0]
    wi1 = w[i, 1]
    wi2 = w[i, 2]
    ri = radius[i]
    f0 = 0.0
    f1 = 0.0
    f2 = 0.0
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    nc = 0
    for s in range(slots[i]):
        j = np.uint64(rows[i, s])           # unsigned: no negative-index wraparound code
        xj0, xj1, xj2 = position(x, j)
        d0 = xj0 - xi0
        d1 = xj1 - xi1
        d2 = xj2 - xi2
        rj = radius[j]
        rsum = ri + rj
        dist2 = d0 * d0 + d1 * d1 + d2 * d2
        if dist2 >= rsum * rsum:
            shear[i, s, 0] = 0.0
            shear[i, s, 1] = 0.0
            shear[i, s, 2] = 0.0
            continue
        dist = math.sqrt(dist2)
        inv = 1.0 / dist
        n0 = d0 * inv
        n1 = d1 * inv
        n2 = d2 * inv
        ov = rsum - dist
        si = ri - 0.5 * ov
        sj = rj - 0.5 * ov
        c0, c1, c2 = cross(si * wi0 + sj * w[j, 0], si * wi1 + sj * w[j, 1], si * wi2 + sj * w[j, 2], n0, n1, n2)
        vj0, vj1, vj2 = position(v, j)
        r0 = vi0 - vj0 + c0
        r1 = vi1 - vj1 + c1
        r2 = vi2 - vj2 + c2
        vn = r0 * n0 + r1 * n1 + r2 * n2
        fs0, fs1, fs2 = rotate_into_plane(shear[i, s, 0], shear[i, s, 1], shear[i, s, 2], d0, d1, d2, dist2)
        fn, fs0, fs1, fs2, ft0, ft1, ft2 = linear_contact(
            ov, vn, r0 - vn * n0, r1 - vn * n1, r2 - vn * n2, fs0, fs1, fs2, params[i, s, 0], params[i, s, 1],
            params[i, s, 2], params[i, s, 3], params[i, s, 4], dt, no_pull)
        shear[i, s, 0] = fs0
        shear[i, s, 1] = fs1
        shear[i, s, 2] = fs2
        F0 = -fn * n0 + ft0
        F1 = -fn * n1 + ft1
        F2 = -fn * n2 + ft2
        m0, m1, m2 = cross(n0, n1, n2, F0, F1, F2)
        f0 += F0
        f1 += F1
        f2 += F2
        t0 += si * m0
        t1 += si * m1
        t2 += si * m2
        force[j, 0] -= F0
        force[j, 1] -= F1
        if dim == 3:
            force[j, 2] -= F2
        torque[j, 0] += sj * m0
        torque[j, 1] += sj * m1
        torque[j, 2] += sj * m2
        n_contacts[j] += 1
        nc += 1
    return f0, f1, f2, t0, t1, t2, nc


@kernel
def clear_row(force, torque, n_contacts, i):
    """Zero particle i's force, torque and contact count before the contact loop adds to them."""
    for d in range(force.shape[1]):
        force[i, d] = 0.0
    for d in range(3):
        torque[i, d] = 0.0
    n_contacts[i] = 0


@cached_driver
def contact_forces(x, v, w, radius, mass, kn, ks, beta_n, beta_s, mu,
                   order, start, slabs, bounds, rows, params, slots, shear,
                   wall_o, wall_n, wall_e1, wall_e2, wall_len, wall_v, wall_mu, wall_slot, wall_shear, near_wall,
                   dt, force, torque, n_contacts, full, no_pull):
    """Linear contacts (eqs. 9–17) of every listed pair (pair_contacts: F on the owner, -F on
    the partner) and every wall contact (wall_contacts); overwrites force [N], torque [N m] and
    n_contacts (touching pairs and walls of each particle).  (order, start, slabs): the build's
    cell list and slabs (module docstring); bounds: scratch for the per-thread slab groups;
    params[i, s]: the pair parameters of each slot (filled at the list build); wall_n: unit
    normals of the walls (0 for a wall without one); near_wall[i] = 0: i can touch no wall
    before the next list build (neighbours.wall_candidates), its walls are skipped.  full[i] = 1
    if i touches more walls than it has wall slots; returns the number of such particles."""
    dim = x.shape[1]
    n_full = 0
    for colour in range(2):
        slab_groups(start, slabs, colour, bounds)
        for grp in numba.prange(bounds.size - 1):
            for t in range(bounds[grp], bounds[grp + 1]):
                sl = colour + 2 * t
                if colour == 0:
                    # the first writes to slabs sl and sl + 1 happen in this pass: clear them here
                    for k in range(start[slabs[sl]], start[slabs[min(sl + 2, slabs.size - 1)]]):
                        clear_row(force, torque, n_contacts, order[k])
                for k in range(start[slabs[sl]], start[slabs[sl + 1]]):
                    i = np.uint64(order[k])
                    f0, f1, f2, t0, t1, t2, nc = pair_contacts(i, x, v, w, radius, rows, params, slots, shear,
                                                               force, torque, n_contacts, dt, no_pull)
                    if near_wall[i]:
                        xi0, xi1, xi2 = position(x, i)
                        vi0, vi1, vi2 = position(v, i)
                        g0, g1, g2, h0, h1, h2, nw, over = wall_contacts(
                            i, xi0, xi1, xi2, vi0, vi1, vi2, radius[i], w, mass, kn, ks, beta_n, beta_s, mu,
                            wall_o, wall_n, wall_e1, wall_e2, wall_len, wall_v, wall_mu, wall_slot, wall_shear, dt,
                            no_pull)
                        if nw > 0:
                            f0 += g0
                            f1 += g1
                            f2 += g2
                            t0 += h0
                            t1 += h1
                            t2 += h2
                            nc += nw
                        if over:
                            full[i] = 1
                            n_full += 1
                    force[i, 0] += f0
                    force[i, 1] += f1
                    if dim == 3:
                        force[i, 2] += f2
                    torque[i, 0] += t0
                    torque[i, 1] += t1
                    torque[i, 2] += t2
                    n_contacts[i] += nc
    return n_full


@serial
def bond_forces(x, v, w, radius, pid, index_of, bond_partner, bond_fn, bond_fs, bond_m,
                bond_kn, bond_ks, bond_area, bond_inertia, bond_polar, bond_radius,
                sigma_c, tau_c, moment_factor, dt, force, torque, bond_sigma, bond_tau, broken, pair):
    """Linear parallel bonds (eqs. 35–38) of every particle; adds their force and moment.  A bond
    whose tensile stress exceeds sigma_c breaks in tension, else one whose shear stress exceeds
    tau_c breaks in shear (PAPER.md §4); both sides see the same stresses and drop the bond in
    the same step.  broken[i, b] = mode of a bond that broke now (0 otherwise; its force is no
    longer applied and the caller clears bond_partner); returns the number of slots that broke
    (each bond counts twice, once per side).  pair: scratch of shape bond_partner.shape + (9,).

    Each bond is evaluated once, by its lower-id side (bond_sides), with that side's section
    and stiffness (every structure sphdem builds gives both sides the same); the other side
    takes the exact negatives (-F, -M, its own arm's couple) and keeps the same history with
    the opposite sign, as it would have computed itself: the terms are odd in the pair's
    direction to the last bit.  Each particle then adds its bonds in slot order (bond_gather),
    so the sums, the forces and the stored histories are those of evaluating every bond from
    both sides, bit for bit, at half the bond evaluations (tests/test_dem_bond_sides.py;
    measured, one thread, interleaved medians: 90 -> 56 us per call on the FPSI wall's 904
    bonds, 39 -> 26 us on the gate's 385)."""
    count = bond_sides(x, v, w, radius, pid, index_of, bond_partner, bond_fn, bond_fs, bond_m, bond_kn, bond_ks,
                       bond_area, bond_inertia, bond_polar, bond_radius, sigma_c, tau_c, moment_factor, dt,
                       bond_sigma, bond_tau, broken, pair)
    count += bond_gather(x, pid, index_of, bond_partner, bond_fn, bond_fs, bond_m, bond_sigma, bond_tau, broken,
                         pair, force, torque)
    return count


@cached_driver
def bond_sides(x, v, w, radius, pid, index_of, bond_partner, bond_fn, bond_fs, bond_m, bond_kn, bond_ks, bond_area,
               bond_inertia, bond_polar, bond_radius, sigma_c, tau_c, moment_factor, dt, bond_sigma, bond_tau,
               broken, pair):
    """The computing slots of bond_forces: each bond from its lower-id side i, updating that
    slot's history and stresses and writing to pair[i, b] the force F on i [N] (0:3), the couple
    a_i x F + M on i (3:6) and a_j x (-F) - M on j (6:9) [N m] (zero for a bond that broke now).
    Returns the number of bonds that broke."""
    n, nb = bond_partner.shape
    count = 0
    for i in numba.prange(n):
        xi0, xi1, xi2 = position(x, i)
        vi0, vi1, vi2 = position(v, i)
        ri = radius[i]
        for b in range(nb):
            if bond_partner[i, b] < pid[i]:         # empty (-1) or evaluated by the partner
                continue
            broken[i, b] = 0
            j = index_of[bond_partner[i, b]]
            xj0, xj1, xj2 = position(x, j)
            d0 = xj0 - xi0
            d1 = xj1 - xi1
            d2 = xj2 - xi2
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            inv = 1.0 / dist
            n0 = d0 * inv
            n1 = d1 * inv
            n2 = d2 * inv
            ov = ri + radius[j] - dist
            ai0, ai1, ai2, aj0, aj1, aj2 = pair_arms(ri, radius[j], ov, n0, n1, n2)
            ci0, ci1, ci2 = contact_velocity(vi0, vi1, vi2, w, i, ai0, ai1, ai2)
            vj0, vj1, vj2 = position(v, j)
            cj0, cj1, cj2 = contact_velocity(vj0, vj1, vj2, w, j, aj0, aj1, aj2)
            r0 = ci0 - cj0
            r1 = ci1 - cj1
            r2 = ci2 - cj2
            vn = r0 * n0 + r1 * n1 + r2 * n2
            fs0, fs1, fs2 = rotate_into_plane(bond_fs[i, b, 0], bond_fs[i, b, 1], bond_fs[i, b, 2], n0, n1, n2, 1.0)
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
            # the weaker side's strength, so both sides break together even if they differ
            if sigma > min(sigma_c[i], sigma_c[j]):
                mode = 1
            elif tau > min(tau_c[i], tau_c[j]):
                mode = 2
            if mode > 0:
                # the caller logs the break and clears bond_partner (both sides break now)
                broken[i, b] = mode
                fnb = fs0 = fs1 = fs2 = m0 = m1 = m2 = 0.0
                count += 1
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
            c0, c1, c2 = cross(ai0, ai1, ai2, F0, F1, F2)
            e0, e1, e2 = cross(aj0, aj1, aj2, -F0, -F1, -F2)
            pair[i, b, 0] = F0
            pair[i, b, 1] = F1
            pair[i, b, 2] = F2
            pair[i, b, 3] = c0 + m0
            pair[i, b, 4] = c1 + m1
            pair[i, b, 5] = c2 + m2
            pair[i, b, 6] = e0 - m0
            pair[i, b, 7] = e1 - m1
            pair[i, b, 8] = e2 - m2
    return count


@cached_driver
def bond_gather(x, pid, index_of, bond_partner, bond_fn, bond_fs, bond_m, bond_sigma, bond_tau, broken, pair, force,
                torque):
    """The other slots of bond_forces: each particle's bonds evaluated by the partner (mirror
    slots) take its stresses, break mode and negated history; then every particle adds its
    bonds' forces and couples (pair, bond_sides) in slot order, as a two-sided evaluation sums
    them.  Returns the number of mirror slots that broke."""
    n, nb = bond_partner.shape
    count = 0
    for i in numba.prange(n):
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        me = pid[i]
        for b in range(nb):
            partner = bond_partner[i, b]
            if partner < 0:
                broken[i, b] = 0
                continue
            if partner > me:                                # computed here (bond_sides)
                if broken[i, b] > 0:
                    continue
                f0 += pair[i, b, 0]
                f1 += pair[i, b, 1]
                f2 += pair[i, b, 2]
                t0 += pair[i, b, 3]
                t1 += pair[i, b, 4]
                t2 += pair[i, b, 5]
                continue
            j = index_of[partner]
            c = 0
            while c < nb - 1 and bond_partner[j, c] != me:     # the partner's slot of this bond
                c += 1
            bond_sigma[i, b] = bond_sigma[j, c]
            bond_tau[i, b] = bond_tau[j, c]
            bond_fn[i, b] = bond_fn[j, c]
            for d in range(3):
                bond_fs[i, b, d] = -bond_fs[j, c, d]
                bond_m[i, b, d] = -bond_m[j, c, d]
            mode = broken[j, c]
            broken[i, b] = mode
            if mode > 0:
                for d in range(3):
                    bond_fs[i, b, d] = 0.0
                    bond_m[i, b, d] = 0.0
                count += 1
                continue
            f0 -= pair[j, c, 0]
            f1 -= pair[j, c, 1]
            f2 -= pair[j, c, 2]
            t0 += pair[j, c, 6]
            t1 += pair[j, c, 7]
            t2 += pair[j, c, 8]
        force[i, 0] += f0
        force[i, 1] += f1
        if x.shape[1] == 3:
            force[i, 2] += f2
        torque[i, 0] += t0
        torque[i, 1] += t1
        torque[i, 2] += t2
    return count


@kernel
def half_kick(i, v, w, force, torque, mass, inertia, fixed, gravity, f_fluid, f_applied, beta, u_fluid, h, impulse,
              planar, alpha):
    """Half kick of particle i (see `kick`)."""
    dim = v.shape[1]
    fx = fixed[i]
    m = mass[i]
    b = beta[i]
    h_m = h / m
    relax = 1.0 / (1.0 + b * h_m)
    for d in range(dim):
        if (fx >> d) & 1:
            # a held component keeps its velocity; the support takes what the fluid gives
            impulse[i, d] += h * (f_fluid[i, d] + b * (u_fluid[i, d] - v[i, d]))
            continue
        fd = force[i, d] + f_fluid[i, d] + f_applied[i, d] + m * gravity[d]
        if alpha > 0.0 and v[i, d] != 0.0:
            fd -= alpha * abs(fd) * math.copysign(1.0, v[i, d])
        vd = (v[i, d] + h_m * (fd + b * u_fluid[i, d])) * relax
        v[i, d] = vd
        impulse[i, d] += h * (f_fluid[i, d] + b * (u_fluid[i, d] - vd))
    if (fx >> 3) & 1 == 0:
        h_i = h / inertia[i]
        for d in range(2 if planar else 0, 3):
            td = torque[i, d]
            if alpha > 0.0 and w[i, d] != 0.0:
                td -= alpha * abs(td) * math.copysign(1.0, w[i, d])
            w[i, d] += h_i * td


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
    for i in numba.prange(v.shape[0]):
        half_kick(i, v, w, force, torque, mass, inertia, fixed, gravity, f_fluid, f_applied, beta, u_fluid, h,
                  impulse, planar, alpha)


@cached_driver
def kick_drift(v, w, force, torque, mass, inertia, fixed, gravity, f_fluid, f_applied, beta, u_fluid, h, impulse,
               planar, alpha, x, dt, x_list, half_skin):
    """The half kick (`kick`) and the drift x += dt v [m] in one pass; returns the number of
    particles now farther than half_skin [m] from their position at the last neighbour-list
    build (> 0: rebuild before the forces, neighbours.py)."""
    dim = x.shape[1]
    moved = 0
    limit = half_skin * half_skin
    for i in numba.prange(x.shape[0]):
        half_kick(i, v, w, force, torque, mass, inertia, fixed, gravity, f_fluid, f_applied, beta, u_fluid, h,
                  impulse, planar, alpha)
        r2 = 0.0
        for d in range(dim):
            xd = x[i, d] + dt * v[i, d]
            x[i, d] = xd
            e = xd - x_list[i, d]
            r2 += e * e
        if r2 > limit:
            moved += 1
    return moved


@cached_driver
def index_by_id(pid, index_of):
    """index_of[pid[i]] = i (ids are 0 .. N-1)."""
    for i in numba.prange(pid.size):
        index_of[pid[i]] = i


@serial
def stiffness_bound(x, mass, inertia, radius, pid, kind, kn, ks, kn_material, ks_material, rows, slots, n_contacts,
                    bond_partner, bond_kn, bond_ks, bond_area, min_contacts, dim, omega2):
    """omega2[i] = Gershgorin bound on the squared angular frequencies of particle i's springs:
    Σ 2 (k_n + k_s)/m + Σ 2 k_s R²/I over its contacts and bonds [1/s²]; the stable leapfrog
    step is 2/√max(omega2).  Each touching listed pair (unbonded ones within TOUCH_TOLERANCE of
    touching) counts at the particle's own stiffness of that pair's kind (kn_material for two
    unbonded structure particles, as neighbours.slot_parameters, else kn), each wall contact
    (n_contacts less the touching pairs, at the last evaluation) at kn_material, and at least
    min_contacts contacts at kn.  k_i per contact is twice the Gershgorin row sum of a pair of
    equal particles (series(k, k) = k/2), a margin the old form had too.  Serial: it adds to
    both ends of each pair, and runs only at checks."""
    n, nb = bond_partner.shape
    kt = np.zeros(n)
    kr = np.zeros(n)
    pairs = np.zeros(n, dtype=np.int64)
    for i in range(n):
        for s in range(slots[i]):
            j = rows[i, s]
            rsum = radius[i] + radius[j]
            dd = 0.0
            for d in range(dim):
                dd += (x[j, d] - x[i, d]) ** 2
            bonded = bonded_to(bond_partner, i, pid[j])
            # an unbonded pair that touches to round-off (a close-packed start) counts: it takes
            # load as soon as gravity settles the pile, and a bound that left it out let dt_factor
            # 0.9 of the start's step exceed the critical step a few hundred steps later
            reach = rsum if bonded else rsum * (1.0 + TOUCH_TOLERANCE)
            if dd >= reach * reach:
                continue
            if kind[i] == STRUCTURE and kind[j] == STRUCTURE and not bonded:
                kt[i] += kn_material[i] + ks_material[i]
                kr[i] += ks_material[i]
                kt[j] += kn_material[j] + ks_material[j]
                kr[j] += ks_material[j]
            else:
                kt[i] += kn[i] + ks[i]
                kr[i] += ks[i]
                kt[j] += kn[j] + ks[j]
                kr[j] += ks[j]
            pairs[i] += 1
            pairs[j] += 1
    for i in range(n):
        walls = max(n_contacts[i] - pairs[i], 0)
        kt[i] += walls * (kn_material[i] + ks_material[i])
        kr[i] += walls * ks_material[i]
        short = min_contacts - pairs[i] - walls
        if short > 0:
            kt[i] += short * (kn[i] + ks[i])
            kr[i] += short * ks[i]
        for b in range(nb):
            if bond_partner[i, b] >= 0:
                kt[i] += bond_area[i] * (bond_kn[i] + bond_ks[i])
                kr[i] += bond_area[i] * bond_ks[i]
        omega2[i] = 2.0 * kt[i] / mass[i] + 2.0 * kr[i] * radius[i] * radius[i] / inertia[i]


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


@serial
def place_linear(rows, u, start, stop, t, o0, o, v):
    """Walls `rows` in linear motion (sph.boundaries.Linear: velocity u [m/s] for
    start <= t < stop [s]) at time t: o = o0 + u (clip(t, start, stop) − start) [m], v = u or 0."""
    dim = u.shape[1]
    for a in range(rows.size):
        k = rows[a]
        tau = min(max(t, start[a]), stop[a]) - start[a]
        moving = start[a] <= t < stop[a]
        for d in range(dim):
            o[k, d] = o0[k, d] + u[a, d] * tau
            v[k, d] = u[a, d] if moving else 0.0


# statuses of `substeps`: why it returned to Python
SUBSTEPS_DONE = 0        # all n sub-steps done
SUBSTEPS_START = 1       # the next sub-step starts with a critical-step check (at a re-sort interval)
SUBSTEPS_AFTER_DRIFT = 2  # the last sub-step drifted and needs a list rebuild or re-sort before its forces
SUBSTEPS_AFTER_BONDS = 3  # the last sub-step broke bonds (or over-filled wall slots): log them, then kick


# The arrays `substeps` works on, grouped by what they describe: engine.py builds these records
# and passes their fields in this order (`*record`), so the call names four groups, not 73 arrays.
# (A namedtuple passed as one argument was measured 8-14% slower per coupled DEM stage: numba
# types a tuple of arrays in Python at every call.)
ParticleArrays = namedtuple("ParticleArrays", "x v w force torque mass inertia fixed f_fluid f_applied beta u_fluid "
                            "impulse x_list radius kn ks beta_n beta_s mu pid")
ContactList = namedtuple("ContactList", "order start slabs bounds rows params slots shear n_contacts full")
WallArrays = namedtuple("WallArrays", "o0 o n e1 e2 length v mu slot shear near lin lin_u lin_start lin_stop")
BondArrays = namedtuple("BondArrays", "index_of partner fn fs m kn ks area inertia polar radius sigma_c tau_c "
                        "sigma tau broken pair")


@numba.njit(cache=True, nogil=True)
def substeps(n, h, clock, counter, resort_every, planar, alpha, half_skin, bonded, moment_factor, no_pull, gravity,
             x, v, w, force, torque, mass, inertia, fixed, f_fluid, f_applied, beta, u_fluid, impulse, x_list,
             radius, kn, ks, beta_n, beta_s, mu, pid,                                    # ParticleArrays
             order, start, slabs, bounds, rows, params, slots, shear, n_contacts, full,   # ContactList
             wall_o0, wall_o, wall_n, wall_e1, wall_e2, wall_len, wall_v, wall_mu, wall_slot, wall_shear,
             near_wall, lin, lin_u, lin_start, lin_stop,                                 # WallArrays
             index_of, bond_partner, bond_fn, bond_fs, bond_m, bond_kn, bond_ks, bond_area, bond_inertia,
             bond_polar, bond_radius, sigma_c, tau_c, bond_sigma, bond_tau, broken, bond_pair):   # BondArrays
    """Up to n leapfrog sub-steps of h [s] in one compiled loop: the same calls, in the same order,
    as ReferenceDEM.step (kick_drift, the walls' linear motion, contact_forces, bond_forces, kick),
    for the sub-steps where no Python event intervenes.  clock[0] = t [s] and counter[0] = the
    step count are advanced in place.  Returns (sub-steps completed, status): it stops before a
    sub-step that must start with a critical-step check (SUBSTEPS_START), or after the drift of a
    sub-step whose particles left their skin or that falls on a re-sort (SUBSTEPS_AFTER_DRIFT), or
    after the forces of one that broke bonds or over-filled wall slots (SUBSTEPS_AFTER_BONDS); the
    caller completes that sub-step in Python.  The arrays come in the four groups of the records
    above (kn, ks: the particles' material contact stiffness)."""
    for k in range(n):
        if counter[0] % resort_every == 0:
            return k, SUBSTEPS_START, 0
        moved = kick_drift(v, w, force, torque, mass, inertia, fixed, gravity, f_fluid, f_applied, beta, u_fluid,
                           0.5 * h, impulse, planar, alpha, x, h, x_list, half_skin)
        clock[0] += h
        counter[0] += 1
        if lin.size:
            place_linear(lin, lin_u, lin_start, lin_stop, clock[0], wall_o0, wall_o, wall_v)
        if moved > 0 or counter[0] % resort_every == 0:
            return k, SUBSTEPS_AFTER_DRIFT, moved
        n_full = contact_forces(x, v, w, radius, mass, kn, ks, beta_n, beta_s, mu, order, start, slabs, bounds, rows,
                                params, slots, shear, wall_o, wall_n, wall_e1, wall_e2, wall_len, wall_v, wall_mu,
                                wall_slot, wall_shear, near_wall, h, force, torque, n_contacts, full, no_pull)
        n_broken = 0
        if bonded:
            n_broken = bond_forces(x, v, w, radius, pid, index_of, bond_partner, bond_fn, bond_fs, bond_m, bond_kn,
                                   bond_ks, bond_area, bond_inertia, bond_polar, bond_radius, sigma_c, tau_c,
                                   moment_factor, h, force, torque, bond_sigma, bond_tau, broken, bond_pair)
        if n_full > 0 or n_broken > 0:
            return k, SUBSTEPS_AFTER_BONDS, 0
        kick(v, w, force, torque, mass, inertia, fixed, gravity, f_fluid, f_applied, beta, u_fluid, 0.5 * h, impulse,
             planar, alpha)
    return n, SUBSTEPS_DONE, 0
