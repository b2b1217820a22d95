"""The run-time estimate against measured runs, and the quality presets against what they state
(`make bench`; coupler/scene/run_cost.py, coupler/scene/quality.py).

1. `sphdem bench costs`: this machine's stage costs (benchmarks/results/stage_costs/, and the
   table `sphdem check` then uses).
2. (run after 3) Every case of CASES run whole on one thread (and on two with --threads 1 2): the wall time of
   the stepping (summary.json's wall_seconds) against the estimate `sphdem check` prints.
3. (run right after 1, the nearest in time to it) The presets on the dam break, one thread: the front's largest error against the converged
   front of the committed sweep (benchmarks/results/accuracy/dam_break_2d/dam_break_2d_reference.csv)
   against the preset's bound, and the wall time against the estimate (must hold: within 20%).

This host's speed drifts by tens of percent over minutes, so each preset runs --repeat times
(default 3), interleaved with the others, and its median wall time is compared with the
estimate; the table gives the fastest and slowest too.  The exit status holds the presets to
their bound and their median to 20% of the estimate.

Results: benchmarks/results/run_time_estimate.{md,json}.

    python benchmarks/run_time_estimate.py [--threads 1 2] [--long] [--skip-costs]
"""
import argparse
import csv
import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
RES = os.path.join(HERE, "results")
CASES = ("dam_break_2d", "static_tank_2d", "poiseuille_2d", "gate_failure_2d", "two_phase_dam_break_2d",
         "sedimentation_2d", "fpsi_failure_2d", "packed_bed_2d", "cantilever_2d", "tension_block_2d", "impact_2d",
         "dry_collapse_2d")
LONG = ("elastic_gate_2d", "dam_break_3d")


def estimate(case, sets, threads):
    from coupler.run import make_run
    from coupler.scene import run_cost
    from coupler.scene.load import load_scene
    scene = load_scene(os.path.join(ROOT, "cases", f"{case}.yaml"), sets)
    run = make_run(scene, os.devnull, quiet=True)
    try:
        units, steps, _ = run.cost_estimate_inputs()
        used = run.stepper.threads_for(threads)
    finally:
        for p in run.parts:
            p.close()
    table, source = run_cost.load_table()
    pairs = sum(n for u, n in units.items() if u.startswith("sph_fluid_neighbour"))
    return sum(run_cost.estimate(units, steps, used, table).values()), steps, source, pairs


def pairs_ratio(sm, pairs):
    """The fluid pairs a run counted per step against the initial particles' (the estimate's)."""
    return sm["fluid_pairs"] / sm["steps"] / pairs if pairs and sm.get("fluid_pairs") and sm["steps"] else None


def fmt(ratio):
    return "" if ratio is None else f"{ratio:.3f}"


def run(case, sets, threads, out):
    from coupler.studies.runs import sphdem_run
    return sphdem_run(os.path.join(ROOT, "cases", f"{case}.yaml"), out, sets, threads)


