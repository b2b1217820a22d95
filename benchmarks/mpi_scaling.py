"""MPI scaling of the distributed fluid (sph/distributed.py) on this machine: `make bench` part 8.

Strong scaling: the 2D dam break at ~300k fluid particles and the 3D dam break at ~1M, on
1 rank (the serial solver, 1 and 2 threads) and on 2 ranks of 1 thread each (the machine's
2 cores).  Weak scaling: the 2D dam break at ~75k fluid particles per rank on 1, 2 and 4 ranks
(4 ranks oversubscribe the 2 cores: they time-share, which the table shows as it is).  Each
configuration is a process (mpiexec for 2 and 4 ranks) that builds the run as `sphdem run`
does, steps a warm-up, then times blocks of steps (`step` + the per-step check, what the run
loop does per step without outputs) and reports the median block; per rank the particles it
owns and holds as halo, the particle data it sent per step (migration, halo build and refresh:
array payload, without the pickle framing) and its peak resident memory.
Results: benchmarks/results/mpi_scaling.{json,md}.

    python benchmarks/mpi_scaling.py [--steps 30] [--block 5] [--quick]
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")
A = 0.05715                       # column width of the dam breaks [m]
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMP_WAIT_POLICY="PASSIVE")


def dx_2d(fluid):
    """Spacing of dam_break_2d's column (a x 2a) holding about `fluid` particles."""
    return A / math.sqrt(fluid / 2.0)


def dx_3d(fluid):
    """Spacing of dam_break_3d's column (a x a/2 x 2a) holding about `fluid` particles."""
    return A / fluid ** (1.0 / 3.0)


