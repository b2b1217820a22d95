"""Reference DEM throughput on a resting pile: ns per particle-step and contacts per second for
~10k and ~100k particles in 2D (hexagonally packed discs) and 3D (simple cubic spheres), 1 and
2 threads, each in its own process.  The pile rests on a floor under gravity with damping; the
particles touch their neighbours (4–6 contacts each), which is the contact load of a settled
pile.  Results: benchmarks/results/dem_throughput.{json,md}.

The issue's comparison with LIGGGHTS and YADE on the same pile is not in this benchmark yet.

    python benchmarks/dem_throughput.py [--sizes 10000 100000] [--threads 1 2] [--steps 200]
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
R = 0.005


def pile(dim, n):
    import numpy as np
    if dim == 2:
        side = int(math.sqrt(n))
        rows, cols = side, side
        pts = [(R + 2 * R * c + (R if r % 2 else 0.0), R + r * math.sqrt(3) * R) for r in range(rows) for c in range(cols)]
        x = np.array(pts)
    else:
        side = round(n ** (1 / 3))
        g = R + 2 * R * np.arange(side)
        x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return x


def child(args):
    sys.path.insert(0, ROOT)
    import numba
    import numpy as np
    numba.set_num_threads(args.threads)
    from dem_adapters.reference.engine import ReferenceDEM
    x = pile(args.dim, args.n)
    # small overlaps (0.1% of R) so every neighbour pair is a contact
    x *= 1.0 - 1e-3
    lo = x.min(axis=0) - 4 * R
    hi = x.max(axis=0) + 4 * R
    g = np.zeros(args.dim)
    g[1] = -9.81
    dem = ReferenceDEM(args.dim, lo, hi, gravity=g)
    floor_axis2 = [0.0, 0.0, 1.0] if args.dim == 3 else None
    dem.walls.add("floor", [0.5 * (lo[0] + hi[0]), 0.0] + ([0.5 * (lo[2] + hi[2])] if args.dim == 3 else []),
                  [1.0, 0.0] + ([0.0] if args.dim == 3 else []), math.inf, floor_axis2, math.inf)
    dem.add_particles(x, R, 2700.0, 1e7, 1e7, 0.45, beta_n=0.3, beta_s=0.3)
    dt = 0.3 * dem.critical_dt()
    for _ in range(20):
        dem.step(dt)
    blocks = []
    contacts = 0
    for b in range(args.steps // 20):
        tic = time.perf_counter()
        for _ in range(20):
            dem.step(dt)
        blocks.append((time.perf_counter() - tic) / 20)
        contacts += int(dem.p.c_n.sum())
    per_step = statistics.median(blocks)
    n = dem.p.n
    import resource
    print(json.dumps({"dim": args.dim, "particles": n, "threads": args.threads, "steps": args.steps,
                      "ns_per_particle_step": 1e9 * per_step / n,
                      "contacts_per_particle": contacts / len(blocks) / n,
                      "contacts_per_s": contacts / len(blocks) / per_step,
                      "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--child", action="store_true")
    p.add_argument("--dim", type=int, default=2)
    p.add_argument("--n", type=int, default=10000)
    p.add_argument("--sizes", type=int, nargs="+", default=[10000, 100000])
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--out", default=os.path.join(HERE, "results", "dem_throughput"))
    args = p.parse_args()
    if args.child:
        args.threads = args.threads[0]
        return child(args)
    rows = []
    for dim in (2, 3):
        for n in args.sizes:
            for th in args.threads:
                env = dict(os.environ, NUMBA_NUM_THREADS=str(th))
                out = subprocess.run([sys.executable, __file__, "--child", "--dim", str(dim), "--n", str(n),
                                      "--threads", str(th), "--steps", str(args.steps)],
                                     capture_output=True, text=True, env=env, cwd=ROOT)
                if out.returncode != 0:
                    raise RuntimeError(out.stderr[-3000:])
                r = json.loads(out.stdout.strip().splitlines()[-1])
                rows.append(r)
                print(f"{dim}D {r['particles']:>7d} particles, {th} thread(s): {r['ns_per_particle_step']:7.1f} ns/particle-step, "
                      f"{r['contacts_per_s'] / 1e6:6.1f} M contact evaluations/s ({r['contacts_per_particle']:.1f} per particle)",
                      flush=True)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out + ".json", "w") as fh:
        json.dump(rows, fh, indent=2)
    lines = ["| dim | particles | threads | ns/particle-step | M contact evaluations/s (each pair twice) | contacts/particle |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['dim']}D | {r['particles']} | {r['threads']} | {r['ns_per_particle_step']:.0f} | "
              f"{r['contacts_per_s'] / 1e6:.1f} | {r['contacts_per_particle']:.1f} |" for r in rows]
    with open(args.out + ".md", "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
