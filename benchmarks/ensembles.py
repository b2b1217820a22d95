"""Every case in cases/ as an ensemble (`sphdem ensemble`): completed K of N, the ρ/ρ0 range over
all members against the density band, and the largest |v|/c_s.  Writes
benchmarks/results/ensembles.md and .json (one row per case, appended as each case finishes, so a
long sweep can be stopped and its rows kept).

    .venv/bin/python benchmarks/ensembles.py [--members 8] [--jobs 2] [CASE.yaml ...]

The issue's criterion: 8 of 8 members complete with a margin of at least 0.05 in ρ/ρ0 inside the
band (default [0.8, 1.2]).
"""
import argparse
import glob
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "benchmarks", "results")
MARGIN = 0.05


def run_case(path, members, jobs, out):
    name = os.path.splitext(os.path.basename(path))[0]
    d = os.path.join(out, name)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "coupler.cli", "ensemble", path, "--members", str(members),
                           "--out", d, "--jobs", str(jobs)], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    row = {"case": name, "wall_s": wall, "exit": proc.returncode}
    path_json = os.path.join(d, "ensemble.json")
    if not os.path.exists(path_json):
        row["error"] = (proc.stderr.strip().splitlines() or ["no ensemble.json"])[-1]
        return row
    data = json.load(open(path_json))
    rows = data["members"]
    sys.path.insert(0, ROOT)
    from coupler.scene.load import load_scene
    band = load_scene(path)["stability"]["density_band"]
    lo = [r["extremes"].get("rho_min") for r in rows if r["extremes"].get("rho_min") is not None]
    hi = [r["extremes"].get("rho_max") for r in rows if r["extremes"].get("rho_max") is not None]
    sp = [r["extremes"].get("speed_over_c_max") for r in rows if r["extremes"].get("speed_over_c_max") is not None]
    row.update(members=len(rows), completed=sum(r["status"] == "completed" for r in rows),
               failures=[f"member {r['member']}: {r['failure']['reason']} at t = {r['failure']['time']:.4g} s"
                         for r in rows if r.get("failure")],
               excluded=sum(r.get("excluded", 0) for r in rows),
               rho_min=min(lo) if lo else None, rho_max=max(hi) if hi else None,
               speed_over_c_max=max(sp) if sp else None, band=band)
    row["margin_met"] = (row["rho_min"] is None or
                         (row["rho_min"] >= band[0] + MARGIN and row["rho_max"] <= band[1] - MARGIN))
    return row


def markdown(rows):
    lines = ["| case | completed | ρ/ρ0 min..max (all members) | margin 0.05 | max \\|v\\|/c_s | excluded | failures "
             "| wall |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['case']} | error: {r['error']} | | | | | | {r['wall_s']:.0f} s |")
            continue
        rho = f"{r['rho_min']:.4f}..{r['rho_max']:.3f}" if r["rho_min"] is not None else "— (no fluid)"
        sp = f"{r['speed_over_c_max']:.3f}" if r["speed_over_c_max"] is not None else "—"
        lines.append(f"| {r['case']} | {r['completed']} of {r['members']} | {rho} | "
                     f"{'yes' if r['margin_met'] else '**no**'} | {sp} | {r['excluded']} | "
                     f"{'; '.join(r['failures']) or '—'} | {r['wall_s']:.0f} s |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="*")
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "ensembles"))
    args = ap.parse_args()
    cases = args.cases or sorted(glob.glob(os.path.join(ROOT, "cases", "*.yaml")))
    os.makedirs(RESULTS, exist_ok=True)
    saved = os.path.join(RESULTS, "ensembles.json")
    rows = json.load(open(saved)) if os.path.exists(saved) else []     # rows of earlier sweeps are kept
    for c in cases:
        row = run_case(os.path.abspath(c), args.members, args.jobs, args.out)
        rows = [r for r in rows if r["case"] != row["case"]] + [row]
        rows.sort(key=lambda r: r["case"])
        print(markdown([row]).splitlines()[-1], flush=True)
        with open(os.path.join(RESULTS, "ensembles.json"), "w") as fh:
            json.dump(rows, fh, indent=2)
        with open(os.path.join(RESULTS, "ensembles.md"), "w") as fh:
            fh.write(f"# Ensembles of the cases ({args.members} members each; benchmarks/ensembles.py)\n\n"
                     + markdown(rows) + "\n")


if __name__ == "__main__":
    main()
