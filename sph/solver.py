"""The WCSPH solver: particle sets, cell lists, the chosen terms, one step of the integrator.

Orchestration only: no particle is indexed here.  Built from a plain `SPHConfig` (the coupler
translates a scene into it), so `sph` never depends on the scene format or on a DEM engine.
"""
import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from sph import integrator, pair_loops, stability, terms
from sph.boundaries import make_motion
from sph.cell_list import CellList, Grid
from sph.jit import specialise
from sph.kernels import Kernel
from sph.particles import boundary_set, fluid_set, structure_set

DIFFUSION = {"none": terms.diffusion_none, "molteni": terms.diffusion_molteni,
             "fourtakas": terms.diffusion_fourtakas}
# (laminar model, artificial viscosity on?) -> the composed pair term
VISCOSITY = {("none", False): terms.viscosity_none, ("morris", False): terms.viscosity_morris,
             ("none", True): terms.viscosity_artificial, ("morris", True): terms.viscosity_morris_artificial}
CLUMP = {"none": terms.clump_none, "monaghan": terms.clump_monaghan}
PRESSURE = {"density": terms.pressure_density, "volume": terms.pressure_volume}


@dataclass
class SPHConfig:
    """Everything the solver needs, in SI units ([m], [s], [kg], [Pa]; 2D masses per unit depth)."""
    dim: int
    dx: float                      # particle spacing Δx [m]
    h: float                       # smoothing length [m]
    domain_lo: np.ndarray
    domain_hi: np.ndarray
    periodic: tuple
    rho0: float = 1000.0           # reference density [kg/m^3]
    sound_speed: float = 20.0      # c_s [m/s]
    gamma: float = 7.0
    background_pressure: float = 0.0   # p_back added to the Tait pressure [Pa] (flows without a free surface)
    mu: float = 1.0e-3             # dynamic viscosity [Pa s]
    gravity: np.ndarray = None     # [m/s^2]
    kernel: str = "wendland_c2"
    viscosity: str = "morris"      # laminar viscosity model: morris | none
    artificial_alpha: float = 0.0  # α of Monaghan's artificial viscosity, added when > 0
    pressure_form: str = "density"  # eq. 43 pressure term: density (the paper's) | volume (sph/terms.py)
    clump: str = "monaghan"
    clump_eps_neg: float = 0.2     # ε_R of eq. 45 for p < 0
    clump_eps_pos: float = 0.0     # factor for p > 0 (Monaghan 2000 uses 0.01)
    clump_n: int = 4                # exponent n of eq. 45
    diffusion: str = "none"
    diffusion_delta: float = 0.1
    cfl: float = 0.25
    viscous_factor: float = 0.125
    force_factor: float = 0.25
    fixed_dt: float = 0.0          # 0 = adaptive
    resort_every: int = 50         # steps between re-sorts of the fluid arrays by cell
    cell_split: int = 2            # cells of size 2h / cell_split (see sph/cell_list.Grid)
    density_band: tuple = (0.8, 1.2)
    on_violation: str = "exclude"  # a particle out of the band, the domain or into a wall: exclude | stop
    exclude_cap: float = 1e-3      # exclude: the run stops once the excluded mass passes this fraction
    tension: str = "clip"          # clip: fluid pressure >= -tension_limit B (sph.terms.tension_floor) | keep
    tension_limit: float = 0.01    # the largest tension kept by clip, as a fraction of B

    @property
    def b(self):
        """Tait stiffness B = c_s² ρ0 / γ [Pa] (eq. 46)."""
        return self.sound_speed**2 * self.rho0 / self.gamma


@dataclass
class WallBlock:
    """A block of boundary ("wall") particles.  `boxes`: the wall material, for the crossed-wall
    check; `motion`: prescribed rigid motion (sph/boundaries.py).  `volumes` [m^d]: per-particle
    (or one) volume, wall mass ρ0·volume (default Δx^d).
    An `external` block is a structure of DEM particles (PAPER.md §4): its x, v, a are set from
    outside each step (FluidSolver.set_external_block), the fluid's force on each of its particles
    is gathered back (FluidSolver.external_force); it deforms, so it has no boxes and no motion.
    `inside_radius` [m] (external blocks): per-particle (or one) radius of the "fluid inside the
    structure" count (FluidSolver.fluid_inside), at most the kernel support 2h."""
    name: str
    points: np.ndarray
    boxes: list = field(default_factory=list)
    motion: dict = field(default_factory=lambda: {"type": "fixed"})
    external: bool = False
    volumes: np.ndarray = None
    inside_radius: np.ndarray = None


