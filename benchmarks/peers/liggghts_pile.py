#!/usr/bin/env python3
"""LIGGGHTS 3.8 (Debian package `liggghts`) on the resting 3D pile of benchmarks/dem_throughput.py:
ns per particle-step on one core from LIGGGHTS' own "Loop time" (its input file:
benchmarks/peers/liggghts/in.pile3d, Hooke contact with given stiffness, tangential history).
Stdlib only.  Results: benchmarks/results/peer_liggghts.{json,md}, with the ratio to sphdem's
reference DEM on the same pile when benchmarks/results/dem_throughput.json exists.

Same dynamics as sphdem: pair kn = kt = 5e6 N/m, the dashpot of damping ratio β = 0.3
(gamman = gammat = 2 β sqrt(kn/m_eff), LIGGGHTS multiplies it by m_eff), and sphdem's dt
(0.3 × 2/ω_max, --dt overrides).  20 warm-up steps, then --steps in `run 20` blocks: the
median block / 20 is the cost of a step.  A second, untimed pass prints the contact count after
every block (compute contact/atom: pair contacts, each counted for both atoms; floor contacts
are not in it) for contacts_per_particle.

    python3 benchmarks/peers/liggghts_pile.py [--sides 22 46] [--steps 200] [--dt DT]
"""
import argparse
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
RES = os.path.join(os.path.dirname(HERE), "results")
R, RHO, K, BETA = 0.005, 2700.0, 1e7, 0.3       # sphdem's pile: K per particle, the pair has K/2


def sphdem_dt(max_contacts=6):
    """sphdem's step on the 3D pile: 0.3 × 2/ω_max, ω² = nc (2 (kn + ks)/m + 2 ks R²/I) (its
    Gershgorin bound, engine.critical_dt) with nc = 6 touching neighbours in the simple cubic pile."""
    m = RHO * 4.0 / 3.0 * math.pi * R**3
    omega2 = max_contacts * (2 * (K + K) / m + 2 * K * R**2 / (0.4 * m * R**2))
    return 0.3 * 2.0 / math.sqrt(omega2)


def gamma_for_beta(beta=BETA):
    """LIGGGHTS' gamman [1/s] for damping ratio beta: c = gamman m_eff = 2 beta sqrt(m_eff kn)."""
    m_eff = 0.5 * RHO * 4.0 / 3.0 * math.pi * R**3
    return 2.0 * beta * math.sqrt(0.5 * K / m_eff)


def liggghts(side, blocks, dt, gamma, diag, work):
    exe = shutil.which("liggghts")
    if exe is None:
        raise SystemExit("liggghts not found: bash benchmarks/peers/setup_liggghts.sh (benchmarks/peers/README.md)")
    cmd = [exe, "-in", os.path.join(HERE, "liggghts", "in.pile3d"), "-var", "side", str(side), "-var", "nblocks",
           str(blocks), "-var", "dt", repr(dt), "-var", "gamma", repr(gamma), "-var", "diag", str(diag), "-log", "none"]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=work, env=dict(os.environ, OMP_NUM_THREADS="1"))
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on 1 procs for (\d+) steps with (\d+) atoms", out.stdout)
    if out.returncode != 0 or len(loops) != blocks + 1:
        raise RuntimeError(" ".join(cmd) + "\n" + out.stdout[-3000:] + out.stderr[-2000:])
    return cmd, out.stdout, loops


def run(side, steps, dt, gamma):
    work = tempfile.mkdtemp(prefix="sphdem-liggghts-")
    blocks = max(1, steps // 20)
    cmd, stdout, loops = liggghts(side, blocks, dt, gamma, 0, work)
    atoms = int(loops[-1][2])
    block_s = [float(t) / int(n) for t, n, _ in loops[1:]]          # loops[0]: the warm-up
    per_step = statistics.median(block_s)
    neighs = re.findall(r"Ave neighs/atom = ([0-9.]+)", stdout)
    # untimed pass: contact count (c_cs) after every block
    _, diag_out, _ = liggghts(side, blocks, dt, gamma, 1, work)
    thermo = [tuple(map(float, m)) for m in
              re.findall(r"^\s*(\d+)\s+(\d+)\s+([0-9.eE+-]+)\s+([0-9.eE+-]+)\s*$", diag_out, re.M)]
    ends = {int(s): c for s, _, _, c in thermo if int(s) > 20 and int(s) % 20 == 0}
    shutil.rmtree(work, ignore_errors=True)
    return {"engine": "liggghts", "particles": atoms, "steps": 20 * blocks, "dt": dt, "gamman": gamma,
            "loop_s": sum(20 * b for b in block_s), "block_s": block_s,
            "ns_per_particle_step": 1e9 * per_step / atoms, "steps_per_s": 1.0 / per_step,
            "contacts_per_particle": statistics.mean(ends.values()) / atoms if ends else None,
            "neighbour_pairs_per_atom": float(neighs[-1]) if neighs else None, "command": " ".join(cmd)}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--sides", type=int, nargs="+", default=[22, 46])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--dt", type=float, default=None, help="time step [s] (default: sphdem's on this pile)")
    p.add_argument("--beta", type=float, default=BETA, help="damping ratio of the dashpot (sphdem's 0.3)")
    a = p.parse_args()
    dt = a.dt or sphdem_dt()
    rows = []
    for s in a.sides:
        rows.append(run(s, a.steps, dt, gamma_for_beta(a.beta)))
        r = rows[-1]
        print(f"LIGGGHTS 3D {r['particles']:>7d} particles, 1 core: {r['ns_per_particle_step']:7.1f} ns/particle-step "
              f"({r['contacts_per_particle']:.1f} contacts per particle, dt {dt:.3g} s)", flush=True)
    ours = {}
    path = os.path.join(RES, "dem_throughput.json")
    if os.path.exists(path):
        ours = {r["particles"]: r for r in json.load(open(path))
                if r.get("case", "pile") == "pile" and r["dim"] == 3 and r["threads"] == 1}
    lines = ["| particles | LIGGGHTS ns/particle-step (1 core) | sphdem reference DEM (1 thread) | sphdem / LIGGGHTS |",
             "|---|---|---|---|"]
    for r in rows:
        mine = ours.get(r["particles"])
        if mine:
            q = mine["ns_per_particle_step"] / r["ns_per_particle_step"]
            ratio = f"{q:.1f}x slower" if q >= 1 else f"{1 / q:.1f}x faster"
            lines.append(f"| {r['particles']} | {r['ns_per_particle_step']:.0f} | {mine['ns_per_particle_step']:.0f} | {ratio} |")
        else:
            lines.append(f"| {r['particles']} | {r['ns_per_particle_step']:.0f} | - | - |")
    os.makedirs(RES, exist_ok=True)
    json.dump(rows, open(os.path.join(RES, "peer_liggghts.json"), "w"), indent=2)
    open(os.path.join(RES, "peer_liggghts.md"), "w").write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
