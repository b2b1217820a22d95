"""The stage-cost table of this machine (`sphdem bench costs`): the seconds per cost unit of each
stage (coupler/scene/run_cost.py) at 1 and 2 threads, fitted from short runs of the cases.

Each calibration scene runs in this process (so that a process's start-up noise stays out): a
warm-up of N steps (about SEGMENT_SECONDS on one thread), then a timed run of N steps and one of
2N.  The second run's figures minus the first's (wall time, stage timers, steps, DEM sub-steps)
are N steps of the flow without the one-off work of a run's first steps.  A new `sphdem run`
process also loads its compiled code at its first steps: `start_seconds` is measured apart, as
the wall time of a short `sphdem run` subprocess of the dam break and of the FPSI case less its
steps at the rate measured in this process (the median).  Per
step of the difference:

  DEM (coupled)   coupling:dem                     = c_p x N_dem x n_sub + c_s x n_sub
  coupling        the rest of a coupled run's wall time beyond its SPH at the fluid-only runs'
                  costs (the coupling stages, sph:structure_forces and the coupled loop's own work)
                                                   = c_f x N_free + c_t x N_structure + c_s
  SPH             sph:boundary                     = c_b x N_boundary (each run's ratio, median;
                                                     2D and 3D apart)
                  the rest of a fluid-only run's wall time
                                                   = c_2 x P (2D) + c_3 x P (3D) + c_s
  DEM-only        wall time                        = c_p x N_dem + c_s

(P: the fluid particles' neighbours per step, the pairs the segment's steps counted
(summary.json `fluid_pairs`), where an estimate counts them on the initial particles; n_sub: the
runs' mean sub-steps per step).  This host's speed drifts: the same run takes up to 2x longer
from one minute to the next (docs/validation.md, "Run-time estimate"), so one calibration is one
moment of it.  The machine's table therefore keeps its last HISTORY calibrations and gives, unit
by unit, their median; every `bench costs` adds one.  A short
probe run beside each sample was tried and dropped: its own noise (a spread of 4x over 27
probes) was larger than the drift it was to remove.  The fits minimise the
relative residual over the group's runs with non-negative coefficients; the table keeps every
run's measured and modelled time, so a user sees how well the model holds.  DEM-only runs of
fewer than 2 x 2000 particles step on one thread (coupler/run/steppers.py), so their costs at 2
threads are the 1-thread ones.
"""
import datetime
import json
import os
import platform
import sys

import numpy as np

from coupler.scene import run_cost
from coupler.studies.runs import sphdem_run

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
THREADS = (1, 2)


def _dam(n, extra=()):
    """--set of dam_break_2d at a/dx = n with a domain that holds the wall layers."""
    from coupler.studies.accuracy import DamBreak
    return DamBreak().resolution(n) + list(extra)


# (label, case, --set)
RUNS = (("dam break 2D a/dx=10", "dam_break_2d", _dam(10)),
        ("dam break 2D a/dx=20", "dam_break_2d", _dam(20)),
        ("dam break 2D a/dx=40", "dam_break_2d", _dam(40)),
        ("dam break 2D a/dx=40 h/dx=1.6", "dam_break_2d", _dam(40, ["sph.h_over_dx=1.6"])),
        ("dam break 2D a/dx=80", "dam_break_2d", _dam(80)),
        ("dam break 3D", "dam_break_3d", []),
        ("static tank 2D", "static_tank_2d", ["probes=[]"]),
        ("FPSI failure 2D", "fpsi_failure_2d", []),
        ("gate failure 2D", "gate_failure_2d", []),
        ("two-phase dam break 2D", "two_phase_dam_break_2d", []),
        ("packed bed 2D", "packed_bed_2d", []),
        ("sedimentation 2D", "sedimentation_2d", []),
        ("cantilever 2D", "cantilever_2d", []),
        ("tension block 2D", "tension_block_2d", []),
        ("dry collapse 2D", "dry_collapse_2d", []))
RETRIES = 2                  # a pair of runs measured again when the host stalled in it
HISTORY = 5                  # calibrations of this machine kept; the table is their median
SEGMENT_SECONDS = 1.5        # the short run's length on one thread (prior), and the difference's
START_CASES = ("dam_break_2d", "fpsi_failure_2d")   # a fluid and a coupled run: a new process's start


