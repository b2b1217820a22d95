"""Verlet neighbour list of the reference DEM: a half list of the candidate pairs closer than
r_i + r_j + skin, rebuilt only when some particle has moved more than skin/2 since the last build
(then a pair outside the list cannot touch: each end moved at most skin/2, so the gap closed by at
most one skin).  This is LIGGGHTS' `neighbor skin bin` with `neigh_modify delay 0`.

Storage.  Each pair is stored once, in the slots of its *owner*: the particle whose half stencil
(sph.cell_list.half_segment) found it.  The slots are ParticleSet arrays, so checkpoints and
re-sorting carry them with the particles:

    c_partner[i, s]  partner id of slot s of owner i                         [-]
    c_shear[i, s]    shear spring force on the owner, 0 while the pair is apart [N]
    c_slots[i]       slots in use                                            [-]
    x_list[i]        position at the last build                              [m]

plus, rebuilt with the list (scratch): `rows[i, s]`, the partner's current array row, and
`params[i, s]`, the pair's contact parameters (so material properties changed between builds
take effect at the next build).  A build carries each pair's shear over from the previous
slots, found by partner id at either end (the owner may change: the force on the other end is
the exact negative), so histories survive rebuilds and re-sorting.  A build from x_list with the
slots it produced finds the same pairs in the same order with the same histories: a restored
checkpoint rebuilds its list exactly.

Walls.  A build also flags the particles that may touch a wall before the next build
(wall_candidates: a held wall contact, a fixed wall closer than r + skin/2, or any moving wall);
the contact loop checks the walls of those particles only.  The flags are conservative, so a
restored run, whose flags may differ, computes the same forces.

Scatter order.  The contact loop (loops.contact_forces) visits owners slab by slab (Grid.slabs,
two colours along axis 0) in the order of the build's cell list; a pair reaches at most the next
slab, so the writes of one colour never collide, and the sum on every particle is taken in one
fixed order whatever the number of threads.  Slabs are those of the build: particles that moved
since still write only rows of their build slabs.
"""
import numba
import numpy as np

from dem_adapters.base import STRUCTURE
from dem_adapters.reference.loops import wall_point
from dem_adapters.reference.terms import bonded_to, pair_parameters
from sph.cell_list import CellList, Grid, cell_coords, half_segment
from sph.jit import cached_driver, kernel
from sph.pair_loops import position


@kernel
def carried_shear(old_partner, old_shear, old_slots, i, j, id_i, id_j):
    """Shear spring force on i of pair (i, j) in the previous slots [N]: from i's slots, or the
    negative of the one in j's slots (its owner was j); 0 for a pair that was not listed."""
    for s in range(old_slots[i]):
        if old_partner[i, s] == id_j:
            return old_shear[i, s, 0], old_shear[i, s, 1], old_shear[i, s, 2]
    for s in range(old_slots[j]):
        if old_partner[j, s] == id_i:
            return -old_shear[j, s, 0], -old_shear[j, s, 1], -old_shear[j, s, 2]
    return 0.0, 0.0, 0.0


@kernel
def slot_parameters(kn, ks, kn_material, ks_material, mass, beta_n, beta_s, mu, kind, bond_partner, pid, i, j):
    """Contact parameters of pair (i, j) (terms.pair_parameters): two structure particles that
    are not bonded (fragments after a break, two structures meeting) meet with kn_material,
    ks_material; every other pair with kn, ks."""
    if kind[i] == STRUCTURE and kind[j] == STRUCTURE and not bonded_to(bond_partner, i, pid[j]):
        return pair_parameters(kn_material[i], kn_material[j], ks_material[i], ks_material[j], mass[i], mass[j],
                               beta_n[i], beta_n[j], beta_s[i], beta_s[j], mu[i], mu[j])
    return pair_parameters(kn[i], kn[j], ks[i], ks[j], mass[i], mass[j], beta_n[i], beta_n[j], beta_s[i], beta_s[j],
                           mu[i], mu[j])


