"""Run time against error (`sphdem bench accuracy`): a case swept over resolution and its main cost
knobs, every run's wall time and error in a stated norm, the Pareto front, the observed
convergence order and a converged reference by Richardson extrapolation.

Cases wired so far: dam_break_2d (the surge front against Martin & Moyce 1952 n² = 2, Koshizuka
& Oka 1996 and the converged SPH front), static_tank_2d (its probes against hydrostatics),
poiseuille_2d (the exact profile), sedimentation_2d (the settling disc's slip against the drag
law), cantilever_2d (the bonded beam's tip deflection against Euler-Bernoulli), packed_bed_2d (the
bed's pressure gradient against the body-force balance and Ergun), restitution_2d (two discs
head-on against the spring-dashpot's closed forms; its cost axis is the DEM steps),
two_phase_dam_break_2d (the coupled surge front against its converged front), elastic_gate_2d
(the gate's peak displacement against its converged value; ~30 min), fpsi_failure_2d (both
strengths) and gate_failure_2d (chaotic: every row an 8-member ensemble, the first break's median
time against its converged value); PySPH's own dam
break on the dam break's plot when its venv is here (coupler/studies/peer_pysph.py).  Each run is a `sphdem run` subprocess on one thread, one
at a time, so that wall times compare; the wall time is summary.json's `wall_seconds` (the
stepping; compiling and setup are apart, in `setup_seconds`).

Norms (dam break): over the reference points with 1 <= T* <= 3, the largest |Z - Z_ref|/Z_ref
against each experiment (coupler/reports/fluid.py); against the converged front Z_∞ the largest
|Z - Z_∞|/Z_∞ on T* = 1, 1.05, .., 3.  Z_∞ comes from the three finest resolution levels of the
sweep: with e₁ = max|Z_c - Z_m| and e₂ = max|Z_m - Z_f| (spacing halved each level), the observed
order p = log2(e₁/e₂), and Z_∞ = Z_f + (Z_f - Z_m)/(2^p - 1).  Without an order > 0.5 the
levels are not converging (p says so) and Z_f itself is the reference.  The experiments'
offset is then |Z_∞ - Z_exp|: the part of the error no resolution removes.
"""
import csv
import json
import math
import os
import statistics
import sys

import numpy as np

from coupler.scene.schema import SceneError
from coupler.studies.runs import sphdem_run

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
T_GRID = np.round(np.arange(1.0, 3.0 + 1e-9, 0.05), 10)
WARM_UP_END = 2e-4                  # [s] a few steps (None: no warm-up; the timings then include compiling)


