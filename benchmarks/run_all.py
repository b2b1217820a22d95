"""`make bench`: every benchmark, one table each, results in benchmarks/results/.

1. SPH throughput on the 2D dam break (benchmarks/sph_throughput.py): ~20k/80k/300k particles,
   1 and 2 threads, ns per particle-step, pair interactions/s, RSS, cold start.
2. PySPH's own 2D dam break at the same particle count (~20k), 1 and 2 threads
   (benchmarks/peers/), and the ratio of ns per particle-step.
3. Run time against error (`sphdem bench accuracy`, benchmarks/dam_break_accuracy.py): the dam
   break at a/dx = 20, 40, 80 and the cost knobs, the front against Martin & Moyce (n² = 2),
   Koshizuka & Oka and the Richardson-converged front; the static tank's probes against
   hydrostatics, Poiseuille flow against its exact profile, the settling disc, the cantilever,
   the packed bed, the restitution of two discs, the two-phase dam break and the elastic gate; the Pareto fronts;
   benchmarks/results/accuracy/.
3b. The run-time estimate (benchmarks/run_time_estimate.py): `sphdem bench costs` (this
   machine's stage costs, benchmarks/results/stage_costs/), the cases run whole against
   `sphdem check`'s estimate, the quality presets against their stated error and time;
   benchmarks/results/run_time_estimate.{md,json}.
4. Reference DEM throughput on the resting pile, 2D and 3D, ~10k and ~100k particles, and a
   bonded 2D beam (~10k / ~100k discs, steps/s) (benchmarks/dem_throughput.py).
5. DEM peers on the same pile, run natively on one core / thread: LIGGGHTS 3.8 (3D;
   benchmarks/peers/liggghts_pile.py, its own input file, Hooke contact) and YADE 2023.02a
   (2D and 3D; benchmarks/peers/yade_pile.py, its own script run by `yade -n -x -j1`), each
   installed from the Debian packages by benchmarks/peers/setup_liggghts.sh / setup_yade.sh
   (apt, root or sudo).  The combined table benchmarks/results/dem_peers.{md,json} gives
   ns/particle-step of sphdem (1 thread), LIGGGHTS and YADE and the ratios peer / sphdem.
6. Coupled runs (benchmarks/coupled_throughput.py): every fluid + DEM case in cases/, 1 and 2
   threads: particles (fluid, boundary, DEM), ns/particle-step, the share of the step in the
   coupling stages (incl. the DEM) and the largest stages; the fluid-only dam break through the
   driver vs the SPH solver alone (interleaved, median ratio); benchmarks/results/coupled_throughput.{md,json}.

7. The DEM engines behind sphdem's adapter in the same run (benchmarks/engines_in_sphdem.py): a
   dry collapse and a coupled case on the reference engine and on YADE, and YADE's per-particle
   exchange cost; benchmarks/results/engines_in_sphdem.{md,json}.

8. MPI scaling of the distributed fluid (benchmarks/mpi_scaling.py): strong scaling 1 -> 2 ranks of
   the 2D dam break at ~300k and the 3D dam break at ~1M fluid particles, against 1 rank at 1 and
   2 threads; weak scaling at ~75k per rank on 1, 2 and 4 (oversubscribed) ranks; halo sizes,
   bytes sent per step per rank, peak memory per rank; benchmarks/results/mpi_scaling.{md,json}.

Set SPHDEM_BENCH_SKIP_PEERS=1 to skip the peers (PySPH, LIGGGHTS, YADE; PySPH's first build
takes several minutes); `--skip-throughput` reuses benchmarks/results/sph_throughput.json;
`--dem-peers-table` only rebuilds dem_peers.{md,json} from the JSON already in results/.
"""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RES = os.path.join(HERE, "results")


def run(cmd, **kw):
    print("+", " ".join(cmd), flush=True)
    return subprocess.run(cmd, cwd=ROOT, **kw)