@cached_driver
def build_slots(x, radius, pid, kn, ks, kn_material, ks_material, mass, beta_n, beta_s, mu, kind, bond_partner,
                skin, cell, start, order, ncell, periodic, half_offsets, parts, old_partner, old_shear, old_slots,
                partner, shear, slots, rows, params):
    """Fill the slots of every owner with its half-stencil pairs closer than r_i + r_j + skin [m]
    (in stencil order, deterministic), each with its carried shear and its contact parameters
    (slot_parameters: kn, ks [N/m], cn, cs [N s/m], μ; the particle properties and bonds are
    read here, at the build).  slots[i] = the pairs found, also beyond the slot width (a pass
    with zero-width slots counts them).  Each owner writes only its own row."""
    n = x.shape[0]
    cap = partner.shape[1]
    n_seg = 2 + half_offsets.shape[0] * parts
    for k in numba.prange(n):
        i = order[k]
        ci = cell[i]
        q0, q1, ql = cell_coords(ci, ncell)
        base = ci - ql
        xi0, xi1, xi2 = position(x, i)
        ri = radius[i] + skin
        m = 0
        for seg in range(n_seg):
            k_lo, k_hi = half_segment(seg, k, q0, q1, ql, base, start, ncell, periodic, 1, half_offsets, parts)
            for kk in range(k_lo, k_hi):
                j = order[kk]
                xj0, xj1, xj2 = position(x, j)
                d0 = xj0 - xi0
                d1 = xj1 - xi1
                d2 = xj2 - xi2
                reach = ri + radius[j]
                if d0 * d0 + d1 * d1 + d2 * d2 >= reach * reach:
                    continue
                if m < cap:
                    partner[i, m] = pid[j]
                    rows[i, m] = j
                    shear[i, m, 0], shear[i, m, 1], shear[i, m, 2] = carried_shear(
                        old_partner, old_shear, old_slots, i, j, pid[i], pid[j])
                    (params[i, m, 0], params[i, m, 1], params[i, m, 2], params[i, m, 3],
                     params[i, m, 4]) = slot_parameters(kn, ks, kn_material, ks_material, mass, beta_n, beta_s, mu,
                                                        kind, bond_partner, pid, i, j)
                m += 1
        slots[i] = m


@cached_driver
def wall_candidates(x, radius, reach, wall_o, wall_e1, wall_e2, wall_len, fixed, wall_slot, near):
    """near[i] = 1 if particle i may touch a wall before the next list build: it holds a wall
    contact, a moving wall exists (fixed[w] = 0), or a fixed wall is closer than r_i + reach [m]
    (reach = skin/2: the farthest a particle moves between builds)."""
    moving = 0
    for wl in range(fixed.size):
        if fixed[wl] == 0:
            moving = 1
    for i in numba.prange(x.shape[0]):
        flag = moving
        for s in range(wall_slot.shape[1]):
            if wall_slot[i, s] != 0:
                flag = 1
        xi0, xi1, xi2 = position(x, i)
        limit = radius[i] + reach
        for wl in range(fixed.size):
            d0, d1, d2, dist2 = wall_point(xi0, xi1, xi2, wall_o, wall_e1, wall_e2, wall_len, wl)
            if dist2 < limit * limit:
                flag = 1
        near[i] = flag