def scene_of(case, sets, end=None):
    """The case with the calibration's overrides: no snapshots, no progress line, no report (a
    report reads a whole run's series; these runs are short)."""
    from coupler.scene.load import load_scene
    extra = ["output.snapshots=[]", "output.progress=false", "report.type=none"] + \
        ([f"time.end={end!r}"] if end is not None else [])
    return load_scene(os.path.join(ROOT, "cases", f"{case}.yaml"), list(sets) + extra)


def plan(case, sets, seconds):
    """(cost units per step, the time.end of a run of about `seconds` on one thread at a prior
    1 us per particle-step (0.4 us for a DEM-only run), at least 100 steps)."""
    from coupler.run import make_run
    scene = scene_of(case, sets)
    run = make_run(scene, os.devnull, quiet=True)
    try:
        units, steps, _ = run.cost_estimate_inputs()
        n = sum(c for p in run.parts for c in p.particle_counts().values())
    finally:
        for p in run.parts:
            p.close()
    per_step = n * (0.4e-6 if "dem_only_step" in units else 1e-6)
    target = max(100, seconds / per_step)
    return units, scene["time"]["end"] * min(1.0, target / steps)


def run_case(case, sets, end, threads, out_dir):
    """One run in this process on `threads` threads into a fresh out_dir; its summary."""
    import shutil

    import numba

    from coupler.run import make_run
    shutil.rmtree(out_dir, ignore_errors=True)
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        run = make_run(scene_of(case, sets, end), out_dir, quiet=True)
        return run.execute()
    finally:
        numba.set_num_threads(before)


def difference(long, short):
    """The figures of the steps the long run made beyond the short one (module docstring)."""
    out = {"steps": long["steps"] - short["steps"], "wall_seconds": long["wall_seconds"] - short["wall_seconds"],
           "dem_sub_steps": long.get("dem_sub_steps", 0) - short.get("dem_sub_steps", 0),
           "fluid_pairs": long.get("fluid_pairs", 0) - short.get("fluid_pairs", 0)}
    st_l, st_s = long.get("stage_seconds", {}), short.get("stage_seconds", {})
    out["stage_seconds"] = {k: st_l[k] - st_s.get(k, 0.0) for k in st_l}
    return out


def counted_units(sm, units):
    """The run's cost units with the fluid pairs its (differenced) steps counted per step in place
    of the initial state's count (the flow has moved on since)."""
    return {u: (sm["fluid_pairs"] / sm["steps"] if u.startswith("sph_fluid_neighbour") and sm.get("fluid_pairs")
                else n) for u, n in units.items()}


def measured_groups(sm, units):
    """{group: (seconds per step, {unit: count per step})} of a (differenced) run."""
    steps = sm["steps"]
    st = sm.get("stage_seconds", {})
    if "dem_only_step" in units:
        return {"dem_only": (sm["wall_seconds"] / steps, {u: units[u] for u in ("dem_only_particle_step", "dem_only_step")})}
    coupled = any(k.startswith("coupling:") for k in st)
    if not coupled:                                   # a fluid-only run names its stages without 'sph:'
        st = {f"sph:{k}": v for k, v in st.items()}
    dem = st.get("coupling:dem", 0.0)
    cpl = sum(v for k, v in st.items() if k.startswith("coupling:") and k != "coupling:dem") + st.get("sph:structure_forces", 0.0)
    bnd = st.get("sph:boundary", 0.0)
    b_unit = next(u for u in units if u.startswith("sph_boundary"))
    counted = counted_units(sm, units)
    sph = {u: counted[u] for u in units if u.startswith("sph_fluid_neighbour")} | {"sph_step": 1}
    out = {b_unit: (bnd / steps, {b_unit: units[b_unit]})}
    if not coupled:
        out["sph"] = ((sm["wall_seconds"] - dem - cpl - bnd) / steps, sph)
        return out
    n_sub = sm["dem_sub_steps"] / steps
    n_dem = units["dem_particle_substep"] / units["dem_substep"]
    # the coupling is what a coupled step costs beyond its SPH (at the fluid-only runs' costs),
    # its DEM and its boundary: the coupling stages and the coupled loop's own work, which no
    # stage timer holds.  `sph` rides along for measure() to subtract.
    out["coupling"] = ((sm["wall_seconds"] - dem - bnd) / steps,
                       {"coupling_free_solid": units["coupling_free_solid"],
                        "coupling_structure_solid": units["coupling_structure_solid"], "coupling_step": 1}, sph)
    out["dem"] = (dem / steps, {"dem_particle_substep": n_dem * n_sub, "dem_substep": n_sub})
    return out