def child(args):
    """One configuration, run by every rank (rank 0 times and writes the row)."""
    sys.path.insert(0, ROOT)
    import numba

    import sph.jit  # noqa: F401  (threading layer before the pool starts)
    numba.set_num_threads(args.threads)
    from coupler.run import make_run
    from coupler.run.distributed import serve_rank, stop_ranks
    from coupler.scene.load import load_scene
    from sph.decomposition import world
    comm = world()
    if comm is not None and comm.rank != 0:
        serve_rank(comm)
        return
    scene = load_scene(os.path.join(ROOT, "cases", args.case),
                       [f"sph.dx={args.dx}", "time.end=10", "output.progress=false", "report.type=none"])
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        run = make_run(scene, tmp, quiet=True)
        setup = time.perf_counter() - t0
        s = run.solver
        n = s.n_fluid + s.walls.n

        def one_step():
            dt, _, _ = s.next_dt()
            s.step(dt)
            s.check(after_step=True)

        for _ in range(args.warm):
            one_step()
        s.timers.total.clear()
        before = s.rank_stats() if comm is not None else None
        blocks = []
        for _ in range(args.steps // args.block):
            tic = time.perf_counter()
            for _ in range(args.block):
                one_step()
            blocks.append((time.perf_counter() - tic) / args.block)
        after = s.rank_stats() if comm is not None else None
        blocks.sort()
        step_s = blocks[len(blocks) // 2]
        import resource
        row = {"case": args.case, "ranks": comm.size if comm else 1, "threads_per_rank": args.threads,
               "fluid": s.n_fluid, "boundary": s.walls.n, "step_ms": 1e3 * step_s,
               "ns_per_particle_step": 1e9 * step_s / n, "setup_s": setup, "steps_timed": len(blocks) * args.block,
               "stage_ms_per_step": {k: 1e3 * v / (len(blocks) * args.block) for k, v in s.timers.total.items()},
               "per_rank": [{"owned": a["owned"], "halo": a["halo"],
                             "bytes_sent_per_step": (a["bytes_sent"] - b["bytes_sent"]) / (len(blocks) * args.block),
                             "max_rss_mb": a["max_rss_bytes"] / 2**20} for a, b in zip(after, before)]
               if comm is not None else
               [{"owned": s.n_fluid, "halo": 0, "bytes_sent_per_step": 0.0,
                 "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}]}
        if comm is not None:
            s.release()
    stop_ranks(0)
    with open(args.out, "w") as fh:
        json.dump(row, fh)


def measure(case, dx, ranks, threads, steps, block, warm):
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as fh:
        out = fh.name
    cmd = [sys.executable, os.path.abspath(__file__), "--child", "--case", case, "--dx", repr(dx), "--threads",
           str(threads), "--steps", str(steps), "--block", str(block), "--warm", str(warm), "--out", out]
    if ranks > 1:
        cmd = ["mpiexec", "-n", str(ranks), "--oversubscribe"] + cmd
    load0 = os.getloadavg()[0]
    tic = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=ENV, check=True)
    with open(out) as fh:
        row = json.load(fh)
    os.remove(out)
    row.update(load_before=load0, load_after=os.getloadavg()[0], process_wall_s=time.perf_counter() - tic)
    print(f"  {case} {ranks} rank(s) x {threads} thread(s): {row['step_ms']:.1f} ms/step, "
          f"{row['ns_per_particle_step']:.0f} ns/particle-step", flush=True)
    return row


def _sent(per_rank):
    return ", ".join(f"{p['bytes_sent_per_step'] / 1e6:.2f} MB" for p in per_rank)


def table(rows):
    strong = [r for r in rows if r["kind"] == "strong"]
    weak = [r for r in rows if r["kind"] == "weak"]
    lines = ["MPI scaling of the distributed fluid (benchmarks/mpi_scaling.py): median of blocks of steps "
             "(step + check) after a warm-up; speed-up against 1 rank of 1 thread in the same run of this script; "
             "bytes = particle data each rank sent per step (migration, halo build and refresh; array payload). "
             "Host: 2 cores, timings noisy (compare ratios within one run).", "",
             "Strong scaling", "",
             "| case | ranks x threads | fluid | boundary | ms/step | ns/particle-step | speed-up | halo per rank | "
             "bytes sent per step per rank | peak RSS per rank [MB] | load (1 min) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in strong:
        base = next(b for b in strong if b["case"] == r["case"] and b["ranks"] == 1 and b["threads_per_rank"] == 1)
        pr = r["per_rank"]
        lines.append(f"| {r['case']} | {r['ranks']} x {r['threads_per_rank']} | {r['fluid']} | {r['boundary']} | "
                     f"{r['step_ms']:.1f} | {r['ns_per_particle_step']:.0f} | {base['step_ms'] / r['step_ms']:.2f} | "
                     f"{', '.join(str(p['halo']) for p in pr)} | {_sent(pr)} | "
                     f"{', '.join(str(round(p['max_rss_mb'])) for p in pr)} | "
                     f"{r['load_before']:.1f} -> {r['load_after']:.1f} |")
    lines += ["", "Weak scaling (fluid particles per rank fixed; 4 ranks oversubscribe the 2 cores)", "",
              "| ranks | fluid | ms/step | efficiency (1 rank / N ranks) | bytes sent per step per rank | load (1 min) |",
              "|---|---|---|---|---|---|"]
    for r in weak:
        base = next(b for b in weak if b["ranks"] == 1)
        lines.append(f"| {r['ranks']} | {r['fluid']} | {r['step_ms']:.1f} | {base['step_ms'] / r['step_ms']:.2f} | "
                     f"{_sent(r['per_rank'])} | "
                     f"{r['load_before']:.1f} -> {r['load_after']:.1f} |")
    return "\n".join(lines) + "\n"


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--child", action="store_true")
    p.add_argument("--case")
    p.add_argument("--dx", type=float)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--block", type=int, default=5)
    p.add_argument("--warm", type=int, default=5)
    p.add_argument("--out")
    p.add_argument("--quick", action="store_true", help="a tenth of the particles (a check of the script)")
    args = p.parse_args()
    if args.child:
        child(args)
        return
    scale = 0.1 if args.quick else 1.0
    rows = []
    for case, dx in (("dam_break_2d.yaml", dx_2d(300_000 * scale)), ("dam_break_3d.yaml", dx_3d(1_000_000 * scale))):
        # 3D: a third of the steps in blocks of a third the length (each step takes ~10x longer)
        steps, block = (args.steps, args.block) if case.endswith("2d.yaml") else \
            (max(3, args.steps // 3), max(1, args.block // 3))
        for ranks, threads in ((1, 1), (1, 2), (2, 1)):
            rows.append(dict(measure(case, dx, ranks, threads, steps, block, args.warm), kind="strong"))
    for ranks in (1, 2, 4):
        rows.append(dict(measure("dam_break_2d.yaml", dx_2d(75_000 * scale * ranks), ranks, 1, args.steps, args.block,
                                 args.warm), kind="weak"))
    os.makedirs(RESULTS, exist_ok=True)
    name = "mpi_scaling_quick" if args.quick else "mpi_scaling"
    with open(os.path.join(RESULTS, f"{name}.json"), "w") as fh:
        json.dump({"date": time.strftime("%Y-%m-%d %H:%M"), "rows": rows}, fh, indent=2)
    text = table(rows)
    with open(os.path.join(RESULTS, f"{name}.md"), "w") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
