#!/usr/bin/env python3
"""YADE 2023.02a (Debian packages `yade python3-yade`) on the resting pile of
benchmarks/dem_throughput.py: ns per particle-step on one thread, timed inside YADE.

The file has two modes.
- Run by any python3 (stdlib only), it is the driver: for each dim, size and contact law it starts
  `yade -n -x -j1 yade_pile.py --inner ...` (YADE's own Python, /usr/bin/python3.11 with
  /usr/lib/x86_64-linux-gnu/yade-double/py; nothing of sphdem is imported) and collects the
  JSON each run writes.  Results: benchmarks/results/peer_yade.{json,md}.
- Run by YADE (`--inner`), it builds the pile with YADE's own API and times it.

The pile is sphdem's (positions computed the same way): R = 5 mm, ρ = 2700 kg/m³, lattice
spacing 2R (1 - 1e-3) so every neighbour pair overlaps by 0.1%, an infinite floor at y = 0,
gravity -9.81 along y.  3D: simple cubic, side = round(n^(1/3)) (22³ = 10 648, 46³ = 97 336).
2D: sphdem's hexagonal disc rows (100² = 10 000, 316² = 99 856) as spheres held in the z = 0
plane (blockedDOFs 'zXY'); their density is 3ρ/(4R) so a sphere has the mass of sphdem's disc
per metre of thickness (the inertia stays a sphere's 2/5 m R², sphdem's disc has 1/2 m R²).

Contact laws (--laws):
- frict (the default, and the "YADE" column of dem_peers.md): FrictMat +
  Ip2_FrictMat_FrictMat_FrictPhys + Law2_ScGeom_FrictPhys_CundallStrack: linear normal and
  incremental shear springs with Coulomb friction, no dashpot.  young = 1e9 Pa and poisson
  (YADE's ks/kn ratio) = 1 give kn = 2 E R1 R2/(R1 + R2) = E R = 5e6 N/m = ks, sphdem's pair
  stiffness (1e7 per particle in series); frictionAngle = atan(0.45).  Damping is YADE's local
  (non-viscous) damping NewtonIntegrator(damping=0.3), not sphdem's viscous dashpot (β = 0.3).
- viscel: ViscElMat(kn=ks=1e7, cn=cs) + Ip2_ViscElMat_ViscElMat_ViscElPhys +
  Law2_ScGeom_ViscElPhys_Basic: YADE combines kn, ks, cn, cs in series, so the pair has
  kn = ks = 5e6 N/m and the dashpot c = 2 β sqrt(m_eff kn) with β = 0.3, m_eff = m/2 — sphdem's
  spring–dashpot law; no local damping.

dt: the same as sphdem's, 0.3 × 2/ω_max with sphdem's Gershgorin bound per particle
(ω² = nc (2 (k_n + k_s)/m + 2 k_s R²/I), k = 1e7 per particle, nc = its contacts at the start,
at least 2; I of sphdem's sphere or disc); --dt overrides it.  Timing: 20 warm-up steps, then
--steps in blocks of 20 (O.run(20, True)), median block / 20 = the cost of one step;
contacts/particle is the mean over the block ends (a pair counts twice, a floor contact once),
as in sphdem's benchmark.

    python3 benchmarks/peers/yade_pile.py [--dims 3 2] [--sizes 10000 100000] [--laws frict viscel] [--steps 200]
"""
import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
RES = os.path.join(os.path.dirname(HERE), "results")
R = 0.005
RHO = 2700.0
K = 1e7           # per-particle stiffness (sphdem); the pair has K/2
MU = 0.45
BETA = 0.3
GRAVITY = 9.81


def pile(dim, n):
    """sphdem's pile (benchmarks/dem_throughput.py: pile() then x *= 1 - 1e-3), as (x, y, z) tuples."""
    s = 1.0 - 1e-3
    if dim == 2:
        side = int(math.sqrt(n))
        return [((R + 2 * R * c + (R if r % 2 else 0.0)) * s, (R + r * math.sqrt(3) * R) * s, 0.0)
                for r in range(side) for c in range(side)]
    side = round(n ** (1 / 3))
    g = [(R + 2 * R * i) * s for i in range(side)]
    return [(a, b, c) for a in g for b in g for c in g]