def fit(rows):
    """Non-negative coefficients of y = sum_u c_u x_u minimising the relative residual; rows are
    (y, {unit: x_u})."""
    from scipy.optimize import nnls
    units = sorted({u for _, x in rows for u in x})
    A = np.array([[x.get(u, 0.0) / y for u in units] for y, x in rows])
    c, _ = nnls(A, np.ones(len(rows)))
    return dict(zip(units, c.tolist()))


def fit_costs(samples):
    """{unit: seconds per unit} from one thread count's samples {group: [measured_groups' samples]}:
    the boundary as the median ratio, then SPH, DEM and DEM-only fitted, then the coupling on what
    a coupled run's wall time leaves beyond its SPH at the fitted SPH costs (module docstring)."""
    c = {}
    for dim in ("2d", "3d"):
        bnd = [y / x[f"sph_boundary_{dim}"] for y, x in samples.get(f"sph_boundary_{dim}", [])
               if x[f"sph_boundary_{dim}"] > 0]
        c[f"sph_boundary_{dim}"] = float(np.median(bnd)) if bnd else 0.0
    for g in ("sph", "dem", "dem_only"):
        if samples.get(g):
            c.update(fit(samples[g]))
    if samples.get("coupling"):
        rest = [(y - sum(c.get(u, 0.0) * n for u, n in sph.items()), x) for y, x, sph in samples["coupling"]]
        c.update(fit([(y, x) for y, x in rest if y > 0.0]))
    return {u: c.get(u, 0.0) for u in run_cost.UNITS}


def measure(out, log=print, runs=RUNS, threads=THREADS, seconds=SEGMENT_SECONDS, python=sys.executable):
    """Run the calibration, fit the table, write it to out/stage_costs.{json,md} and to this
    machine's table (run_cost.machine_file()).  Returns the table."""
    os.makedirs(out, exist_ok=True)
    planned = []
    for label, case, sets in runs:
        units, end = plan(case, sets, seconds)
        # the short run once untimed: whatever compiles or loads on its way is in memory before a
        # timed run
        run_case(case, sets, end, 1, os.path.join(out, "warm_up", case))
        planned.append((label, case, sets, units, end))
    samples, table_rows, starts = {t: {} for t in threads}, [], {t: [] for t in threads}
    for t in threads:
        for label, case, sets, units, end in planned:
            if "dem_only_step" in units and t > 1:
                continue                      # steps on one thread below 4000 particles (module docstring)
            run_dir = os.path.join(out, "runs", f"{case}_{len(table_rows)}")
            for attempt in range(RETRIES + 1):
                short = run_case(case, sets, end, t, run_dir)
                long = run_case(case, sets, 2.0 * end, t, run_dir)
                sm = difference(long, short)
                if sm["steps"] > 0 and sm["wall_seconds"] > 0.0:
                    break
                # a stall of the host during the short run (seen once: 9 s) leaves no difference
                log(f"{label}, {t} thread(s): the long run took {sm['wall_seconds']:.3g} s and {sm['steps']} steps "
                    f"beyond the short one ({short['wall_seconds']:.3g} s); measuring the pair again")
            else:
                raise RuntimeError(f"{label}: the long run made no steps or took no time beyond the short one "
                                   f"({sm['steps']} steps, {sm['wall_seconds']:.3g} s) in {RETRIES + 1} tries")
            if case in START_CASES:            # a new process's start, against this steady rate
                fresh = sphdem_run(os.path.join(ROOT, "cases", f"{case}.yaml"), os.path.join(out, "start"),
                                   list(sets) + [f"time.end={end!r}", "report.type=none"], t, label, python)
                starts[t].append(fresh["wall_seconds"] - fresh["steps"] * sm["wall_seconds"] / sm["steps"])
            groups = measured_groups(sm, units)
            for g, sample in groups.items():
                samples[t].setdefault(g, []).append(sample)
            table_rows.append({"run": label, "threads": t, "steps": sm["steps"], "wall_s": sm["wall_seconds"],
                               "units": counted_units(sm, units), "units_initial": units})
            log(f"{label}, {t} thread(s): {sm['steps']} steps, {sm['wall_seconds']:.2f} s beyond the first "
                f"{short['steps']} ({short['wall_seconds']:.2f} s)")
    costs = {t: fit_costs(samples[t]) for t in threads}
    for t in threads[1:]:                     # DEM-only: the 1-thread costs (module docstring)
        for u in ("dem_only_particle_step", "dem_only_step"):
            costs[t][u] = costs[threads[0]][u]
    for r in table_rows:
        per_unit = costs[r["threads"]]
        r["estimated_s"] = r["steps"] * sum(n * per_unit[u] for u, n in r["units"].items())
        nb = [u for u in r["units"] if u.startswith("sph_fluid_neighbour")]
        r["pairs_over_initial"] = (r["units"][nb[0]] / r["units_initial"][nb[0]]
                                   if nb and r["units_initial"][nb[0]] > 0 else None)
    this = {"measured": datetime.datetime.now().isoformat(timespec="minutes"),
            "seconds_per_unit": {str(t): v for t, v in costs.items()},
            "start_seconds": {str(t): float(max(0.0, np.median(v))) for t, v in starts.items() if v}}
    path = run_cost.machine_file()
    history = (earlier_calibrations(path, machine_name()) + [this])[-HISTORY:]
    table = combine(history)
    table.update(machine=machine_name(), measured=datetime.date.today().isoformat(), calibrations=history,
                 runs=[{k: r[k] for k in ("run", "threads", "steps", "wall_s", "estimated_s", "pairs_over_initial")}
                       for r in table_rows])
    write(out, table)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        json.dump(table, fh, indent=2)
    log(f"this machine's stage costs: {path}")
    return table


