"""The coupling step (DESIGN.md, "The coupling step"): one SPH step dt with the DEM sub-cycled
inside it, exchanging voidage, drag, buoyancy, lubrication and structure forces.

`CouplingStep(scene, solver, adapter)` is assembled once from the scene: without free solids no
voidage, sampling, drag or spreading runs; without structures no structure exchange; a
fluid-only scene never builds one (coupler/run: the loop with the fluid part alone).

Time levels of one call `advance(dt)` (n -> n+1):
 1. `dem.kinematics()`: solids at x^n, v^n (bond breaks are read with the outputs' state()).
 2. locate the solids on the coupling grid (cell list of h_c) and find the solid–fluid pairs
    within 2 h_c (and each solid's wall share S^w_p of its kernel support);
 3. voidage ε_f^n at fluid particles (eq. 18) and, by the Shepard filter, ε_p, the wet
    fraction S_p, the fluid velocity ū_f (eq. 21) and ∇p at each solid;
 4. drag coefficient γ_p = β V_p / (1 − ε_p) (eqs. 19–23), buoyancy (coupling.buoyancy) and
    lubrication (eq. 24) from those, on the fluid's share of the open support
    min(S_p / (1 − S^w_p), 1); the SPH force on each structure particle (from the SPH
    evaluation at t^n, Newton's third law of the fluid–structure pair terms);
 5. `dem.apply_fluid_coupling`, `J = dem.advance(dt, n_sub)`: the engine re-evaluates the drag
    γ (ū_f − v) at each sub-step (implicitly) and returns the impulse J_p each solid received;
 6. the free solids' impulse, less the solid–solid lubrication share, goes back to the fluid
    by normalised kernel weights as a velocity change (eqs. 47–48 in impulse form), so the
    momentum handed to the DEM equals minus the momentum the fluid lost, every step;
 7. structure particles are placed in the SPH sums at x^{n+1}, v^{n+1}; the SPH step
    (continuity, EOS with ρ = ρ̂/ε^n, momentum) advances the fluid to t^{n+1}.
The voidage used in the SPH step is the one of t^n (explicit coupling, first order in the
exchange, as in the paper's Fig. 8 loop).
"""
import math
import time

import numpy as np

from coupler.coupling import forces
from coupler.coupling.interpolation import Averaging, apply_velocity_change, wet_fraction_of_open_support
from dem_adapters.base import FREE, STRUCTURE, FluidCoupling
from sph.cell_list import CellList, Grid
from sph.jit import specialise
from sph.kernels import Kernel
from sph.stability import InstabilityError


def solid_volumes(dim, radius, voidage_2d="disc"):
    """(V_force, V_void) [m^d]: the volume the forces use (disc area per unit thickness in 2D,
    sphere volume in 3D) and the one the voidage uses (the same, or in 2D with sphere_layer
    a sphere of diameter 2R in a layer 2R thick: (2/3) π R²)."""
    r = np.asarray(radius, float)
    if dim == 3:
        v = 4.0 / 3.0 * math.pi * r**3
        return v, v
    v = math.pi * r**2
    return v, (2.0 / 3.0 * v if voidage_2d == "sphere_layer" else v)


def structure_volume(dim, radius):
    """Volume of one particle of a close-packed structure [m^d]: 2√3 R² (2D hexagonal), 4√2 R³
    (3D FCC) — the wall mass ρ0 V it has in the SPH sums."""
    r = np.asarray(radius, float)
    return 2.0 * math.sqrt(3.0) * r**2 if dim == 2 else 4.0 * math.sqrt(2.0) * r**3


class CouplingTimers:
    """Wall time per coupling stage [s] (merged into the run summary with the SPH stages)."""

    def __init__(self):
        self.total = {}

    def add(self, stage, tic):
        now = time.perf_counter()
        self.total[stage] = self.total.get(stage, 0.0) + now - tic
        return now