# ---------------------------------------------------------------------------------------- YADE side
def inner(a):
    from yade import O, utils
    from yade.wrapper import (Bo1_Sphere_Aabb, Bo1_Wall_Aabb, ForceResetter, FrictMat, Ig2_Sphere_Sphere_ScGeom,
                              Ig2_Wall_Sphere_ScGeom, InsertionSortCollider, InteractionLoop,
                              Ip2_FrictMat_FrictMat_FrictPhys, Ip2_ViscElMat_ViscElMat_ViscElPhys,
                              Law2_ScGeom_FrictPhys_CundallStrack, Law2_ScGeom_ViscElPhys_Basic, NewtonIntegrator,
                              ViscElMat)
    import resource
    t_build = time.perf_counter()
    # 2D: a sphere with the mass of sphdem's disc per metre of thickness
    rho = RHO if a.dim == 3 else RHO * 3.0 / (4.0 * R)
    mass = rho * 4.0 / 3.0 * math.pi * R**3
    inertia_sphdem = (0.4 if a.dim == 3 else 0.5) * mass * R**2
    # The floor is rigid, as sphdem's walls (a wall contact has the particle's own kn = ks = K and
    # dashpot 2 β sqrt(m K)): its material is RIGID times stiffer (and more viscous), so in series
    # a floor contact gets K (1 - 1/RIGID) — and a sphere pair K/2.
    RIGID = 1e6
    if a.law == "frict":
        # kn = 2 E1 R1 E2 R2/(E1 R1 + E2 R2), ks = the same with E_i poisson_i (poisson = ks/kn)
        mat = O.materials.append(FrictMat(young=0.5 * K / R, poisson=1.0, frictionAngle=math.atan(MU), density=rho))
        wall_mat = O.materials.append(FrictMat(young=RIGID * 0.5 * K / R, poisson=1.0, frictionAngle=math.atan(MU),
                                               density=rho))
        ip2, law2, local_damping = Ip2_FrictMat_FrictMat_FrictPhys(), Law2_ScGeom_FrictPhys_CundallStrack(), BETA
    else:
        # per-material values; YADE takes the pair's kn, ks, cn, cs in series (x1 x2 / (x1 + x2))
        c_pair = 2.0 * BETA * math.sqrt(0.5 * mass * 0.5 * K)
        mat = O.materials.append(ViscElMat(kn=K, ks=K, cn=2 * c_pair, cs=2 * c_pair, frictionAngle=math.atan(MU),
                                           density=rho))
        wall_mat = O.materials.append(ViscElMat(kn=RIGID * K, ks=RIGID * K, cn=RIGID * 2 * c_pair,
                                                cs=RIGID * 2 * c_pair, frictionAngle=math.atan(MU), density=rho))
        ip2, law2, local_damping = Ip2_ViscElMat_ViscElMat_ViscElPhys(), Law2_ScGeom_ViscElPhys_Basic(), 0.0
    ids = O.bodies.append([utils.sphere(p, R, material=mat) for p in pile(a.dim, a.n)])
    if a.dim == 2:
        for i in ids:
            O.bodies[i].state.blockedDOFs = "zXY"
    floor = O.bodies.append(utils.wall(0.0, axis=1, sense=1, material=wall_mat))
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb()]),
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()], [ip2], [law2]),
        NewtonIntegrator(damping=local_damping, gravity=(0.0, -GRAVITY, 0.0)),
    ]
    O.dt = 1e-12
    O.run(1, True)            # contacts of the start state (the step itself moves nothing)
    nc = contact_counts(O, floor, len(ids))
    omega2 = max(nc + [2]) * (2 * (K + K) / mass + 2 * K * R**2 / inertia_sphdem)
    dt_sphdem = 0.3 * 2.0 / math.sqrt(omega2)
    O.dt = a.dt if a.dt else dt_sphdem
    t_build = time.perf_counter() - t_build
    O.run(20, True)
    blocks = []
    ev = 0
    for _ in range(max(1, a.steps // 20)):
        tic = time.perf_counter()
        O.run(20, True)
        blocks.append((time.perf_counter() - tic) / 20)
        # counted after each block, outside the timing, as sphdem does: a pair twice, a wall contact once
        ev += sum(contact_counts(O, floor, len(ids)))
    per_step = statistics.median(blocks)
    ev /= len(blocks)
    n = len(ids)
    row = {"engine": "yade", "yade_version": yade_version(), "law": a.law, "dim": a.dim, "particles": n,
           "threads": O.numThreads, "steps": len(blocks) * 20, "dt": O.dt, "dt_sphdem_formula": dt_sphdem,
           "pwave_dt": utils.PWaveTimeStep(), "local_damping": local_damping,
           "ns_per_particle_step": 1e9 * per_step / n, "steps_per_s": 1.0 / per_step,
           "contacts_per_particle": ev / n, "contacts_per_s": ev / per_step,
           "block_s": blocks, "build_s": t_build, "pair_kn_ks": pair_kn(O, floor, False), "floor_kn_ks": pair_kn(O, floor, True),
           "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}
    with open(a.json, "w") as fh:
        json.dump(row, fh, indent=2)
    print(json.dumps({k: v for k, v in row.items() if k != "block_s"}))


def contact_counts(O, floor, n):
    nc = [0] * n
    for i in O.interactions:
        if not i.isReal:
            continue
        for b in (i.id1, i.id2):
            if b != floor:
                nc[b] += 1
    return nc


def pair_kn(O, floor, wall):
    for i in O.interactions:
        if i.isReal and (floor in (i.id1, i.id2)) == wall:
            return [i.phys.kn, i.phys.ks]
    return None


def yade_version():
    try:
        import yade.config
        return yade.config.version
    except Exception:
        return None


# ------------------------------------------------------------------------------------- driver side
def run(dim, n, law, steps, dt):
    exe = shutil.which("yade")
    if exe is None:
        raise SystemExit("yade not found: bash benchmarks/peers/setup_yade.sh (benchmarks/peers/README.md)")
    work = tempfile.mkdtemp(prefix="sphdem-yade-")
    out_json = os.path.join(work, "row.json")
    cmd = [exe, "-n", "-x", "-j1", os.path.abspath(__file__), "--inner", "--dim", str(dim), "--n", str(n),
           "--law", law, "--steps", str(steps), "--json", out_json] + (["--dt", repr(dt)] if dt else [])
    tic = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=work,
                         env=dict(os.environ, OMP_NUM_THREADS="1", DISPLAY=""))
    if out.returncode != 0 or not os.path.exists(out_json):
        raise RuntimeError(" ".join(cmd) + "\n" + out.stdout[-3000:] + out.stderr[-3000:])
    row = json.load(open(out_json))
    row["wall_total_s"] = time.perf_counter() - tic
    row["command"] = " ".join(cmd)
    shutil.rmtree(work, ignore_errors=True)
    return row


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--inner", action="store_true", help="(run by YADE) build and time one pile")
    p.add_argument("--dim", type=int, default=3)
    p.add_argument("--n", type=int, default=10000)
    p.add_argument("--law", default="frict", choices=["frict", "viscel"])
    p.add_argument("--json")
    p.add_argument("--dims", type=int, nargs="+", default=[3, 2])
    p.add_argument("--sizes", type=int, nargs="+", default=[10000, 100000])
    p.add_argument("--laws", nargs="+", default=["frict", "viscel"], choices=["frict", "viscel"])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--dt", type=float, default=None, help="time step [s] (default: sphdem's formula)")
    p.add_argument("--out", default=os.path.join(RES, "peer_yade"))
    a = p.parse_args()
    if a.inner:
        return inner(a)
    rows = []
    for dim in a.dims:
        for n in a.sizes:
            for law in a.laws:
                r = run(dim, n, law, a.steps, a.dt)
                rows.append(r)
                print(f"YADE {r['yade_version']} {dim}D {r['particles']:>7d} particles, law {law}, 1 thread: "
                      f"{r['ns_per_particle_step']:7.1f} ns/particle-step ({r['contacts_per_particle']:.1f} contacts "
                      f"per particle, dt {r['dt']:.3g} s, build {r['build_s']:.1f} s)", flush=True)
    lines = ["| dim | particles | law | YADE ns/particle-step (1 thread) | contacts/particle | dt [s] |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['dim']}D | {r['particles']} | {r['law']} | {r['ns_per_particle_step']:.0f} | "
              f"{r['contacts_per_particle']:.1f} | {r['dt']:.3g} |" for r in rows]
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out + ".json", "w") as fh:
        json.dump(rows, fh, indent=2)
    with open(a.out + ".md", "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
