"""The DEM engines behind sphdem's adapter, in the same run: wall time of a dry collapse and of a
coupled case on each engine, and YADE's per-particle exchange cost (what the adapter's Python
work costs per coupling step, beside YADE's own step).

- dry_collapse_2d to 0.2 s at a fixed dem.dt (the same steps on every engine);
- two_phase_dam_break_2d (fluid + 180 discs) to 0.1 s;
each run `--reps` times, engines interleaved, median wall time; and for 200 and 1000 free
spheres: O.step() alone, advance(dt, 1) (fluid forces in, the half kicks, one step) and state().
Writes benchmarks/results/engines_in_sphdem.{json,md}.  The engines run as the scene asks:
the reference on the run's threads (2 here), YADE on one thread (dem_adapters/yade).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RES = os.path.join(HERE, "results")
sys.path.insert(0, ROOT)

CASES = [("dry_collapse_2d", ["time.end=0.2", "dem.dt=3.5e-7", "output.every=0.1", "output.snapshots=[]"]),
         ("two_phase_dam_break_2d", ["time.end=0.1", "output.every=0.1", "output.snapshots=[]"])]


def run_case(name, sets, engine, out):
    cmd = [sys.executable, "-m", "coupler.cli", "run", os.path.join(ROOT, "cases", name + ".yaml"), "--out", out,
           "--overwrite", "--quiet", "--set", f"dem.engine={engine}"]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
    sm = json.load(open(os.path.join(out, "summary.json")))
    return sm["wall_seconds"], sm["ns_per_particle_step"]


def exchange_cost(n, reps=50):
    """µs per particle of YADE's O.step(), of one advance(dt, 1) beyond it, and of state()."""
    import numpy as np
    from dem_adapters import registry
    from dem_adapters.base import FluidCoupling
    x = np.stack([np.arange(n) * 0.03, np.zeros(n)], 1)
    sec = {"dim": 2, "domain": {"min": [-1.0, -1.0], "max": [0.03 * n + 1.0, 1.0]}, "gravity": None,
           "particles": [{"x": x, "radius": 0.01, "density": 2500.0, "kn": 1e6, "ks": 1e6, "mu": 0.5}]}
    a = registry.create("yade")
    a.initialize(sec)
    c = FluidCoupling(np.arange(n), np.full((n, 2), 0.1), np.zeros((n, 1)), np.full(n, 0.01), np.zeros((n, 2)))
    O = a._use()
    t0 = time.perf_counter()
    for _ in range(reps):
        O.step()
    step = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        a.apply_fluid_coupling(c)
        a.advance(1e-5, 1)
    adv = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        a.state()
    st = (time.perf_counter() - t0) / reps
    a.finalize()
    return {"particles": n, "step_us_per_particle": step / n * 1e6,
            "exchange_us_per_particle": (adv - step) / n * 1e6, "state_us_per_particle": st / n * 1e6}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--engines", default="reference,yade")
    args = ap.parse_args()
    engines = args.engines.split(",")
    rows = []
    for name, sets in CASES:
        walls = {e: [] for e in engines}
        nsps = {e: [] for e in engines}
        for _ in range(args.reps):
            for e in engines:                               # interleaved: a slow spell hits both
                w, ns = run_case(name, sets, e, f"/tmp/sphdem-bench-{name}-{e}")
                walls[e].append(w)
                nsps[e].append(ns)
        row = {"case": name, "sets": sets}
        for e in engines:
            row[e] = {"wall_s_median": statistics.median(walls[e]), "wall_s": walls[e],
                      "ns_per_particle_step_median": statistics.median(nsps[e])}
        if "reference" in engines:
            for e in engines:
                row[e]["wall_over_reference"] = row[e]["wall_s_median"] / row["reference"]["wall_s_median"]
        rows.append(row)
        print(name, {e: round(row[e]["wall_s_median"], 2) for e in engines}, flush=True)
    exchange = [exchange_cost(n) for n in (200, 1000)] if "yade" in engines else []
    os.makedirs(RES, exist_ok=True)
    with open(os.path.join(RES, "engines_in_sphdem.json"), "w") as fh:
        json.dump({"cases": rows, "yade_exchange": exchange}, fh, indent=2)
    lines = ["# DEM engines behind the adapter, same run (benchmarks/engines_in_sphdem.py)", "",
             f"Median of {args.reps} runs each, engines interleaved; wall time of the whole run.", "",
             "| case | " + " | ".join(f"{e} wall [s]" for e in engines) + " | "
             + " | ".join(f"{e} / reference" for e in engines if e != "reference") + " |",
             "|---|" + "---|" * (2 * len(engines) - 1)]
    for r in rows:
        lines.append(f"| {r['case']} ({', '.join(r['sets'][:2])}) | "
                     + " | ".join(f"{r[e]['wall_s_median']:.2f}" for e in engines) + " | "
                     + " | ".join(f"{r[e]['wall_over_reference']:.2f}" for e in engines if e != "reference") + " |")
    if exchange:
        lines += ["", "YADE's per-particle cost in µs (no contacts): its own step, the adapter's exchange "
                  "per coupling step (fluid forces in, the two half kicks), state():", "",
                  "| particles | O.step() | exchange | state() |", "|---|---|---|---|"]
        for x in exchange:
            lines.append(f"| {x['particles']} | {x['step_us_per_particle']:.3f} | {x['exchange_us_per_particle']:.2f} | "
                         f"{x['state_us_per_particle']:.2f} |")
    text = "\n".join(lines) + "\n"
    with open(os.path.join(RES, "engines_in_sphdem.md"), "w") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