class Sweep:
    """A case swept over resolution levels (each with half the spacing of the one before) and
    cost knobs (each alone, at the middle level).  A subclass gives the scene, its levels and
    knobs, `resolution(n)` (the --set of level n), `measure(run_dir)` (the run's errors that need
    no other run, and a series for `finish`) and `finish(rows, series, levels, base)` (the
    observed order, whether the levels converge, and the summary's lines)."""
    name = scene = None
    end = None                   # time.end of every run [s]
    levels = ()
    level_name = "n"             # what a level counts: a/dx, H/dx, L/dx
    knobs = ()
    primary = ("err", "error")   # (the error column of the Pareto front, its plot title)
    secondary = None             # a second error column plotted beside it, or None
    columns = ()                 # (error column, markdown header, percent?) after the common ones
    cost = ("wall_s", "wall time [s] (1 thread)")   # (the cost column of the Pareto front, its axis label)

    def peers(self, base, python=sys.executable, log=print):
        """Rows of other codes' runs of the case for the same plot (none but for the dam break)."""
        return []

    def done(self, run_dir):
        """Whether run_dir holds this row's completed run (what --reuse takes instead of running)."""
        return reusable(run_dir, self) is not None

    def execute(self, label, sets, run_dir, python=sys.executable, reuse=False):
        """Run one row of the sweep into run_dir (or, with reuse, read a completed run there again);
        returns the summary.json whose wall time and particles the row reports."""
        return (reuse and reusable(run_dir, self)) or run_one(self, label, sets, run_dir, python)

    def runs(self, levels=None):
        """(label, --set overrides, level) of every run: the levels at the case's settings, then
        each knob value alone at the middle level."""
        levels = tuple(levels or self.levels)
        out = [(f"{self.level_name}={n:g}", self.resolution(n), n) for n in levels]
        mid = levels[len(levels) // 2]
        for key, values in self.knobs:
            for v in values:
                out.append((f"{self.level_name}={mid:g} {key}={v}", self.resolution(mid) + [f"{key}={v}"], mid))
        return out


def observed_order(errors):
    """(p, converging) from the errors of three levels against an exact answer: p = log2(e_m / e_f),
    converging when p > 0.5 (module docstring)."""
    e_m, e_f = errors[-2], errors[-1]
    if not (e_m > 0.0 and e_f > 0.0):
        return (math.inf if e_f == 0.0 else math.nan), e_f == 0.0
    p = math.log2(e_m / e_f)
    return p, p > 0.5


class AnalyticSweep(Sweep):
    """A sweep whose reference is exact: the primary error's observed order over the finest three
    levels is the convergence order; no extrapolation."""

    def finish(self, rows, series, levels, base):
        errs = [r[self.primary[0]] for r in rows[:len(levels)]][-3:]
        order, converging = observed_order(errs)
        first = math.log2(errs[0] / errs[1]) if errs[0] > 0 and errs[1] > 0 else math.nan
        lines = [f"Observed order of {self.primary[1]} over {self.level_name} = {', '.join(str(n) for n in levels[-3:])}: "
                 f"p = {order:.2f} (the first halving: {first:.2f})"
                 + ("." if converging else "; not converging at these levels."),
                 f"The reference is exact: {self.reference_text}."]
        return order, converging, lines


class DamBreak(Sweep):
    """The dam_break_2d sweep: column width a = 0.05715 m, resolutions a/Δx, knobs at the middle
    one, and the quality presets' runs (coupler/scene/quality.py) that are not among those."""
    name = "dam_break_2d"
    scene = os.path.join(ROOT, "cases", "dam_break_2d.yaml")
    width = 0.05715
    end = 0.175                                   # T* = 3.2
    levels = (20, 40, 80)                         # a / Δx; the spacing halves from level to level
    level_name = "a/dx"
    knobs = (("time.cfl", (0.125, 0.4)), ("sph.h_over_dx", (1.6,)), ("sph.kernel", ("cubic_spline",)),
             ("sph.density_diffusion", ("fourtakas",)), ("sph.artificial_viscosity", (0.02,)))
    primary = ("err_converged", "against the converged SPH front (method error)")
    secondary = ("err_martin_moyce", "against Martin & Moyce 1952 (experiment)")
    columns = (("err_martin_moyce", "vs Martin & Moyce", True), ("mean_err_martin_moyce", "mean vs Martin & Moyce", True),
               ("err_koshizuka_oka", "vs Koshizuka & Oka", True), ("err_converged", "vs converged", True))
    ylabel = "largest relative front error, 1 <= T* <= 3"

    def runs(self, levels=None):
        from coupler.scene.quality import PRESETS
        levels = tuple(levels or self.levels)
        out = super().runs(levels)
        for p in PRESETS.values():
            if p.sweep_run not in [label for label, _, _ in out] and p.per_length in levels:
                out.append((p.sweep_run, self.resolution(p.per_length) + [f"time.cfl={p.cfl}"], p.per_length))
        return out

    def resolution(self, n):
        """--set of level a/Δx = n: the spacing, and a domain that holds the tank's wall layers
        (a few Δx thick) at any level."""
        dx = self.width / n
        margin = 0.01 + 5.0 * dx
        return [f"sph.dx={dx!r}", f"domain.min=[{-margin!r}, {-margin!r}]", f"domain.max=[{0.4572 + margin!r}, 0.2]"]

    def front(self, run_dir):
        """Z*(T*) of a run on T_GRID (NaN beyond the run's end)."""
        from coupler.reports.fluid import front_series
        t, x = front_series(run_dir)
        T = t * math.sqrt(2.0 * 9.81 / self.width)
        return np.where(T_GRID <= T.max(), np.interp(T_GRID, T, x / self.width), np.nan)

    def measure(self, run_dir):
        """The front errors against the experiments (the run's own report), and its front."""
        with open(os.path.join(run_dir, "front_errors.json")) as fh:
            rep = json.load(fh)
        return ({"err_martin_moyce": rep["max_abs_rel_error"], "mean_err_martin_moyce": rep["mean_signed_rel_error"],
                 "err_koshizuka_oka": rep["max_abs_rel_error_koshizuka_oka"]}, self.front(run_dir))

    def finish(self, rows, fronts, levels, base):
        """The converged front from the finest three levels (Richardson), every run's error
        against it, the reference CSV, and the experiment's offset from the converged front."""
        level_fronts = fronts[:len(levels)][-3:]
        order, reference, converging = richardson(*level_fronts)
        for row, z in zip(rows, fronts):
            row["err_converged"] = float(np.nanmax(np.abs(z - reference) / reference))
        self.reference = reference
        offset = self.reference_offset(reference)
        with open(os.path.join(base, f"{self.name}_reference.csv"), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["T_star", "Z_star_converged"] + [f"Z_star_a_over_dx_{n}" for n in levels[-3:]])
            for k, t in enumerate(T_GRID):
                w.writerow([f"{t:.3f}", f"{reference[k]:.6g}"] + [f"{z[k]:.6g}" for z in level_fronts])
        n_osc = int(oscillating(*level_fronts).sum())
        lines = [f"Observed order of the front over a/dx = {', '.join(f'{n:g}' for n in levels[-3:])}: "
                 + (f"p = {order:.2f}; converged reference = Richardson extrapolation" if converging else
                    f"p = {order:.2f} (not converging at these levels: the finest run is the reference)")
                 + (f"; at {n_osc} of {T_GRID.size} points (T* = {T_GRID[oscillating(*level_fronts)].min():.2f}.."
                    f"{T_GRID[oscillating(*level_fronts)].max():.2f}) the levels oscillate and the finest run is the "
                    "reference there." if n_osc else "."),
                 f"The converged front against Martin & Moyce (n² = 2), 1 <= T* <= 3: largest offset {100 * offset:.1f}% "
                 "(the part of the experiment error no resolution removes)."]
        self.offset = offset
        return order, converging, lines

    def peers(self, base, python=sys.executable, log=print):
        """PySPH's dam break at four spacings (coupler/studies/peer_pysph.py), in the same norms,
        against this sweep's converged front; written to dam_break_2d_pysph.csv.  Without PySPH's
        venv, a line says how to get it and there are none."""
        from coupler.reports.fluid import KO, MM_N2_2, front_errors
        from coupler.studies import peer_pysph
        if not peer_pysph.available():
            log("PySPH is not installed here: `bash benchmarks/peers/setup_pysph.sh` (about 4 min) puts its dam "
                "break on this plot.")
            return []
        rows = []
        for dx in peer_pysph.SPACINGS:
            res = peer_pysph.run(dx, os.path.join(base, "pysph"), python)
            r = peer_pysph.row(res, T_GRID, self.reference, front_errors, MM_N2_2, KO)
            rows.append(r)
            log(f"{r['run']} (dx = {dx:g} m): {r['particles']} particles, {r['steps']} steps, {r['wall_s']:.1f} s, "
                f"{r['ns_per_particle_step']:.0f} ns/particle-step; vs Martin & Moyce {100 * r['err_martin_moyce']:.2f}%, "
                f"vs converged {100 * r['err_converged']:.2f}%")
        cols = ["run", "dx_m", "a_over_dx", "particles", "steps", "wall_s", "ns_per_particle_step", "T_end",
                "err_martin_moyce", "mean_err_martin_moyce", "err_koshizuka_oka", "err_converged", "pysph_version"]
        with open(os.path.join(base, f"{self.name}_pysph.csv"), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for r in rows:
                w.writerow([f"{r[c]:.5g}" if isinstance(r[c], float) else r[c] for c in cols])
        return rows

    def reference_offset(self, reference):
        """Largest |Z_∞ - Z_MM| / Z_MM of the converged front at Martin & Moyce's points, 1 <= T* <= 3."""
        from coupler.reports.fluid import MM_N2_2, front_errors
        ok = ~np.isnan(reference)
        t = T_GRID[ok] / math.sqrt(2.0 * 9.81 / self.width)
        rows = front_errors(t, reference[ok] * self.width, self.width, 9.81, MM_N2_2)
        return max((abs(r["rel_error"]) for r in rows), default=math.nan)


class TwoPhaseDamBreak(DamBreak):
    """two_phase_dam_break_2d: the dam break with 200 g of beads (d = 2.4 mm) in the column
    (a = 0.0495 m), levels a/Δx = 16.5, 33 (the case's Δx = 1.5 mm) and 66.  The coupling's h_c is
    held at 3.9 mm, 1.3 times the coarsest Δx (h_c may not be below h), so the voidage and the drag
    see the same beads at every level; the case's own h_c = 3 mm is a knob at a/Δx = 33.  The
    error is the surge front against the converged front of the three levels (Richardson, as the
    dam break), Martin & Moyce's fluid-only front beside it (their column had no beads and no
    gate: a comparison, not the two-phase flow's reference)."""
    name = "two_phase_dam_break_2d"
    scene = os.path.join(ROOT, "cases", "two_phase_dam_break_2d.yaml")
    width = 0.0495
    end = 0.2                                     # T* = 3.98
    levels = (16.5, 33, 66)
    h_c = 0.0039
    knobs = (("coupling.smoothing_length", (0.003,)), ("time.cfl", (0.4,)), ("dem.dt_factor", (0.25,)))
    primary = ("err_converged", "against the converged coupled front (method error)")
    secondary = ("err_martin_moyce", "against Martin & Moyce 1952 (fluid only)")
    columns = (("err_converged", "vs converged", True), ("err_martin_moyce", "vs Martin & Moyce (fluid only)", True),
               ("solids_shift", "solids' centre of mass moved [m]", False))
    ylabel = "largest relative front error, 1 <= T* <= 3"

    def runs(self, levels=None):
        return Sweep.runs(self, levels)

    def resolution(self, n):
        """--set of level a/Δx = n: the spacing, the held h_c, and a domain that holds the tank's
        wall layers (4 Δx, as the case) at any level."""
        dx = self.width / n
        margin = 4.0 * dx
        return [f"sph.dx={dx!r}", f"coupling.smoothing_length={self.h_c!r}",
                f"domain.min=[{-margin!r}, {-margin!r}]", f"domain.max=[{0.25 + margin!r}, 0.16]"]

    def front(self, run_dir):
        data = np.genfromtxt(os.path.join(run_dir, "front_comparison.csv"), delimiter=",", skip_header=1, names=True)
        T, Z = data["T_star"], data["Z_coupled"]
        return np.where(T_GRID <= T.max(), np.interp(T_GRID, T, Z), np.nan)

    def measure(self, run_dir):
        with open(os.path.join(run_dir, "two_phase_front.json")) as fh:
            rep = json.load(fh)
        return ({"err_martin_moyce": rep["mm_max_abs_rel_diff"],
                 "solids_shift": rep["solid_com_x_end_m"] - rep["solid_com_x_start_m"]}, self.front(run_dir))

    def finish(self, rows, fronts, levels, base):
        """As the dam break's, with the Martin & Moyce line said for what it is here: an experiment
        of a column without beads or gate, a comparison and not the case's reference."""
        order, converging, lines = super().finish(rows, fronts, levels, base)
        lines[1] = (f"The converged coupled front against Martin & Moyce's fluid-only front (n² = 2), 1 <= T* <= 3: largest "
                    f"offset {100 * self.offset:.1f}% (their column had no beads and no gate: a comparison, not this "
                    "case's reference).")
        if converging and order < 1.0:
            lines.append(f"With p = {order:.2f} < 1 the extrapolation is long (Z_∞ − Z_f = (Z_f − Z_m)/{2.0**order - 1.0:.2f}): "
                         "the converged front is uncertain by about its distance from the finest level.")
        return order, converging, lines

    def peers(self, base, python=sys.executable, log=print):
        return []


class ElasticGate(Sweep):
    """elastic_gate_2d: the rubber gate (Antoci et al. 2007, calibrate: bending) under the 0.1 m
    wide water column, levels a/Δx = 50, 100 (the case's Δx = 1 mm) and 200 of the fluid, the
    gate's lattice (R = 0.5 mm) held; each run to 0.15 s, past the free end's first peak (0.118 s in
    the case; the summary names a run whose largest displacement is at its end).  The error is the peak horizontal displacement of the free end against its
    converged value (Richardson of the three levels, as the dam break's front); the time of the
    peak beside it.  No experimental curve is in shared/reference-data, so none is compared."""
    name = "elastic_gate_2d"
    scene = os.path.join(ROOT, "cases", "elastic_gate_2d.yaml")
    width = 0.1
    end = 0.15
    levels = (50, 100, 200)
    level_name = "a/dx"
    knobs = (("time.cfl", (0.4,)),)
    primary = ("err_converged", "the peak displacement against its converged value (method error)")
    secondary = ("err_peak_time", "the peak's time against its converged value")
    columns = (("err_converged", "peak vs converged", True), ("err_peak_time", "peak time vs converged", True),
               ("peak_dx_m", "peak |dx| m", False), ("peak_time_s", "peak time s", False))
    ylabel = "relative error against the converged value"

    def resolution(self, n):
        dx = self.width / n
        margin = 6.0 * dx
        return [f"sph.dx={dx!r}", f"domain.min=[{-margin!r}, {-margin!r}]"]

    def measure(self, run_dir):
        with open(os.path.join(run_dir, "gate_displacement.json")) as fh:
            rep = json.load(fh)
        return {"peak_dx_m": rep["peak_dx_m"], "peak_time_s": rep["peak_time_s"]}, None

    def finish(self, rows, series, levels, base):
        """The converged peak and its time by Richardson from the three levels (the scalar form of
        `richardson`), every run's error against them."""
        out = {}
        for key in ("peak_dx_m", "peak_time_s"):
            vals = [np.array([r[key]]) for r in rows[:len(levels)][-3:]]
            out[key] = richardson(*vals)
        order, ref, converging = out["peak_dx_m"]
        t_order, t_ref, t_conv = out["peak_time_s"]
        for r in rows:
            r["err_converged"] = abs(r["peak_dx_m"] - float(ref[0])) / float(ref[0])
            r["err_peak_time"] = abs(r["peak_time_s"] - float(t_ref[0])) / float(t_ref[0])
        peaks = [r["peak_dx_m"] for r in rows[:len(levels)][-3:]]
        swing = bool(oscillating(*(np.array([v]) for v in peaks))[0])
        lines = [f"Observed order of the peak displacement over a/dx = {', '.join(f'{n:g}' for n in levels[-3:])}: "
                 + (f"p = {order:.2f}; converged peak {1e3 * float(ref[0]):.2f} mm (Richardson)." if converging else
                    ("the peak oscillates over the levels (" + " -> ".join(f"{1e3 * v:.2f}" for v in peaks) + " mm)"
                     if swing else f"p = {order:.2f}")
                    + f": not converging at these levels; the finest run's {1e3 * float(ref[0]):.2f} mm is the reference."),
                 f"The peak's time: p = {t_order:.2f}, converged {float(t_ref[0]):.4f} s"
                 + ("." if t_conv else " (not converging: the finest run's)."),
                 "No experiment is compared: Antoci et al.'s curve is not in shared/reference-data."]
        at_end = [r["run"] for r in rows if r["peak_time_s"] >= 0.98 * self.end]
        if at_end:
            lines.append(f"In {', '.join(at_end)} the largest displacement is at the run's end: not a peak, so "
                         "those rows do not measure it.")
        return order, converging, lines


class StaticTank(AnalyticSweep):
    """static_tank_2d: water H = 0.2 m deep at rest, levels H/Δx; its probes (the case's, on the
    left wall at depths d = 0.05, 0.1, 0.15 m, the level gauge and the right wall's force) time-
    averaged over 0.5-1 s against ρ g d, H and ρ g H²/2."""
    name = "static_tank_2d"
    scene = os.path.join(ROOT, "cases", "static_tank_2d.yaml")
    end = 1.0
    levels = (20, 40, 80)
    level_name = "H/dx"
    knobs = (("time.cfl", (0.4,)), ("sph.density_diffusion", ("fourtakas",)), ("sph.kernel", ("cubic_spline",)))
    primary = ("err_pressure", "the wall pressure against ρ g d")
    secondary = ("err_force", "the wall force against ρ g H²/2")
    columns = (("err_pressure", "pressure vs ρgd (largest of 3)", True), ("err_force", "force vs ρgH²/2", True),
               ("err_level", "level vs H", True))
    ylabel = "relative error of the 0.5-1 s average"
    reference_text = "hydrostatic pressure ρ g d at the three wall probes, the level H and the force ρ g H²/2"
    H, rho, g = 0.2, 1000.0, 9.81

    def resolution(self, n):
        dx = self.H / n
        margin = 0.01 + 4.0 * dx
        return [f"sph.dx={dx!r}", f"domain.min=[{-margin!r}, {-margin!r}]", f"domain.max=[{0.2 + margin!r}, 0.3]"]

    def measure(self, run_dir):
        with open(os.path.join(run_dir, "probes.csv")) as fh:
            rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
        t = np.array([float(r["time_s"]) for r in rows])
        late = t >= 0.5

        def mean(col):
            return float(np.mean([float(r[col]) for r, ok in zip(rows, late) if ok]))
        p_err = max(abs(mean(f"pressure_{name}_Pa") - self.rho * self.g * d) / (self.rho * self.g * d)
                    for name, d in (("p_d050", 0.05), ("p_d100", 0.10), ("p_d150", 0.15)))
        force = 0.5 * self.rho * self.g * self.H**2
        return ({"err_pressure": p_err, "err_force": abs(mean("force_right_wall_x_N_per_m") - force) / force,
                 "err_level": abs(mean("level_level_mid_m") - self.H) / self.H}, None)


class Poiseuille(AnalyticSweep):
    """poiseuille_2d: the body-force-driven periodic channel L = 1 mm wide, levels L/Δx (the
    periodic length 12 Δx, walls 4 Δx thick at every level); the largest |u - u_exact| / u_max
    over the fluid at t = 1 s (steady: the slowest mode has decayed by e^-π² ν t / L² = 5e-5)."""
    name = "poiseuille_2d"
    scene = os.path.join(ROOT, "cases", "poiseuille_2d.yaml")
    end = 1.0
    levels = (10, 20, 40)
    level_name = "L/dx"
    knobs = (("sph.kernel", ("wendland_c2",)), ("sph.h_over_dx", (1.6,)), ("time.viscous_factor", (0.25,)))
    primary = ("err_velocity", "the steady velocity profile")
    columns = (("err_velocity", "max |u - u_exact| / u_max", True),)
    ylabel = "largest |u - u_exact| / u_max at t = 1 s"
    reference_text = "u(y) = F y (L - y) / (2 ν) (Morris et al. 1997)"
    L = 1.0e-3

    def resolution(self, n):
        dx = self.L / n
        w, t = 12 * dx, 4 * dx
        return [f"sph.dx={dx!r}", f"domain.min=[0.0, {-t!r}]", f"domain.max=[{w!r}, {self.L + t!r}]",
                f"fluid_blocks[0].max=[{w!r}, {self.L!r}]", f"walls[0].min=[0.0, {-t!r}]", f"walls[0].max=[{w!r}, 0.0]",
                f"walls[1].min=[0.0, {self.L!r}]", f"walls[1].max=[{w!r}, {self.L + t!r}]"]

    def measure(self, run_dir):
        from sph.output import read_frame
        frames = sorted(os.listdir(os.path.join(run_dir, "frames")))
        fr = read_frame(os.path.join(run_dir, "frames", frames[-1]))
        with open(os.path.join(run_dir, "scene.resolved.yaml")) as fh:
            import yaml
            sc = yaml.safe_load(fh)
        F, nu = sc["gravity"][0], sc["fluid"]["viscosity"] / sc["fluid"]["density"]
        y, u = fr["fluid"]["x"][:, 1], fr["fluid"]["velocity"][:, 0]
        exact = F * y * (self.L - y) / (2.0 * nu)
        return {"err_velocity": float(np.abs(u - exact).max() / (F * self.L**2 / (8.0 * nu)))}, None


class Sedimentation(AnalyticSweep):
    """sedimentation_2d: a disc (d = 2.5 mm) settling through a box W = 19.5 mm wide, levels W/Δx
    (the case is 13; the coupling's h_c = 5 mm stays fixed, so the coupling is unresolved at every
    level).  The error is the drag law's own statement: the disc's mean slip |ū_f - v_p| over the
    report's plateau against the law's terminal velocity at the voidage the run measured.  The
    disc's velocity also carries the fluid's return flow around it, so it is given beside, with
    the single-particle value at ε = 1."""
    name = "sedimentation_2d"
    scene = os.path.join(ROOT, "cases", "sedimentation_2d.yaml")
    end = 1.0
    levels = (6, 12, 24)
    level_name = "W/dx"
    knobs = (("dem.dt_factor", (0.25,)), ("coupling.smoothing_length", (0.0075,)))
    primary = ("err_slip", "the slip against the drag law at the run's voidage")
    secondary = ("err_velocity", "the disc's velocity against the same")
    columns = (("err_slip", "slip vs drag law", True), ("err_velocity", "velocity vs drag law", True),
               ("err_eps1", "velocity vs ε = 1 value", True), ("terminal_velocity", "terminal velocity m/s", False))
    ylabel = "relative error against the drag law's terminal velocity"
    reference_text = ("the drag law's terminal velocity (ergun_wen_yu, archimedes buoyancy) at the voidage the run "
                      "measured")
    W = 0.0195

    def resolution(self, n):
        dx = self.W / n
        margin = 0.006 + 4.0 * dx
        return [f"sph.dx={dx!r}", f"domain.min=[{-margin!r}, {-margin!r}]", f"domain.max=[{self.W + margin!r}, 0.07]"]

    def measure(self, run_dir):
        with open(os.path.join(run_dir, "sedimentation.json")) as fh:
            rep = json.load(fh)
        return ({"err_slip": abs(rep["slip_ratio"] - 1.0), "err_velocity": abs(rep["velocity_ratio"] - 1.0),
                 "err_eps1": abs(rep["velocity_ratio_eps1"] - 1.0), "terminal_velocity": rep["terminal_velocity_m_s"]},
                None)


class Cantilever(AnalyticSweep):
    """cantilever_2d: the bonded hexagonal beam of the case (L/H = 20, H = 10.10 mm, E = 10 MPa,
    ν = 0.2, tip load 0.06 N/m ramped over 0.1 s, local damping) at 3, 6 and 12 rows of discs,
    the beam's size held and the radius R = H / (√3 (n − c/(1 + c))), c = (1 − 3ν)/2, refined
    (the spacing halves to 3%: R ratios 2.06 and 2.03).  The error is the static tip deflection
    at t = 1.5 s against Euler–Bernoulli with the equivalent depth H (the case's report); beside
    it, against the lattice beam theory (bond moments, discrete rows and shear: docs/theory.md).
    The knob `calibrate: bending` compares with Euler–Bernoulli of the box it fills instead (the
    continuum it stands for, coupler/reports/dem.py)."""
    name = "cantilever_2d"
    scene = os.path.join(ROOT, "cases", "cantilever_2d.yaml")
    end = 1.5
    levels = (3, 6, 12)
    level_name = "rows"
    knobs = (("dem_structures[0].calibrate", ("bending",)), ("dem.local_damping", (0.7,)), ("dem.dt_factor", (0.45,)))
    primary = ("err_euler_bernoulli", "the tip deflection against Euler-Bernoulli")
    secondary = ("err_lattice", "against the lattice beam theory")
    columns = (("err_euler_bernoulli", "vs Euler-Bernoulli", True), ("err_lattice", "vs lattice theory", True),
               ("ratio", "δ / δ_EB", False))
    ylabel = "|δ/δ_EB − 1| at t = 1.5 s"
    reference_text = "δ_EB = F L³ / (3 E H³/12) with the beam's equivalent depth H, held at every level"
    rows_case, radius_case, nu = 6, 1.0e-3, 0.2

    def resolution(self, n):
        from dem_adapters.bonded_lattice import block_depth_2d
        depth = block_depth_2d(self.rows_case, self.radius_case, self.nu)
        c = (1.0 - 3.0 * self.nu) / 2.0
        r = depth / (math.sqrt(3.0) * (n - c / (1.0 + c)))
        length = 7.0 * r + 20.0 * depth                  # the root's 5.5 R, 20 H, the tip's 1.5 R
        top = (2.0 + (n - 1) * math.sqrt(3.0) + 0.01) * r  # n rows of the hexagonal packing
        return [f"dem_structures[0].radius={r!r}", f"dem_structures[0].max=[{length!r}, {top!r}]",
                f"dem_constraints[0].min=[0.0, {-r!r}]", f"dem_constraints[0].max=[{6.5 * r!r}, {top + r!r}]",
                f"dem_loads[0].min=[{length - 2.99 * r!r}, {-r!r}]", f"dem_loads[0].max=[{length!r}, {top + r!r}]"]

    def measure(self, run_dir):
        with open(os.path.join(run_dir, "cantilever.json")) as fh:
            rep = json.load(fh)
        return {"err_euler_bernoulli": abs(rep["ratio"] - 1.0), "err_lattice": abs(rep["ratio_to_lattice"] - 1.0),
                "ratio": rep["ratio"]}, None


class PackedBed(AnalyticSweep):
    """packed_bed_2d: the fixed bed of discs (d = 0.4 mm, pitch 0.5 mm, ε = 0.4973) in the doubly
    periodic channel H = 12 mm high, levels H/Δx (the case is 12; the coupling's h_c = 1.3 mm, the
    case's, stays fixed: the voidage field and the drag see the same bed at every level, and the
    periodic height admits no larger h_c, so the coarsest level is the case's).  The primary error
    is the steady state's own statement: the pressure gradient across the bed against the body-force
    balance ρ0 g_x L_x / L_bed (exact once the flow is steady, whatever the drag law); beside it,
    against Ergun's equation at the bed's voidage and the superficial velocity the run measured (an
    empirical correlation, itself ± a few %: a level's agreement with it is not a method error)."""
    name = "packed_bed_2d"
    scene = os.path.join(ROOT, "cases", "packed_bed_2d.yaml")
    end = 0.024
    levels = (12, 24, 48)
    level_name = "H/dx"
    knobs = (("time.cfl", (0.4,)), ("sph.kernel", ("cubic_spline",)), ("sph.h_over_dx", (1.6,)))
    primary = ("err_balance", "the pressure gradient against the body-force balance")
    secondary = ("err_ergun", "against Ergun at the run's voidage and flow rate")
    columns = (("err_balance", "gradient vs balance", True), ("err_ergun", "gradient vs Ergun", True),
               ("velocity_spread", "U spread", True), ("superficial_velocity", "U m/s", False))
    ylabel = "relative error of the 12-24 ms average"
    reference_text = ("the body-force balance ρ0 g_x L_x / L_bed of the steady state (Ergun 1952 at the run's voidage "
                      "and U beside it)")
    H, h_c = 0.012, 0.0013

    def resolution(self, n):
        return [f"sph.dx={self.H / n!r}", f"coupling.smoothing_length={self.h_c!r}"]

    def measure(self, run_dir):
        with open(os.path.join(run_dir, "packed_bed.json")) as fh:
            rep = json.load(fh)
        return ({"err_balance": abs(rep["ratio_to_balance"] - 1.0), "err_ergun": abs(rep["ratio_to_ergun"] - 1.0),
                 "velocity_spread": rep["velocity_spread"], "superficial_velocity": rep["superficial_velocity_m_s"]},
                None)


class Restitution(AnalyticSweep):
    """restitution_2d: two discs head-on (β_n = 0.3), levels the DEM steps per contact time t_c of
    the linear spring-dashpot (dem.dt = t_c / n); the error is the coefficient of restitution
    against exp(−πβ/√(1 − β²)), the contact time beside it.  A run is ~300 steps of two particles,
    so its wall time is start-up noise: the cost axis is the steps.  Knobs at the middle level: the
    clipped law (dem.attractive_normal_force false, against Schwager & Pöschel) and every other DEM
    engine installed here (YADE's law is always the clipped one; the report compares each run with
    the law it ran)."""
    name = "restitution_2d"
    scene = os.path.join(ROOT, "cases", "restitution_2d.yaml")
    end = 0.02
    levels = (10, 20, 40)
    level_name = "steps/contact"
    primary = ("err_restitution", "the restitution against the closed form")
    secondary = ("err_contact_time", "the contact time against the closed form")
    columns = (("err_restitution", "e vs closed form", True), ("err_contact_time", "t_c vs closed form", True),
               ("restitution", "e", False))
    cost = ("steps", "DEM steps of the run")
    ylabel = "relative error"
    reference_text = ("e = exp(−πβ/√(1 − β²)), t_c = π/(ω0 √(1 − β²)) of the damped overlap (or the clipped law's, "
                      "Schwager & Pöschel 2007)")

    @property
    def t_contact(self):
        """t_c = π/(ω0 √(1 − β²)) [s] of the case's pair (its two blocks' stiffness, mass and β)."""
        from coupler.reports.contact_law import linear_restitution
        from coupler.scene.load import load_scene
        a, b = load_scene(self.scene)["dem_particles"]
        mass = [blk["density"] * math.pi * blk["radius"]**2 for blk in (a, b)]      # 2D discs, per m
        k = a["kn"] * b["kn"] / (a["kn"] + b["kn"])
        omega0 = math.sqrt(k * (mass[0] + mass[1]) / (mass[0] * mass[1]))
        return linear_restitution(a["damping_normal"])[1] / omega0

    @property
    def knobs(self):
        from dem_adapters.registry import ENGINES
        others = tuple(name for name, e in ENGINES.items()
                       if name not in ("reference", "fake") and e.unavailable() is None)
        return (("dem.attractive_normal_force", (False,)),) + ((("dem.engine", others),) if others else ())

    def resolution(self, n):
        return [f"dem.dt={self.t_contact / n!r}"]

    def measure(self, run_dir):
        """The errors of a run that saw the whole contact (NaN otherwise: off the front and the fit)."""
        with open(os.path.join(run_dir, "restitution.json")) as fh:
            rep = json.load(fh)
        if not rep["after_contact"]:
            return {"err_restitution": math.nan, "err_contact_time": math.nan, "restitution": math.nan}, None
        return ({"err_restitution": abs(rep["ratio"] - 1.0), "err_contact_time": abs(rep["contact_time_ratio"] - 1.0),
                 "restitution": rep["restitution"]}, None)


class EnsembleSweep(Sweep):
    """A chaotic case (a structure that cracks under a free-surface flow): every row of the sweep is
    an ensemble of `members` perturbed runs (coupler/studies/ensemble.py: lattice jitter 1e-6 Δx,
    1 and 2 threads, time.cfl and dem.dt_factor within 2%), since one trajectory is not a result.
    Member 0 (the scene as it is, one thread) runs alone and its wall time is the row's cost; the
    others run two at a time.  The outcome is the report's `outcome` figure; the row's value is its
    median over the members that reached it, its spread (max − min)/median beside it.  A member the
    stability policy stopped is a row of the table, not a failure of the sweep: it counts as not
    completed, and its first break (logged before the stop) counts.  The converged
    value is the scalar Richardson extrapolation of the three levels' medians (as the elastic
    gate's peak), or the finest level's median where they do not converge; `finish` also says
    whether the change between the two finest levels is larger than the members' spread (a change
    within the spread is not resolved by the ensemble)."""
    members = 8
    outcome = "first_break_s"
    outcome_text = "the first bond break's time"
    overrides = ()               # --set of the case variant (a second strength), before the level's
    columns = (("err_converged", "median vs converged", True), ("spread", "members' spread", True),
               ("median", "median first break s", False), ("height", "first breaks' height fraction", False),
               ("reached", "members that broke", False))
    primary = ("err_converged", "the median first break against its converged value (method error)")
    secondary = ("spread", "the members' spread (max − min) / median")
    ylabel = "relative"

    def member_dirs(self, run_dir):
        return [os.path.join(run_dir, f"member_{k}") for k in range(self.members)]

    def finished(self, member_dir):
        """The member's summary.json if its run ended: completed to the sweep's end, or stopped by the
        stability policy (failure.json beside it: a rerun stops the same way); else None."""
        sm = reusable(member_dir, self)
        if sm is None and os.path.exists(os.path.join(member_dir, "failure.json")) \
                and os.path.exists(os.path.join(member_dir, "summary.json")):
            with open(os.path.join(member_dir, "summary.json")) as fh:
                sm = json.load(fh)
        return sm

    def done(self, run_dir):
        return all(self.finished(d) is not None for d in self.member_dirs(run_dir))

    def first_break(self, member_dir, row):
        """The member's outcome: the report's figure, or (a run the stability policy stopped, which
        has no report) the first line of its break log, written as the bonds broke."""
        if self.outcome in row["outcome"] or row["status"] == "completed":    # a report says it
            return row["outcome"].get(self.outcome)
        path = os.path.join(member_dir, "breaks.csv")
        if self.outcome != "first_break_s" or not os.path.exists(path):
            return None
        with open(path) as fh:
            lines = [ln for ln in fh if not ln.startswith("#")]
        return float(lines[1].split(",")[0]) if len(lines) > 1 else None

    def execute(self, label, sets, run_dir, python=sys.executable, reuse=False):
        """Member 0 alone on one thread (its summary is the row's), then members 1.. two at a time
        (`sphdem run` processes, ensemble.run_members); with reuse, completed members are read again."""
        from coupler.scene.load import load_scene
        from coupler.studies import ensemble
        dirs = self.member_dirs(run_dir)
        sets = list(self.overrides) + list(sets)
        sm = reuse and self.finished(dirs[0])
        if not sm:
            try:
                sm = run_one(self, f"{label} member 0", sets, dirs[0], python)
            except RuntimeError:
                # stopped by the stability policy (a row of the table, counted as not completed);
                # anything else (no summary written) is the sweep's failure
                sm = self.finished(dirs[0])
                if sm is None:
                    raise
        todo = [k for k in range(1, self.members) if not (reuse and self.finished(dirs[k]))]
        if todo:
            over = [f"time.end={self.end!r}", "output.snapshots=[]", "output.progress=false"] + sets
            scene = load_scene(self.scene, over)
            # members todo[0] .. members - 1 (a reused member in between is run again: cheap next to
            # a sweep, and it keeps run_members' one contiguous block)
            ensemble.run_members(self.scene, scene, over, self.members - todo[0], run_dir, jobs=2, python=python,
                                 quiet=True, first=todo[0])
        return sm

    def measure(self, run_dir):
        from coupler.studies import ensemble
        dirs = self.member_dirs(run_dir)
        rows = [ensemble.read_member(d) for d in dirs]
        done = [r for r in rows if r["status"] == "completed"]
        # the first break of every member that reached it, also of one stopped later (the break
        # came before the failure: the policy stops a run at its first violation)
        vals = sorted(v for v in (self.first_break(d, r) for d, r in zip(dirs, rows)) if v is not None)
        heights = sorted(r["outcome"]["first_breaks_height_fraction_mean"] for r in done
                         if "first_breaks_height_fraction_mean" in r["outcome"])
        out = {"reached": float(len(vals)), "completed": float(len(done)), "median": _median(vals),
               "height": _median(heights)}
        out["spread"] = (vals[-1] - vals[0]) / out["median"] if vals and out["median"] else math.nan
        return out, None

    def finish(self, rows, series, levels, base):
        meds = [r["median"] for r in rows[:len(levels)][-3:]]
        order, ref, converging = richardson(*(np.array([v]) for v in meds))
        ref = float(ref[0])
        for r in rows:
            r["err_converged"] = abs(r["median"] - ref) / ref if math.isfinite(r["median"]) else math.nan
        tail = rows[:len(levels)][-2:]
        change = abs(tail[1]["median"] - tail[0]["median"]) / tail[1]["median"]
        spread = max(tail[0]["spread"], tail[1]["spread"])
        n = self.members
        incomplete = [f"{r['run']} ({r['completed']:.0f} of {n} completed, {r['reached']:.0f} broke)" for r in rows
                      if r["completed"] < n or r["reached"] < n]
        swing = bool(oscillating(*(np.array([v]) for v in meds))[0])
        unbroken = [r["run"] for r in rows[:len(levels)] if not math.isfinite(r["median"])]
        if unbroken:
            lines = [f"The median of {self.outcome_text} over {self.level_name} = "
                     f"{', '.join(f'{m:g}' for m in levels[-3:])}: {' -> '.join(f'{v:.5g}' for v in meds)} s "
                     f"({n}-member ensembles). At {', '.join(unbroken)} no member broke by the runs' end "
                     f"({self.end:g} s): the first break there comes later than that, so there is no order and no "
                     "converged value.",
                     f"The members' spread at the other levels: " + ", ".join(
                         f"{r['run']} {100 * r['spread']:.2f}%" for r in rows[:len(levels)] if math.isfinite(r["median"])) + ".",
                     "Not every member completed and broke: " + "; ".join(incomplete) + "."]
            return math.nan, False, lines
        lines = [f"Observed order of the median of {self.outcome_text} over {self.level_name} = "
                 f"{', '.join(f'{m:g}' for m in levels[-3:])} ({' -> '.join(f'{v:.5g}' for v in meds)} s, {n}-member "
                 "ensembles): "
                 + (f"p = {order:.2f}; converged {ref:.5g} s (Richardson)." if converging else
                    ("the medians oscillate over the levels" if swing else f"p = {order:.2f}")
                    + f": not converging at these levels; the finest level's {ref:.5g} s is the reference."),
                 f"From {tail[0]['run']} to {tail[1]['run']} the median moves {100 * change:.2f}%, the members spread "
                 f"{100 * spread:.2f}%: " + ("the change is larger than the spread (resolved by the ensemble)." if change > spread
                                             else "the change is within the spread (the ensemble does not resolve it)."),
                 "Every member of every run completed and broke." if not incomplete else
                 "Not every member completed and broke: " + "; ".join(incomplete) + " (the median is over the members that broke, also those the stability policy stopped after their first break)."]
        return order, converging, lines


def _median(vals):
    return statistics.median(vals) if vals else math.nan


class FpsiFailure(EnsembleSweep):
    """fpsi_failure_2d (the 4.0e4 Pa wall): water a = 0.0495 m wide with beads against a bonded wall,
    levels a/Δx = 16.5, 33 (the case's Δx = 1.5 mm) and 66 of the fluid; the wall's and the beads'
    lattices held, and the coupling's h_c held at 3.9 mm (1.3 times the coarsest Δx, as the two-phase
    dam break; the case's own 3 mm is a knob at a/Δx = 33).  Each run ends at 0.09 s, past the
    first break (0.041 s in the case's 8-member ensemble; it comes later at finer levels).  The outcome is the first break's time;
    the crack's height (the first breaks' mean height fraction) beside it."""
    name = "fpsi_failure_2d"
    scene = os.path.join(ROOT, "cases", "fpsi_failure_2d.yaml")
    width = 0.0495
    end = 0.09
    levels = (16.5, 33, 66)
    level_name = "a/dx"
    h_c = 0.0039
    knobs = (("coupling.smoothing_length", (0.003,)), ("dem.dt_factor", (0.25,)), ("sph.artificial_viscosity", (0.05,)))
    resolution = TwoPhaseDamBreak.resolution      # the same tank, column and held h_c


class FpsiFailureWeak(FpsiFailure):
    """fpsi_failure_2d with the 2.0e4 Pa wall (the demo's weak run: tensile 2.0e4, shear 4.0e4 Pa),
    as FpsiFailure; each run ends at 0.035 s (first break 0.0178 s in the case's ensemble)."""
    name = "fpsi_failure_2d_weak"
    end = 0.035
    overrides = ("dem_structures[0].tensile_strength=2.0e4", "dem_structures[0].shear_strength=4.0e4")


class GateFailure(EnsembleSweep):
    """gate_failure_2d: the surge of a 0.0495 m wide column against the bonded gate (R = 0.5 mm,
    tensile strength 50 kPa), levels a/Δx = 16.5, 33 (the case's Δx = 1.5 mm) and 66 of the fluid,
    the gate's lattice held; each run ends at 0.22 s, past the first break (0.1416 s in the case).
    The first breaks' stresses are within 7% of the strength (50.05-53.5 kPa in the case): the
    first break's time is the time the surge's load first reaches it, which a small change of the
    load moves far.  The outcome is that time; the crack's height beside it."""
    name = "gate_failure_2d"
    scene = os.path.join(ROOT, "cases", "gate_failure_2d.yaml")
    width = 0.0495
    end = 0.22
    levels = (16.5, 33, 66)
    level_name = "a/dx"
    knobs = (("time.cfl", (0.4,)), ("dem.dt_factor", (0.25,)))

    def resolution(self, n):
        dx = self.width / n
        margin = 4.0 * dx
        return [f"sph.dx={dx!r}", f"domain.min=[{-margin!r}, {-margin!r}]", f"domain.max=[{0.3 + margin!r}, 0.6]"]


CASES = {"dam_break_2d": DamBreak, "static_tank_2d": StaticTank, "poiseuille_2d": Poiseuille,
         "sedimentation_2d": Sedimentation, "cantilever_2d": Cantilever,
         "packed_bed_2d": PackedBed, "restitution_2d": Restitution, "two_phase_dam_break_2d": TwoPhaseDamBreak,
         "elastic_gate_2d": ElasticGate, "fpsi_failure_2d": FpsiFailure, "fpsi_failure_2d_weak": FpsiFailureWeak,
         "gate_failure_2d": GateFailure}


def richardson(coarse, medium, fine):
    """(observed order p, extrapolated series, converging) from three series on spacings h, h/2,
    h/4 (module docstring).  p = log2(e1/e2); when it is <= 0.5 (the differences do not shrink
    by more than √2 per halving) the levels are not converging, and the fine series is returned
    as the reference.  Identical medium and fine series are converged: p = inf, the fine series.
    Series with no common finite point give p = NaN, the fine series, not converging.  Where the
    three levels oscillate (coarse − medium and medium − fine of opposite signs: `oscillating`)
    nothing is extrapolated and the fine value is the reference; when they oscillate everywhere
    the levels are not converging."""
    d1, d2 = np.abs(coarse - medium), np.abs(medium - fine)
    if not (np.isfinite(d1).any() and np.isfinite(d2).any()):
        return math.nan, fine.copy(), False
    e1, e2 = float(np.nanmax(d1)), float(np.nanmax(d2))
    if e2 == 0.0:
        return math.inf, fine.copy(), True
    p = math.log2(e1 / e2) if e1 > 0.0 else -math.inf
    osc = oscillating(coarse, medium, fine)
    if p <= 0.5 or osc[np.isfinite(d1 + d2)].all():      # not converging at these levels
        return p, fine.copy(), False
    return p, np.where(osc, fine, fine + (fine - medium) / (2.0**p - 1.0)), True


def oscillating(coarse, medium, fine):
    """Points where the three levels do not approach a limit from one side: (c − m)(m − f) < 0."""
    with np.errstate(invalid="ignore"):
        return (coarse - medium) * (medium - fine) < 0.0


def pareto(rows, cost="wall_s", error="err_converged"):
    """Indices of the rows no other row beats on both cost and error (the Pareto front), by cost.
    Errors within 1e-9 relative of each other are equal (two engines with the same law differ by
    round-off)."""
    idx = [i for i, r in enumerate(rows) if r.get(error) is not None and not math.isnan(r[error])]

    def less(a, b):
        return a < b * (1.0 - 1e-9)
    front = [i for i in idx
             if not any(rows[j][cost] <= rows[i][cost] and not less(rows[i][error], rows[j][error])
                        and (rows[j][cost] < rows[i][cost] or less(rows[j][error], rows[i][error])) for j in idx)]
    return sorted(front, key=lambda i: rows[i][cost])


def run_one(case, label, sets, out_dir, python=sys.executable):
    """One `sphdem run` of the case on one thread; returns its summary.json."""
    return sphdem_run(case.scene, out_dir, [f"time.end={case.end}"] + list(sets), 1, label, python)


def reusable(run_dir, case):
    """The summary.json of a run folder that holds a completed run of the case to its end (what
    `--reuse` takes instead of running again), else None."""
    path = os.path.join(run_dir, "summary.json")
    if not os.path.isfile(path):
        return None
    with open(path) as fh:
        sm = json.load(fh)
    ok = sm.get("status") == "completed" and sm.get("scene") == os.path.splitext(os.path.basename(case.scene))[0] \
        and abs(sm.get("time", -1.0) - case.end) <= 1e-9 * case.end
    return sm if ok else None


def sweep(name, out, levels=None, python=sys.executable, log=print, reuse=False):
    """Run the case's sweep into out/<name>/ and write <name>.csv, <name>.png and <name>.md there.
    Returns (rows, the Pareto front's indices, the observed order, converging).  reuse: a run whose
    folder (named by its level and knob) already holds a completed run to the case's end is read
    again, not rerun (to redo the analysis after a change of the norms; the folder's run must come
    from the same code and settings, which the folder name alone does not check)."""
    if name not in CASES:
        raise SceneError(f"bench accuracy: no sweep for case {name!r}; cases with one: {', '.join(CASES)} (the "
                         "others report their error at one resolution: docs/validation.md).")
    case = CASES[name]()
    levels = tuple(levels or case.levels)
    if len(levels) < 3:
        raise SceneError(f"--levels: got {list(levels)}; the observed order and the extrapolated reference need "
                         "three resolutions, each with half the spacing of the one before.")
    base = os.path.join(out, name)
    os.makedirs(base, exist_ok=True)
    rows, series = [], []
    # warm-up: a few steps of every run first, so that no timed run compiles (numba compiles
    # some drivers at their first call inside the loop, which would count as stepping)
    def folder(label):
        return os.path.join(base, "runs", label.replace("/", "").replace(" ", "_").replace("=", "-"))
    for label, sets, n in case.runs(levels) if WARM_UP_END else ():
        if not (reuse and case.done(folder(label))):
            run_one(case, label, sets + [f"time.end={WARM_UP_END!r}"], os.path.join(base, "warm_up"), python)
    for label, sets, n in case.runs(levels):
        run_dir = folder(label)
        sm = case.execute(label, sets, run_dir, python, reuse)
        row = {"run": label, "level": n, "particles": sum(sm["particles"].values()),
               "steps": sm["steps"], "wall_s": sm["wall_seconds"], "ns_per_particle_step": sm["ns_per_particle_step"]}
        errors, s = case.measure(run_dir)
        row.update(errors)
        rows.append(row)
        series.append(s)
        log(f"{label}: {row['particles']} particles, {row['steps']} steps, {row['wall_s']:.1f} s, "
            f"{row['ns_per_particle_step']:.0f} ns/particle-step"
            + "".join(f"; {head} {100 * row[k]:.2f}%" if pct else f"; {head} {row[k]:.4g}"
                      for k, head, pct in case.columns if k in row))
    order, converging, lines = case.finish(rows, series, levels, base)
    front = pareto(rows, cost=case.cost[0], error=case.primary[0])
    peers = case.peers(base, python, log)
    write(base, case, rows, front, order, converging, lines, peers)
    log(" ".join(lines) + f" Pareto front ({case.primary[1]}): {', '.join(rows[i]['run'] for i in front)}")
    return rows, front, order, converging


def write(base, case, rows, front, order, converging, lines, peers=()):
    """The CSV (one row per run, `pareto` marks the front of the primary error), the PNG and a
    markdown table; other codes' runs (`peers`, rows with the same error columns) go on the plot
    and in a table of their own."""
    name = case.name
    errs = [k for k, _, _ in case.columns]
    cols = ["run", case.level_name.replace("/", "_over_"), "particles", "steps", "wall_s", "ns_per_particle_step"] + errs + ["pareto"]
    with open(os.path.join(base, f"{name}.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for i, r in enumerate(rows):
            w.writerow([r["run"], r["level"], r["particles"], r["steps"], f"{r['wall_s']:.4g}",
                        f"{r['ns_per_particle_step']:.4g}"] + [f"{r[k]:.5g}" for k in errs] + [int(i in front)])
    _plot(base, case, rows, order, converging, peers)
    md = [f"# {name}: run time against error", ""] + lines + ["",
          "| run | particles | steps | wall s | ns/p-step | " + " | ".join(h.replace("|", "\\|") for _, h, _ in case.columns) + " | Pareto |",
          "|---|---|---|---|---|" + "---|" * len(case.columns) + "---|"]
    for i, r in enumerate(rows):
        md.append(f"| {r['run']} | {r['particles']} | {r['steps']} | {r['wall_s']:.1f} | {r['ns_per_particle_step']:.0f} | "
                  + " | ".join(f"{100 * r[k]:.2f}%" if pct else f"{r[k]:.4g}" for k, _, pct in case.columns)
                  + f" | {'yes' if i in front else ''} |")
    if peers:
        md += ["", f"Other codes on the same case (PySPH {peers[0]['pysph_version']}'s own dam break, WCSPH, one "
               f"thread; its column is 1 m + dx wide, its runs end at T* = {min(r['T_end'] for r in peers):.2f}; "
               "coupler/studies/peer_pysph.py):", "",
               "| run | particles | steps | wall s | ns/p-step | " + " | ".join(h.replace("|", "\\|") for _, h, _ in case.columns) + " |",
               "|---|---|---|---|---|" + "---|" * len(case.columns)]
        for r in peers:
            md.append(f"| {r['run']} | {r['particles']} | {r['steps']} | {r['wall_s']:.1f} | "
                      f"{r['ns_per_particle_step']:.0f} | "
                      + " | ".join(f"{100 * r[k]:.2f}%" if pct else f"{r[k]:.4g}" for k, _, pct in case.columns) + " |")
    with open(os.path.join(base, f"{name}.md"), "w") as fh:
        fh.write("\n".join(md) + "\n")


def _two_and_five(value, _pos):
    """A log axis' minor tick label: the value at 2 and 5 times a power of ten, else none."""
    if not value > 0:
        return ""
    lead = value / 10.0 ** math.floor(math.log10(value) + 1e-9)
    return f"{value:g}" if min(abs(lead - 2.0), abs(lead - 5.0)) < 1e-6 else ""


def _plot(base, case, rows, order, converging, peers=()):
    from matplotlib.ticker import FuncFormatter

    from coupler.reports.dem import _plt
    plt = _plt()
    panels = [case.primary] + ([case.secondary] if case.secondary else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.5), squeeze=False)
    wall = np.array([r[case.cost[0]] for r in rows])
    for ax, (key, title) in zip(axes[0], panels):
        err = np.array([r[key] for r in rows])
        levels = [i for i, r in enumerate(rows) if " " not in r["run"]]
        ax.loglog(wall, err, "o", mfc="none", color="0.4", label="runs")
        ax.loglog(wall[levels], err[levels], "ks-", label="resolution levels")
        pf = pareto(rows, cost=case.cost[0], error=key)
        ax.loglog(wall[pf], err[pf], "r-o", lw=2, ms=9, mfc="none", alpha=0.7, label="Pareto front")
        at = {}                                   # runs at the same point get one label
        for i, r in enumerate(rows):
            at.setdefault((float(wall[i]), float(err[i])), []).append(r["run"].split(" ", 1)[-1])
        for (x, y), names in at.items():
            ax.annotate(", ".join(names), (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
        if peers:
            pw, pe = np.array([r["wall_s"] for r in peers]), np.array([r[key] for r in peers])
            ax.loglog(pw, pe, "b^--", mfc="none", label=f"PySPH {peers[0]['pysph_version']} (WCSPH)")
            for r in peers:
                ax.annotate(r["run"].split(" ", 1)[-1], (r["wall_s"], r[key]), fontsize=6, color="b",
                            xytext=(3, -8), textcoords="offset points")
        for axis in (ax.xaxis, ax.yaxis):        # minor labels at 2 and 5 only (all of them overlap)
            axis.set_minor_formatter(FuncFormatter(_two_and_five))
        ax.set_xlabel(case.cost[1])
        ax.set_ylabel(case.ylabel)
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(f"{case.name}: observed order p = {order:.2f}" + ("" if converging else " (not converging)"))
    fig.tight_layout()
    fig.savefig(os.path.join(base, f"{case.name}.png"), dpi=120)
    plt.close(fig)
