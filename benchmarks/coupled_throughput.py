"""Coupled-run throughput: every fluid + DEM case in cases/, the fluid-only dam break through the
driver vs the SPH solver alone, and the coupling share of the two-phase dam break.

1. Each coupled case (a scene with fluid blocks and DEM particles; those present in cases/ when
   it runs) in its own process: the CoupledRun of `sphdem run` (coupler.cli.make_run), a warm-up
   of `--warmup` steps, then `--steps` steps in blocks of `--block` timed one by one; the figure
   is the median block.  The timed loop body is the driver's step without its output:
   `dt = min(next_dt, end - t); coupling.advance(dt); solver.step(dt); solver.check()`.  Reported:
   particles (fluid, boundary incl. structure particles in the SPH sums, DEM), ns per
   particle-step (particles = fluid + boundary + DEM, as the driver's summary counts them), the
   coupling share (the coupling stages incl. the DEM sub-steps, run.coupling.timers, over the
   wall time of the timed steps), the SPH share and the largest stages.
2. The fluid-only dam break (cases/dam_break_2d.yaml): the run loop of `sphdem run`
   (coupler.cli.make_run, its body RunLoop.step_once: next_dt, step, the fluid part's check and
   exclusions, the output-due tests; output intervals set beyond the run, so nothing is written)
   against the solver alone (`dt = next_dt(); step(dt)`, whose last kick carries the stability
   check and the extremes pass, stability.kick_check_and_extremes) and against the solver with a
   plain last kick (no check at all), in blocks interleaved on one solver in one process (separate solver instances differ by a few % in memory layout,
   more than the loop's cost being measured).  Reported: the median of the per-block ratios loop /
   solver (target: < 1.03, issue 12) and loop / unchecked solver (what the check and the loop
   cost together).
3. The two-phase dam break's coupling share (target: < 25 % of the step) is row
   two_phase_dam_break_2d of table 1.
`--compare-root DIR [--after-root DIR2]` instead times the two-phase dam break with the code tree
DIR (e.g. a copy from before a change) and with DIR2 (default: this one), alternating processes
`--repeat` times, and writes coupled_compare.{json,md}: per-stage times, before / after medians.

Each measurement states the host load (os.getloadavg before and after): the machine is shared,
so only ratios measured side by side (interleaved) are meaningful, never absolute times alone.
Results: benchmarks/results/coupled_throughput.{json,md}.

    python benchmarks/coupled_throughput.py [--cases NAME ...] [--threads 1 2] [--steps 200] [--block 20]
                                            [--warmup 20] [--fluid-blocks 30] [--compare-root DIR --repeat 3]
"""
import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RES = os.path.join(HERE, "results")
NEVER = {"output.every": 1e9, "output.checkpoint_every": 1e9}   # the timed loops write nothing


def coupled_cases(root=ROOT):
    """Names of the cases/*.yaml scenes with fluid blocks and DEM particles (sorted)."""
    sys.path.insert(0, root)
    from coupler.scene.dem import has_dem
    from coupler.scene.load import load_scene
    names = []
    for path in sorted(glob.glob(os.path.join(root, "cases", "*.yaml"))):
        try:
            scene = load_scene(path, [])
        except Exception as exc:                    # a case being written right now
            print(f"skipping {os.path.basename(path)}: {type(exc).__name__}: {exc}", file=sys.stderr)
            continue
        if has_dem(scene) and scene["fluid_blocks"]:
            names.append(scene["name"])
    return names


def _threads(n):
    import numba

    import sph.jit  # noqa: F401  (puts OpenMP first before the thread pool starts)
    numba.set_num_threads(n)


def _load():
    return [round(x, 2) for x in os.getloadavg()]


