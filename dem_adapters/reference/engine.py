"""The reference DEM engine: discs (2D, unit thickness, as PFC2D) or spheres (3D) with linear
contacts, breakable linear parallel bonds and finite walls, integrated by the velocity form of
leapfrog (kick–drift–kick, positions and velocities at whole steps):

    v += dt/2 (F/m + g),  ω += dt/2 T/I       (kick, forces of the step's start)
    x += dt v                                  (drift; walls move to t + dt)
    F, T = contacts + bonds at the new positions with the half-step velocities
    v += dt/2 (F/m + g),  ω += dt/2 T/I       (kick)

This is PFC's leapfrog written with synchronous velocities (the same trajectory), so a state,
an energy or a checkpoint refers to one time level.  Every per-particle array lives in one
registry (`self.p`, sph.particles.ParticleSet): re-sorting by cell permutes all of them,
contact and bond slots included, and checkpoints store them by name.

Contacts are found through a Verlet neighbour list with a skin (neighbours.py): a half list of
candidate pairs, rebuilt when some particle has moved more than half the skin and at every
re-sort; each listed pair is evaluated once and its force scattered to both particles
(loops.contact_forces).

Units SI; 2D masses, forces and inertias are per metre of thickness.
"""
import math

import numba
import numpy as np

from dem_adapters.base import MODE_NAMES, STRUCTURE, BondBreak, DEMInputError
from dem_adapters.bonded_lattice import bond_section
from dem_adapters.reference import loops, neighbours
from dem_adapters.reference.neighbours import NeighbourList, skin_for
from sph.boundaries import Fixed, Linear, make_motion
from sph.cell_list import CellList
from sph.particles import ArraySpec, ParticleSet

FIX_X, FIX_Y, FIX_Z, FIX_SPIN = 1, 2, 4, 8
FIX_ALL = 15
WALL_SLOTS = {2: 3, 3: 4}          # wall contacts per particle (a box corner touches 2 / 3)
BOND_SLOTS = {2: 6, 3: 12}         # hexagonal / close packing coordination


def slot_specs(contacts):
    """The neighbour-list slots (neighbours.py), `contacts` wide."""
    s = ArraySpec
    return [s("c_partner", "-", "neighbour-list partner id of each slot owned by the particle", dtype=np.int32,
              trailing=(contacts,)),
            s("c_shear", "N", "shear spring force on the owner, per slot (0 while apart)", trailing=(contacts, 3))]


