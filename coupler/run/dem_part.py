"""The DEM part of a run: any engine behind the adapter contract (dem_adapters/base.py), chosen by
`dem.engine` from the registry (dem_adapters/registry.py), with its checks and its output.

Output, the same with or without fluid:
- the frame set 'dem' (sorted by id; kind 2 free, 3 structure) and the intact bonds as line
  cells ('bonds', with their normal and shear stress), so ParaView shows cracks;
- dem_series.csv: time, centre of mass, front, momentum, kinetic energy, intact bonds, breaks by
  mode, and per constraint the reaction and mean displacement, per load and probe the mean
  displacement of its particles;
- breaks.csv: every broken bond once (time, pair, mode, stresses);
- snapshots/snapshot_<t>.png at output.snapshots (with the fluid when the run has one);
- the checkpoint arrays 'dem/<the engine's own names>' (contact springs, bonds: resuming is bit
  for bit).
Checks: a non-finite state, a particle leaving the domain, an overlap above dem.overlap_limit (if
the engine reports overlaps) stop the run with the particles and the limit named.
"""
import math
import os
from types import SimpleNamespace

import numpy as np

from coupler.scene.dem import build_dem_section, group_members, wall_geometry
from coupler.run.part import Part
from coupler.scene.derived import gravity
from coupler.scene.schema import SceneError, motion_params
from dem_adapters import member_calibration, registry
from dem_adapters.base import MODE_NAMES, STRUCTURE, CapabilityError, DEMInputError, require
from sph.boundaries import make_motion
from sph.stability import InstabilityError

SERIES_EVERY_STEPS = 100    # rows of dem_series.csv when output.series_every = 0


def needed_capabilities(scene):
    """The adapter capabilities a scene needs."""
    needed = ["supports_2d_discs" if scene["dim"] == 2 else "supports_3d_spheres", "supports_checkpoint"]
    if scene["dem_structures"]:
        needed.append("supports_bonds")
    if any(w["motion"]["type"] != "fixed" for w in scene["dem_walls"]):
        needed.append("supports_moving_walls")
    return needed


def create_engine(scene):
    """The scene's engine from the registry, checked against what the scene needs and
    initialised; a missing engine or capability is a SceneError naming dem.engine and the
    engines that have it."""
    name = scene["dem"]["engine"]
    try:
        adapter = registry.create(name)
        require(adapter.capabilities, needed_capabilities(scene), name, registry.capabilities())
        adapter.initialize(build_dem_section(scene))
        return adapter, adapter.critical_dt()
    except (DEMInputError, CapabilityError, ValueError) as exc:
        if isinstance(exc, SceneError):
            raise
        raise SceneError(str(exc)) from None


