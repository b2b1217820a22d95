"""Dam-break accuracy vs cost: the surge front against Martin & Moyce (1952, n² = 2; every data
point with 1 <= T* <= 3) and Koshizuka & Oka (1996) at three resolutions, with wall time.
Results: benchmarks/results/dam_break_accuracy.{json,md}.

    python benchmarks/dam_break_accuracy.py [--cells 20 40 80]
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
A = 0.05715


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--cells", type=int, nargs="+", default=[20, 40, 80], help="a / dx")
    p.add_argument("--end", type=float, default=0.175, help="end time [s] (T* = 3.2)")
    args = p.parse_args()
    rows = []
    for n in args.cells:
        out = os.path.join(ROOT, "out", f"bench_dam_break_a{n}")
        tic = time.perf_counter()
        subprocess.run([sys.executable, "-m", "coupler.cli", "run", "cases/dam_break_2d.yaml", "--quiet", "--out", out,
                        "--set", f"sph.dx={A / n}", "--set", f"time.end={args.end}"], cwd=ROOT, check=True)
        wall = time.perf_counter() - tic
        rep = json.load(open(os.path.join(out, "front_errors.json")))
        sm = json.load(open(os.path.join(out, "summary.json")))
        rows.append({"a_over_dx": n, "particles": sm["particles"]["fluid"] + sm["particles"]["boundary"],
                     "steps": sm["steps"], "wall_s": wall, "ns_per_particle_step": sm["ns_per_particle_step"],
                     "mm_max_abs_err": rep["max_abs_rel_error"], "mm_mean_signed_err": rep["mean_signed_rel_error"],
                     "ko_max_abs_err": rep["max_abs_rel_error_koshizuka_oka"], "plot": rep["plot"]})
        r = rows[-1]
        print(f"a/dx = {n}: {r['particles']} particles, {r['steps']} steps, {wall:.0f} s; front vs M&M: max |err| "
              f"{100 * r['mm_max_abs_err']:.1f}%, mean {100 * r['mm_mean_signed_err']:+.1f}%; vs K&O max |err| "
              f"{100 * r['ko_max_abs_err']:.1f}%", flush=True)
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    with open(os.path.join(HERE, "results", "dam_break_accuracy.json"), "w") as fh:
        json.dump(rows, fh, indent=2)
    lines = ["| a/dx | particles | steps | wall s | ns/particle-step | M&M max abs err | M&M mean err | K&O max abs err |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['a_over_dx']} | {r['particles']} | {r['steps']} | {r['wall_s']:.0f} | {r['ns_per_particle_step']:.0f} | "
              f"{100 * r['mm_max_abs_err']:.1f}% | {100 * r['mm_mean_signed_err']:+.1f}% | {100 * r['ko_max_abs_err']:.1f}% |"
              for r in rows]
    with open(os.path.join(HERE, "results", "dam_break_accuracy.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
