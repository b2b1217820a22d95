"""Run time against error (`make bench`): `sphdem bench accuracy dam_break_2d static_tank_2d
poiseuille_2d sedimentation_2d cantilever_2d packed_bed_2d restitution_2d two_phase_dam_break_2d
elastic_gate_2d fpsi_failure_2d fpsi_failure_2d_weak gate_failure_2d`
with its outputs in benchmarks/results/accuracy/<case>/ (CSV, PNG
with the Pareto front, markdown; coupler/studies/accuracy.py says what is swept and which norms).  The dam
break's plot has PySPH's runs on it when its venv is here (run_all.py installs it first).  About 2 h 40 min
(the elastic gate's sweep ~30 min of it, the packed bed's ~12 min, the two-phase dam break's
~5 min; the three ensemble sweeps of the chaotic cases ~70 min, their members two at a time on
both cores).

    python benchmarks/dam_break_accuracy.py [--levels 20 40 80]   (--levels: the dam break only)
"""
import argparse
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--levels", type=int, nargs="+", default=[20, 40, 80], help="a / dx, each twice the one before")
    args = p.parse_args()
    out = os.path.join(HERE, "results", "accuracy")
    cmd = [sys.executable, "-m", "coupler.cli", "bench", "accuracy", "dam_break_2d", "--out", out,
           "--levels", *map(str, args.levels)]
    code = subprocess.run(cmd, cwd=ROOT).returncode
    if code == 0:
        code = subprocess.run([sys.executable, "-m", "coupler.cli", "bench", "accuracy", "static_tank_2d",
                               "poiseuille_2d", "sedimentation_2d", "cantilever_2d", "packed_bed_2d",
                               "restitution_2d", "two_phase_dam_break_2d", "elastic_gate_2d",
                               "fpsi_failure_2d", "fpsi_failure_2d_weak", "gate_failure_2d", "--out", out], cwd=ROOT).returncode
    if code == 0:                 # the sweeps' tables in docs/validation.md from these results
        code = subprocess.run([sys.executable, "-m", "coupler.studies.sweep_tables",
                               os.path.join(ROOT, "docs", "validation.md")], cwd=ROOT).returncode
    sys.exit(code)


if __name__ == "__main__":
    main()