def particle_specs(dim, contacts, bonds):
    """Every per-particle array; `contacts` is the neighbour-list slot width (each list build
    sets it to the most pairs an owner has, neighbours.py)."""
    walls = WALL_SLOTS[dim]
    s = ArraySpec
    return [
        s("id", "-", "particle id (0 .. N-1), stable under re-sorting", dtype=np.int32),
        s("x", "m", "centre position", vector=True),
        s("v", "m/s", "velocity", vector=True),
        s("w", "rad/s", "angular velocity (x, y, z; 2D uses z)", trailing=(3,)),
        s("force", "N", "contact + bond force of the last evaluation", vector=True),
        s("torque", "N m", "contact + bond moment of the last evaluation", trailing=(3,)),
        s("radius", "m", "radius"),
        s("mass", "kg", "mass (per m of thickness in 2D)"),
        s("inertia", "kg m^2", "moment of inertia (m R²/2 disc, 2 m R²/5 sphere)"),
        s("kind", "-", "0 free solid, 1 structure", dtype=np.int8),
        s("fixed", "-", "kinematic bits: 1 x, 2 y, 4 z velocity, 8 spin held (FIX_ALL = 15)", dtype=np.int8),
        s("kn", "N/m", "normal contact stiffness of the particle (pairs: in series): bonded pairs, free solids"),
        s("ks", "N/m", "shear contact stiffness of the particle"),
        s("kn_material", "N/m", "normal contact stiffness against walls and, for two structure particles, in an "
          "unbonded pair (dem_structures[].unbonded_contact; free solids: kn)"),
        s("ks_material", "N/m", "shear contact stiffness against walls and in unbonded structure pairs"),
        s("beta_n", "-", "normal critical damping ratio"),
        s("beta_s", "-", "shear critical damping ratio"),
        s("mu", "-", "friction coefficient"),
        s("f_fluid", "N", "explicit fluid force for the current coupling step", vector=True),
        s("f_applied", "N", "prescribed external load (tests, scene loads)", vector=True),
        s("beta", "N s/m", "drag coefficient β (drag = β (u_f - v))"),
        s("u_fluid", "m/s", "fluid velocity at the particle for the drag", vector=True),
        s("impulse", "N s", "impulse received from the fluid since the last advance()", vector=True),
    ] + slot_specs(contacts) + [
        s("c_slots", "-", "neighbour-list slots in use", dtype=np.int32),
        s("x_list", "m", "position at the last neighbour-list build", vector=True),
        s("c_wall", "-", "wall of each wall-contact slot, index + 1 (0 free)", dtype=np.int32, trailing=(walls,)),
        s("c_wall_shear", "N", "shear spring force on the particle, per wall contact", trailing=(walls, 3)),
        s("c_n", "-", "number of contacts (particles and walls) at the last evaluation", dtype=np.int32),
        s("b_partner", "-", "bonded partner id, -1 none or broken", dtype=np.int32, trailing=(bonds,)),
        s("b_fn", "N", "bond normal force, tension positive", trailing=(bonds,)),
        s("b_fs", "N", "bond shear force on the particle", trailing=(bonds, 3)),
        s("b_m", "N m", "bond moment on the particle", trailing=(bonds, 3)),
        s("b_sigma", "Pa", "bond normal stress at the last evaluation", trailing=(bonds,)),
        s("b_tau", "Pa", "bond shear stress at the last evaluation", trailing=(bonds,)),
        s("bond_kn", "Pa/m", "bond normal stiffness per area k̄n"),
        s("bond_ks", "Pa/m", "bond shear stiffness per area k̄s"),
        s("bond_area", "m^2", "bond cross-section A (2 R t in 2D, π R² in 3D)"),
        s("bond_inertia", "m^4", "bond second moment I (2 R³ t/3 in 2D, π R⁴/4 in 3D)"),
        s("bond_polar", "m^4", "bond polar moment J (0 in 2D, π R⁴/2 in 3D)"),
        s("bond_radius", "m", "bond radius R̄"),
        s("sigma_c", "Pa", "bond tensile strength"),
        s("tau_c", "Pa", "bond shear strength"),
    ]


class Walls:
    """Finite walls: segments (2D) or rectangles (3D) given by a centre, in-plane unit axes and
    half-lengths (inf: unbounded), with prescribed motion (sph.boundaries)."""

    def __init__(self, dim):
        self.dim = dim
        self.names, self.motions = [], []
        self.o0 = np.zeros((0, 3))
        self.o = np.zeros((0, 3))
        self.e1 = np.zeros((0, 3))
        self.e2 = np.zeros((0, 3))
        self.length = np.zeros((0, 2))
        self.v = np.zeros((0, 3))
        self.mu = np.zeros(0)

    def add(self, name, centre, axis1, half1, axis2=None, half2=0.0, mu=math.inf, motion=None):
        c = np.zeros(3)
        c[:self.dim] = centre
        a1 = np.zeros(3)
        a1[:self.dim] = axis1
        a1 /= np.linalg.norm(a1)
        a2 = np.zeros(3)
        if axis2 is not None:
            a2[:self.dim] = axis2
            a2 /= np.linalg.norm(a2)
        big = 1e30
        self.names.append(name)
        self.motions.append(make_motion(self.dim, motion))
        self.o0 = np.vstack([self.o0, c])
        self.o = self.o0.copy()
        self.e1 = np.vstack([self.e1, a1])
        self.e2 = np.vstack([self.e2, a2])
        self.length = np.vstack([self.length, [min(half1, big), min(half2, big)]])
        self.v = np.vstack([self.v, np.zeros(3)])
        self.mu = np.append(self.mu, mu)

    def _motion_groups(self):
        """(rows, u, start, stop) of the walls with linear motion, stacked so `place` moves them
        in one compiled call (it runs at every DEM sub-step), and the rows of other moving
        walls; rebuilt when walls are added."""
        if getattr(self, "_groups_for", -1) != len(self.motions):
            lin = [k for k, m in enumerate(self.motions) if type(m) is Linear]
            other = [k for k, m in enumerate(self.motions) if type(m) not in (Fixed, Linear)]
            ms = [self.motions[k] for k in lin]
            self._groups = (np.array(lin, dtype=np.int64),
                            np.array([m.u for m in ms], float).reshape(len(lin), self.dim),
                            np.array([m.start for m in ms], float), np.array([m.stop for m in ms], float), other)
            self._groups_for = len(self.motions)
        return self._groups

    def place(self, t):
        """Centres and velocities of the moving walls at time t (fixed walls never change);
        linear motions as in sph.boundaries.Linear, all in one compiled call."""
        lin, u, start, stop, other = self._motion_groups()
        if not (lin.size or other):
            return
        d = self.dim
        if lin.size:
            loops.place_linear(lin, u, start, stop, float(t), self.o0, self.o, self.v)
        for k in other:
            m = self.motions[k]
            self.o[k, :d] = self.o0[k, :d] + m.displacement(t)
            self.v[k, :d] = m.velocity(t)


