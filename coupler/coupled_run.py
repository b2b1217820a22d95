"""The time loop of a scene with fluid and DEM blocks: the SPH solver, the DEM engine behind the
adapter, and the coupling step between them (coupler/coupling.py).

Per step: dt from the SPH limits, `coupling.advance(dt)` (DEM sub-cycled inside, reactions to
the fluid), `solver.step(dt)`, checks of both sides.  Output, in the layout of the other drivers:
- frames/*.h5 + <name>.xdmf: sets 'fluid', 'boundary' and 'dem' (sorted by id; kind 2 free,
  3 structure) and the intact bonds as line cells;
- coupling_series.csv (every output.series_every, or every 10 steps): fluid front, solids'
  centre of mass, mean and largest speed, momentum handed to the DEM and taken from the fluid
  (cumulative) with the largest per-step residual since the last row, the impulse of the SPH
  forces on structures, intact bonds, breaks by mode, fluid particles inside structures,
  probe / constraint displacements, the DEM sub-steps per SPH step;
- dem_series.csv and breaks.csv as a DEM-only run writes them; snapshots/*.png;
- checkpoints (fluid arrays + engine state + exchange totals; resuming is bit-for-bit) and
  summary.json with the time per stage (SPH and coupling) and the coupling share.
An unstable run on either side stops with failure.json (which particles, which limit) and keeps
everything already written.
"""
import copy
import json
import math
import os
import sys
import time

import numpy as np
import yaml

from coupler import interrupt
from coupler import excluded_line, finish_run, run_meta, write_exclusions
from coupler.coupling import CouplingStep, structure_volume
from coupler.dem_run import DEMRun
from coupler.dem_scene import walls_from_sph
from coupler.driver import Run, describe as describe_fluid
from coupler.scene import build_fluid_problem, expected_velocity, initial_dt_limits
from dem_adapters.base import DEMInputError, STRUCTURE
from sph import output
from sph.solver import FluidSolver, WallBlock
from sph.stability import InstabilityError

SERIES_EVERY_STEPS = 10     # rows of coupling_series.csv when output.series_every = 0
DEM_CHECK_EVERY = 20        # SPH steps between DEM stability checks (overlaps)


def with_dem_walls(scene):
    """The scene with the DEM walls generated from the SPH walls (dem.walls_from_sph) written
    out, so the resolved scene saved with the run holds them and a resume does not add them
    twice."""
    if not scene["dem"]["walls_from_sph"]:
        return scene
    scene = copy.deepcopy(scene)
    scene["dem_walls"] = list(scene["dem_walls"]) + walls_from_sph(scene)
    scene["dem"]["walls_from_sph"] = False
    return scene


