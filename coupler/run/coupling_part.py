"""The coupling part of a run: the exchange between the fluid and the DEM at every SPH step
(coupler/coupling.py: voidage, drag, buoyancy, lubrication, structure forces; the DEM sub-cycled
inside), its momentum balance and its series.

Output: coupling_series.csv (every output.series_every, or every 10 steps): fluid front, solids'
centre of mass, mean and largest speed, momentum handed to the DEM and taken from the fluid
(cumulative) with the largest per-step residual since the last row, the impulse of the SPH forces
on structures, intact bonds, breaks by mode, fluid particles inside structures, probe
displacements, the DEM sub-steps per SPH step; the checkpoint arrays 'coupling/' (the coupling's
own state, coupling.CouplingStep.checkpoint).
"""
import math

import numpy as np

from coupler.coupling.step import CouplingStep
from coupler.run.part import Part
from coupler.scene.derived import coupling_h

SERIES_EVERY_STEPS = 10     # rows of coupling_series.csv when output.series_every = 0


def make_step(scene, solver, adapter, dem_dt, structure_block):
    """The coupling step; in a distributed run (solver: sph.distributed.DistributedSolver) with
    the DEM replicated on every rank (coupler/coupling/distributed.py)."""
    if getattr(solver, "comm", None) is None:
        return CouplingStep(scene, solver, adapter, dem_dt, structure_block, h_c=coupling_h(scene))
    from coupler.coupling.distributed import DistributedCouplingStep
    return DistributedCouplingStep(scene, solver, adapter, dem_dt, structure_block, h_c=coupling_h(scene))