def converged_front():
    path = os.path.join(RES, "accuracy", "dam_break_2d", "dam_break_2d_reference.csv")
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return np.array([float(r["Z_star_converged"]) for r in rows])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--threads", type=int, nargs="+", default=[1])
    p.add_argument("--long", action="store_true", help=f"also {', '.join(LONG)} (about 15 min on one thread)")
    p.add_argument("--skip-costs", action="store_true", help="keep this machine's stage-cost table")
    p.add_argument("--repeat", type=int, default=3, help="runs of each preset (median)")
    args = p.parse_args()
    work = os.path.join(ROOT, "out", "bench_run_time_estimate")
    if not args.skip_costs:
        subprocess.run([sys.executable, "-m", "coupler.cli", "bench", "costs", "--out", os.path.join(RES, "stage_costs")],
                       cwd=ROOT, check=True)
    from coupler.scene.quality import PRESETS
    from coupler.studies.accuracy import DamBreak
    rows, source = [], ""
    # each run once with a few steps first: nothing compiles in a timed run
    plan = [(c, [], t) for c in CASES + (LONG if args.long else ()) for t in args.threads]
    presets = [(level, ["quality=" + level, "time.end=0.175"]) for level in PRESETS]
    for case, sets, t in plan + [("dam_break_2d", s, 1) for _, s in presets]:
        run(case, sets + ["time.end=1e-4"], t, os.path.join(work, "warm_up"))
    # the presets first, nearest in time to the stage costs measured above (the host drifts)
    reference = converged_front()
    walls, errors, pairs = {level: [] for level, _ in presets}, {}, {}
    for k in range(args.repeat):                 # interleaved: a slow spell of the host hits every preset
        for level, sets in presets:
            out = os.path.join(work, f"preset_{level}")
            sm = run("dam_break_2d", sets, 1, out)
            walls[level].append(sm["wall_seconds"])
            pairs[level] = sm
            z = DamBreak().front(out)
            errors[level] = float(np.nanmax(np.abs(z - reference) / reference))
            print(f"quality {level}, run {k + 1}: error {100 * errors[level]:.2f}%, {sm['wall_seconds']:.1f} s", flush=True)
    for case, sets, t in plan:
        est, steps, source, p0 = estimate(case, sets, t)
        sm = run(case, sets, t, os.path.join(work, case))
        rows.append({"run": case, "threads": t, "steps_expected": steps, "steps": sm["steps"],
                     "wall_s": sm["wall_seconds"], "estimated_s": est, "ratio": est / sm["wall_seconds"],
                     "pairs_over_initial": pairs_ratio(sm, p0)})
        print(f"{case}, {t} thread(s): {sm['wall_seconds']:.1f} s measured, {est:.1f} s estimated", flush=True)
    preset_rows = []
    for level, sets in presets:
        est, steps, source, p0 = estimate("dam_break_2d", sets, 1)
        pr = PRESETS[level]
        med = float(np.median(walls[level]))
        preset_rows.append({"quality": level, "a_over_dx": pr.per_length, "cfl": pr.cfl, "bound": pr.bound,
                            "error": errors[level], "wall_s": med, "wall_min_s": min(walls[level]),
                            "wall_max_s": max(walls[level]), "estimated_s": est, "ratio": est / med,
                            "pairs_over_initial": pairs_ratio(pairs[level], p0),
                            "error_met": errors[level] <= pr.bound, "time_within_20pct": abs(med / est - 1.0) <= 0.2})
    lines = [f"# The run-time estimate against measured runs ({source})", "",
             "pairs / initial: the fluid pairs the run counted per step against the initial particles' "
             "(what the estimate counts).", "",
             "| case | threads | steps expected | steps | wall s | estimate s | estimate / wall | pairs / initial |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['run']} | {r['threads']} | {r['steps_expected']} | {r['steps']} | {r['wall_s']:.1f} "
                     f"| {r['estimated_s']:.1f} | {r['ratio']:.2f} | {fmt(r['pairs_over_initial'])} |")
    lines += ["", f"## Quality presets on dam_break_2d (one thread, 0.175 s, {args.repeat} runs each, interleaved)", "",
              "| quality | a/dx | CFL | error vs converged front | bound | wall s (median) | fastest .. slowest | "
              "estimate s | estimate / median | pairs / initial | error met | median within 20% |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in preset_rows:
        lines.append(f"| {r['quality']} | {r['a_over_dx']} | {r['cfl']} | {100 * r['error']:.2f}% | {100 * r['bound']:.3g}% "
                     f"| {r['wall_s']:.1f} | {r['wall_min_s']:.1f} .. {r['wall_max_s']:.1f} | {r['estimated_s']:.1f} "
                     f"| {r['ratio']:.2f} | {fmt(r['pairs_over_initial'])} | {'yes' if r['error_met'] else 'NO'} | {'yes' if r['time_within_20pct'] else 'NO'} |")
    with open(os.path.join(RES, "run_time_estimate.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    with open(os.path.join(RES, "run_time_estimate.json"), "w") as fh:
        json.dump({"source": source, "cases": rows, "presets": preset_rows}, fh, indent=2)
    print("\n".join(lines))
    if not all(r["error_met"] and r["time_within_20pct"] for r in preset_rows):
        sys.exit(1)


if __name__ == "__main__":
    main()