def earlier_calibrations(path, machine):
    """The calibrations kept in the machine table at path when it was measured on `machine`
    (a table from before calibrations were kept counts as one), else none."""
    try:
        with open(path) as fh:
            old = json.load(fh)
    except (OSError, ValueError):
        return []
    if not isinstance(old, dict) or old.get("machine") != machine or not isinstance(old.get("seconds_per_unit"), dict):
        return []
    return list(old.get("calibrations") or [{k: old[k] for k in ("measured", "seconds_per_unit", "start_seconds")
                                              if k in old}])


def combine(history):
    """seconds_per_unit and start_seconds of a table from its calibrations: each the median over
    the calibrations that have its thread count.  A calibration is one moment of a host whose
    speed drifts (module docstring); the median of several taken at different times is nearer
    its typical speed than any one of them."""
    threads = sorted({t for h in history for t in h["seconds_per_unit"]}, key=int)
    per_unit, start = {}, {}
    for t in threads:
        have = [h for h in history if t in h["seconds_per_unit"]]
        per_unit[t] = {u: float(np.median([h["seconds_per_unit"][t].get(u, 0.0) for h in have])) for u in run_cost.UNITS}
        starts = [h["start_seconds"][t] for h in have if t in h.get("start_seconds", {})]
        if starts:
            start[t] = float(np.median(starts))
    return {"seconds_per_unit": per_unit, "start_seconds": start}


def machine_name():
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), cpu)
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores"


def write(out, table):
    with open(os.path.join(out, "stage_costs.json"), "w") as fh:
        json.dump(table, fh, indent=2)
    cal = table.get("calibrations") or []
    lines = [f"# Stage costs: {table['machine']}, {table['measured']}", "",
             f"Each cost is the median over this machine's last {len(cal)} calibration(s) "
             f"({', '.join(c['measured'] for c in cal)}); the calibration runs below are the last one's, "
             "with its own costs.", "",
             "| unit | " + " | ".join(f"{t} thread(s)" for t in table["seconds_per_unit"]) + " |",
             "|---|" + "---|" * len(table["seconds_per_unit"])]
    for u in run_cost.UNITS:
        lines.append(f"| {u} | " + " | ".join(f"{1e9 * v[u]:.4g} ns" for v in table["seconds_per_unit"].values()) + " |")
    lines.append("| start (one-off, per run) | " + " | ".join(f"{v:.3g} s" for v in table["start_seconds"].values()) + " |")
    lines += ["", "The calibration runs: the steps of the long run beyond the short one, their wall time and the "
              "model's (from the pairs those steps counted), and those pairs against the initial particles' "
              "(the count an estimate uses).", "",
              "| calibration run | threads | steps | wall s | model s | model / wall | pairs / initial pairs |",
              "|---|---|---|---|---|---|---|"]
    for r in table["runs"]:
        ratio = r.get("pairs_over_initial")
        lines.append(f"| {r['run']} | {r['threads']} | {r['steps']} | {r['wall_s']:.3f} | {r['estimated_s']:.3f} "
                     f"| {r['estimated_s'] / r['wall_s']:.2f} | {'' if ratio is None else f'{ratio:.3f}'} |")
    with open(os.path.join(out, "stage_costs.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