def dem_peer_table():
    """benchmarks/results/dem_peers.{md,json}: for each dim and size of the pile, ns/particle-step
    of sphdem (1 thread), LIGGGHTS (1 core) and YADE (1 thread, both contact laws) and the ratios
    peer / sphdem (> 1: sphdem is faster), from the JSON the three benchmarks wrote."""
    def load(name):
        path = os.path.join(RES, name)
        return json.load(open(path)) if os.path.exists(path) else []
    ours = [r for r in load("dem_throughput.json") if r.get("case", "pile") == "pile" and r["threads"] == 1]
    lig = {(3, r["particles"]): r for r in load("peer_liggghts.json")}
    yade = {(r["dim"], r["particles"], r["law"]): r for r in load("peer_yade.json")}
    rows = []
    for o in sorted(ours, key=lambda r: (r["dim"], r["particles"])):
        key = (o["dim"], o["particles"])
        row = {"dim": o["dim"], "particles": o["particles"],
               "sphdem": {k: o.get(k) for k in ("ns_per_particle_step", "contacts_per_particle", "dt")}}
        for name, peer in (("liggghts", lig.get(key)), ("yade_frict", yade.get(key + ("frict",))),
                           ("yade_viscel", yade.get(key + ("viscel",)))):
            if peer:
                row[name] = {k: peer.get(k) for k in ("ns_per_particle_step", "contacts_per_particle", "dt")}
                row[name]["ratio_to_sphdem"] = peer["ns_per_particle_step"] / o["ns_per_particle_step"]
        rows.append(row)

    def cell(row, name):
        p = row.get(name)
        if not p:
            return "- | -"
        c = p["contacts_per_particle"]
        return f"{p['ns_per_particle_step']:.0f} ({c:.1f}) | {p['ratio_to_sphdem']:.2f}" if c is not None else \
            f"{p['ns_per_particle_step']:.0f} | {p['ratio_to_sphdem']:.2f}"
    lines = ["ns per particle-step on one core (contacts per particle, mean over the timed blocks); "
             "ratio = peer / sphdem (> 1: sphdem is faster).  YADE frict: Cundall-Strack law with local damping 0.3; "
             "YADE viscel: linear spring-dashpot (sphdem's law).  benchmarks/peers/README.md.", "",
             "| dim | particles | sphdem (1 thread) | LIGGGHTS (1 core) | LIGGGHTS / sphdem | YADE frict (1 thread) | "
             "YADE frict / sphdem | YADE viscel (1 thread) | YADE viscel / sphdem |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s = r["sphdem"]
        lines.append(f"| {r['dim']}D | {r['particles']} | {s['ns_per_particle_step']:.0f} ({s['contacts_per_particle']:.1f}) | "
                     f"{cell(r, 'liggghts')} | {cell(r, 'yade_frict')} | {cell(r, 'yade_viscel')} |")
    with open(os.path.join(RES, "dem_peers.json"), "w") as fh:
        json.dump(rows, fh, indent=2)
    with open(os.path.join(RES, "dem_peers.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


def main():
    os.makedirs(RES, exist_ok=True)
    if "--dem-peers-table" in sys.argv:
        return dem_peer_table()
    if "--skip-throughput" not in sys.argv:
        run([sys.executable, os.path.join(HERE, "sph_throughput.py")], check=True)
    ours = json.load(open(os.path.join(RES, "sph_throughput.json")))
    if os.environ.get("SPHDEM_BENCH_SKIP_PEERS") != "1":
        run(["bash", os.path.join(HERE, "peers", "setup_pysph.sh")], check=True)
        lines = ["| threads | particles (PySPH / sphdem) | PySPH ns/particle-step | sphdem ns/particle-step | "
                 "speed-up |", "|---|---|---|---|---|"]
        for th in (1, 2):
            mine = [r for r in ours["rows"] if r["target_particles"] == 20000 and r["threads"] == th][0]
            out = os.path.join(RES, f"pysph_dam_break_{th}thread.json")
            # t_f = 0.35 s: PySPH 1.0b2's dam break goes unstable near 0.4 s at this resolution
            # (benchmarks/peers/README.md); its per-step cost is stationary before that.
            # --repeat 2 keeps the faster of two runs (host noise), as ours keeps a median block
            run([sys.executable, os.path.join(HERE, "peers", "pysph_dam_break.py"), "--particles",
                 str(mine["particles"]), "--threads", str(th), "--tf", "0.35", "--repeat", "2", "--json", out], check=True)
            peer = json.load(open(out))
            lines.append(f"| {th} | {peer['particles_total']} / {mine['particles']} | {peer['ns_per_particle_step']:.0f} | "
                         f"{mine['ns_per_particle_step']:.0f} | {peer['ns_per_particle_step'] / mine['ns_per_particle_step']:.2f}x |")
        with open(os.path.join(RES, "peer_pysph.md"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
        print("\n".join(lines))
    run([sys.executable, os.path.join(HERE, "dam_break_accuracy.py")], check=True)
    run([sys.executable, os.path.join(HERE, "run_time_estimate.py")])      # exit 1: a preset missed (in its table)
    run([sys.executable, os.path.join(HERE, "dem_throughput.py")], check=True)
    run([sys.executable, os.path.join(HERE, "coupled_throughput.py")], check=True)
    if os.environ.get("SPHDEM_BENCH_SKIP_PEERS") != "1":
        run(["bash", os.path.join(HERE, "peers", "setup_liggghts.sh")], check=True)
        run([sys.executable, os.path.join(HERE, "peers", "liggghts_pile.py")], check=True)
        run(["bash", os.path.join(HERE, "peers", "setup_yade.sh")], check=True)
        # the driver is stdlib only; each pile runs in `yade -n -x -j1` (YADE's own python3.11)
        run([sys.executable, os.path.join(HERE, "peers", "yade_pile.py")], check=True)
        dem_peer_table()
        run([sys.executable, os.path.join(HERE, "engines_in_sphdem.py")], check=True)
    run([sys.executable, os.path.join(HERE, "mpi_scaling.py")], check=True)


if __name__ == "__main__":
    main()
