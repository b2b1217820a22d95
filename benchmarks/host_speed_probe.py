"""Would a host-speed probe taken just before a run make the run-time estimate hold on a host
whose speed drifts?  (docs/validation.md, "Run-time estimate"; tried and not kept.)

Alternates, N times: two short probes of the host's speed (a k-d tree's pair search on 40k fixed
random points, cache-resident; a random gather from a 128 MB array, memory-bound; each the median
of 5 repeats, ~0.05-0.1 s), then one fixed run (the dam break at quality: standard to 0.06 s, one
thread, `sphdem run`).  It prints each probe's correlation with the run's wall time and how many
runs fall within 20% of the median wall time, unscaled and scaled by each probe (what a probe in
`sphdem check` would do).

    python benchmarks/host_speed_probe.py [--iterations 40]
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def kdtree_probe(pts, reps=5):
    from scipy.spatial import cKDTree
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        cKDTree(pts).query_pairs(0.012, output_type="ndarray")
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def gather_probe(big, idx, reps=5):
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        big[idx].sum()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=40)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    pts, big = rng.random((40000, 2)), rng.random(16_000_000)
    idx = rng.integers(0, big.size, 4_000_000)
    out = tempfile.mkdtemp(prefix="sphdem_probe_")
    rows = []
    for k in range(args.iterations):
        p, q = kdtree_probe(pts), gather_probe(big, idx)
        proc = subprocess.run([sys.executable, "-m", "coupler.cli", "--threads", "1", "run",
                               os.path.join(ROOT, "cases", "dam_break_2d.yaml"), "--out", out, "--overwrite",
                               "--set", "quality=standard", "--set", "time.end=0.06", "--set", "output.progress=false",
                               "--set", "report.type=none"], cwd=ROOT, capture_output=True, text=True)
        w = float(re.search(r"wall ([0-9.]+) s", proc.stdout + proc.stderr).group(1))
        rows.append((p, q, w))
        print(f"{k + 1}: kd-tree {1e3 * p:.1f} ms, gather {1e3 * q:.1f} ms, run {w:.2f} s", flush=True)
    p, q, w = (np.array(c) for c in zip(*rows))
    print(f"\nrun wall: median {np.median(w):.2f} s, {w.min():.2f} .. {w.max():.2f} s")
    print(f"within 20% of the median, unscaled: {(abs(w / np.median(w) - 1) < 0.2).sum()} of {w.size}")
    for name, x in (("kd-tree", p), ("gather", q)):
        scaled = np.median(w) * x / np.median(x)
        print(f"{name}: correlation with the wall {np.corrcoef(x, w)[0, 1]:.2f}; scaled by it, within 20%: "
              f"{(abs(w / scaled - 1) < 0.2).sum()} of {w.size}")


if __name__ == "__main__":
    main()