class CoupledRun(DEMRun):
    """Fluid + DEM simulation: `CoupledRun(scene, out_dir).execute()`.  The DEM-side output
    (frames' 'dem' set, breaks, DEM series, snapshots, checks) is DEMRun's."""

    def __init__(self, scene, out_dir, quiet=False):
        scene = with_dem_walls(scene)
        super().__init__(scene, out_dir, quiet)          # the DEM engine, its walls, bonds, groups
        tic = time.perf_counter()
        cfg, x, rho, v, walls = build_fluid_problem(scene)
        Run.check_fixed_dt(cfg, expected_velocity(scene))
        st = self.start
        self.structure_block = None
        if scene["dem_structures"]:
            order = np.argsort(st.id)
            sel = order[st.kind[order] == STRUCTURE]
            r = st.radius[sel]
            walls = list(walls) + [WallBlock("dem_structures", st.x[sel].copy(), [], {"type": "fixed"}, external=True,
                                             volumes=structure_volume(self.dim, r),
                                             inside_radius=scene["coupling"]["structure_inside_radius"] * r)]
            self.structure_block = len(walls) - 1
        self.solver = FluidSolver(cfg, x, rho, v, walls)
        self.dem_dt = self.dt                  # the largest DEM sub-step [s]
        self.coupling = CouplingStep(scene, self.solver, self.adapter, self.dem_dt, self.structure_block)
        self.coupling.start()
        self.setup_seconds += time.perf_counter() - tic
        self.scene_yaml = yaml.safe_dump(scene, sort_keys=False)
        self.meta = run_meta(scene, self.scene_yaml)
        self.fluid_series_every = scene["output"]["series_every"]
        self.next_cseries = 0.0
        self.residual_since_row = 0.0
        self.fluid_inside_max = 0
        self.last_row_t = -math.inf
        self.fluid_counts = []     # fluid particles per frame (fewer after exclusions)

    # ------------------------------------------------------------------ output
    def write_frame(self, st, name=None):
        sets, lines = self._frame_sets(st)
        s = self.solver
        sets = {"fluid": s.fluid, "boundary": s.walls, **sets}
        rel = os.path.join("frames", name or f"frame_{len(self.frames):05d}.h5")
        output.write_frame(self._path(rel), sets, self.t, self.step, self.dim, self.meta, lines)
        if name is None:
            self.frames.append((self.t, rel))
            self.fluid_counts.append(s.fluid.n)
            self.bond_counts.append(0 if lines is None else int(lines["bonds"].pairs.shape[0]))
            output.write_xdmf(self._path(f"{self.scene['name']}.xdmf"), self.frames,
                              {"fluid": list(self.fluid_counts), "boundary": s.walls.n, "dem": st.id.size},
                              {"bonds": self.bond_counts} if lines is not None else None)
        return rel

    def record_breaks(self, st):
        """Breaks the coupling step's state() calls saw, then this state's own."""
        st.breaks = self.coupling.take_breaks() + list(st.breaks)
        super().record_breaks(st)

    def write_snapshot(self, st, t_wanted):
        from coupler import coupled_report
        s = self.solver
        coupled_report.snapshot_png(self._path("snapshots", f"snapshot_{t_wanted:.3f}s.png"), s.fluid.x, s.fluid.v,
                                    s.walls.x, st, self.t, self.wall_segments(self.t), self.scene)

    def _csv_paths(self):
        return super()._csv_paths() + [self._path("coupling_series.csv"), self._path("excluded.csv")]

    def coupling_header(self):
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

    def record_coupling(self, st):
        c, s = self.coupling, self.solver
        free = st.kind == 0
        axes = self.dim
        if free.any():
            m = st.mass[free]
            com = (m[:, None] * st.x[free]).sum(axis=0) / m.sum()
            vmean = (m[:, None] * st.v[free]).sum(axis=0) / m.sum()
            vmax = float(np.sqrt((st.v[free]**2).sum(axis=1)).max())
            front = float((st.x[free, 0] + st.radius[free]).max())
        else:
            com, vmean, vmax, front = np.full(axes, math.nan), np.full(axes, math.nan), math.nan, math.nan
        inside = s.fluid_inside(self.structure_block) if self.structure_block is not None else 0
        self.fluid_inside_max = max(self.fluid_inside_max, inside)
        bonds = int(st.bond_pairs.shape[0]) if st.bond_pairs is not None else 0
        x = self._by_id(st, st.x)
        vals = [self.t, s.dt, c.n_sub, s.front(0), *com, *vmean, vmax, front, *c.momentum_to_dem,
                *c.momentum_from_fluid, self.residual_since_row, *c.structure_impulse, *c.solid_means(), bonds,
                self.breaks["tension"], self.breaks["shear"], inside]
        for ids in self.probe_ids:
            vals += list((x[ids] - self.x_start[ids]).mean(axis=0))
        self._append("coupling_series.csv", self.coupling_header(), ",".join(f"{v:.10g}" for v in vals) + "\n")
        self.residual_since_row = 0.0
        self.last_row_t = self.t

    def write_checkpoint(self):
        s, c = self.solver, self.coupling
        path = self._path("checkpoints", f"checkpoint_{self.step:08d}.h5")
        scalars = {"t": self.t, "step": self.step, "solver_t": s.t, "solver_step": s.step_count, "solver_dt": s.dt,
                   "frames": self.frames, "bond_counts": self.bond_counts, "next_frame": self.next_frame,
                   "next_ckpt": self.next_ckpt, "next_series": self.next_series, "next_cseries": self.next_cseries,
                   "snap_done": self.snap_done, "breaks": self.breaks,
                   "momentum_to_dem": c.momentum_to_dem.tolist(), "momentum_from_fluid": c.momentum_from_fluid.tolist(),
                   "structure_impulse": c.structure_impulse.tolist(), "max_residual": c.max_residual,
                   "n_sub": c.n_sub, "residual_since_row": self.residual_since_row,
                   "fluid_inside_max": self.fluid_inside_max, "last_row_t": self.last_row_t,
                   "csv_bytes": output.file_sizes(self._csv_paths()), "extremes": s.extremes,
                   "excluded": s.excluded, "fluid_counts": self.fluid_counts}
        arrays = dict(s.state_arrays())
        arrays.update(self.adapter.checkpoint())
        if c.struct_v_prev is not None:
            arrays["coupling/struct_v_prev"] = c.struct_v_prev
        if getattr(c, "lub_pairs", None) is not None:
            # the lubrication pair list as it stands: rebuilt later it could list the pairs in
            # another order, and the resumed run would differ at round-off
            arrays["coupling/lub_pairs"] = c.lub_pairs
            arrays["coupling/lub_x0"] = c.lub_x0
        from coupler import VERSION
        output.write_checkpoint(path, arrays, scalars, self.scene_yaml, {"sphdem_version": VERSION})
        output.write_text_atomic(self._path("checkpoints", "latest"), os.path.basename(path) + "\n")
        return path

    def restore(self, ckpt_path):
        arrays, sc, _ = output.read_checkpoint(ckpt_path)
        s, c = self.solver, self.coupling
        self.adapter.restore({k: v for k, v in arrays.items() if k.startswith("dem/")})
        s.restore_arrays({k: v for k, v in arrays.items() if k.startswith(("fluid/", "boundary/", "structure/"))},
                         sc["solver_t"], sc["solver_step"], sc["solver_dt"])
        c.struct_v_prev = arrays.get("coupling/struct_v_prev")
        if c.has_free:
            c.lub_pairs = arrays.get("coupling/lub_pairs")
            c.lub_x0 = arrays.get("coupling/lub_x0")
            if c.lub_pairs is not None:
                c.lub_pairs = np.asarray(c.lub_pairs, dtype=np.int64).reshape(-1, 2)
                c.lub_x0 = np.asarray(c.lub_x0, dtype=float)
        c.momentum_to_dem = np.array(sc["momentum_to_dem"])
        c.momentum_from_fluid = np.array(sc["momentum_from_fluid"])
        c.structure_impulse = np.array(sc["structure_impulse"])
        c.max_residual, c.n_sub = sc["max_residual"], sc["n_sub"]
        self.residual_since_row, self.fluid_inside_max = sc["residual_since_row"], sc["fluid_inside_max"]
        self.last_row_t = sc["last_row_t"]
        s.extremes = dict(sc.get("extremes", s.extremes))
        s.excluded = dict(sc.get("excluded", s.excluded))
        self.fluid_counts = list(sc.get("fluid_counts", [s.fluid.n] * len(sc["frames"])))
        self.t, self.step = sc["t"], sc["step"]
        self.frames = [tuple(f) for f in sc["frames"]]
        self.bond_counts = list(sc["bond_counts"])
        self.next_frame, self.next_ckpt = sc["next_frame"], sc["next_ckpt"]
        self.next_series, self.next_cseries = sc["next_series"], sc["next_cseries"]
        self.snap_done, self.breaks = sc["snap_done"], dict(sc["breaks"])
        output.truncate_to(sc["csv_bytes"], self._csv_paths())

    # ------------------------------------------------------------------ the loop
    def execute(self, fresh=True):
        end = self.scene["time"]["end"]
        s, c = self.solver, self.coupling
        self.prepare_dirs()
        if fresh:
            for name in ("dem_series.csv", "breaks.csv", "coupling_series.csv", "excluded.csv", "failure.json"):
                if os.path.exists(self._path(name)):
                    os.remove(self._path(name))
            self.print_setup()
            st = self.adapter.state()
            self._events(st, first=True)
            self.record_coupling(st)
            self.next_cseries = self.fluid_series_every
            self.write_checkpoint()
        t_wall0 = time.perf_counter()
        last_print = t_wall0
        steps0 = s.step_count
        n_particles = s.fluid.n + s.walls.n + self.start.id.size
        try:
            while self.t < end - 1e-12 * max(end, 1.0):
                if interrupt.pending():
                    self.wall_seconds += time.perf_counter() - t_wall0
                    interrupt.stop(self)
                dt, binding, _ = s.next_dt()
                dt = min(dt, end - s.t)
                try:
                    c.advance(dt)
                except DEMInputError:            # the critical step fell below the sub-step as contacts formed
                    st = self.adapter.state()
                    self.record_breaks(st)
                    now = self.adapter.critical_dt()
                    self._fail(f"the DEM critical step fell to {now:.4g} s as contacts formed, below the sub-step "
                               f"{dt / c.n_sub:.4g} s", st, np.arange(min(st.id.size, 10)),
                               f"sub-step <= critical step; use a smaller dem.dt_factor (now "
                               f"{self.scene['dem']['dt_factor']:g})")
                except RuntimeError as exc:
                    st = self.adapter.state()
                    self.record_breaks(st)
                    self._fail(str(exc), st, np.arange(min(st.id.size, 10)), "engine limit")
                s.step(dt)
                self.t, self.step = s.t, s.step_count
                self.particle_steps += n_particles
                self.residual_since_row = max(self.residual_since_row, c.last_residual)
                s.check()
                write_exclusions(self._path("excluded.csv"), s)
                due = self._due()
                if due or self.step % DEM_CHECK_EVERY == 0:
                    st = self.adapter.state()
                    self.record_breaks(st)
                    self.check(st)
                    if due:
                        # the row before _events, which may write a checkpoint that must hold it
                        if self._coupling_row_due():
                            self.record_coupling(st)
                        self._events(st)
                now = time.perf_counter()
                if self.scene["output"]["progress"] and not self.quiet and now - last_print > 2.0 \
                        and s.step_count - steps0 >= 10:
                    self.print_progress(now - t_wall0, s.step_count - steps0, dt, binding)
                    last_print = now
        except InstabilityError as exc:
            self.wall_seconds += time.perf_counter() - t_wall0
            write_exclusions(self._path("excluded.csv"), s)
            st = self.adapter.state()
            self.record_breaks(st)
            rel = self.write_frame(st, name=f"failure_step{self.step:08d}.h5")
            diag = dict(exc.diagnosis, failed_state_frame=rel,
                        last_good_frame=self.frames[-1][1] if self.frames else None)
            output.write_text_atomic(self._path("failure.json"), json.dumps(diag, indent=2, default=str))
            self.write_summary("unstable")
            raise
        self.wall_seconds += time.perf_counter() - t_wall0
        st = self.adapter.state()
        self.record_breaks(st)
        if not self.frames or self.frames[-1][0] < self.t - 1e-12:
            self.write_frame(st)
        if self.last_row_t < self.t:
            self.record_coupling(st)
        self.write_checkpoint()
        from coupler import coupled_report
        return finish_run(self, coupled_report.make_report)

    def _coupling_row_due(self):
        if self.fluid_series_every == 0.0:
            return self.step % SERIES_EVERY_STEPS == 0
        if self.t >= self.next_cseries - 1e-12:
            while self.next_cseries <= self.t + 1e-12:
                self.next_cseries += self.fluid_series_every
            return True
        return False

    def _due(self):
        """Any output event at self.t (series rows, frames, snapshots, checkpoints)?"""
        tol = 1e-12
        if self.fluid_series_every == 0.0:
            if self.step % SERIES_EVERY_STEPS == 0:
                return True
        elif self.t >= self.next_cseries - tol:
            return True
        if self.series_every > 0 and self.t >= self.next_series - tol:
            return True
        if self.snap_done < len(self.snapshots) and self.t >= self.snapshots[self.snap_done] - tol:
            return True
        return self.t >= self.next_frame - tol or self.t >= self.next_ckpt - tol

    # ------------------------------------------------------------------ printing
    def describe(self):
        s, c = self.solver, self.coupling
        cfg = s.cfg
        lim = initial_dt_limits(cfg, expected_velocity(self.scene))
        dt = cfg.fixed_dt if cfg.fixed_dt > 0 else min(lim.values())
        n_sub = c.n_substeps(dt)
        st = self.start
        n_struct = int((st.kind == STRUCTURE).sum())
        bonds = int(st.bond_pairs.shape[0]) if st.bond_pairs is not None else 0
        cp = self.scene["coupling"]
        lines = [describe_fluid(self.scene, s),
                 f"  DEM (engine {self.scene['dem']['engine']}): {st.id.size - n_struct} free solids + {n_struct} "
                 f"structure particles, {bonds} bonds, {len(self.scene['dem_walls'])} DEM walls",
                 f"  DEM critical step {self.dt_critical:.4g} s; sub-step <= {self.dem_dt:.4g} s "
                 f"(dem.dt_factor {self.scene['dem']['dt_factor']:g}) -> n_sub = {n_sub} DEM sub-steps per SPH step "
                 f"of {dt:.3g} s",
                 f"  coupling: drag {cp['drag']}, buoyancy {cp['buoyancy']}, lubrication {cp['lubrication']}, "
                 f"h_c = {c.h_c if c.has_free else s.cfg.h:.4g} m, voidage clipped at {cp['voidage_min']:g}"
                 + ("; drag re-evaluated at every DEM sub-step (implicit)" if c.implicit else
                    "; drag fixed over the SPH step (engine without implicit drag)")]
        if c.has_free:
            d = c.d
            lines.append(f"  solid diameter {d.min():.4g}..{d.max():.4g} m = {d.min() / cfg.dx:.3g}..{d.max() / cfg.dx:.3g} "
                         f"x fluid spacing; h_c / d = {c.h_c / d.max():.3g} (unresolved coupling wants h_c > d)")
        return "\n".join(lines)

    def print_progress(self, wall, steps, dt, binding):
        s, end = self.solver, self.scene["time"]["end"]
        rate = steps / wall if wall > 0 else 0.0
        remaining = (end - s.t) / dt / rate if rate > 0 else math.inf
        end_char = "\r" if sys.stderr.isatty() else "\n"
        print(f"t = {s.t:.4g}/{end:g} s [{100 * s.t / end:5.1f}%]  step {s.step_count}  {rate:.0f} steps/s  "
              f"dt = {dt:.3g} s ({binding}), n_sub {self.coupling.n_sub}  breaks {self.breaks}  ETA {remaining:.0f} s",
              file=sys.stderr, end=end_char, flush=True)

    def write_summary(self, status):
        s, c = self.solver, self.coupling
        sph_stages = dict(s.timers.total)
        coupling_stages = dict(c.timers.total)
        total = sum(sph_stages.values()) + sum(coupling_stages.values())
        coupling_share = sum(coupling_stages.values()) / total if total > 0 else None
        summary = {"status": status, "scene": self.scene["name"], "time": self.t, "steps": self.step,
                   "particles": {"fluid": s.fluid.n, "boundary": s.walls.n, "dem": int(self.start.id.size)},
                   "dem_sub_step_max": self.dem_dt, "dt_critical": self.dt_critical, "n_sub_last": c.n_sub,
                   "bond_breaks": dict(self.breaks), "wall_seconds": self.wall_seconds,
                   "setup_seconds": self.setup_seconds,
                   "ns_per_particle_step": 1e9 * self.wall_seconds / self.particle_steps if self.particle_steps else None,
                   "stage_seconds": dict(sorted({**{f"sph:{k}": v for k, v in sph_stages.items()},
                                                 **{f"coupling:{k}": v for k, v in coupling_stages.items()}}.items(),
                                                key=lambda kv: -kv[1])),
                   "coupling_share": coupling_share,
                   "momentum_to_dem": c.momentum_to_dem.tolist(), "momentum_from_fluid": c.momentum_from_fluid.tolist(),
                   "max_exchange_residual": c.max_residual, "fluid_inside_structure_max": self.fluid_inside_max,
                   "fluid_extremes": s.extremes, "excluded": s.excluded,
                   "frames": len(self.frames), "git_revision": self.meta["git_revision"]}
        output.write_text_atomic(self._path("summary.json"), json.dumps(summary, indent=2))
        return summary

    def print_summary(self, sm):
        nsps = sm["ns_per_particle_step"]
        share = sm["coupling_share"]
        print(f"\ndone: t = {sm['time']:.4g} s in {sm['steps']} steps, wall {sm['wall_seconds']:.1f} s "
              f"(+{sm['setup_seconds']:.1f} s setup/compile)" + (f"; {nsps:.0f} ns per particle-step" if nsps else "")
              + (f"; coupling + DEM {100 * share:.0f}% of the step" if share is not None else "")
              + f"; bond breaks: {sm['bond_breaks']['tension']} tension, {sm['bond_breaks']['shear']} shear; "
              f"largest momentum-exchange residual {sm['max_exchange_residual']:.2g}", file=sys.stderr)
        if excluded_line(sm["excluded"]):
            print(excluded_line(sm["excluded"]), file=sys.stderr)
        if sm.get("report"):
            from coupler import coupled_report
            print(coupled_report.describe(sm["report"]), file=sys.stderr)
        print(f"output: {self.out_dir}", file=sys.stderr)
