"""`make bench`: every benchmark, one table each, results in benchmarks/results/.

1. SPH throughput on the 2D dam break (benchmarks/sph_throughput.py): ~20k/80k/300k particles,
   1 and 2 threads, ns per particle-step, pair interactions/s, RSS, cold start.
2. PySPH's own 2D dam break at the same particle count (~20k), 1 and 2 threads
   (benchmarks/peers/), and the ratio of ns per particle-step.
3. Dam-break accuracy vs cost: front error against Martin & Moyce (n² = 2) and Koshizuka & Oka at
   a/dx = 20, 40, 80 (benchmarks/dam_break_accuracy.py).
4. Reference DEM throughput on a resting pile, 2D and 3D, ~10k and ~100k particles
   (benchmarks/dem_throughput.py), and LIGGGHTS 3.8 on the same 3D pile
   (benchmarks/peers/liggghts_pile.py; YADE is still to come).

Set SPHDEM_BENCH_SKIP_PEERS=1 to skip PySPH (its first build takes several minutes);
`--skip-throughput` reuses benchmarks/results/sph_throughput.json.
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


def main():
    os.makedirs(RES, exist_ok=True)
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
    run([sys.executable, os.path.join(HERE, "dem_throughput.py")], check=True)
    if os.environ.get("SPHDEM_BENCH_SKIP_PEERS") != "1":
        run(["bash", os.path.join(HERE, "peers", "setup_liggghts.sh")], check=True)
        run([sys.executable, os.path.join(HERE, "peers", "liggghts_pile.py")], check=True)


if __name__ == "__main__":
    main()