class Timers:
    """Accumulated wall time per stage [s]."""

    def __init__(self):
        self.total = {}

    def add(self, stage, seconds):
        self.total[stage] = self.total.get(stage, 0.0) + seconds


class FluidSolver:
    """WCSPH solver state and step.  `fluid`, `walls` are ParticleSets; `t` [s], `step_count`.
    The solver takes ownership of fluid_x, fluid_rho and fluid_v (it integrates them in place)."""

    def __init__(self, cfg, fluid_x, fluid_rho, fluid_v, walls):
        self.cfg = cfg
        dim = cfg.dim
        self.kernel = Kernel(cfg.kernel, dim, cfg.h)
        self.grid = Grid(cfg.domain_lo, cfg.domain_hi, self.kernel.support, cfg.periodic, cfg.cell_split)
        self.g3 = np.zeros(3)
        self.g3[:dim] = cfg.gravity if cfg.gravity is not None else 0.0
        self.vol0 = cfg.dx**dim
        self._build_fluid(fluid_x, fluid_rho, fluid_v)
        self._build_walls(walls)
        self.cell_f = CellList(self.grid, self.fluid.n)
        self.cell_w = CellList(self.grid, self.walls.n)
        # the terms as the drivers take them: their index in the terms' tuples (sph/terms.py)
        self.diffusion = terms.choice(terms.DIFFUSION_TERMS, DIFFUSION[cfg.diffusion])
        self.viscosity = terms.choice(terms.VISCOSITY_TERMS, VISCOSITY[(cfg.viscosity, cfg.artificial_alpha > 0.0)])
        self.clump = terms.choice(terms.CLUMP_TERMS, CLUMP[cfg.clump])
        self.pressure = terms.choice(terms.PRESSURE_TERMS, PRESSURE[cfg.pressure_form])
        # the pair drivers with the kernel shape fixed, compiled once per shape and cached
        k = self.kernel
        self._continuity_rate = specialise(pair_loops.continuity_rate, kdfq=k.dfq)
        self._momentum_rate = specialise(pair_loops.momentum_rate, kf=k.f, kdfq=k.dfq)
        self._wall_extrapolation = specialise(pair_loops.wall_extrapolation, kf=k.f)
        # compiled only for scenes with structure particles (a fluid-only scene never loads it)
        self._wall_reaction = specialise(pair_loops.wall_reaction, kf=k.f, kdfq=k.dfq) if self.external else None
        self.inv_f_dp = 1.0 / self.kernel.f.py_func(cfg.dx / cfg.h)
        self.eta2 = 0.01 * cfg.h**2
        self.alpha_c_h = cfg.artificial_alpha * cfg.sound_speed * cfg.h
        self.diff_coef = cfg.diffusion_delta * cfg.h * cfg.sound_speed
        self.rho_floor = terms.tension_floor(cfg.tension, cfg.rho0, cfg.b, cfg.gamma, cfg.background_pressure,
                                             cfg.tension_limit)
        self.t = 0.0
        self.step_count = 0
        self.dt = 0.0
        self.timers = Timers()
        self.pair_count = 0          # pair interactions summed over all steps (throughput figures)
        self._flags = np.zeros(self.fluid.n, dtype=np.int8)
        self._n_bad = 0                      # flagged particles at the last check
        self._checked_step = -1              # the step whose last kick checked the state (check)
        self._ext = np.zeros(3)              # the step's min ρ, max ρ, max |v|² (stability.extremes)
        self._ext_at = np.zeros(3, dtype=np.int64)   # ... and the rows where each is reached
        # the run's extremes seen by check(): ρ/ρ0 and |v|/c_s (ensemble rows, the summary)
        self.extremes = {"rho_min": math.inf, "rho_max": -math.inf, "speed_over_c_max": 0.0}
        # particles taken out of the fluid (on_violation: exclude): totals, and the records the
        # driver has not yet written (take_exclusions)
        self.excluded = {"particles": 0, "mass": 0.0, "mass_start": 0.0}
        self._exclusions = []
        self.cell_w.update(self.walls.x)
        self.evaluate()

    # ------------------------------------------------------------------ setup
    def _build_fluid(self, x, rho, v):
        cfg = self.cfg
        n = x.shape[0]
        f = fluid_set(cfg.dim, n)
        f.id[:] = np.arange(n)
        # the solver takes ownership of the initial arrays (no copies: memory per particle is
        # what the solver holds, also while it is being built)
        f.x = np.ascontiguousarray(x, dtype=np.float64).reshape(n, cfg.dim)
        f.v = np.ascontiguousarray(v, dtype=np.float64).reshape(n, cfg.dim)
        f.rhat = np.ascontiguousarray(rho, dtype=np.float64).reshape(n)
        np.multiply(f.rhat, self.vol0, out=f.m)    # consistent volume Δx^d per particle
        self.fluid = f
        self.n_fluid_ids = n       # fluid ids are 0 .. n_fluid_ids - 1; the walls' follow

    def _build_walls(self, blocks):
        cfg = self.cfg
        pts = [b.points for b in blocks]
        n = sum(p.shape[0] for p in pts)
        w = boundary_set(cfg.dim, n)
        w.id[:] = self.n_fluid_ids + np.arange(n)
        if n:
            w.x[:] = np.concatenate(pts)
            w.block[:] = np.concatenate([np.full(p.shape[0], k) for k, p in enumerate(pts)])
        w.x0[:] = w.x
        w.m[:] = cfg.rho0 * self.vol0
        w.rho[:] = cfg.rho0
        offsets = np.concatenate([[0], np.cumsum([p.shape[0] for p in pts])]).astype(np.int64)
        self.block_slices = [slice(int(offsets[k]), int(offsets[k + 1])) for k in range(len(blocks))]
        for b, sl in zip(blocks, self.block_slices):
            if b.volumes is not None:
                w.m[sl] = cfg.rho0 * np.asarray(b.volumes, dtype=np.float64)
        self.walls = w
        self.wall_blocks = blocks
        self._build_structure(blocks)
        self.motions = [make_motion(cfg.dim, b.motion) for b in blocks]
        self.moving = [(k, np.flatnonzero(w.block == k)) for k, b in enumerate(blocks)
                       if (b.motion or {}).get("type", "fixed") != "fixed"]
        self.block_boxes = [(np.asarray(lo), np.asarray(hi)) for b in blocks for (lo, hi) in b.boxes]
        self.box_owner = [k for k, b in enumerate(blocks) for _ in b.boxes]
        self._wall_boxes_at(0.0)

    def _build_structure(self, blocks):
        """The external blocks: `external` maps block index -> its rows (a slice) in the structure
        set, which holds one row per external wall particle (forces, inside counts)."""
        cfg = self.cfg
        ext = [k for k, b in enumerate(blocks) if b.external]
        for k in ext:
            b = blocks[k]
            if b.boxes:
                raise ValueError(f"wall block {b.name!r} is external (a deforming structure): it takes no boxes")
            if (b.motion or {}).get("type", "fixed") != "fixed":
                raise ValueError(f"wall block {b.name!r} is external: its motion comes from outside, not "
                                 f"motion {b.motion!r}")
        walls_of = [np.arange(self.block_slices[k].start, self.block_slices[k].stop) for k in ext]
        n = sum(a.size for a in walls_of)
        st = structure_set(cfg.dim, n)
        self.external = {}
        row = 0
        for k, idx in zip(ext, walls_of):
            sl = slice(row, row + idx.size)
            st.wall[sl] = idx
            r = blocks[k].inside_radius
            st.radius[sl] = 0.0 if r is None else np.asarray(r, dtype=np.float64)
            self.external[k] = sl
            row += idx.size
        if n:
            st.id[:] = self.walls.id[st.wall]
            if st.radius.max() > self.kernel.support:
                raise ValueError(f"inside_radius {st.radius.max():.4g} m exceeds the kernel support "
                                 f"{self.kernel.support:.4g} m (the count searches the kernel stencil only)")
        self.structure = st

    def set_external_block(self, k, x, v, a):
        """Place external block k: positions x [m], velocities v [m/s], accelerations a [m/s²],
        (n_k, dim) arrays in the block's particle order (as given at construction).  Takes effect
        in the next step() / evaluate() (the wall cell list is rebuilt each step)."""
        if k not in self.external:
            raise ValueError(f"wall block {k} is not external; external blocks: {sorted(self.external)}")
        w, sl = self.walls, self.block_slices[k]
        shape = (sl.stop - sl.start, self.cfg.dim)
        for name, val in (("x", x), ("v", v), ("a", a)):
            val = np.asarray(val, dtype=np.float64)
            if val.shape != shape:
                raise ValueError(f"set_external_block({k}): {name} has shape {val.shape}, expected {shape}")
            getattr(w, name)[sl] = val

    def external_force(self, k):
        """(n_k, dim) force [N; N per unit thickness in 2D] of the fluid on each particle of external
        block k at the current time level (the last step or evaluate), in the block's order; a view
        that the next step overwrites (copy it to keep it)."""
        return self.structure.force[self.external[k]]

    def fluid_inside(self, k):
        """Number of (fluid particle, particle of external block k) pairs closer than the block's
        inside_radius at the current time level: 0 unless fluid has entered the structure (a fluid
        particle inside two radii counts twice)."""
        return int(self.structure.n_inside[self.external[k]].sum())

    def _wall_boxes_at(self, t):
        """The boxes a fluid particle must not enter (stability CROSSED) at time t: each block's
        wall material shrunk by Δx/2, to the centres of its outer particle layer.  Between the
        wall's surface and those centres a fluid particle is touching the wall, not through it:
        a particle sliding down a wall at the free-surface corner, where no pressure pushes it
        back, reaches the surface (measured: 1.8 µm past it at 0.06 m/s, sphdem stress).  A box
        thinner than 2 Δx shrinks by a quarter of its size instead, so it never vanishes."""
        dim = self.cfg.dim
        nb = len(self.block_boxes)
        self.box_lo = np.zeros((nb, dim))
        self.box_hi = np.zeros((nb, dim))
        for k, ((lo, hi), owner) in enumerate(zip(self.block_boxes, self.box_owner)):
            d = self.motions[owner].displacement(t)
            # Δx/2, but never more than a quarter of the box: a slab one or two layers thick
            # keeps half its thickness as the check; none along a periodic axis (no surface there)
            shrink = np.minimum(0.5 * self.cfg.dx, 0.25 * (np.asarray(hi) - np.asarray(lo)))
            shrink = np.where(np.asarray(self.grid.period)[:dim] > 0, 0.0, shrink)
            self.box_lo[k] = lo + d + shrink
            self.box_hi[k] = hi + d - shrink

    def move_walls(self, t):
        """Place moving wall blocks at time t (x = x0 + d(t), v = v(t), a = a(t))."""
        if not self.moving:
            return False
        w = self.walls
        for k, sel in self.moving:
            mot = self.motions[k]
            w.x[sel] = w.x0[sel] + mot.displacement(t)
            w.v[sel] = mot.velocity(t)
            w.a[sel] = mot.acceleration(t)
        self._wall_boxes_at(t)
        return True

    # ------------------------------------------------------------------ evaluation
    def evaluate(self):
        """Neighbour lists and a^{n} at the current positions/density (used at t = 0 and restore)."""
        self.cell_f.update(self.fluid.x)
        if self.external:
            self.cell_w.update(self.walls.x)
        self._continuity()      # not needed for a^n, but compiles the driver before step 1
        self._pressure_and_walls()
        self._momentum()
        if self.external:
            self._structure_forces()

    def _pressure_and_walls(self, dt=0.0):
        """ρ̂ += dt dρ̂/dt (dt = 0 at evaluate), EOS, then the wall boundary state."""
        self._particle_state(dt)
        self._walls_state()

    def _particle_state(self, dt):
        cfg, f = self.cfg, self.fluid
        tic = time.perf_counter()
        pair_loops.particle_state(f.rhat, f.drho, dt, f.eps, f.m, cfg.rho0, cfg.b, cfg.gamma, f.p, f.rho, f.pr,
                                  f.vol, cfg.background_pressure, self.rho_floor)
        self.timers.add("eos", time.perf_counter() - tic)

    def _walls_state(self):
        cfg, f, w, k = self.cfg, self.fluid, self.walls, self.kernel
        tic = time.perf_counter()
        if w.n:
            g = self.grid
            self._wall_extrapolation(self._wall_rows(), w.x, w.v, w.a, self.cell_w.cell, f.x, f.v, f.rho, f.p,
                                     self.cell_f.start, self.cell_f.order, g.ncell, g.periodic, g.split,
                                     g.row_offsets, g.parts, g.period, cfg.h, k.w_scale, k.f, self.g3,
                                     cfg.rho0, cfg.b, 1.0 / cfg.gamma,
                                     w.p, w.vfluid, w.wsum, w.rho, w.pr, w.vslip, cfg.background_pressure)
        self.timers.add("boundary", time.perf_counter() - tic)

    def _wall_rows(self):
        """The wall particles whose boundary state this solver computes: all of them."""
        if getattr(self, "_all_walls", None) is None or self._all_walls.size != self.walls.n:
            self._all_walls = np.arange(self.walls.n, dtype=np.int64)
        return self._all_walls

    def _momentum(self):
        cfg, f, w, k = self.cfg, self.fluid, self.walls, self.kernel
        tic = time.perf_counter()
        self._momentum_rate(f.x, f.v, f.rho, f.m, f.pr, cfg.mu, self.cell_f.cell,
                            self.cell_f.start, self.cell_f.order,
                            w.x, w.vslip, w.rho, w.m, w.pr, self.cell_w.start, self.cell_w.order,
                            *self._grid_args(), cfg.h, k.f_scale, k.f, k.dfq,
                            self.viscosity, self.clump, self.inv_f_dp, cfg.clump_n, cfg.clump_eps_neg,
                            cfg.clump_eps_pos, self.alpha_c_h,
                            self.eta2, self.g3, f.ext_acc, f.acc, f.n_pairs, f.rhat, self.pressure)
        self.timers.add("momentum", time.perf_counter() - tic)

    def _structure_forces(self):
        """Fluid force on every external wall particle (Newton's third law of the fluid–wall pair
        terms just added by _momentum) and the fluid-inside counts."""
        cfg, f, w, k, st, g = self.cfg, self.fluid, self.walls, self.kernel, self.structure, self.grid
        tic = time.perf_counter()
        self._wall_reaction(st.wall, st.radius, w.x, w.vslip, w.rho, w.m, w.pr, self.cell_w.cell,
                            f.x, f.v, f.rho, f.m, f.pr, cfg.mu, self.cell_f.start, self.cell_f.order,
                            g.ncell, g.periodic, g.split, g.row_offsets, g.parts, g.period, cfg.h, k.f_scale,
                            k.f, k.dfq, self.viscosity, self.clump, self.inv_f_dp, cfg.clump_n, cfg.clump_eps_neg,
                            cfg.clump_eps_pos, self.alpha_c_h, self.eta2, st.force, st.n_inside, f.rhat, self.pressure)
        self.timers.add("structure_forces", time.perf_counter() - tic)

    def _grid_args(self):
        g = self.grid
        # one slab group per thread (cell_list.slab_groups); the grouping never changes results
        bounds = np.empty(numba.get_num_threads() + 1, dtype=np.int64)
        return g.ncell, g.periodic, g.split, g.row_offsets, g.half_row_offsets, g.parts, g.slabs, bounds, g.period

    def _continuity(self):
        cfg, f, w, k = self.cfg, self.fluid, self.walls, self.kernel
        tic = time.perf_counter()
        self._continuity_rate(f.x, f.v, f.rhat, f.m, f.vol, self.cell_f.cell, self.cell_f.start,
                              self.cell_f.order, w.x, w.v, w.m, self.cell_w.start,
                              self.cell_w.order, *self._grid_args(), cfg.h,
                              k.f_scale, k.dfq, self.diffusion, self.diff_coef, cfg.rho0, cfg.b,
                              1.0 / cfg.gamma, self.g3, self.eta2, f.drho, f.eps, f.rho)
        self.timers.add("continuity", time.perf_counter() - tic)

    # ------------------------------------------------------------------ time step
    def dt_limits(self):
        """The stable steps [s] at the current state: {'cfl':…, 'viscous':…, 'force':…}."""
        cfg = self.cfg
        v_max, a_max = self._max_speed_and_acceleration()
        return terms.dt_limits(cfg.h, cfg.sound_speed, v_max, cfg.mu / cfg.rho0, a_max,
                               cfg.cfl, cfg.viscous_factor, cfg.force_factor)

    def _max_speed_and_acceleration(self):
        """(max |v| [m/s], max |a| [m/s²]) over the fluid."""
        return integrator.max_norm(self.fluid.v), integrator.max_norm(self.fluid.acc)

    def next_dt(self):
        """(dt, binding limit name or 'fixed', all limits).  A fixed dt that the flow has made
        unstable stops the run (InstabilityError naming the limit)."""
        limits = self.dt_limits()
        binding = min(limits, key=limits.get)
        if self.cfg.fixed_dt <= 0.0:
            return limits[binding], binding, limits
        if self.cfg.fixed_dt > limits[binding] * (1.0 + 1e-9):
            raise stability.InstabilityError(
                f"run stopped at t = {self.t:.6g} s: the fixed time.dt = {self.cfg.fixed_dt:g} s exceeds the "
                f"{binding} limit {limits[binding]:.3g} s reached by the flow; use time.dt: auto.",
                {"reason": "time step above stability limit", "limit": f"{binding} {limits[binding]:.3g} s",
                 "time": self.t, "step": self.step_count, "particles": []})
        return self.cfg.fixed_dt, "fixed", limits

    def step(self, dt):
        """Advance from t to t + dt (KDK, sph/integrator.py)."""
        cfg, f, w = self.cfg, self.fluid, self.walls
        tic = time.perf_counter()
        integrator.kick_drift(f.x, f.v, f.acc, 0.5 * dt, dt, self.grid.lo, self.grid.period)
        self.t += dt
        self.step_count += 1
        self.dt = dt
        moved = self.move_walls(self.t)
        self.timers.add("integrate", time.perf_counter() - tic)
        tic = time.perf_counter()
        self._neighbours(moved)
        self.timers.add("neighbours", time.perf_counter() - tic)
        self._continuity()
        self._pressure_and_walls(dt)
        self._momentum()
        if self.external:
            self._structure_forces()
        self.pair_count += int(f.n_pairs[:self.n_owned].sum())
        tic = time.perf_counter()
        self._kick_and_check(0.5 * dt)         # the last kick, and the stability check of its state
        self._checked_step = self.step_count
        self.timers.add("integrate", time.perf_counter() - tic)

    def _neighbours(self, moved):
        """The cell lists at the new positions; every resort_every steps the fluid arrays are
        re-sorted by cell (memory locality)."""
        f, w = self.fluid, self.walls
        self.cell_f.update(f.x)
        if self.step_count % self.cfg.resort_every == 0:
            f.permute(self.cell_f.order)
            self.cell_f.sorted()
        if moved or self.external:
            self.cell_w.update(w.x)

    @property
    def n_owned(self):
        """Rows of the fluid set this solver integrates (all of them; a rank of a distributed run
        also holds halo rows after these, sph/distributed.py)."""
        return self.fluid.n

    @property
    def n_fluid(self):
        """Fluid particles of the whole run."""
        return self.fluid.n

    def pair_total(self):
        """Pair interactions summed over all steps (throughput figures)."""
        return self.pair_count

    def frame_sets(self):
        """The particle sets a frame or a checkpoint writes: {'fluid': ..., 'boundary': ...}."""
        return {"fluid": self.fluid, "boundary": self.walls}

    # ------------------------------------------------------------------ checks
    def _kick_and_check(self, half_dt):
        """v += half_dt · a (half_dt = 0: none) and the per-particle checks of the resulting state,
        then its extremes (stability.kick_check_and_extremes); keeps the number of flagged particles
        and the extremes (self._ext, self._ext_at) for check()."""
        cfg, f, n = self.cfg, self.fluid, self.n_owned
        if self._flags.size != n:
            self._flags = np.zeros(n, dtype=np.int8)
        self._n_bad = stability.kick_check_and_extremes(
            f.v[:n], f.acc[:n], half_dt, f.x[:n], f.rhat[:n], f.eps[:n], cfg.rho0, cfg.density_band[0],
            cfg.density_band[1], self.grid.lo, self.grid.hi, self.grid.period, self.box_lo, self.box_hi, self._flags,
            f.rho[:n], self._ext, self._ext_at)

    def check(self, after_step=False):
        """Raise InstabilityError naming the particles and the limit if the state is bad.

        after_step=True: the state is the one the last step() left, so the check step() made with
        its last kick applies (the run loop calls it so, straight after the step); otherwise, or if
        no step ran since the last check, the state is checked now (it may have been edited)."""
        if not (after_step and self._checked_step == self.step_count):
            self._kick_and_check(0.0)
        self._checked_step = -1                # one check per step's flags
        self._track_extremes(self._ext, self._ext_at)    # located by the same pass as the flags
        cfg, n_bad = self.cfg, self._n_bad
        if n_bad == 0:
            return
        bad = np.flatnonzero(self._flags)
        if cfg.on_violation == "exclude" and not np.any(self._flags[bad] == stability.NONFINITE):
            self._exclude(bad)
            return
        code = int(self._flags[bad[0]])
        sel = bad[self._flags[bad] == code][:10]
        self._raise_unstable(code, int((self._flags == code).sum()), [self._flagged(i) for i in sel])

    def _flagged(self, i):
        """What a diagnosis says of the flagged fluid particle in row i."""
        f = self.fluid
        return {"id": int(f.id[i]), "x": f.x[i].tolist(), "v": f.v[i].tolist(),
                "rho_over_rho0": float(f.rhat[i] / f.eps[i] / self.cfg.rho0)}

    def _raise_unstable(self, code, n_particles, particles):
        """InstabilityError for `n_particles` fluid particles that failed check `code`; `particles`:
        the first ten of them (_flagged), in row order."""
        cfg = self.cfg
        limit = {stability.NONFINITE: "finite values",
                 stability.DENSITY: f"{cfg.density_band[0]} <= rho/rho0 <= {cfg.density_band[1]} "
                                    "(scene key stability.density_band)",
                 stability.ESCAPED: f"domain box {self.grid.lo.tolist()} .. {self.grid.hi.tolist()} "
                                    "(scene key domain)",
                 stability.CROSSED: "outside the wall material of every boundary block"}[code]
        diag = {"reason": stability.REASONS[code], "limit": limit, "time": self.t, "step": self.step_count,
                "dt": self.dt, "n_particles": n_particles, "particles": particles}
        first = diag["particles"][0]
        msg = (f"run unstable at t = {self.t:.6g} s (step {self.step_count}, dt = {self.dt:.3g} s): "
               f"{diag['reason']} for {diag['n_particles']} fluid particle(s); allowed: {limit}. "
               f"First: id {first['id']} at x = {np.round(first['x'], 6).tolist()}, "
               f"v = {np.round(first['v'], 4).tolist()} m/s, rho/rho0 = {first['rho_over_rho0']:.4f}.")
        raise stability.InstabilityError(msg, diag)

    def _exclude(self, bad):
        """Take the fluid particles `bad` (rows) out of the fluid (DualSPHysics' excluded particles):
        log each (id, time, position, ρ/ρ0, momentum, the violated check); stop the run once the
        excluded mass passes cfg.exclude_cap of the fluid mass at the first check."""
        f = self.fluid
        fluid_mass = float(f.m.sum()) if self.excluded["mass_start"] == 0.0 else 0.0
        records = [self._exclusion_record(i) for i in bad]
        removed = float(f.m[bad].sum())
        self._remove_rows(bad)
        self._count_exclusions(records, removed, fluid_mass)

    def _exclusion_record(self, i):
        f = self.fluid
        return {"time": self.t, "step": self.step_count, "id": int(f.id[i]),
                "reason": stability.REASONS[int(self._flags[i])], "x": f.x[i].tolist(),
                "rho_over_rho0": float(f.rhat[i] / f.eps[i] / self.cfg.rho0), "mass": float(f.m[i]),
                "momentum": (f.m[i] * f.v[i]).tolist()}

    def _remove_rows(self, bad):
        f = self.fluid
        keep = np.ones(f.n, dtype=np.bool_)
        keep[bad] = False
        f.take(keep)
        self._flags = np.zeros(self.n_owned, dtype=np.int8)
        self.cell_f.update(f.x)

    def _count_exclusions(self, records, removed_mass, fluid_mass):
        """Add the exclusion `records` (row order) of mass `removed_mass` [kg] to the totals; the
        fluid held `fluid_mass` before (used at the first exclusion); stop above the cap."""
        cfg, ex = self.cfg, self.excluded
        if ex["mass_start"] == 0.0:
            ex["mass_start"] = fluid_mass + ex["mass"]
        self._exclusions.extend(records)
        ex["particles"] += len(records)
        ex["mass"] += removed_mass
        share = ex["mass"] / ex["mass_start"]
        if share > cfg.exclude_cap:
            last = self._exclusions[-1]
            raise stability.InstabilityError(
                f"run stopped at t = {self.t:.6g} s (step {self.step_count}): {ex['particles']} fluid particle(s) "
                f"excluded, {100 * share:.3g}% of the fluid mass, above the cap of {100 * cfg.exclude_cap:g}% "
                f"(scene key stability.exclude_cap). Last: id {last['id']} ({last['reason']}) at x = "
                f"{np.round(last['x'], 6).tolist()}, rho/rho0 = {last['rho_over_rho0']:.4f}.",
                {"reason": "excluded mass above the cap", "limit": f"excluded mass <= {cfg.exclude_cap:g} of the fluid",
                 "time": self.t, "step": self.step_count, "excluded": dict(ex),
                 "particles": self._exclusions[-10:]})

    def take_exclusions(self):
        """The exclusion records since the last call (the driver writes them to excluded.csv)."""
        out, self._exclusions = self._exclusions, []
        return out

    def _track_extremes(self, ext, at):
        """Fold this step's smallest and largest ρ/ρ0 (ρ = ρ̂/ε) and largest |v|/c_s (ext, from
        stability.extremes) into extremes, with where and when each was reached (rows `at`)."""
        if self.n_owned:
            self._fold_extremes(ext, lambda k: self._where(int(at[k])))

    def _fold_extremes(self, ext, where):
        """extremes <- this step's (min ρ, max ρ, max |v|²) = ext; where(k): the place of ext[k]."""
        ex = self.extremes
        rho0 = self.cfg.rho0
        lo, hi = float(ext[0]) / rho0, float(ext[1]) / rho0
        speed = math.sqrt(ext[2]) / self.cfg.sound_speed
        if lo < ex["rho_min"]:
            ex["rho_min"], ex["rho_min_at"] = lo, where(0)
        if hi > ex["rho_max"]:
            ex["rho_max"], ex["rho_max_at"] = hi, where(1)
        if speed > ex["speed_over_c_max"]:
            ex["speed_over_c_max"] = speed
            ex["speed_max_at"] = where(2)

    def _where(self, i):
        """{time, id, x} of fluid particle row i now (for the extremes)."""
        f = self.fluid
        return {"time": self.t, "id": int(f.id[i]), "x": [round(float(c), 6) for c in f.x[i]]}

    # ------------------------------------------------------------------ state for output/restart
    def state_arrays(self):
        """Every array that defines the state (for checkpoints), prefixed by set name."""
        out = {f"fluid/{k}": v for k, v in self.fluid.arrays().items()}
        out.update({f"boundary/{k}": v for k, v in self.walls.arrays().items()})
        if self.external:
            # the forces of the last step were evaluated with v^{n+1/2}, which the final kick
            # overwrote: they cannot be recomputed from the rest, so they are saved
            out.update({f"structure/{k}": v for k, v in self.structure.arrays().items()})
        return out

    def restore_arrays(self, arrays, t, step_count, dt):
        sets = {"fluid": self.fluid, "boundary": self.walls, "structure": self.structure}
        for key, val in arrays.items():
            kind, name = key.split("/", 1)
            setattr(sets[kind], name, np.array(val))
        self.t, self.step_count, self.dt = float(t), int(step_count), float(dt)
        self._checked_step = -1
        self._wall_boxes_at(self.t)
        self.cell_f = CellList(self.grid, self.fluid.n)
        self.cell_f.update(self.fluid.x)
        self.cell_w.update(self.walls.x)

    def memory_bytes(self):
        return (self.fluid.nbytes() + self.walls.nbytes() + self.structure.nbytes() + self.cell_f.nbytes()
                + self.cell_w.nbytes())

    def front(self, axis=0):
        """Largest coordinate of the fluid along `axis` [m] (surge-front position)."""
        return float(self.fluid.x[:, axis].max()) if self.fluid.n else math.nan