# ---------------------------------------------------------------------- children
def child_case(args):
    """One coupled case: JSON on stdout (module docstring, 1)."""
    sys.path.insert(0, args.root)
    load0 = _load()
    _threads(args.threads)
    from coupler.cli import make_run
    try:
        from coupler.scene.load import load_scene
    except ImportError:                  # a tree from before coupler/ was split in layers (--compare-root)
        from coupler.scene import load_scene
    scene = load_scene(os.path.join(ROOT, "cases", args.case + ".yaml"), [])
    tic = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="sphdem-bench-") as out:
        run = make_run(scene, out, quiet=True)
        setup = time.perf_counter() - tic
        s, c = run.solver, run.coupling
        end = scene["time"]["end"]

        def steps(k):
            done = 0
            for _ in range(k):
                if s.t >= end - 1e-12 * max(end, 1.0):
                    break
                dt, _, _ = s.next_dt()
                dt = min(dt, end - s.t)
                c.advance(dt)
                s.step(dt)
                s.check()
                done += 1
            return done

        steps(args.warmup)
        s.timers.total.clear()
        c.timers.total.clear()
        blocks, n_sub, timed = [], [], 0
        wall = 0.0
        for _ in range(max(1, args.steps // args.block)):
            t0 = time.perf_counter()
            k = steps(args.block)
            dt_wall = time.perf_counter() - t0
            if k == 0:
                break
            wall += dt_wall
            timed += k
            blocks.append(dt_wall / k)
            n_sub.append(c.n_sub)
        n_f, n_b, n_d = s.fluid.n, s.walls.n, c.n_dem
        n = n_f + n_b + n_d
        per_step = statistics.median(blocks)
        sph = dict(s.timers.total)
        cpl = dict(c.timers.total)
        stages = {**{f"sph.{k}": v for k, v in sph.items()}, **{f"coupling.{k}": v for k, v in cpl.items()}}
        print(json.dumps({
            "case": args.case, "threads": args.threads, "fluid": n_f, "boundary": n_b, "dem": n_d, "particles": n,
            "structure_in_boundary": int(c.structure_block is not None and c.struct_ids.size),
            "warmup_steps": args.warmup, "steps_timed": timed, "block": args.block,
            "sim_time_end_s": s.t, "dt_s": s.dt, "n_sub": n_sub[-1] if n_sub else None,
            "setup_s": setup, "wall_s": wall, "per_step_s": per_step,
            "ns_per_particle_step": 1e9 * per_step / n,
            "ns_per_particle_step_blocks": [1e9 * b / n for b in blocks],
            "coupling_share": sum(cpl.values()) / wall, "sph_share": sum(sph.values()) / wall,
            "dem_share": (cpl.get("dem", 0.0) + cpl.get("dem_state", 0.0)) / wall,
            "stage_us_per_step": {k: 1e6 * v / timed for k, v in sorted(stages.items(), key=lambda kv: -kv[1])},
            "stage_share": {k: v / wall for k, v in sorted(stages.items(), key=lambda kv: -kv[1])},
            "load_before": load0, "load_after": _load(), "code_root": args.root}))


def child_fluid(args):
    """Fluid-only dam break: the run loop vs the solver alone, and the solver without its check
    (module docstring, 2), interleaved on one solver."""
    sys.path.insert(0, args.root)
    load0 = _load()
    _threads(args.threads)
    import numba
    from coupler.cli import make_run
    from coupler.scene.load import load_scene
    path = os.path.join(ROOT, "cases", "dam_break_2d.yaml")
    overrides = [f"{k}={v}" for k, v in NEVER.items()] + ["output.front_every=1e9"]
    scene = load_scene(path, overrides)

    @numba.njit(parallel=True, nogil=True)
    def plain_kick(v, acc, half_dt):
        for i in numba.prange(v.shape[0]):
            for d in range(v.shape[1]):
                v[i, d] += half_dt * acc[i, d]

    with tempfile.TemporaryDirectory(prefix="sphdem-bench-") as out:
        run = make_run(scene, out, quiet=True)
        assert [p.name for p in run.parts] == ["fluid"], "a fluid-only scene must run without coupling"
        run.prepare_dirs()
        s = run.solver
        checked = s._kick_and_check

        def loop_block(k):
            # the run loop's own body (coupler/run/loop.py RunLoop.step_once), output beyond the run
            for _ in range(k):
                run.step_once()

        def bare_block(k):
            for _ in range(k):
                dt, _, _ = s.next_dt()
                s.step(dt)

        def unchecked_block(k):
            # the step with its last kick alone (the check fused into it left out)
            s._kick_and_check = lambda half_dt: plain_kick(s.fluid.v, s.fluid.acc, half_dt)
            try:
                bare_block(k)
            finally:
                s._kick_and_check = checked

        run.next_frame = run.next_ckpt = run.part("fluid").next_front = 1e9
        blocks = {"loop": loop_block, "bare": bare_block, "unchecked": unchecked_block}
        for fn in blocks.values():
            fn(args.warmup)
        times = {k: [] for k in blocks}
        names = list(blocks)
        for j in range(args.fluid_blocks):
            for name in names[j % 3:] + names[:j % 3]:      # rotate the order: no block always first
                t0 = time.perf_counter()
                blocks[name](args.block)
                times[name].append((time.perf_counter() - t0) / args.block)
        ratio = [a / b for a, b in zip(times["loop"], times["bare"])]
        ratio_unchecked = [a / b for a, b in zip(times["loop"], times["unchecked"])]
        n = s.fluid.n + s.walls.n
        print(json.dumps({
            "case": "dam_break_2d", "threads": args.threads, "particles": n, "fluid": s.fluid.n, "boundary": s.walls.n,
            "block": args.block, "blocks": args.fluid_blocks, "driver_s_per_step": times["loop"],
            "bare_s_per_step": times["bare"], "unchecked_s_per_step": times["unchecked"],
            "ratio_median": statistics.median(ratio), "ratios": ratio,
            "ratio_unchecked_median": statistics.median(ratio_unchecked),
            "driver_ns_per_particle_step": 1e9 * statistics.median(times["loop"]) / n,
            "bare_ns_per_particle_step": 1e9 * statistics.median(times["bare"]) / n,
            "load_before": load0, "load_after": _load()}))


def run_child(kind, threads, args, case=None, root=ROOT):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(max(threads, 1)))
    cmd = [sys.executable, os.path.abspath(__file__), "--child", kind, "--threads", str(threads), "--steps",
           str(args.steps), "--block", str(args.block), "--warmup", str(args.warmup), "--fluid-blocks",
           str(args.fluid_blocks), "--root", root]
    if case:
        cmd += ["--cases", case]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{kind} {case or ''} ({threads} threads) failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------- tables
def top_stages(r, k=4):
    return ", ".join(f"{name} {100 * v:.0f}%" for name, v in list(r["stage_share"].items())[:k])


def case_table(rows):
    lines = ["| case | threads | fluid | boundary | DEM | n_sub | steps timed | ns/particle-step | step [ms] | "
             "coupling share (incl. DEM) | DEM share | top stages | load (1 min) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['threads']} | {r['fluid']} | {r['boundary']} | {r['dem']} | {r['n_sub']} | "
                     f"{r['steps_timed']} | {r['ns_per_particle_step']:.0f} | {1e3 * r['per_step_s']:.2f} | "
                     f"{100 * r['coupling_share']:.0f}% | {100 * r['dem_share']:.0f}% | {top_stages(r)} | "
                     f"{r['load_before'][0]:.1f} -> {r['load_after'][0]:.1f} |")
    return lines


def fluid_lines(f):
    unchecked = (f"; loop / solver without its check {f['ratio_unchecked_median']:.3f}"
                 if "ratio_unchecked_median" in f else "")
    return [f"Fluid-only dam break ({f['particles']} particles, {f['threads']} thread(s)) through the run loop "
            f"(make_run, RunLoop.step_once) vs FluidSolver.step alone, {f['blocks']} interleaved triples of "
            f"{f['block']}-step blocks on one solver: median ratio loop / solver = **{f['ratio_median']:.3f}** "
            f"(target < 1.03; per block {min(f['ratios']):.3f} .. {max(f['ratios']):.3f}){unchecked}; "
            f"{f['driver_ns_per_particle_step']:.0f} vs {f['bare_ns_per_particle_step']:.0f} ns/particle-step; "
            f"load {f['load_before'][0]:.1f} -> {f['load_after'][0]:.1f}."]


def compare(args):
    """The two-phase dam break with --compare-root and with this tree, alternating processes."""
    rows = {"before": [], "after": []}
    for _ in range(args.repeat):
        for label, root in (("before", args.compare_root), ("after", args.after_root)):
            for th in args.threads:
                r = run_child("case", th, args, "two_phase_dam_break_2d", root)
                rows[label].append(r)
                print(f"{label:6s} {th} thread(s): {1e3 * r['per_step_s']:.2f} ms/step, coupling "
                      f"{100 * r['coupling_share']:.0f}%, dem {r['stage_us_per_step'].get('coupling.dem', 0):.0f} us",
                      flush=True)
    lines = [f"Two-phase dam break, {args.compare_root} (before) vs {args.after_root} (after), alternating processes, "
             f"{args.repeat} repeats, medians; us per SPH step.", "",
             "| threads | stage | before | after | after / before |", "|---|---|---|---|---|"]
    summary = []
    for th in args.threads:
        b = [r for r in rows["before"] if r["threads"] == th]
        a = [r for r in rows["after"] if r["threads"] == th]
        keys = ["step"] + sorted({k for r in a + b for k in r["stage_us_per_step"]},
                                 key=lambda k: -statistics.median(r["stage_us_per_step"].get(k, 0.0) for r in b))

        def med(rs, k):
            return statistics.median(1e6 * r["per_step_s"] if k == "step" else r["stage_us_per_step"].get(k, 0.0)
                                     for r in rs)
        for k in keys:
            mb, ma = med(b, k), med(a, k)
            lines.append(f"| {th} | {k} | {mb:.0f} | {ma:.0f} | {ma / mb:.2f} |" if mb > 0 else
                         f"| {th} | {k} | {mb:.0f} | {ma:.0f} | - |")
        cs_b = statistics.median(r["coupling_share"] for r in b)
        cs_a = statistics.median(r["coupling_share"] for r in a)
        lines.append(f"| {th} | coupling share | {100 * cs_b:.0f}% | {100 * cs_a:.0f}% | |")
        summary.append({"threads": th, "coupling_share_before": cs_b, "coupling_share_after": cs_a,
                        "step_us_before": med(b, "step"), "step_us_after": med(a, "step"),
                        "dem_us_before": med(b, "coupling.dem"), "dem_us_after": med(a, "coupling.dem")})
    loads = [r["load_before"][0] for r in rows["before"] + rows["after"]]
    lines.append("")
    lines.append(f"host load (1 min) during the runs: {min(loads):.1f} .. {max(loads):.1f} on "
                 f"{os.cpu_count()} cores")
    with open(os.path.join(RES, "coupled_compare.json"), "w") as fh:
        json.dump({"summary": summary, "runs": rows}, fh, indent=2)
    with open(os.path.join(RES, "coupled_compare.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--child", choices=["case", "fluid"])
    p.add_argument("--root", default=ROOT, help=argparse.SUPPRESS)
    p.add_argument("--cases", nargs="+", default=None, help="case names (default: every coupled case in cases/)")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--block", type=int, default=20)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--fluid-blocks", type=int, default=30)
    p.add_argument("--compare-root", default=None)
    p.add_argument("--after-root", default=ROOT, help="the tree compared with --compare-root (default: this one)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", default=os.path.join(RES, "coupled_throughput"))
    p.add_argument("--table", action="store_true", help="only rebuild the .md from the .json")
    args = p.parse_args()
    if args.child:
        args.threads = args.threads[0]
        if args.child == "case":
            args.case = args.cases[0]
            return child_case(args)
        return child_fluid(args)
    os.makedirs(RES, exist_ok=True)
    if args.compare_root:
        return compare(args)
    if args.table:
        return write_tables(args.out)
    cases = args.cases or coupled_cases()
    rows = []
    for case in cases:
        for th in args.threads:
            try:
                r = run_child("case", th, args, case)
            except RuntimeError as exc:            # a case being written may not run yet: say so, go on
                print(str(exc)[-1500:], file=sys.stderr)
                rows.append({"case": case, "threads": th, "error": str(exc)[-1500:]})
                continue
            rows.append(r)
            print(f"{case:28s} {th} thread(s): {r['ns_per_particle_step']:7.0f} ns/particle-step, "
                  f"{1e3 * r['per_step_s']:.2f} ms/step, coupling {100 * r['coupling_share']:.0f}% "
                  f"(DEM {100 * r['dem_share']:.0f}%)", flush=True)
    fluid = [run_child("fluid", th, args) for th in args.threads]
    for f in fluid:
        print(fluid_lines(f)[0], flush=True)
    with open(args.out + ".json", "w") as fh:
        json.dump({"cases": rows, "fluid_only": fluid, "cpu_count": os.cpu_count(), "warmup": args.warmup,
                   "steps": args.steps, "block": args.block}, fh, indent=2)
    write_tables(args.out)


def write_tables(out):
    """coupled_throughput.md from coupled_throughput.json (also alone: --table)."""
    data = json.load(open(out + ".json"))
    rows, fluid = data["cases"], data["fluid_only"]
    ok = [r for r in rows if "error" not in r]
    tp = [r for r in ok if r["case"] == "two_phase_dam_break_2d"]
    lines = [f"Coupled cases: {data['warmup']} warm-up steps, then {data['steps']} steps in blocks of {data['block']}, "
             "median block; ns per particle-step over fluid + boundary (incl. structure particles) + DEM particles; "
             "coupling share = coupling stages incl. the DEM sub-steps (and DEM share: sub-steps + state()) over the "
             "wall time of the timed steps. "
             f"Host: {data['cpu_count']} cores, shared (load = 1-minute load average before -> after each run); with "
             "the load at or above the core count a 2-thread row measures how long each parallel region waits for a "
             "second core, not the code: compare the 1-thread rows, and ratios taken in one run.", ""]
    lines += case_table(ok)
    for r in rows:
        if "error" in r:
            lines.append(f"\n{r['case']} ({r['threads']} threads) did not run: "
                         f"{r['error'].strip().splitlines()[-1] if r['error'].strip() else 'error'}")
    lines.append("")
    lines += [fluid_lines(f)[0] for f in fluid]
    for r in tp:
        lines.append("")
        lines.append(f"Two-phase dam break, {r['threads']} thread(s): coupling share {100 * r['coupling_share']:.0f}% "
                     f"of the step (target < 25%); per stage [us per step]: " +
                     ", ".join(f"{k} {v:.0f}" for k, v in r["stage_us_per_step"].items()))
    with open(out + ".md", "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
