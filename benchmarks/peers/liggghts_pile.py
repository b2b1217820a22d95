#!/usr/bin/env python3
"""LIGGGHTS 3.8 (Debian package `liggghts`) on the resting 3D pile of benchmarks/dem_throughput.py:
ns per particle-step on one core from LIGGGHTS' own "Loop time" (its input file:
benchmarks/peers/liggghts/in.pile3d, Hooke contact with given stiffness, tangential history).
Stdlib only.  Results: benchmarks/results/peer_liggghts.{json,md}, with the ratio to sphdem's
reference DEM on the same pile when benchmarks/results/dem_throughput.json exists.

    python3 benchmarks/peers/liggghts_pile.py [--sides 22 46] [--steps 200]
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
RES = os.path.join(os.path.dirname(HERE), "results")


def run(side, steps):
    exe = shutil.which("liggghts")
    if exe is None:
        raise SystemExit("liggghts not found: apt-get install liggghts (benchmarks/peers/README.md)")
    work = tempfile.mkdtemp(prefix="sphdem-liggghts-")
    out = subprocess.run([exe, "-in", os.path.join(HERE, "liggghts", "in.pile3d"), "-var", "side", str(side),
                          "-var", "nsteps", str(steps), "-var", "dt", "1e-5", "-log", "none"],
                         capture_output=True, text=True, cwd=work, env=dict(os.environ, OMP_NUM_THREADS="1"))
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on 1 procs for (\d+) steps with (\d+) atoms", out.stdout)
    if out.returncode != 0 or len(loops) < 2:
        raise RuntimeError(out.stdout[-3000:] + out.stderr[-2000:])
    t, n_steps, atoms = float(loops[-1][0]), int(loops[-1][1]), int(loops[-1][2])
    neighs = re.findall(r"Ave neighs/atom = ([0-9.]+)", out.stdout)
    return {"particles": atoms, "steps": n_steps, "loop_s": t, "ns_per_particle_step": 1e9 * t / (atoms * n_steps),
            "neighbour_pairs_per_atom": float(neighs[-1]) if neighs else None}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--sides", type=int, nargs="+", default=[22, 46])
    p.add_argument("--steps", type=int, default=200)
    a = p.parse_args()
    rows = [run(s, a.steps) for s in a.sides]
    ours = {}
    path = os.path.join(RES, "dem_throughput.json")
    if os.path.exists(path):
        ours = {r["particles"]: r for r in json.load(open(path)) if r["dim"] == 3 and r["threads"] == 1}
    lines = ["| particles | LIGGGHTS ns/particle-step (1 core) | sphdem reference DEM (1 thread) | sphdem / LIGGGHTS |",
             "|---|---|---|---|"]
    for r in rows:
        mine = ours.get(r["particles"])
        ratio = f"{mine['ns_per_particle_step'] / r['ns_per_particle_step']:.1f}x slower" if mine else "-"
        lines.append(f"| {r['particles']} | {r['ns_per_particle_step']:.0f} | "
                     f"{mine['ns_per_particle_step']:.0f} | {ratio} |" if mine else
                     f"| {r['particles']} | {r['ns_per_particle_step']:.0f} | - | - |")
    os.makedirs(RES, exist_ok=True)
    json.dump(rows, open(os.path.join(RES, "peer_liggghts.json"), "w"), indent=2)
    open(os.path.join(RES, "peer_liggghts.md"), "w").write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