class DEMPart(Part):
    """The DEM engine in a run.  check_every: loop steps between checks when no output is due
    (1 in a DEM-only run, whose steps are batches that end at a check; more in a coupled run)."""

    name = "dem"
    csv_files = ("dem_series.csv", "breaks.csv")

    def __init__(self, scene, check_every=1):
        self.scene, self.dim = scene, scene["dim"]
        self.check_every = check_every
        self.adapter, self.dt_critical = create_engine(scene)
        self.dt = self.choose_dt()
        st = self.adapter.state()
        self.start_state = st
        self.n = st.id.size
        self.constraint_ids = group_members(st.id, st.x, scene["dem_constraints"], "dem_constraints")
        self.load_ids = group_members(st.id, st.x, scene["dem_loads"], "dem_loads")
        self.probe_ids = group_members(st.id, st.x, scene["dem_probes"], "dem_probes")
        self.x_start = self.by_id(st, st.x)
        self.gravity = gravity(scene)
        self.held_axes = [np.array([a in c["fix"] for a in "xyz"[:self.dim]]) for c in scene["dem_constraints"]]
        out = scene["output"]
        self.series_every = out["series_every"]
        self.snapshots = sorted(out["snapshots"])
        self.bond_counts = []       # intact bonds per frame (XDMF line cells)
        self.next_series, self.snap_done = 0.0, 0
        self.breaks = {m: 0 for m in MODE_NAMES.values()}
        self.wall_motions = [make_motion(self.dim, motion_params(w["motion"])) for w in scene["dem_walls"]]
        self.more_breaks = lambda: []   # breaks seen by other parts' state() calls (the coupling's)
        self.st = None                  # the state read at the last check (this step), or None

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
    def by_id(st, a):
        out = np.empty_like(a)
        out[st.id] = a
        return out

    def state(self):
        """The engine's state now (kept for this step's rows)."""
        self.st = self.adapter.state()
        return self.st

    # ------------------------------------------------------------------ checks
    def after_step(self):
        self.st = None

    def check(self, due, first=False):
        if first:
            self.record_breaks(self.state())
            return
        if not due and self.loop.step % self.check_every != 0:
            return
        st = self.state()
        self.record_breaks(st)           # before the check: a failing run keeps its break log
        self.check_state(st)

    def check_state(self, st):
        """Stop with a diagnosis if the state is non-finite, a particle left the domain or two
        particles overlap by more than dem.overlap_limit of the smaller radius."""
        lo = np.asarray(self.scene["domain"]["min"], float)
        hi = np.asarray(self.scene["domain"]["max"], float)
        bad = ~np.all(np.isfinite(st.x), axis=1) | ~np.all(np.isfinite(st.v), axis=1)
        if bad.any():
            self.fail("non-finite position or velocity", st, np.flatnonzero(bad), "finite state")
        out = np.any((st.x < lo) | (st.x > hi), axis=1)
        if out.any():
            self.fail("DEM particle left the domain", st, np.flatnonzero(out), f"domain {lo.tolist()} .. {hi.tolist()}")
        worst = self.adapter.worst_overlap()
        if worst is not None:
            ratio, a, b = worst
            limit = self.scene["dem"]["overlap_limit"]
            if ratio > limit:
                rows = np.flatnonzero(np.isin(st.id, [a, b]))
                self.fail(f"DEM overlap {ratio:.3g} of the smaller radius between particles {a} and {b}", st, rows,
                          f"dem.overlap_limit = {limit:g} (contacts too soft or dem.dt too large)")

    def fail(self, reason, st, rows, limit):
        """Raise the InstabilityError of this part, naming the particles (ids, positions, velocities)."""
        t, step = self.loop.t, self.loop.step
        ids = st.id[rows][:20].tolist()
        diag = {"reason": reason, "time": t, "step": step, "limit": limit, "particles": ids,
                "positions": np.round(st.x[rows][:20], 9).tolist(), "velocities": np.round(st.v[rows][:20], 9).tolist(),
                "dt": self.dt, "dt_critical": self.dt_critical}
        raise InstabilityError(f"DEM run unstable at t = {t:.6g} s (step {step}): {reason}; particles "
                               f"{ids[:10]}; limit: {limit}.", diag)

    def engine_failed(self, exc, what_dt, advice):
        """An exception from the engine's advance: the critical step fell below the step
        (DEMInputError) or an engine limit (RuntimeError, e.g. a contact-slot overflow)."""
        st = self.state()
        self.record_breaks(st)
        rows = np.arange(min(st.id.size, 10))
        if isinstance(exc, DEMInputError):
            now = self.adapter.critical_dt()
            self.fail(f"the DEM critical step fell to {now:.4g} s as contacts formed, below {what_dt}", st, rows,
                      advice(now))
        self.fail(str(exc), st, rows, "engine limit")

    def on_failure(self):
        self.record_breaks(self.state())

    def before_finish(self):
        self.record_breaks(self.state())

    def on_interrupt(self):
        self.record_breaks(self.state())

    def close(self):
        self.adapter.finalize()

    # ------------------------------------------------------------------ rows
    def output_due(self):
        t, tol = self.loop.t, self.loop.stepper.tolerance
        if self.series_every > 0 and t >= self.next_series - tol:
            return True
        if self.series_every == 0 and self.loop.step % SERIES_EVERY_STEPS == 0:
            return True
        return self.snap_done < len(self.snapshots) and t >= self.snapshots[self.snap_done] - tol

    def write_rows(self, first):
        loop = self.loop
        t, tol = loop.t, loop.stepper.tolerance
        st = self.st if self.st is not None else self.state()
        if first or (self.series_every > 0 and t >= self.next_series - tol) or \
                (self.series_every == 0 and loop.step % SERIES_EVERY_STEPS == 0):
            self.record_series(st)
            while self.series_every > 0 and self.next_series <= t + tol:
                self.next_series += self.series_every
        while self.snap_done < len(self.snapshots) and t >= self.snapshots[self.snap_done] - tol:
            self.write_snapshot(st, self.snapshots[self.snap_done])
            self.snap_done += 1
            if not loop.frames or loop.frames[-1][0] < t - tol:
                loop.write_frame()

    def _append(self, name, header, row):
        path = self.loop.path(name)
        new = not os.path.exists(path)
        with open(path, "a") as fh:
            if new:
                fh.write(header)
            fh.write(row)

    def record_breaks(self, st):
        """Log the breaks other parts' state() calls saw, then this state's own."""
        for b in list(self.more_breaks()) + list(st.breaks):
            mode = MODE_NAMES[b.mode]
            self.breaks[mode] += 1
            self._append("breaks.csv", "# broken bonds, each once; stresses at failure (tension positive)\n"
                         "time_s,id_a,id_b,mode,sigma_Pa,tau_Pa\n",
                         f"{b.time:.9g},{b.id_a},{b.id_b},{mode},{b.sigma:.6g},{b.tau:.6g}\n")
        st.breaks = []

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
        vals = [self.loop.t, *com, *front, *momentum, ke, bonds, self.breaks["tension"], self.breaks["shear"]]
        force = self.by_id(st, st.force) if st.force is not None else np.zeros((st.id.size, self.dim))
        x = self.by_id(st, st.x)
        mass = self.by_id(st, st.mass)
        for ids, held in zip(self.constraint_ids, self.held_axes):
            # what the support supplies to keep the held components: -(contact + bond force + weight)
            reaction = -(force[ids] + mass[ids, None] * self.gravity).sum(axis=0)
            vals += list(np.where(held, reaction, 0.0))
            vals += list((x[ids] - self.x_start[ids]).mean(axis=0))
        for ids in self.load_ids + self.probe_ids:
            vals += list((x[ids] - self.x_start[ids]).mean(axis=0))
        self._append("dem_series.csv", self.series_header(), ",".join(f"{v:.10g}" for v in vals) + "\n")

    def write_snapshot(self, st, t_wanted):
        loop = self.loop
        path = loop.path("snapshots", f"snapshot_{t_wanted:.3f}s.png")
        fluid = loop.part("fluid")
        if fluid is None:
            from coupler.reports import dem as dem_report
            dem_report.snapshot_png(path, st, loop.t, self.wall_segments(loop.t), self.scene)
        else:
            from coupler.reports import coupled as coupled_report
            s = fluid.solver
            sets = s.frame_sets()              # the whole fluid, also in a distributed run
            coupled_report.snapshot_png(path, sets["fluid"].x, sets["fluid"].v, s.walls.x, st, loop.t,
                                        self.wall_segments(loop.t), self.scene)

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

    # ------------------------------------------------------------------ frames and checkpoints
    def frame_sets(self):
        st = self.st if self.st is not None else self.state()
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

    def frame_written(self, sets, lines):
        if not self.scene["dem_structures"]:
            self.bond_counts.append(0)
            return {"dem": self.n}, {}
        self.bond_counts.append(int(lines["bonds"].pairs.shape[0]))
        return {"dem": self.n}, {"bonds": self.bond_counts}

    def checkpoint(self):
        arrays = {f"dem/{k}": v for k, v in self.adapter.checkpoint().items()}
        return arrays, {"dt": self.dt, "bond_counts": self.bond_counts, "next_series": self.next_series,
                        "snap_done": self.snap_done, "breaks": self.breaks}

    def restore(self, arrays, sc):
        self.adapter.restore({k[4:]: v for k, v in arrays.items() if k.startswith("dem/")})
        self.dt, self.bond_counts = sc["dt"], list(sc["bond_counts"])
        self.next_series, self.snap_done, self.breaks = sc["next_series"], sc["snap_done"], dict(sc["breaks"])

    # ------------------------------------------------------------------ printing and summary
    def describe(self):
        st = self.start_state
        n_struct = int((st.kind == STRUCTURE).sum())
        bonds = int(st.bond_pairs.shape[0]) if st.bond_pairs is not None else 0
        engine = self.scene["dem"]["engine"]
        members = [line for i, s in enumerate(self.scene["dem_structures"])
                   if (line := member_calibration.describe(s, self.dim, f"dem_structures[{i}]")) is not None]
        if self.loop.part("fluid") is not None:
            return [f"  DEM (engine {engine}): {self.n - n_struct} free solids + {n_struct} structure particles, "
                    f"{bonds} bonds, {len(self.scene['dem_walls'])} DEM walls"] + members
        end = self.scene["time"]["end"]
        return [f"scene '{self.scene['name']}': {self.dim}D DEM only (engine {engine}): "
                f"{self.n - n_struct} free + {n_struct} structure particles, {bonds} bonds, "
                f"{len(self.scene['dem_walls'])} walls",
                f"  DEM critical step {self.dt_critical:.4g} s (2/omega_max); dt = {self.dt:.4g} s "
                f"({self.dt / self.dt_critical:.2f} of critical) -> {self.expected_steps()} steps to t = {end:g} s"] + members

    def cost_units(self):
        if self.loop.part("fluid") is not None:
            return {}                            # the coupling part states the sub-steps
        return {"dem_only_particle_step": self.n, "dem_only_step": 1}

    def expected_steps(self):
        if self.loop.part("fluid") is not None:
            return None
        return int(round(self.scene["time"]["end"] / self.dt))

    def progress(self):
        return f"  breaks {self.breaks}"

    def particle_counts(self):
        return {"dem": int(self.n)}

    def summary(self):
        out = {"dt_critical": self.dt_critical, "bond_breaks": dict(self.breaks)}
        if self.loop.part("fluid") is None:
            out["dt"] = self.dt
        return out

    def summary_text(self, sm):
        return f"; bond breaks: {sm['bond_breaks']['tension']} tension, {sm['bond_breaks']['shear']} shear"