class NeighbourList:
    """The skin list of one ReferenceDEM: grid of cells 2 r_max + skin wide, the cell list of the
    last build (its order and slabs drive the contact loop), partner rows and slot scratch."""

    def __init__(self, lo, hi, dim, r_max, skin):
        self.skin = skin
        self.grid = Grid(lo, hi, (2.0 * r_max + skin) * 1.0001, [False] * dim, 1)
        self.cells = CellList(self.grid, 0)
        self.rows = np.zeros((0, 0), dtype=np.int32)
        self.params = np.zeros((0, 0, 5))
        self._spare = None
        self.builds = 0

    def build(self, p, x_ref):
        """Rebuild from positions x_ref [m] (p.x, or p.x_list to restore a checkpoint's list),
        carrying the shear histories of p's current slots; x_list <- x_ref.  The slot arrays
        are made exactly as wide as the most pairs an owner has, so the contact loop streams
        through them (filled at the current width, again wider if some owner needs more, cut
        down if all need fewer).  Returns the new width."""
        g = self.grid
        self.cells.update(x_ref)
        width = max(p.c_partner.shape[1], 1)
        while True:
            partner, shear, slots = self._scratch(p, width)
            build_slots(x_ref, p.radius, p.id, p.kn, p.ks, p.kn_material, p.ks_material, p.mass, p.beta_n,
                        p.beta_s, p.mu, p.kind, p.b_partner, self.skin, self.cells.cell, self.cells.start,
                        self.cells.order, g.ncell, g.periodic, g.half_row_offsets, g.parts, p.c_partner, p.c_shear,
                        p.c_slots, partner, shear, slots, self.rows, self.params)
            need = max(int(slots.max()) if slots.size else 0, 1)
            if need <= width:
                break
            width = need
        if need < width:
            partner, shear = partner[:, :need].copy(), shear[:, :need].copy()
            self.rows, self.params = self.rows[:, :need].copy(), self.params[:, :need].copy()
        self._spare = (p.c_partner, p.c_shear, p.c_slots)     # scratch for the next build
        p.c_partner, p.c_shear, p.c_slots = partner, shear, slots
        if x_ref is not p.x_list:
            p.x_list[:] = x_ref
        self.builds += 1
        return need

    def unbond(self, p, rows, partners, index_of):
        """Bonds (row rows[k], partner id partners[k]) have just broken: the listed slot of each
        such pair (two structure particles) takes its unbonded contact parameters now, those
        slot_parameters gives an unbonded structure pair, so a list built later (a restored
        checkpoint) holds the same parameters and the run continues identically."""
        for i, pj in zip(rows, partners):
            j = int(index_of[pj])
            for owner, other in ((int(i), j), (j, int(i))):
                s = np.flatnonzero(p.c_partner[owner, :p.c_slots[owner]] == p.id[other])
                if s.size:
                    self.params[owner, s[0]] = fragment_parameters(p, owner, other)

    def _scratch(self, p, width):
        """Slot arrays `width` wide for a build: the previous build's old slots when they fit
        (reset: unused slots hold -1 / 0, checkpoints compare whole arrays), else new ones;
        likewise the partner rows and pair parameters (their unused slots are never read)."""
        spare = self._spare
        if spare is not None and spare[0].shape == (p.n, width):
            partner, shear, slots = spare
            partner.fill(-1)
            shear.fill(0.0)
        else:
            partner = np.full((p.n, width), -1, dtype=np.int32)
            shear = np.zeros((p.n, width, 3))
            slots = np.zeros(p.n, dtype=np.int32)
        self._spare = None
        if self.rows.shape != (p.n, width):
            self.rows = np.zeros((p.n, width), dtype=np.int32)
            self.params = np.zeros((p.n, width, 5))
        return partner, shear, slots

    def half_skin(self):
        return 0.5 * self.skin


def fragment_parameters(p, i, j):
    """Contact parameters (kn, ks, cn, cs, μ) of structure rows i and j as an unbonded pair."""
    return pair_parameters(p.kn_material[i], p.kn_material[j], p.ks_material[i], p.ks_material[j], p.mass[i],
                           p.mass[j], p.beta_n[i], p.beta_n[j], p.beta_s[i], p.beta_s[j], p.mu[i], p.mu[j])


def skin_for(r_max):
    """Skin [m]: 0.1 of the largest radius (the LIGGGHTS peer input's 0.5 mm for R = 5 mm); a
    resting pile never rebuilds, a particle at speed u rebuilds every skin / (2 u dt) steps."""
    return 0.1 * r_max if r_max > 0 else 0.0
