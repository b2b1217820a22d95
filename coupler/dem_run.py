"""The time loop of a pure DEM scene (no fluid: no SPH work at all), through the adapter contract.

Per DEM step nothing runs but the engine (`adapter.advance(dt, 1)`); every `CHECK_EVERY` steps
and at each output event the driver reads `adapter.state()` and checks it.  Output, in the same
layout as a fluid run:
- frames/frame_NNNNN.h5 + <name>.xdmf: particles (set 'dem', sorted by id) and intact bonds as
  line cells ('bonds', with their normal and shear stress), so ParaView shows cracks;
- dem_series.csv: time, centre of mass, front, kinetic energy, intact bonds, breaks by mode, and
  per constraint the reaction and mean displacement, per load the mean displacement of its particles;
- breaks.csv: every broken bond once (time, pair, mode, stresses);
- snapshots/snapshot_<t>.png at output.snapshots;
- checkpoints/ (engine state incl. contact shear springs and bonds; resuming is bit-for-bit) and
  summary.json with break counts per mode.
An unstable run (non-finite state, a particle leaving the domain, an overlap above
dem.overlap_limit, a contact overflow) stops with failure.json naming the particles and the limit,
and keeps everything already written.
"""
import json
import math
import os
import sys
import time
from types import SimpleNamespace

import numpy as np
import yaml

from coupler import VERSION, finish_run, run_meta
from coupler import dem_report, interrupt
from coupler.dem_scene import build_dem_section, group_members, wall_geometry
from coupler.scene import gravity
from coupler.schema import SceneError, motion_params
from dem_adapters.base import MODE_NAMES, CapabilityError, DEMInputError, require
from sph import output
from sph.boundaries import make_motion
from sph.stability import InstabilityError

CHECK_EVERY = 1000          # DEM steps between stability checks
SERIES_EVERY_STEPS = 100    # rows of dem_series.csv when output.series_every = 0
PARTICLES_PER_THREAD = 2000  # fewer particles per thread than this: fewer threads


def engines():
    """name -> adapter class of the DEM engines this build knows."""
    from dem_adapters.reference.adapter import ReferenceAdapter
    return {"reference": ReferenceAdapter}