class ReferenceDEM:
    """The numba DEM.  Build with `add_particles`, `add_bonds`, `walls.add`; then `step(dt)`."""

    def __init__(self, dim, domain_lo, domain_hi, gravity, moment_factor=0.0, resort_every=100, local_damping=0.0,
                 attractive_normal_force=True):
        self.dim = dim
        self.lo = np.asarray(domain_lo, float)
        self.hi = np.asarray(domain_hi, float)
        self.gravity = np.zeros(dim) if gravity is None else np.asarray(gravity, float)
        self.moment_factor = moment_factor
        self.touch_tolerance = 1e-6      # bonds: gap / radius allowed between "touching" particles
        self.overlap_tolerance = 0.01    # start state: overlap / radius allowed
        self._dt_limit = None            # the critical step at the last check [s]
        self.local_damping = local_damping
        # False: contact normal forces are clipped at zero (terms.linear_contact, no_pull)
        self.no_pull = not attractive_normal_force
        self.resort_every = resort_every
        self.threads = None              # set while a caller holds the thread count fixed (adapter.advance)
        self.p = ParticleSet("dem", dim, 0, particle_specs(dim, 1, BOND_SLOTS[dim]))
        self.walls = Walls(dim)
        self.t = 0.0
        self.step_count = 0
        self.breaks = []              # BondBreak log since the last state() / take_breaks()
        self.break_counts = {name: 0 for name in MODE_NAMES.values()}
        self._ready = False

    # ------------------------------------------------------------------ building
    def add_particles(self, x, radius, density, kn, ks, mu, beta_n=0.0, beta_s=0.0, v=None, kind=0, fixed=None,
                      kn_material=None, ks_material=None):
        """Append particles (positions (N, dim)); radius, density [kg/m³] and the contact
        parameters are scalars or per particle.  kn, ks [N/m]: the contact stiffness with other
        particles (bonded pairs, free solids); kn_material, ks_material: against walls and in an
        unbonded pair of two structure particles (default kn, ks).  Returns their ids."""
        x = np.atleast_2d(np.asarray(x, float))
        if x.shape[1] != self.dim:
            raise DEMInputError(f"particle positions have {x.shape[1]} components; this is a {self.dim}D scene.")
        for name, value, ok, allowed in (("radius", radius, lambda a: a > 0, "> 0 m"),
                                         ("density", density, lambda a: a > 0, "> 0 kg/m³"),
                                         ("kn", kn, lambda a: a > 0, "> 0 N/m"), ("ks", ks, lambda a: a >= 0, ">= 0 N/m"),
                                         ("friction", mu, lambda a: a >= 0, ">= 0"),
                                         ("damping_normal", beta_n, lambda a: (a >= 0) & (a < 1), "0 <= β < 1"),
                                         ("damping_shear", beta_s, lambda a: (a >= 0) & (a < 1), "0 <= β < 1")):
            a = np.asarray(value, float)
            bad = ~ok(a) | ~np.isfinite(a)
            if np.any(bad):
                raise DEMInputError(f"particle {name} = {a[bad].ravel()[0]:g} is not allowed; it must be {allowed}.")
        n0, k = self.p.n, x.shape[0]
        ids = np.arange(n0, n0 + k, dtype=np.int32)
        new = ParticleSet("dem", self.dim, k, self.p.specs.values())
        new.id[:] = ids
        new.x[:] = x
        if v is not None:
            new.v[:] = v
        new.radius[:] = radius
        if self.dim == 2:
            new.mass[:] = density * math.pi * new.radius**2          # disc of unit thickness
            new.inertia[:] = 0.5 * new.mass * new.radius**2
        else:
            new.mass[:] = density * 4.0 / 3.0 * math.pi * new.radius**3
            new.inertia[:] = 0.4 * new.mass * new.radius**2
        new.kn[:], new.ks[:], new.mu[:] = kn, ks, mu
        new.kn_material[:] = kn if kn_material is None else kn_material
        new.ks_material[:] = ks if ks_material is None else ks_material
        new.beta_n[:], new.beta_s[:] = beta_n, beta_s
        new.kind[:] = kind
        new.fixed[:] = 0 if fixed is None else fixed
        new.c_partner[:] = -1
        new.b_partner[:] = -1
        self._append(new)
        return ids

    def _append(self, new):
        for name in self.p.specs:
            setattr(self.p, name, np.concatenate([getattr(self.p, name), getattr(new, name)]))
        self._ready = False

    def add_bonds(self, pairs, kbn, kbs, sigma_c, tau_c):
        """Bond the particle pairs (ids, (M, 2)) with bond stiffness per area k̄n, k̄s [Pa/m] and
        strengths [Pa]; bond radius = the smaller particle radius (PAPER.md §4)."""
        p = self.p
        order = np.argsort(p.id)                 # index of each id
        nb = p.b_partner.shape[1]
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        ia, ib = order[pairs[:, 0]], order[pairs[:, 1]]
        gap = np.linalg.norm(p.x[ia] - p.x[ib], axis=1) - (p.radius[ia] + p.radius[ib])
        far = gap > self.touch_tolerance * np.minimum(p.radius[ia], p.radius[ib])
        if far.any():
            k = int(np.flatnonzero(far)[0])
            raise DEMInputError(f"bond between particles {pairs[k, 0]} and {pairs[k, 1]}: they do not touch (gap "
                                f"{gap[k]:.3g} m); bonds join touching particles only (gap <= "
                                f"{self.touch_tolerance:g} radius).")
        for a, b in pairs:
            for u, w in ((a, b), (b, a)):
                i = order[u]
                free = np.flatnonzero(p.b_partner[i] < 0)
                if free.size == 0:
                    raise ValueError(f"particle {u} has more than {nb} bonds")
                p.b_partner[i, free[0]] = w
        bonded = np.unique(np.concatenate([ia, ib]))       # only this call's particles (other blocks keep theirs)
        r = p.radius[bonded]
        p.bond_kn[bonded], p.bond_ks[bonded] = kbn, kbs
        p.sigma_c[bonded], p.tau_c[bonded] = sigma_c, tau_c
        p.bond_radius[bonded] = r
        p.bond_area[bonded], p.bond_inertia[bonded], p.bond_polar[bonded] = bond_section(self.dim, r)
        p.kind[bonded] = STRUCTURE
        self._bonded = True

    def _prepare(self):
        """Grid, neighbour list and scratch for the current particles; start-state checks;
        forces at the start state."""
        self._allocate()
        self._build_list(self.p.x)
        self._check_start_overlap()
        self.forces(0.0)

    def worst_overlap(self):
        """(largest overlap / smaller radius, row i, row j) over all particle pairs at the current
        positions (the re-sort's cell list is refilled for it); (0, -1, -1) below two particles."""
        p, g, cells = self.p, self.nlist.grid, self._sorter
        if p.n < 2:
            return 0.0, -1, -1
        cells.update(p.x)
        rel = np.zeros(p.n)
        partner = np.full(p.n, -1, dtype=np.int64)
        loops.worst_overlap(p.x, p.radius, cells.cell, cells.start, cells.order, g.ncell, g.periodic,
                            g.row_offsets, g.parts, rel, partner)
        i = int(np.argmax(rel))
        return float(rel[i]), i, int(partner[i])

    def _check_start_overlap(self):
        ratio, i, j = self.worst_overlap()
        if ratio > self.overlap_tolerance:
            p = self.p
            raise DEMInputError(
                f"DEM particles {int(p.id[i])} and {int(p.id[j])} overlap by {ratio:.3g} of the smaller radius at the "
                f"start (x = {np.round(p.x[i], 6).tolist()} and {np.round(p.x[j], 6).tolist()}); allowed: "
                f"{self.overlap_tolerance:g}. Space the particles out or reduce their radius.")

    def check_dt(self, dt, key="dem.dt"):
        """Raise DEMInputError if dt [s] exceeds the critical step (names the key and the limit);
        the limit is kept (step() checks a larger dt against it until the next re-sort)."""
        limit = self.critical_dt()
        self._dt_limit = limit
        if not (0.0 < dt <= limit):
            raise DEMInputError(f"scene key '{key}': {dt:g} s exceeds the DEM critical step {limit:.3g} s "
                                f"(2/ω_max from stiffness and mass); allowed: 0 < dt <= {limit:.3g} s, or 'auto'.")

    def _prepare_after_restore(self):
        """As _prepare, but keep the restored forces (they were computed with the half-step
        velocities of the step that produced the checkpoint) and rebuild the neighbour list
        from the restored x_list and slots, which reproduces the list of the checkpointed run
        exactly (neighbours.py): resuming is bit-for-bit.  A checkpoint taken before the first
        step holds no list yet: prepare as at the start."""
        if self.step_count == 0:
            self._prepare()
            return
        self._allocate()
        self._build_list(self.p.x_list)

    def _allocate(self):
        p = self.p
        rmax = float(p.radius.max()) if p.n else 1.0
        self.nlist = NeighbourList(self.lo, self.hi, self.dim, rmax, skin_for(rmax))
        self._sorter = CellList(self.nlist.grid, p.n)
        self.index_of = np.zeros(p.n, dtype=np.int32)
        loops.index_by_id(p.id, self.index_of)
        self._full = np.zeros(p.n, dtype=np.int8)
        self._near_wall = np.ones(p.n, dtype=np.int8)   # may touch a wall before the next build
        self._broken = np.zeros(p.b_partner.shape, dtype=np.int8)
        self._bond_pair = np.empty(p.b_partner.shape + (9,))     # scratch of loops.bond_forces
        self._bonded = bool((p.b_partner >= 0).any())
        self._g = np.zeros(3)
        self._g[:self.dim] = self.gravity
        self._gd = self._g[:self.dim]
        self._bounds = np.empty(0, dtype=np.int64)
        self.walls.place(self.t)
        self._wall_n = self._wall_normals()
        self._ready = True

    def _wall_normals(self):
        """Unit normal of each wall's plane (0 for a 3D wall given by one axis: no plane)."""
        w = self.walls
        if self.dim == 2:
            normal = np.stack([-w.e1[:, 1], w.e1[:, 0], np.zeros(len(w.names))], axis=1)
        else:
            normal = np.cross(w.e1, w.e2)
        size = np.linalg.norm(normal, axis=1)
        return np.where(size[:, None] > 0, normal / np.where(size > 0, size, 1.0)[:, None], 0.0)

    def _build_list(self, x_ref):
        """Rebuild the neighbour list from positions x_ref (neighbours.NeighbourList.build) and
        keep the slot specs at the width it chose."""
        p, w = self.p, self.walls
        width = self.nlist.build(p, x_ref)
        for spec in slot_specs(width):
            p.specs[spec.name] = spec
        fixed = np.array([type(m) is Fixed for m in w.motions], dtype=np.int8)
        neighbours.wall_candidates(x_ref, p.radius, self.nlist.half_skin(), w.o, w.e1, w.e2, w.length, fixed, p.c_wall,
                                   self._near_wall)

    # ------------------------------------------------------------------ physics
    def forces(self, dt):
        """Contact + bond forces and torques at the current positions; dt is the step over
        which the shear springs and bonds integrate the relative velocity (0: evaluate only).
        The neighbour list must be current (step() rebuilds it when needed)."""
        p, g, nl = self.p, self.nlist.grid, self.nlist
        w = self.walls
        if self._wall_n.shape[0] != w.o.shape[0]:      # walls added since the last preparation
            self._wall_n = self._wall_normals()
            self._near_wall[:] = 1                      # every particle checks them until the next build
        nt = self.threads or numba.get_num_threads()
        bounds = self._bounds
        if bounds.size != nt + 1:                       # scratch of the per-thread slab groups
            bounds = self._bounds = np.empty(nt + 1, dtype=np.int64)
        n_full = loops.contact_forces(p.x, p.v, p.w, p.radius, p.mass, p.kn_material, p.ks_material, p.beta_n,
                                      p.beta_s, p.mu,
                                      nl.cells.order, nl.cells.start, g.slabs, bounds, nl.rows, nl.params, p.c_slots,
                                      p.c_shear, w.o, self._wall_n, w.e1, w.e2, w.length, w.v, w.mu, p.c_wall,
                                      p.c_wall_shear, self._near_wall, dt, p.force, p.torque, p.c_n, self._full,
                                      self.no_pull)
        if n_full:
            bad = p.id[np.flatnonzero(self._full)][:10].tolist()
            raise RuntimeError(f"DEM particles {bad} touch more than {p.c_wall.shape[1]} walls at once")
        if self._bonded:
            n_broken = loops.bond_forces(p.x, p.v, p.w, p.radius, p.id, self.index_of, p.b_partner, p.b_fn,
                                         p.b_fs, p.b_m, p.bond_kn, p.bond_ks, p.bond_area, p.bond_inertia,
                                         p.bond_polar, p.bond_radius, p.sigma_c, p.tau_c, self.moment_factor,
                                         dt, p.force, p.torque, p.b_sigma, p.b_tau, self._broken,
                                         self._bond_pair)
            if n_broken:
                self._log_breaks()

    def _log_breaks(self):
        """Log each bond that broke in this step once (from its lower-id side) and remove it
        from both particles: it never comes back; the pair keeps only the linear contact."""
        p = self.p
        rows, slots = np.nonzero(self._broken)
        self.nlist.unbond(p, rows, p.b_partner[rows, slots], self.index_of)
        for i, b in zip(rows, slots):
            partner = int(p.b_partner[i, b])
            if p.id[i] < partner:
                mode = int(self._broken[i, b])
                self.breaks.append(BondBreak(self.t, int(p.id[i]), partner, mode,
                                             float(p.b_sigma[i, b]), float(p.b_tau[i, b])))
                self.break_counts[MODE_NAMES[mode]] += 1
        p.b_partner[rows, slots] = -1

    def step(self, dt):
        """One leapfrog step of dt [s] (KDK, module docstring)."""
        if not self._ready:
            self._prepare()
        if self._dt_limit is None or dt > self._dt_limit or self.step_count % self.resort_every == 0:
            # the critical step changes with the contacts: computed at the start, at every
            # re-sort, and again for a dt above the last limit
            self.check_dt(dt)
        p = self.p
        moved = loops.kick_drift(p.v, p.w, p.force, p.torque, p.mass, p.inertia, p.fixed, self._gd,
                                 p.f_fluid, p.f_applied, p.beta, p.u_fluid, 0.5 * dt, p.impulse, self.dim == 2,
                                 self.local_damping, p.x, dt, p.x_list, self.nlist.half_skin())
        self.t += dt
        self.step_count += 1
        self.walls.place(self.t)
        self._finish_step(dt, moved)

    def _finish_step(self, dt, moved):
        """The rest of a step after its drift: re-sort or rebuild the list, forces, second half kick."""
        p = self.p
        if self.step_count % self.resort_every == 0:
            self.resort(rebuild=moved > 0)
        elif moved:
            self._build_list(p.x)
        self.forces(dt)
        self._kick(dt)

    def _kick(self, dt):
        p = self.p
        loops.kick(p.v, p.w, p.force, p.torque, p.mass, p.inertia, p.fixed, self._gd, p.f_fluid,
                   p.f_applied, p.beta, p.u_fluid, 0.5 * dt, p.impulse, self.dim == 2, self.local_damping)

    def advance(self, dt, n):
        """n steps of dt [s], the same as n calls of step(dt) to the last bit, with the steps where
        nothing needs Python (no list rebuild, re-sort, critical-step check or bond break) run in
        one compiled loop (loops.substeps: the sub-steps of a coupling step cost the numba call
        overheads of one).  Walls with a motion other than linear take the step() path."""
        if not self._ready:
            self._prepare()
        lin, u, start, stop, other = self.walls._motion_groups()
        if other or self._wall_n.shape[0] != self.walls.o.shape[0]:
            for _ in range(n):
                self.step(dt)
            return
        p, w = self.p, self.walls
        done = 0
        while done < n:
            if self._dt_limit is None or dt > self._dt_limit:
                self.step(dt)
                done += 1
                continue
            nt = self.threads or numba.get_num_threads()
            if self._bounds.size != nt + 1:
                self._bounds = np.empty(nt + 1, dtype=np.int64)
            nl = self.nlist
            clock = np.array([self.t])
            counter = np.array([self.step_count], dtype=np.int64)
            particles = loops.ParticleArrays(p.x, p.v, p.w, p.force, p.torque, p.mass, p.inertia, p.fixed, p.f_fluid,
                                             p.f_applied, p.beta, p.u_fluid, p.impulse, p.x_list, p.radius,
                                             p.kn_material, p.ks_material, p.beta_n, p.beta_s, p.mu, p.id)
            contacts = loops.ContactList(nl.cells.order, nl.cells.start, nl.grid.slabs, self._bounds, nl.rows,
                                         nl.params, p.c_slots, p.c_shear, p.c_n, self._full)
            walls = loops.WallArrays(w.o0, w.o, self._wall_n, w.e1, w.e2, w.length, w.v, w.mu, p.c_wall,
                                     p.c_wall_shear, self._near_wall, lin, u, start, stop)
            bonds = loops.BondArrays(self.index_of, p.b_partner, p.b_fn, p.b_fs, p.b_m, p.bond_kn, p.bond_ks,
                                     p.bond_area, p.bond_inertia, p.bond_polar, p.bond_radius, p.sigma_c, p.tau_c,
                                     p.b_sigma, p.b_tau, self._broken, self._bond_pair)
            k, status, moved = loops.substeps(n - done, dt, clock, counter, self.resort_every, self.dim == 2,
                                              self.local_damping, nl.half_skin(), self._bonded, self.moment_factor,
                                              self.no_pull, self._gd, *particles, *contacts, *walls, *bonds)
            self.t, self.step_count = float(clock[0]), int(counter[0])
            done += k
            if status == loops.SUBSTEPS_DONE:
                break
            if status == loops.SUBSTEPS_START:
                self.step(dt)
            elif status == loops.SUBSTEPS_AFTER_DRIFT:
                self._finish_step(dt, moved)
            else:                                        # SUBSTEPS_AFTER_BONDS
                if self._full.any():
                    bad = p.id[np.flatnonzero(self._full)][:10].tolist()
                    raise RuntimeError(f"DEM particles {bad} touch more than {p.c_wall.shape[1]} walls at once")
                if self._broken.any():
                    self._log_breaks()
                self._kick(dt)
            done += 1

    def resort(self, rebuild=True):
        """Permute every particle array into cell order (memory locality) and rebuild the
        neighbour list if the order changed or `rebuild` (some particle left its skin)."""
        p = self.p
        self._sorter.update(p.x)
        order = self._sorter.order
        if not np.array_equal(order, np.arange(p.n, dtype=order.dtype)):
            p.permute(order)
            loops.index_by_id(p.id, self.index_of)
            rebuild = True
        if rebuild:
            self._build_list(p.x)

    def critical_dt(self):
        """Stable leapfrog step [s]: 2/ω_max with ω_max² bounded per particle by Gershgorin over
        its contacts (at least two) and bonds (loops.stiffness_bound)."""
        if not self._ready:
            self._prepare()
        p = self.p
        if p.n == 0:
            return math.inf
        omega2 = np.zeros(p.n)
        loops.stiffness_bound(p.x, p.mass, p.inertia, p.radius, p.id, p.kind, p.kn, p.ks, p.kn_material, p.ks_material,
                              self.nlist.rows, p.c_slots, p.c_n, p.b_partner, p.bond_kn, p.bond_ks,
                              p.bond_area, 2, self.dim, omega2)
        return 2.0 / math.sqrt(omega2.max())

    # ------------------------------------------------------------------ views
    def by_id(self, name):
        """Array `name` ordered by particle id."""
        a = getattr(self.p, name)
        out = np.empty_like(a)
        out[self.p.id] = a
        return out

    def index(self, ids):
        """Current array rows of particles `ids` (rows change when the arrays are re-sorted)."""
        if not self._ready:
            self._prepare()
        return self.index_of[np.asarray(ids)]

    def intact_bonds(self):
        """(M, 2) array of intact bonded id pairs (each once)."""
        p = self.p
        i, b = np.nonzero(p.b_partner >= 0)
        a, c = p.id[i], p.b_partner[i, b]
        keep = a < c
        return np.stack([a[keep], c[keep]], axis=1)

    def take_breaks(self):
        out, self.breaks = self.breaks, []
        return out
