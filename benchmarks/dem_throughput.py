"""Reference DEM throughput on a resting pile: ns per particle-step and contacts per second for
~10k and ~100k particles in 2D (hexagonally packed discs) and 3D (simple cubic spheres), 1 and
2 threads, each in its own process.  The pile stands on a floor under gravity with damping
(dashpot, β = 0.3); every neighbour pair starts with a 0.1% overlap, so each particle starts
with its full 4–6 contacts.  That overlap is a pre-stress (about 50 N per contact against a
particle weight of 0.014 N), which the free surfaces release during the run: the kinetic
energy rises (3D 10k: to about 5 J by step 220) and the contact count falls (3D 10k: from 5.8 to
about 2 per particle by step 220, 4.6 on average over the timed blocks; the 2D and 100k piles
keep nearly all).  `contacts_per_particle` is the mean over the timed blocks.  LIGGGHTS and
YADE, damped the same way, follow the same trajectory (benchmarks/peers/README.md).  Plus a bonded beam (2D): a hexagonal block of ~10k / ~100k bonded discs
(dem_adapters.reference.packing.build_bonded_block_2d, E = 1 GPa, ν = 0.25, strengths far above
the stresses, so no bond breaks) as a cantilever under gravity, its left end held (FIX_ALL):
steps per second and ns per particle-step with bonds and contacts.
Results: benchmarks/results/dem_throughput.{json,md}; every row has "case" ("pile" or
"bonded_beam") and the dt it ran with (0.3 × the engine's critical step).

LIGGGHTS and YADE run the same pile natively (benchmarks/peers/liggghts_pile.py,
benchmarks/peers/yade_pile.py); benchmarks/run_all.py joins the three in dem_peers.md.

    python benchmarks/dem_throughput.py [--sizes 10000 100000] [--threads 1 2] [--steps 200]
                                        [--beam-sizes 10000 100000] [--cases pile bonded_beam]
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
BEAM = {"density": 2700.0, "youngs": 1e9, "poisson": 0.25, "sigma_c": 1e9, "tau_c": 1e9, "aspect": 4.0}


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


def beam_box(n):
    """Box [lo, hi] of a hexagonal 2D beam of about n discs, `aspect` times longer than deep."""
    rows = max(2, round(math.sqrt(n / BEAM["aspect"])))
    cols = max(2, round(n / rows))
    return [0.0, 0.0], [2 * R * cols + R, 2 * R + (rows - 1) * math.sqrt(3) * R]


def build_beam(n):
    import numpy as np
    from dem_adapters.reference import packing
    from dem_adapters.reference.engine import FIX_ALL, ReferenceDEM
    lo, hi = beam_box(n)
    margin = 0.25 * (hi[0] - lo[0])        # room for the sag (negligible over a few hundred steps)
    dem = ReferenceDEM(2, np.array(lo) - margin, np.array(hi) + margin, gravity=[0.0, -9.81])
    packing.build_bonded_block_2d(dem, lo, hi, R, BEAM["density"], BEAM["youngs"], BEAM["poisson"],
                                  BEAM["sigma_c"], BEAM["tau_c"], beta_n=0.3, beta_s=0.3)
    # cantilever: the first disc of every row (x < lo + 2.5 R) is held
    dem.p.fixed[dem.p.x[:, 0] < lo[0] + 2.5 * R] = FIX_ALL
    return dem


def child(args):
    sys.path.insert(0, ROOT)
    import numba
    import numpy as np
    # the engine first: sph.jit sets numba's threading-layer priority (OpenMP, not Debian's TBB)
    # before anything starts the thread pool
    from dem_adapters.reference.engine import ReferenceDEM
    numba.set_num_threads(args.threads)
    if args.case == "bonded_beam":
        return measure(args, build_beam(args.n))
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
    return measure(args, dem)


def measure(args, dem):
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
    row = {"case": args.case, "dim": dem.dim, "particles": n, "threads": args.threads, "steps": args.steps,
           "dt": dt, "ns_per_particle_step": 1e9 * per_step / n, "steps_per_s": 1.0 / per_step,
           "contacts_per_particle": contacts / len(blocks) / n,
           "contacts_per_s": contacts / len(blocks) / per_step,
           "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}
    if args.case == "bonded_beam":
        row["bonds_per_particle"] = float((dem.p.b_partner >= 0).sum()) / n      # each bond twice
        row["bonds_broken"] = int(sum(dem.break_counts.values()))
        row["fixed_particles"] = int((dem.p.fixed != 0).sum())
    print(json.dumps(row))


def run_child(case, dim, n, th, steps):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(th))
    out = subprocess.run([sys.executable, __file__, "--child", "--case", case, "--dim", str(dim), "--n", str(n),
                          "--threads", str(th), "--steps", str(steps)],
                         capture_output=True, text=True, env=env, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--child", action="store_true")
    p.add_argument("--case", default="pile", choices=["pile", "bonded_beam"])
    p.add_argument("--dim", type=int, default=2)
    p.add_argument("--n", type=int, default=10000)
    p.add_argument("--sizes", type=int, nargs="+", default=[10000, 100000])
    p.add_argument("--beam-sizes", type=int, nargs="+", default=[10000, 100000])
    p.add_argument("--cases", nargs="+", default=["pile", "bonded_beam"], choices=["pile", "bonded_beam"])
    p.add_argument("--dims", type=int, nargs="+", default=[2, 3], help="dimensions of the pile")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--out", default=os.path.join(HERE, "results", "dem_throughput"))
    args = p.parse_args()
    if args.child:
        args.threads = args.threads[0]
        return child(args)
    rows = []
    if "pile" in args.cases:
        for dim in args.dims:
            for n in args.sizes:
                for th in args.threads:
                    r = run_child("pile", dim, n, th, args.steps)
                    rows.append(r)
                    print(f"pile {dim}D {r['particles']:>7d} particles, {th} thread(s): {r['ns_per_particle_step']:7.1f} "
                          f"ns/particle-step, {r['contacts_per_s'] / 1e6:6.1f} M contacts/s "
                          f"({r['contacts_per_particle']:.1f} per particle)", flush=True)
    if "bonded_beam" in args.cases:
        for n in args.beam_sizes:
            for th in args.threads:
                r = run_child("bonded_beam", 2, n, th, args.steps)
                rows.append(r)
                print(f"bonded beam 2D {r['particles']:>7d} discs, {th} thread(s): {r['steps_per_s']:7.1f} steps/s, "
                      f"{r['ns_per_particle_step']:7.1f} ns/particle-step ({r['bonds_per_particle']:.1f} bond ends, "
                      f"{r['contacts_per_particle']:.1f} contacts per disc, {r['bonds_broken']} broken)", flush=True)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out + ".json", "w") as fh:
        json.dump(rows, fh, indent=2)
    piles = [r for r in rows if r["case"] == "pile"]
    beams = [r for r in rows if r["case"] == "bonded_beam"]
    lines = []
    if piles:
        lines += ["| dim | particles | threads | ns/particle-step | M contacts/s (a pair counts for both particles) | contacts/particle |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {r['dim']}D | {r['particles']} | {r['threads']} | {r['ns_per_particle_step']:.0f} | "
                  f"{r['contacts_per_s'] / 1e6:.1f} | {r['contacts_per_particle']:.1f} |" for r in piles]
    if beams:
        if lines:
            lines.append("")
        lines += [f"Bonded beam (2D cantilever under gravity, E = {BEAM['youngs']:g} Pa, ν = {BEAM['poisson']:g}, "
                  "left end held, no bond breaks):", "",
                  "| discs | threads | steps/s | ns/particle-step | bond ends/disc | contacts/disc | dt [s] |",
                  "|---|---|---|---|---|---|---|"]
        lines += [f"| {r['particles']} | {r['threads']} | {r['steps_per_s']:.0f} | {r['ns_per_particle_step']:.0f} | "
                  f"{r['bonds_per_particle']:.1f} | {r['contacts_per_particle']:.1f} | {r['dt']:.3g} |" for r in beams]
    with open(args.out + ".md", "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