class DEMRun:
    """A DEM-only simulation: `DEMRun(scene, out_dir).execute()`."""

    def __init__(self, scene, out_dir, quiet=False):
        self.scene, self.out_dir, self.quiet = scene, out_dir, quiet
        self.dim = scene["dim"]
        tic = time.perf_counter()
        known = engines()
        name = scene["dem"]["engine"]
        self.adapter = known[name]()
        needed = ["supports_2d_discs" if self.dim == 2 else "supports_3d_spheres", "supports_checkpoint"]
        if scene["dem_structures"]:
            needed.append("supports_bonds")
        if any(w["motion"]["type"] != "fixed" for w in scene["dem_walls"]):
            needed.append("supports_moving_walls")
        try:
            require(self.adapter.capabilities, needed, name, {k: v.capabilities for k, v in known.items()})
            self.adapter.initialize(build_dem_section(scene))
            self.dt_critical = self.adapter.critical_dt()
        except (DEMInputError, CapabilityError, ValueError) as exc:
            if isinstance(exc, SceneError):
                raise
            raise SceneError(str(exc)) from None
        self.dt = self.choose_dt()
        st = self.adapter.state()
        self.start = st
        self.constraint_ids = group_members(st.id, st.x, scene["dem_constraints"], "dem_constraints")
        self.load_ids = group_members(st.id, st.x, scene["dem_loads"], "dem_loads")
        self.probe_ids = group_members(st.id, st.x, scene["dem_probes"], "dem_probes")
        self.x_start = self._by_id(st, st.x)
        self.gravity = gravity(scene)
        self.held_axes = [np.array([a in c["fix"] for a in "xyz"[:self.dim]]) for c in scene["dem_constraints"]]
        self.setup_seconds = time.perf_counter() - tic
        self.scene_yaml = yaml.safe_dump(scene, sort_keys=False)
        self.meta = run_meta(scene, self.scene_yaml)
        out = scene["output"]
        self.frame_every, self.ckpt_every = out["every"], out["checkpoint_every"]
        self.series_every = out["series_every"]
        self.snapshots = sorted(out["snapshots"])
        self.frames = []            # (time, relative path)
        self.bond_counts = []       # intact bonds per frame (XDMF line cells)
        self.next_frame, self.next_ckpt, self.next_series = 0.0, self.ckpt_every, 0.0
        self.snap_done = 0
        self.t, self.step = 0.0, 0
        self.breaks = {m: 0 for m in MODE_NAMES.values()}
        self.wall_seconds, self.particle_steps = 0.0, 0
        self.wall_motions = [make_motion(self.dim, motion_params(w["motion"])) for w in scene["dem_walls"]]

    # ------------------------------------------------------------------ set-up
    def choose_dt(self):
        """dem.dt, or dem.dt_factor x the critical step; rounded down so that time.end is a whole
        number of steps.  A fixed dt above the critical step is an error naming dem.dt."""
        d, end = self.scene["dem"], self.scene["time"]["end"]
        if d["dt"] == "auto":
            dt = d["dt_factor"] * self.dt_critical
        else:
            dt = d["dt"]
            if dt > self.dt_critical:
                raise SceneError(f"scene key 'dem.dt': got {dt:g} s; the DEM critical step (2/omega_max from "
                                 f"stiffness and mass) is {self.dt_critical:.4g} s; allowed: 0 < dt <= "
                                 f"{self.dt_critical:.4g} s, or 'auto'.")
        return end / math.ceil(end / dt - 1e-9)

    @staticmethod
    def _by_id(st, a):
        out = np.empty_like(a)
        out[st.id] = a
        return out

    def _path(self, *parts):
        return os.path.join(self.out_dir, *parts)

    # ------------------------------------------------------------------ output
    def prepare_dirs(self):
        for d in ("frames", "checkpoints", "snapshots"):
            os.makedirs(self._path(d), exist_ok=True)
        output.write_text_atomic(self._path("scene.resolved.yaml"), self.scene_yaml)

    def _frame_sets(self, st):
        order = np.argsort(st.id)
        omega = np.zeros((st.id.size, 3))
        if self.dim == 2:
            omega[:, 2] = st.omega[order, 0]
        else:
            omega[:] = st.omega[order]
        dem = SimpleNamespace(n=st.id.size, id=st.id[order], x=st.x[order], v=st.v[order], omega=omega,
                              radius=st.radius[order], mass=st.mass[order], kind_code=2 + st.kind[order].astype(np.int8),
                              bonds=(st.bonds[order] if st.bonds is not None else np.zeros(st.id.size)).astype(float),
                              force=st.force[order] if st.force is not None else np.zeros_like(st.x))
        lines = None
        if self.scene["dem_structures"]:
            pairs = st.bond_pairs if st.bond_pairs is not None else np.zeros((0, 2), np.int32)
            lines = {"bonds": SimpleNamespace(pairs=pairs, sigma=st.bond_sigma, tau=st.bond_tau)}
        return {"dem": dem}, lines

    def write_frame(self, st, name=None):
        sets, lines = self._frame_sets(st)
        rel = os.path.join("frames", name or f"frame_{len(self.frames):05d}.h5")
        output.write_frame(self._path(rel), sets, self.t, self.step, self.dim, self.meta, lines)
        if name is None:
            self.frames.append((self.t, rel))
            self.bond_counts.append(0 if lines is None else int(lines["bonds"].pairs.shape[0]))
            output.write_xdmf(self._path(f"{self.scene['name']}.xdmf"), self.frames, {"dem": st.id.size},
                              {"bonds": self.bond_counts} if lines is not None else None)
        return rel

    def _append(self, name, header, row):
        path = self._path(name)
        new = not os.path.exists(path)
        with open(path, "a") as fh:
            if new:
                fh.write(header)
            fh.write(row)

    def record_breaks(self, st):
        for b in st.breaks:
            mode = MODE_NAMES[b.mode]
            self.breaks[mode] += 1
            self._append("breaks.csv", "# broken bonds, each once; stresses at failure (tension positive)\n"
                         "time_s,id_a,id_b,mode,sigma_Pa,tau_Pa\n",
                         f"{b.time:.9g},{b.id_a},{b.id_b},{mode},{b.sigma:.6g},{b.tau:.6g}\n")

    def series_header(self):
        axes = "xyz"[:self.dim]
        cols = ["time_s"] + [f"com_{a}_m" for a in axes] + [f"front_{a}_m" for a in axes] + \
            [f"momentum_{a}_Ns" for a in axes] + ["kinetic_energy_J", "intact_bonds", "breaks_tension", "breaks_shear"]
        for c in self.scene["dem_constraints"]:
            cols += [f"reaction_{c['name']}_{a}_N" for a in axes]
            cols += [f"displacement_{c['name']}_{a}_m" for a in axes]
        for ld in self.scene["dem_loads"] + self.scene["dem_probes"]:
            cols += [f"displacement_{ld['name']}_{a}_m" for a in axes]
        return ("# DEM series: centre of mass, front (max of x + r) and momentum of all particles; kinetic energy "
                "(translation + rotation; 2D per m of thickness); reaction = force the support exerts on its "
                "particles along the held axes (minus their contact + bond force and weight; 0 on free axes); "
                "displacement = mean of the group's particles\n"
                + ",".join(cols) + "\n")

    def record_series(self, st):
        m = st.mass
        com = (m[:, None] * st.x).sum(axis=0) / m.sum()
        front = (st.x + st.radius[:, None]).max(axis=0)
        inertia = st.inertia if st.inertia is not None else (0.5 if self.dim == 2 else 0.4) * m * st.radius**2
        ke = 0.5 * float((m * (st.v**2).sum(axis=1)).sum() + (inertia * (st.omega**2).sum(axis=1)).sum())
        bonds = int(st.bond_pairs.shape[0]) if st.bond_pairs is not None else 0
        momentum = (m[:, None] * st.v).sum(axis=0)
        vals = [self.t, *com, *front, *momentum, ke, bonds, self.breaks["tension"], self.breaks["shear"]]
        force = self._by_id(st, st.force) if st.force is not None else np.zeros((st.id.size, self.dim))
        x = self._by_id(st, st.x)
        mass = self._by_id(st, st.mass)
        for ids, held in zip(self.constraint_ids, self.held_axes):
            # what the support supplies to keep the held components: -(contact + bond force + weight)
            reaction = -(force[ids] + mass[ids, None] * self.gravity).sum(axis=0)
            vals += list(np.where(held, reaction, 0.0))
            vals += list((x[ids] - self.x_start[ids]).mean(axis=0))
        for ids in self.load_ids + self.probe_ids:
            vals += list((x[ids] - self.x_start[ids]).mean(axis=0))
        self._append("dem_series.csv", self.series_header(), ",".join(f"{v:.10g}" for v in vals) + "\n")

    def write_snapshot(self, st, t_wanted):
        dem_report.snapshot_png(self._path("snapshots", f"snapshot_{t_wanted:.3f}s.png"), st, self.t,
                                self.wall_segments(self.t), self.scene)

    def wall_segments(self, t):
        """Outlines of the walls at time t for pictures, as point lists: a 2D wall is its
        segment; a 3D rectangle its four corners, a 3D plane its trace on the picture plane
        (axis 0 and the vertical; planes parallel to that plane are left out)."""
        span = 10.0 * float(np.max(np.subtract(self.scene["domain"]["max"], self.scene["domain"]["min"])))
        out = []
        for i, (w, mot) in enumerate(zip(self.scene["dem_walls"], self.wall_motions)):
            c, e1, h1, e2, h2 = wall_geometry(self.dim, f"dem_walls[{i}]", w)
            c = c + mot.displacement(t)
            if self.dim == 2:
                h1 = min(h1, span)
                out.append([c - h1 * e1, c + h1 * e1])
            elif math.isfinite(h1):
                out.append([c + a * h1 * e1 + b * h2 * e2 for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))])
            else:
                trace = np.cross(np.cross(e1, e2), [0.0, 1.0, 0.0])
                if np.linalg.norm(trace) > 1e-9:
                    trace /= np.linalg.norm(trace)
                    out.append([c - span * trace, c + span * trace])
        return out

    def write_checkpoint(self):
        path = self._path("checkpoints", f"checkpoint_{self.step:08d}.h5")
        scalars = {"t": self.t, "step": self.step, "dt": self.dt, "frames": self.frames,
                   "bond_counts": self.bond_counts, "next_frame": self.next_frame, "next_ckpt": self.next_ckpt,
                   "next_series": self.next_series, "snap_done": self.snap_done, "breaks": self.breaks,
                   "csv_bytes": output.file_sizes(self._csv_paths())}
        output.write_checkpoint(path, self.adapter.checkpoint(), scalars, self.scene_yaml,
                                {"sphdem_version": VERSION})
        output.write_text_atomic(self._path("checkpoints", "latest"), os.path.basename(path) + "\n")
        return path

    def restore(self, ckpt_path):
        arrays, sc, _ = output.read_checkpoint(ckpt_path)
        self.adapter.restore(arrays)
        self.t, self.step, self.dt = sc["t"], sc["step"], sc["dt"]
        self.frames = [tuple(f) for f in sc["frames"]]
        self.bond_counts = list(sc["bond_counts"])
        self.next_frame, self.next_ckpt, self.next_series = sc["next_frame"], sc["next_ckpt"], sc["next_series"]
        self.snap_done, self.breaks = sc["snap_done"], dict(sc["breaks"])
        output.truncate_to(sc["csv_bytes"], self._csv_paths())   # rows after the checkpoint are redone

    def _csv_paths(self):
        return [self._path("dem_series.csv"), self._path("breaks.csv")]

    # ------------------------------------------------------------------ checks
    def check(self, st):
        """Stop with a diagnosis if the state is non-finite, a particle left the domain or two
        particles overlap by more than dem.overlap_limit of the smaller radius."""
        lo = np.asarray(self.scene["domain"]["min"], float)
        hi = np.asarray(self.scene["domain"]["max"], float)
        bad = ~np.all(np.isfinite(st.x), axis=1) | ~np.all(np.isfinite(st.v), axis=1)
        if bad.any():
            self._fail("non-finite position or velocity", st, np.flatnonzero(bad), "finite state")
        out = np.any((st.x < lo) | (st.x > hi), axis=1)
        if out.any():
            self._fail("DEM particle left the domain", st, np.flatnonzero(out),
                       f"domain {lo.tolist()} .. {hi.tolist()}")
        if hasattr(self.adapter, "worst_overlap"):
            ratio, a, b = self.adapter.worst_overlap()
            limit = self.scene["dem"]["overlap_limit"]
            if ratio > limit:
                rows = np.flatnonzero(np.isin(st.id, [a, b]))
                self._fail(f"DEM overlap {ratio:.3g} of the smaller radius between particles {a} and {b}", st, rows,
                           f"dem.overlap_limit = {limit:g} (contacts too soft or dem.dt too large)")

    def _fail(self, reason, st, rows, limit):
        ids = st.id[rows][:20].tolist()
        diag = {"reason": reason, "time": self.t, "step": self.step, "limit": limit, "particles": ids,
                "positions": np.round(st.x[rows][:20], 9).tolist(), "velocities": np.round(st.v[rows][:20], 9).tolist(),
                "dt": self.dt, "dt_critical": self.dt_critical}
        raise InstabilityError(f"DEM run unstable at t = {self.t:.6g} s (step {self.step}): {reason}; particles "
                               f"{ids[:10]}; limit: {limit}.", diag)

    # ------------------------------------------------------------------ the loop
    def _steps_to(self, t_event):
        return max(1, int(math.ceil((t_event - self.t) / self.dt - 1e-6)))

    def execute(self, fresh=True):
        """Run to time.end.  Small scenes run on one thread: a parallel region over a few hundred
        particles costs more than it saves (results do not depend on the thread count)."""
        import numba
        threads = numba.get_num_threads()
        numba.set_num_threads(max(1, min(threads, self.start.id.size // PARTICLES_PER_THREAD)))
        try:
            return self._execute(fresh)
        finally:
            numba.set_num_threads(threads)

    def _execute(self, fresh):
        end = self.scene["time"]["end"]
        self.prepare_dirs()
        if fresh:
            for name in ("dem_series.csv", "breaks.csv", "failure.json"):   # a fresh run starts new files
                if os.path.exists(self._path(name)):
                    os.remove(self._path(name))
            self.print_setup()
            self._events(self.adapter.state(), first=True)
            self.write_checkpoint()
        t_wall0 = time.perf_counter()
        last_print = t_wall0
        series_steps = SERIES_EVERY_STEPS
        n_particles = self.start.id.size
        try:
            while self.t < end - 1e-9 * self.dt:
                if interrupt.pending():
                    self.wall_seconds += time.perf_counter() - t_wall0
                    interrupt.stop(self)
                horizon = [self._steps_to(end), CHECK_EVERY, self._steps_to(self.next_frame),
                           self._steps_to(self.next_ckpt)]
                horizon.append(self._steps_to(self.next_series) if self.series_every > 0
                               else series_steps - self.step % series_steps)
                if self.snap_done < len(self.snapshots):
                    horizon.append(self._steps_to(self.snapshots[self.snap_done]))
                for _ in range(min(horizon)):
                    try:
                        self.adapter.advance(self.dt, 1)
                    except DEMInputError:            # the critical step fell below dt as contacts formed
                        st = self.adapter.state()
                        self.record_breaks(st)
                        now = self.adapter.critical_dt()
                        self._fail(f"the DEM critical step fell to {now:.4g} s as contacts formed, below dt = "
                                   f"{self.dt:.4g} s", st, np.arange(min(st.id.size, 10)),
                                   f"dt <= critical step; use dem.dt_factor <= {0.9 * now / self.dt_critical:.2g} "
                                   "(of the start's critical step) or a smaller dem.dt")
                    except RuntimeError as exc:      # e.g. a contact-slot overflow
                        st = self.adapter.state()
                        self.record_breaks(st)
                        self._fail(str(exc), st, np.arange(min(st.id.size, 10)), "engine limit")
                    self.step += 1
                    self.t = self.step * self.dt
                self.particle_steps += min(horizon) * n_particles
                st = self.adapter.state()
                self.record_breaks(st)           # before the check: a failing run keeps its break log
                self.check(st)
                self._events(st)
                now = time.perf_counter()
                if self.scene["output"]["progress"] and not self.quiet and now - last_print > 2.0:
                    self.print_progress(now - t_wall0)
                    last_print = now
        except InstabilityError as exc:
            self.wall_seconds += time.perf_counter() - t_wall0
            st = self.adapter.state()
            rel = self.write_frame(st, name=f"failure_step{self.step:08d}.h5")
            diag = dict(exc.diagnosis, failed_state_frame=rel,
                        last_good_frame=self.frames[-1][1] if self.frames else None)
            output.write_text_atomic(self._path("failure.json"), json.dumps(diag, indent=2))
            self.write_summary("unstable")
            raise
        self.wall_seconds += time.perf_counter() - t_wall0
        st = self.adapter.state()
        if not self.frames or self.frames[-1][0] < self.t - 1e-12:
            self.write_frame(st)
        self.write_checkpoint()
        return finish_run(self, dem_report.make_report)

    def _events(self, st, first=False):
        """Breaks, series rows, frames, snapshots and checkpoints that are due at self.t."""
        tol = 1e-9 * self.dt
        if first:
            self.record_breaks(st)
        if first or (self.series_every > 0 and self.t >= self.next_series - tol) or \
                (self.series_every == 0 and self.step % SERIES_EVERY_STEPS == 0):
            self.record_series(st)
            while self.series_every > 0 and self.next_series <= self.t + tol:
                self.next_series += self.series_every
        while self.snap_done < len(self.snapshots) and self.t >= self.snapshots[self.snap_done] - tol:
            self.write_snapshot(st, self.snapshots[self.snap_done])
            self.snap_done += 1
            if not self.frames or self.frames[-1][0] < self.t - tol:
                self.write_frame(st)
        if self.t >= self.next_frame - tol:
            if not self.frames or self.frames[-1][0] < self.t - tol:
                self.write_frame(st)
            while self.next_frame <= self.t + tol:
                self.next_frame += self.frame_every
        if not first and self.t >= self.next_ckpt - tol:
            while self.next_ckpt <= self.t + tol:
                self.next_ckpt += self.ckpt_every
            self.write_checkpoint()

    # ------------------------------------------------------------------ printing
    def describe(self):
        st = self.start
        n = st.id.size
        n_struct = int((st.kind == 1).sum())
        bonds = int(st.bond_pairs.shape[0]) if st.bond_pairs is not None else 0
        end = self.scene["time"]["end"]
        steps = int(round(end / self.dt))
        est_ns = 500.0
        return "\n".join([
            f"scene '{self.scene['name']}': {self.dim}D DEM only (engine {self.scene['dem']['engine']}): "
            f"{n - n_struct} free + {n_struct} structure particles, {bonds} bonds, {len(self.scene['dem_walls'])} walls",
            f"  DEM critical step {self.dt_critical:.4g} s (2/omega_max); dt = {self.dt:.4g} s "
            f"({self.dt / self.dt_critical:.2f} of critical) -> {steps} steps to t = {end:g} s",
            f"  estimated run time ~ {steps * n * est_ns * 1e-9 + steps * 3e-5:.0f} s "
            f"(~{est_ns:.0f} ns per particle-step + ~30 us per step)"])

    def print_setup(self):
        if not self.quiet:
            print(self.describe(), file=sys.stderr)

    def print_progress(self, wall):
        end = self.scene["time"]["end"]
        rate = self.step / wall if wall > 0 else 0.0
        remaining = (end - self.t) / self.dt / rate if rate > 0 else math.inf
        end_char = "\r" if sys.stderr.isatty() else "\n"
        print(f"t = {self.t:.4g}/{end:g} s [{100 * self.t / end:5.1f}%]  step {self.step}  {rate:.0f} steps/s  "
              f"breaks {self.breaks}  ETA {remaining:.0f} s", file=sys.stderr, end=end_char, flush=True)

    def write_summary(self, status):
        summary = {"status": status, "scene": self.scene["name"], "time": self.t, "steps": self.step,
                   "dt": self.dt, "dt_critical": self.dt_critical, "particles": {"dem": int(self.start.id.size)},
                   "bond_breaks": dict(self.breaks), "wall_seconds": self.wall_seconds,
                   "setup_seconds": self.setup_seconds,
                   "ns_per_particle_step": 1e9 * self.wall_seconds / self.particle_steps if self.particle_steps else None,
                   "frames": len(self.frames), "git_revision": self.meta["git_revision"]}
        output.write_text_atomic(self._path("summary.json"), json.dumps(summary, indent=2))
        return summary

    def print_summary(self, sm):
        nsps = sm["ns_per_particle_step"]
        print(f"\ndone: t = {sm['time']:.4g} s in {sm['steps']} DEM steps, wall {sm['wall_seconds']:.1f} s "
              f"(+{sm['setup_seconds']:.1f} s setup/compile)" + (f"; {nsps:.0f} ns per particle-step" if nsps else "")
              + f"; bond breaks: {sm['bond_breaks']['tension']} tension, {sm['bond_breaks']['shear']} shear",
              file=sys.stderr)
        if sm.get("report"):
            print(dem_report.describe(sm["report"]), file=sys.stderr)
        print(f"output: {self.out_dir}", file=sys.stderr)

