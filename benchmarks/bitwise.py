"""Trajectories of every shipped case, this tree against an earlier commit, bit for bit.

A refactor that must not change the physics (issue "One run built from parts") is checked here:
each case in cases/ runs for 300 steps (the time its 300th SPH step reaches at the baseline; 300
DEM steps for DEM-only scenes, times in STEP_300 below) in a git worktree of the baseline commit and
in this tree, and every array of the final frame and of the final checkpoint, its time and step, and every CSV series (fluid, boundary and
DEM positions, velocities, densities, bonds, contact springs...) must be equal to the last bit.

    .venv/bin/python benchmarks/bitwise.py [--against REV] [CASE ...]

Prints one row per case and writes benchmarks/results/bitwise.md; exit 1 if any case differs.
Both trees compile their own numba caches (the first run is slow: ~5 min on 2 cores).
"""
import argparse
import glob
import os
import subprocess
import sys
import tempfile

import h5py
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASELINE = "d638db0"      # the last commit before the run was rebuilt from parts

# cases whose trajectories a later, deliberate physics change altered: reported, not failed (the
# other cases must still be identical); each names the change
CHANGED_ON_PURPOSE = {
    "dry_collapse_2d": "reference DEM start state: no shear dashpot on a contact with no spring yet, and touching "
                       "pairs in the critical-step bound (the case's dt changed with it)",
    "dry_collapse_3d": "as dry_collapse_2d",
    "elastic_gate_2d": "the case's domain reaches 0.6 m (was 0.3 m; a splash particle left over the top in an "
                       "ensemble member): the cell grid, and so the order of the pair sums, changed (round-off: after "
                       "300 steps bond stresses differ by <= 1.1e-7 Pa, boundary pressures by <= 1.6e-7 Pa)",
    "fpsi_failure_2d": "the case's sound speed: fluid.max_velocity 3 m/s (c_s 30 m/s), the speed its squeeze jets "
                       "reach (docs/validation.md, Robustness)",
}

# t after 300 steps at BASELINE (fluid and coupled: adaptive SPH steps; DEM-only: 300 x dem dt)
STEP_300 = {
    "cantilever_2d": 0.002288480804731561, "cantilever_3d": 0.0014059918686803595,
    "dam_break_2d": 0.006546427482927604, "dam_break_3d": 0.013060674360912397,
    "dry_collapse_2d": 0.00011362646436105946, "dry_collapse_3d": 9.035502295619951e-05,
    "elastic_gate_2d": 0.0041439360591027504, "fpsi_failure_2d": 0.0073215932411883995,
    "gate_failure_2d": 0.007325581889505415, "impact_2d": 0.0007653061224489796,
    "packed_bed_2d": 0.00487469204667196, "poiseuille_2d": 0.10140000000000045,
    "sedimentation_2d": 0.009529177980144389, "sedimentation_3d": 0.038883740088033136,
    "static_tank_2d": 0.017397802560380562, "tension_block_2d": 0.0007628249952323439,
    "two_phase_dam_break_2d": 0.007254297658029607, "two_phase_dam_break_3d": 0.012115025554798459,
}


def run_case(tree, case, out):
    end = STEP_300[case]
    cmd = [sys.executable, "-m", "coupler.cli", "run", os.path.join(tree, "cases", case + ".yaml"), "--quiet",
           "--out", out, "--overwrite", "--set", f"time.end={end!r}", "--set", "output.progress=false"]
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{case} in {tree}: exit {proc.returncode}: {proc.stderr.strip()[-400:]}")


def arrays(path):
    """{dataset path: array} of an HDF5 file (attributes left out: they hold the git revision)."""
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda k, v: out.__setitem__(k, v[()]) if isinstance(v, h5py.Dataset) else None)
    return out


def scalars(path):
    import json
    with h5py.File(path, "r") as f:
        return json.loads(f.attrs["scalars"])


def final_files(out):
    frames = sorted(glob.glob(os.path.join(out, "frames", "frame_*.h5")))
    latest = open(os.path.join(out, "checkpoints", "latest")).read().strip()
    return frames[-1], os.path.join(out, "checkpoints", latest)


def compare(a, b):
    """(number of arrays compared, list of differences) between two {name: array} maps."""
    diffs = []
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            diffs.append(f"{k}: only in {'baseline' if k in a else 'this tree'}")
            continue
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.shape != y.shape:
            diffs.append(f"{k}: shape {x.shape} vs {y.shape}")
        elif x.dtype.kind == "f":
            if not np.array_equal(x, y, equal_nan=True):
                d = np.abs(x - y)
                diffs.append(f"{k}: {int((x != y).sum())} values differ, max |diff| {np.nanmax(d):.3g}")
        elif not np.array_equal(x, y):
            diffs.append(f"{k}: {int((x != y).sum())} values differ")
    return len(set(a) & set(b)), diffs


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="*")
    ap.add_argument("--against", default=BASELINE)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "bitwise"))
    ap.add_argument("--results", default=os.path.join(ROOT, "benchmarks", "results"),
                    help="folder of bitwise.md (default benchmarks/results)")
    args = ap.parse_args(argv)
    cases = args.cases or sorted(STEP_300)
    work = tempfile.mkdtemp(prefix="sphdem-bitwise-")
    base = os.path.join(work, "baseline")
    subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", base, args.against], check=True,
                   capture_output=True)
    rows, failed = [], 0
    try:
        for case in cases:
            a_out = os.path.join(args.out, "baseline", case)
            b_out = os.path.join(args.out, "tree", case)
            run_case(base, case, a_out)
            run_case(ROOT, case, b_out)
            (fa, ca), (fb, cb) = final_files(a_out), final_files(b_out)
            n1, d1 = compare(arrays(fa), arrays(fb))
            n2, d2 = compare({k: v for k, v in arrays(ca).items() if k != "scene"},
                             {k: v for k, v in arrays(cb).items() if k != "scene"})
            d3 = [f"{os.path.basename(f)}: text differs" for f in sorted(glob.glob(os.path.join(a_out, "*.csv")))
                  if open(f).read() != open(os.path.join(b_out, os.path.basename(f))).read()] + \
                [f"{os.path.basename(f)}: only in this tree" for f in sorted(glob.glob(os.path.join(b_out, "*.csv")))
                 if not os.path.exists(os.path.join(a_out, os.path.basename(f)))]
            d2 += [f"checkpoint {k}: {ta[k]} vs {tb[k]}" for ta, tb in [(scalars(ca), scalars(cb))]
                   for k in ("t", "step") if ta.get(k) != tb.get(k)]
            ok = not d1 and not d2 and not d3
            d2 += d3
            expected = case in CHANGED_ON_PURPOSE and args.against == BASELINE
            failed += not ok and not expected
            verdict = ("identical" if ok else f"differs, on purpose ({CHANGED_ON_PURPOSE[case]})" if expected
                       else "**differs**: " + "; ".join((d1 + d2)[:4]))
            row = f"| {case} | {STEP_300[case]:.6g} s | {n1} | {n2} | {verdict} |"
            print(row, flush=True)
            rows.append(row)
    finally:
        subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", base], capture_output=True)
    os.makedirs(args.results, exist_ok=True)
    with open(os.path.join(args.results, "bitwise.md"), "w") as fh:
        fh.write(f"# Every case after 300 steps, this tree against {args.against} (benchmarks/bitwise.py)\n\n"
                 "| case | t | frame arrays | checkpoint arrays | result |\n|---|---|---|---|---|\n"
                 + "\n".join(rows) + "\n")
    print(f"{len(cases) - failed} of {len(cases)} cases identical to {args.against} or changed on purpose")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