class CouplingPart(Part):
    """Couples a FluidPart and a DEMPart; `step_` is the CouplingStep."""

    name = "coupling"
    csv_files = ("coupling_series.csv",)

    def __init__(self, scene, fluid, dem, structure_block):
        self.scene, self.dim = scene, scene["dim"]
        self.fluid, self.dem = fluid, dem
        self.structure_block = structure_block
        self.step_ = make_step(scene, fluid.solver, dem.adapter, dem.dt, structure_block)
        self.distributed = fluid.distributed
        self.step_.start()
        dem.more_breaks = self.step_.take_breaks
        self.series_every = scene["output"]["series_every"]
        self.next_row = 0.0
        self.residual_since_row = 0.0
        self.fluid_inside_max = 0
        self.last_row_t = -math.inf

    # ------------------------------------------------------------------ per step
    def advance(self, dt):
        """The coupling step over dt (the DEM sub-cycled inside); an engine failure stops the run
        with the DEM part's diagnosis."""
        from dem_adapters.base import DEMInputError
        c = self.step_
        try:
            c.advance(dt)
        except (DEMInputError, RuntimeError) as exc:
            self.dem.engine_failed(exc, f"the sub-step {dt / max(c.n_sub, 1):.4g} s",
                                   lambda now: "sub-step <= critical step; use a smaller dem.dt_factor (now "
                                   f"{self.scene['dem']['dt_factor']:g})")

    def after_step(self):
        self.residual_since_row = max(self.residual_since_row, self.step_.last_residual)

    def row_due(self):
        loop = self.loop
        if self.series_every == 0.0:
            return loop.step % SERIES_EVERY_STEPS == 0
        return loop.t >= self.next_row - 1e-12

    def output_due(self):
        return self.row_due()

    def write_rows(self, first):
        if first:
            self.record(self.dem.st if self.dem.st is not None else self.dem.state())
            self.next_row = self.series_every
            return
        if self.row_due():
            while self.series_every > 0.0 and self.next_row <= self.loop.t + 1e-12:
                self.next_row += self.series_every
            self.record(self.dem.st if self.dem.st is not None else self.dem.state())

    def finish(self):
        if self.last_row_t < self.loop.t:
            self.record(self.dem.st if self.dem.st is not None else self.dem.state())

    def header(self):
        axes = "xyz"[:self.dim]
        cols = ["time_s", "dt_s", "n_sub", f"fluid_front_{axes[0]}_m"] + [f"solid_com_{a}_m" for a in axes] + \
            [f"solid_mean_v_{a}_m_s" for a in axes] + ["solid_max_speed_m_s", f"solid_front_{axes[0]}_m"] + \
            [f"momentum_to_dem_{a}_Ns" for a in axes] + [f"momentum_from_fluid_{a}_Ns" for a in axes] + \
            ["max_exchange_residual"] + [f"structure_impulse_{a}_Ns" for a in axes] + \
            ["solid_mean_voidage", "solid_mean_slip_m_s", "solid_mean_wet"] + \
            ["intact_bonds", "breaks_tension", "breaks_shear", "fluid_inside_structure"] + \
            [f"displacement_{g['name']}_{a}_m" for g in self.scene["dem_probes"] for a in axes]
        return ("# coupled run: fluid front = largest fluid coordinate on axis 0; solid_* over the free solids; "
                "momentum_to_dem = impulse the free solids received from the fluid (drag + buoyancy), "
                "momentum_from_fluid = what the fluid received back (eqs. 47-48), cumulative: they sum to zero; "
                "max_exchange_residual = largest per-step |sum J + sum m dv| / sum |J| since the last row; "
                "structure_impulse = impulse of the SPH forces on structure particles (cumulative); probe "
                "displacements = mean over the probe's particles; solid_mean_voidage / _slip / _wet = mean over the "
                "free solids of eps_p, |u_f - v_p| and the wet fraction S_p of the last coupling step\n" + ",".join(cols) + "\n")

    def record(self, st):
        c, s, dem = self.step_, self.fluid.solver, self.dem
        free = st.kind == 0
        if free.any():
            m = st.mass[free]
            com = (m[:, None] * st.x[free]).sum(axis=0) / m.sum()
            vmean = (m[:, None] * st.v[free]).sum(axis=0) / m.sum()
            vmax = float(np.sqrt((st.v[free]**2).sum(axis=1)).max())
            front = float((st.x[free, 0] + st.radius[free]).max())
        else:
            com, vmean, vmax, front = np.full(self.dim, math.nan), np.full(self.dim, math.nan), math.nan, math.nan
        inside = s.fluid_inside(self.structure_block) if self.structure_block is not None else 0
        self.fluid_inside_max = max(self.fluid_inside_max, inside)
        bonds = int(st.bond_pairs.shape[0]) if st.bond_pairs is not None else 0
        x = dem.by_id(st, st.x)
        vals = [self.loop.t, s.dt, c.n_sub, s.front(0), *com, *vmean, vmax, front, *c.momentum_to_dem,
                *c.momentum_from_fluid, self.residual_since_row, *c.structure_impulse, *c.solid_means(), bonds,
                dem.breaks["tension"], dem.breaks["shear"], inside]
        for ids in dem.probe_ids:
            vals += list((x[ids] - dem.x_start[ids]).mean(axis=0))
        dem._append("coupling_series.csv", self.header(), ",".join(f"{v:.10g}" for v in vals) + "\n")
        self.residual_since_row = 0.0
        self.last_row_t = self.loop.t

    # ------------------------------------------------------------------ checkpoints
    def checkpoint(self):
        arrays, scalars = self.step_.checkpoint()
        scalars.update(residual_since_row=self.residual_since_row, fluid_inside_max=self.fluid_inside_max,
                       last_row_t=self.last_row_t, next_row=self.next_row)
        return arrays, scalars

    def restore(self, arrays, sc):
        if self.distributed:                     # the other ranks' engines too
            self.step_.restore(arrays, sc, {k[4:]: v for k, v in arrays.items() if k.startswith("dem/")}, self.dem.dt)
        else:
            self.step_.restore(arrays, sc)
        self.step_.dem_dt = self.dem.dt          # the checkpointed run's DEM step (restored before this part)
        self.residual_since_row, self.fluid_inside_max = sc["residual_since_row"], sc["fluid_inside_max"]
        self.last_row_t, self.next_row = sc["last_row_t"], sc["next_row"]

    # ------------------------------------------------------------------ printing and summary
    def describe(self):
        from coupler.scene.derived import expected_velocity, initial_dt_limits
        s, c, dem = self.fluid.solver, self.step_, self.dem
        cfg = s.cfg
        lim = initial_dt_limits(cfg, expected_velocity(self.scene))
        dt = cfg.fixed_dt if cfg.fixed_dt > 0 else min(lim.values())
        cp = self.scene["coupling"]
        lines = [f"  DEM critical step {dem.dt_critical:.4g} s; sub-step <= {dem.dt:.4g} s "
                 f"(dem.dt_factor {self.scene['dem']['dt_factor']:g}) -> n_sub = {c.n_substeps(dt)} DEM sub-steps per "
                 f"SPH step of {dt:.3g} s",
                 f"  coupling: drag {cp['drag']}, buoyancy {cp['buoyancy']}, lubrication {cp['lubrication']}, "
                 f"h_c = {c.h_c if c.has_free else cfg.h:.4g} m, voidage clipped at {cp['voidage_min']:g}"
                 + ("; drag re-evaluated at every DEM sub-step (implicit)" if c.implicit else
                    "; drag fixed over the SPH step (engine without implicit drag)")]
        if c.has_free:
            d = c.d
            lines.append(f"  solid diameter {d.min():.4g}..{d.max():.4g} m = {d.min() / cfg.dx:.3g}..{d.max() / cfg.dx:.3g} "
                         f"x fluid spacing; h_c / d = {c.h_c / d.max():.3g} (unresolved coupling wants h_c > d)")
        return lines

    def progress(self):
        return f", n_sub {self.step_.n_sub}"

    def cost_units(self):
        from coupler.run.fluid_part import expected_dt
        n_sub = self.step_.n_substeps(expected_dt(self.scene, self.fluid.solver.cfg))
        c = self.step_
        return {"coupling_free_solid": int(c.free_ids.size),
                "coupling_structure_solid": int(c.struct_ids.size) if c.has_structure else 0, "coupling_step": 1,
                "dem_particle_substep": self.dem.n * n_sub, "dem_substep": n_sub}

    def summary(self):
        c = self.step_
        return {"dem_sub_step_max": self.dem.dt, "n_sub_last": c.n_sub, "dem_sub_steps": c.substeps_total,
                "momentum_to_dem": c.momentum_to_dem.tolist(), "momentum_from_fluid": c.momentum_from_fluid.tolist(),
                "max_exchange_residual": c.max_residual, "fluid_inside_structure_max": self.fluid_inside_max}

    def summary_text(self, sm):
        share = sm.get("coupling_share")
        return ((f"; coupling + DEM {100 * share:.0f}% of the step" if share is not None else "")
                + f"; largest momentum-exchange residual {sm['max_exchange_residual']:.2g}")
