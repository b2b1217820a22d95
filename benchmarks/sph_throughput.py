"""SPH throughput on the 2D dam break: ns per particle-step, pair interactions per second, peak
RSS and cold-start compile time at ~20k, 80k and 300k particles (fluid + boundary), 1 and 2 threads.

Each measurement runs in its own process (so RSS and compile time are its own).  A run times
`--steps` steps after a warm-up of 20 steps, in blocks of 20, and reports the median block; the
cold-start figure is the time from import to the end of the first step with an empty numba cache.  Results: benchmarks/results/sph_throughput.{json,md}.

    python benchmarks/sph_throughput.py [--sizes 20000 80000 300000] [--threads 1 2] [--steps 200]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
A = 0.05715  # column width of cases/dam_break_2d.yaml [m]


def dx_for(total):
    """Spacing giving about `total` fluid + boundary particles in cases/dam_break_2d.yaml."""
    # fluid 2 (a/dx)^2, boundary ~ 3 layers around an 8a x 3.3a tank (measured fit)
    import math
    n = 10.0
    for _ in range(60):
        fluid = 2 * n * n
        walls = 3 * (2 * 3.3 * n + 8 * n) + 18
        n *= math.sqrt(total / (fluid + walls)) if fluid + walls > 0 else 1
    return A / n


def child(args):
    t0 = time.perf_counter()
    sys.path.insert(0, ROOT)
    import numba
    from coupler.scene.load import build_fluid_problem, load_scene
    from sph.solver import FluidSolver
    numba.set_num_threads(args.threads)   # after sph.jit set the threading-layer priority (not TBB)
    scene = load_scene(os.path.join(ROOT, "cases", "dam_break_2d.yaml"), [f"sph.dx={args.dx}"])
    cfg, x, rho, v, walls = build_fluid_problem(scene)
    s = FluidSolver(cfg, x, rho, v, walls)
    dt, _, _ = s.next_dt()
    s.step(dt)
    cold = time.perf_counter() - t0
    for _ in range(20):
        dt, _, _ = s.next_dt()
        s.step(dt)
    s.timers.total.clear()
    # timed in blocks of 20 steps; the figure is the median block (this machine's timings are
    # noisy: single blocks vary by +-30% when the host is busy), total wall kept for the shares
    blocks = []
    tic = time.perf_counter()
    for k in range(args.steps):
        if k % 20 == 0:
            t_block = time.perf_counter()
        dt, _, _ = s.next_dt()
        s.step(dt)
        s.check(after_step=True)
        if k % 20 == 19:
            blocks.append((time.perf_counter() - t_block) / 20)
    wall = time.perf_counter() - tic
    import statistics
    per_step = statistics.median(blocks) if blocks else wall / args.steps
    import resource
    n = s.fluid.n + s.walls.n
    pairs = int(s.fluid.n_pairs.sum())
    print(json.dumps({"particles": n, "fluid": s.fluid.n, "boundary": s.walls.n, "threads": args.threads,
                      "steps": args.steps, "wall_s": wall, "ns_per_particle_step": 1e9 * per_step / n,
                      "ns_per_particle_step_blocks": [1e9 * b / n for b in blocks],
                      "pair_interactions_per_s": pairs / per_step, "pairs_per_fluid_particle": pairs / s.fluid.n,
                      "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                      "startup_to_first_step_s": cold,
                      "stage_share": {k: v / wall for k, v in sorted(s.timers.total.items(), key=lambda kv: -kv[1])}}))


def run_child(dx, threads, steps, cold_cache):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(max(threads, 1)))
    tmp = None
    if cold_cache:
        tmp = tempfile.mkdtemp(prefix="sphdem-numba-cache-")
        env["NUMBA_CACHE_DIR"] = tmp
    out = subprocess.run([sys.executable, __file__, "--child", "--dx", repr(dx), "--threads", str(threads),
                          "--steps", str(steps)], capture_output=True, text=True, env=env, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--child", action="store_true")
    p.add_argument("--dx", type=float)
    p.add_argument("--sizes", type=int, nargs="+", default=[20000, 80000, 300000])
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--out", default=os.path.join(HERE, "results", "sph_throughput"))
    args = p.parse_args()
    if args.child:
        args.threads = args.threads[0] if isinstance(args.threads, list) else args.threads
        return child(args)
    rows = []
    for size in args.sizes:
        dx = dx_for(size)
        for th in args.threads:
            r = run_child(dx, th, args.steps if size < 100000 else max(args.steps // 4, 30), cold_cache=False)
            r["target_particles"] = size
            rows.append(r)
            print(f"{r['particles']:>8d} particles, {th} thread(s): {r['ns_per_particle_step']:7.1f} ns/particle-step, "
                  f"{r['pair_interactions_per_s'] / 1e6:7.1f} M pair interactions/s, RSS {r['peak_rss_bytes'] / 2**20:7.1f} MiB",
                  flush=True)
    cold = run_child(dx_for(args.sizes[0]), 1, 5, cold_cache=True)
    warm = run_child(dx_for(args.sizes[0]), 1, 5, cold_cache=False)
    by = {(r["target_particles"], r["threads"]): r for r in rows}
    small, large = min(args.sizes), max(args.sizes)
    rss_per = None
    if small != large:
        a, b = by[(small, args.threads[0])], by[(large, args.threads[0])]
        rss_per = (b["peak_rss_bytes"] - a["peak_rss_bytes"]) / (b["particles"] - a["particles"])
    result = {"rows": rows, "cold_start_s": cold["startup_to_first_step_s"], "warm_start_s": warm["startup_to_first_step_s"],
              "rss_bytes_per_extra_particle": rss_per}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out + ".json", "w") as fh:
        json.dump(result, fh, indent=2)
    lines = ["| particles | threads | ns/particle-step | M pair interactions/s | peak RSS MiB | main stages |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        st = ", ".join(f"{k} {100 * v:.0f}%" for k, v in list(r["stage_share"].items())[:4])
        lines.append(f"| {r['particles']} | {r['threads']} | {r['ns_per_particle_step']:.1f} | "
                     f"{r['pair_interactions_per_s'] / 1e6:.1f} | {r['peak_rss_bytes'] / 2**20:.1f} | {st} |")
    lines.append("")
    lines.append(f"cold start (empty numba cache, import to end of step 1): {result['cold_start_s']:.1f} s; "
                 f"warm: {result['warm_start_s']:.1f} s")
    if rss_per is not None:
        lines.append(f"RSS per extra particle ({small} -> {large}): {rss_per:.0f} bytes")
    with open(args.out + ".md", "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