class CouplingStep:
    """The coupling of one scene (module docstring).  Attributes read by the driver:
    `momentum_to_dem`, `momentum_from_fluid` (cumulative, N s), `max_residual` (largest
    per-step |ΣJ + Σ m Δv| / |ΣJ|), `n_sub` (last sub-step count), `timers`."""

    def __init__(self, scene, solver, adapter, dem_dt, structure_block=None, h_c=None):
        self.scene, self.solver, self.dem = scene, solver, adapter
        self.dim = scene["dim"]
        cp = scene["coupling"]
        self.cp = cp
        self.dem_dt = dem_dt
        self.implicit = adapter.capabilities.supports_implicit_drag
        st = adapter.state()
        self.n_dem = st.id.size
        order = np.argsort(st.id)
        kind = st.kind[order]
        self.ids = st.id[order]
        self.free_ids = self.ids[kind == FREE]
        self.struct_ids = self.ids[kind == STRUCTURE]
        self.has_free = self.free_ids.size > 0
        self.has_structure = self.struct_ids.size > 0 and structure_block is not None
        self.structure_block = structure_block
        self.rho_f, self.mu = solver.cfg.rho0, solver.cfg.mu
        self.g3 = solver.g3.copy()
        self.timers = CouplingTimers()
        self.momentum_to_dem = np.zeros(self.dim)
        self.momentum_from_fluid = np.zeros(self.dim)
        self.structure_impulse = np.zeros(self.dim)
        self.max_residual = 0.0
        self.last_residual = 0.0
        self.n_sub = 0
        self.steps = 0
        self.substeps_total = 0        # DEM sub-steps run by this process (with the stage timers)
        radius_by_id = np.empty(self.ids.max() + 1 if self.ids.size else 0)
        radius_by_id[st.id] = st.radius
        self.radius_by_id = radius_by_id
        self.index_of = np.full(radius_by_id.size, -1, dtype=np.int64)
        if self.has_free:
            r = radius_by_id[self.free_ids]
            self.d = 2.0 * r
            self.vol_force, self.vol_void = solid_volumes(self.dim, r, cp["solid_volume_2d"])
            h_c = h_c if h_c is not None else solver.cfg.h
            self.h_c = h_c
            if h_c == solver.cfg.h:
                self.grid, self.own_fluid_cells = solver.grid, False
            else:
                cfg = solver.cfg
                self.grid = Grid(cfg.domain_lo, cfg.domain_hi, 2.0 * h_c, cfg.periodic, cfg.cell_split)
                self.own_fluid_cells = True
                self.cell_fc = CellList(self.grid, solver.fluid.n)
            # the boundary particles on the coupling grid (their share of a solid's kernel support,
            # wet_fraction_of_open_support); the SPH's own wall cell list when the grids agree
            w = solver.walls
            self.vol_w = w.m / solver.cfg.rho0
            if w.n == 0:
                self.cell_wc = None
            elif self.own_fluid_cells:
                self.cell_wc = CellList(self.grid, w.n)
                self.cell_wc.update(w.x)
            else:
                self.cell_wc = solver.cell_w
            self.walls_move = bool(solver.moving) or bool(solver.external)
            self.kernel = Kernel(solver.cfg.kernel, self.dim, h_c)
            self.avg = Averaging(self.grid, self.kernel, self.dim)
            self.cell_s = CellList(self.grid, self.free_ids.size)
            self.particle_forces = forces.make_particle_forces(cp["drag"], cp["buoyancy"])
            self.lub = forces.LUBRICATION[cp["lubrication"]] if cp["lubrication"] != "none" else None
            # the driver with the law compiled in (a function argument costs a slow dispatch per call)
            self.lub_forces = specialise(forces.lubrication_forces, lub=self.lub) if self.lub is not None else None
            # eq. 24's gap cut-off and regularisation as fractions of the diameter [m]
            self.lub_cutoff = cp["lubrication_cutoff"] * float(self.d.max())
            self.lub_min_gap = cp["lubrication_min_gap"] * float(self.d.min())
            self.period = solver.grid.period[:self.dim] if np.any(solver.grid.period > 0) else None
            self.lub_skin = 0.25 * float(self.d.min())
            self.lub_pairs, self.lub_x0 = None, None
            n = self.free_ids.size
            self.wet = np.zeros(n)
            self.wet_force = np.zeros(n)
            self.eps_s = np.ones(n)
            self.u_s = np.zeros((n, self.dim))
            self.gradp = np.zeros((n, self.dim))
            self.gamma = np.zeros(n)
            self.f_explicit = np.zeros((n, self.dim))
            self.f_lub = np.zeros((n, self.dim))
            self.dv = np.zeros((solver.fluid.n, self.dim))
            self.slip = np.zeros((n, self.dim))
        self.coupling_ids = np.concatenate([self.free_ids, self.struct_ids]) if self.has_structure else self.free_ids
        nc = self.coupling_ids.size
        self.c_force = np.zeros((nc, self.dim))
        self.c_beta = np.zeros(nc)
        self.c_u = np.zeros((nc, self.dim))
        self.c_torque = np.zeros((nc, 1 if self.dim == 2 else 3))
        self.index_of[self.coupling_ids] = np.arange(nc)
        self.struct_v_prev = None
        self.breaks = []
        self._row_cache = None
        self._periodic_axes = None

    # ------------------------------------------------------------------ pieces
    def _walls(self):
        """(x_w, V_w, cell list) of the boundary particles on the coupling grid, or None."""
        if self.cell_wc is None:
            return None
        w = self.solver.walls
        if self.walls_move and self.own_fluid_cells:
            self.cell_wc.update(w.x)
        return w.x, self.vol_w, self.cell_wc

    def _fluid_cells(self):
        if self.own_fluid_cells:
            self.cell_fc.update(self.solver.fluid.x)
            return self.cell_fc
        return self.solver.cell_f

    def start(self):
        """t = 0: structure particles into the SPH sums, the voidage ε_f, and ρ̂ = ε ρ with the
        fluid masses m = ε ρ Δx^d (solids take the place of fluid), then a^0."""
        f = self.solver.fluid
        self.place_structure()
        if self.has_free:
            self.solver.cell_f.update(f.x)
            self.refresh_voidage()
            f.rhat *= f.eps
            f.m *= f.eps
        self.solver.evaluate()

    def _rows_of(self, engine_ids, ids):
        """Rows of `ids` (self.free_ids or self.struct_ids) in arrays aligned with `engine_ids`
        (the engine's current order).  Kept until the engine re-orders its particles (checked
        by comparing the ids: cheaper than building the map at every call)."""
        cache = self._row_cache
        if cache is None or not forces.same_ids(cache[0], engine_ids):
            pos = np.empty(engine_ids.max() + 1, dtype=np.int64)
            pos[engine_ids] = np.arange(engine_ids.size)
            cache = self._row_cache = (engine_ids.copy(), pos[self.free_ids], pos[self.struct_ids])
        if ids is self.free_ids:
            return cache[1]
        if ids is self.struct_ids:
            return cache[2]
        raise ValueError("rows are kept for the free and the structure ids only")

    def _rows(self, st, ids, a):
        """a (aligned with st.id) re-ordered to follow `ids`."""
        return a[self._rows_of(st.id, ids)]

    def state(self):
        """dem.state(), keeping its bond breaks for the driver (take_breaks)."""
        st = self.dem.state()
        self.breaks.extend(st.breaks)
        return st

    def kinematics(self):
        """dem.kinematics() (id, x, v, mass), keeping any bond breaks it carries (take_breaks)."""
        st = self.dem.kinematics()
        self.breaks.extend(st.breaks)
        return st

    def checkpoint(self):
        """The coupling's own restart state: ({name: array}, {name: scalar}).  The arrays: the
        structure's velocities of the last step and the lubrication pair list as it stands
        (rebuilt later it could list the pairs in another order, and a resumed run would differ
        at round-off)."""
        arrays = {}
        if self.struct_v_prev is not None:
            arrays["coupling/struct_v_prev"] = self.struct_v_prev
        if getattr(self, "lub_pairs", None) is not None:
            arrays["coupling/lub_pairs"] = self.lub_pairs
            arrays["coupling/lub_x0"] = self.lub_x0
        scalars = {"momentum_to_dem": self.momentum_to_dem.tolist(), "momentum_from_fluid": self.momentum_from_fluid.tolist(),
                   "structure_impulse": self.structure_impulse.tolist(), "max_residual": self.max_residual,
                   "n_sub": self.n_sub}
        return arrays, scalars

    def restore(self, arrays, scalars):
        """Continue from checkpoint()'s arrays and scalars."""
        self.struct_v_prev = arrays.get("coupling/struct_v_prev")
        if self.has_free:
            self.lub_pairs = arrays.get("coupling/lub_pairs")
            self.lub_x0 = arrays.get("coupling/lub_x0")
            if self.lub_pairs is not None:
                self.lub_pairs = np.asarray(self.lub_pairs, dtype=np.int64).reshape(-1, 2)
                self.lub_x0 = np.asarray(self.lub_x0, dtype=float)
        self.momentum_to_dem = np.array(scalars["momentum_to_dem"])
        self.momentum_from_fluid = np.array(scalars["momentum_from_fluid"])
        self.structure_impulse = np.array(scalars["structure_impulse"])
        self.max_residual, self.n_sub = scalars["max_residual"], scalars["n_sub"]

    def take_breaks(self):
        """The bond breaks seen since the last call (the driver logs them)."""
        out, self.breaks = self.breaks, []
        return out

    def _wrap(self, x):
        """Positions wrapped into the domain on periodic axes (the cell list clamps, it does not wrap);
        x itself when no axis is periodic."""
        g = self.solver.grid
        if self._periodic_axes is None:
            self._periodic_axes = np.flatnonzero(g.period[:self.dim] > 0).tolist()
        if self._periodic_axes:
            x = x.copy()
            for k in self._periodic_axes:
                x[:, k] = g.lo[k] + np.mod(x[:, k] - g.lo[k], g.period[k])
        return x

    def refresh_voidage(self):
        """ε_f at the current fluid and solid positions (after a restore)."""
        if self.has_free:
            st = self.state()
            xs = self._wrap(self._rows(st, self.free_ids, st.x))
            self.cell_s.update(xs)
            self.avg.find_pairs(xs, self.cell_s, self.solver.fluid.x, self._fluid_cells(), self._walls())
            self.avg.voidage(self.vol_void, self.cp["voidage_min"], self.solver.fluid.eps)

    def place_structure(self, st=None, dt=0.0):
        """Structure particles into the SPH sums at the DEM's current x, v (a from the change of v)."""
        if not self.has_structure:
            return
        st = st or self.kinematics()
        x = self._rows(st, self.struct_ids, st.x)
        v = self._rows(st, self.struct_ids, st.v)
        a = np.zeros_like(v) if self.struct_v_prev is None or dt <= 0.0 else (v - self.struct_v_prev) / dt
        self.struct_v_prev = v
        self.solver.set_external_block(self.structure_block, x, v, a)

    def solid_means(self):
        """(mean ε_p, mean |ū_f − v_p| [m/s], mean S_p) over the free solids at the last coupling
        step (nan without free solids)."""
        if not self.has_free:
            return math.nan, math.nan, math.nan
        return float(self.eps_s.mean()), float(np.mean(np.sqrt((self.slip**2).sum(axis=1)))), float(self.wet.mean())

    def n_substeps(self, dt):
        return max(1, int(math.ceil(dt / self.dem_dt * (1.0 - 1e-12))))

    # ------------------------------------------------------------------ the step
    def advance(self, dt):
        """One coupled step of dt [s] (module docstring, points 1-7)."""
        s, f = self.solver, self.solver.fluid
        tic = time.perf_counter()
        st = self.kinematics()                                                   # 1
        tic = self.timers.add("dem_state", tic)
        if self.has_free:
            rows = self._rows_of(st.id, self.free_ids)
            xs = self._wrap(st.x[rows])
            vs = st.v[rows]
            self.cell_s.update(xs)                                               # 2
            cell_f = self._fluid_cells()
            self.avg.find_pairs(xs, self.cell_s, f.x, cell_f, self._walls())   # the solid–fluid pairs of this step
            tic = self.timers.add("locate", tic)
            self.avg.voidage(self.vol_void, self.cp["voidage_min"], f.eps)                    # 3
            np.divide(f.rhat, f.eps, out=f.rho)           # ρ = ρ̂/ε at the new voidage (continuity's diffusion)
            self.avg.sample(xs, f.x, f.v, f.vol, f.eps, f.p, self.wet, self.eps_s, self.u_s, self.gradp)
            self.sampled_at_solids(xs)
            tic = self.timers.add("voidage_interpolation", tic)
            wet_fraction_of_open_support(self.wet, self.avg.wall_support, self.wet_force)
            self.particle_forces(None, None, self.eps_s, self.u_s, vs, self.gradp, self.wet_force, self.d, self.vol_force,   # 4
                                 self.rho_f, self.mu, self.g3, self.gamma, self.f_explicit)
            self.f_lub[:] = 0.0
            if self.lub is not None:
                # candidate pairs within cut-off + skin, rebuilt when a solid has moved half the
                # skin (a Verlet list: the tree search was most of this stage at every step)
                moved = 0.0 if self.lub_pairs is None else forces.max_displacement(xs, self.lub_x0)
                if self.lub_pairs is None or moved > 0.5 * self.lub_skin:
                    self.lub_pairs = forces.candidate_pairs(xs, 0.5 * self.d, self.lub_cutoff + self.lub_skin,
                                                            self.period)
                    self.lub_x0 = xs.copy()
                pairs = self.lub_pairs
                if pairs.shape[0]:
                    self.lub_forces(pairs, xs, vs, self.d, self.wet_force, self.mu, self.lub_cutoff,
                                    self.lub_min_gap, self.lub, self.f_lub, self.period)
            np.subtract(self.u_s, vs, out=self.slip)
            nf = self.free_ids.size
            self.c_force[:nf] = self.f_explicit + self.f_lub
            self.c_beta[:nf] = self.gamma
            self.c_u[:nf] = self.u_s
            if not self.implicit:
                self._check_response_time(dt, st)
            tic = self.timers.add("fluid_forces", tic)
        if self.has_structure:
            nf = self.free_ids.size
            self.c_force[nf:] = s.external_force(self.structure_block)
            self.structure_impulse += dt * self.c_force[nf:].sum(axis=0)
        self.dem.apply_fluid_coupling(FluidCoupling(self.coupling_ids, self.c_force, self.c_torque, self.c_beta,
                                                    self.c_u))                  # 5
        self.n_sub = self.n_substeps(dt)
        self.substeps_total += self.n_sub
        ids, impulse = self.dem.advance(dt, self.n_sub)
        tic = self.timers.add("dem", tic)
        if self.has_free:                                                        # 6
            if self.dv.shape[0] != f.n:            # fluid particles were excluded (stability.on_violation)
                self.dv = np.zeros((f.n, self.dim))
            j_free = impulse[self._rows_of(ids, self.free_ids)] - dt * self.f_lub
            self.avg.spread(f.m, f.vol, j_free, self.wet, self.dv)
            self.last_residual = self.velocity_change(f, self.dv, j_free)
            self.max_residual = max(self.max_residual, self.last_residual)
            tic = self.timers.add("spread_reaction", tic)
        if self.has_structure:                                                   # 7
            self.place_structure(None, dt)
            tic = self.timers.add("structure_placement", tic)
        self.steps += 1

    # what a distributed run (coupler/coupling/distributed.py) does otherwise
    def sampled_at_solids(self, xs):
        """The sums at the solids are complete (one process holds all the fluid)."""

    def velocity_change(self, f, dv, j_free):
        """v_f += dv and the momentum bookkeeping; returns the step's residual."""
        return apply_velocity_change(f.v, dv, f.m, j_free, self.momentum_to_dem, self.momentum_from_fluid)

    def _check_response_time(self, dt, st):
        """Engines without implicit drag: the particle response time m/γ must exceed dt."""
        m = self._rows(st, self.free_ids, st.mass)
        with np.errstate(divide="ignore"):
            tau = np.where(self.gamma > 0.0, m / np.maximum(self.gamma, 1e-300), np.inf)
        k = int(np.argmin(tau))
        if tau[k] < dt:
            raise InstabilityError(
                f"the drag response time m/gamma = {tau[k]:.3g} s of solid {int(self.free_ids[k])} is below the SPH "
                f"step {dt:.3g} s and engine '{self.dem.name}' cannot re-evaluate the drag at each sub-step; use the "
                "reference engine (supports_implicit_drag), larger particles or a smaller time.dt.",
                {"reason": "drag response time below the SPH step", "limit": f"m/gamma >= dt = {dt:.3g} s",
                 "particles": [int(self.free_ids[k])]})
