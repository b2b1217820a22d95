"""`sphdem validate` (`make validate`): every paper case (PAPER.md §7) run whole at its validated
resolution, and the section of docs/validation.md that shows them regenerated from those runs.

Each case runs as a `sphdem run` subprocess (the case file as committed) on the given threads.
Its section holds the setup (particles, spacing, steps), the plot against its reference (the
run's own report plot, copied to docs/validation/<case>.png; the static tank's probes and the
impact's momentum are plotted here), the figures of its report (the error against the
reference), the run time, the commit, and what the paper compared with.  The section lies
between the markers BEGIN and END in docs/validation.md; the rest of that file (how each
figure was investigated, the ensembles) is written by hand and left as it is, but for the sweeps'
tables, which `make docs` writes from benchmarks/results/accuracy/ (coupler/studies/sweep_tables.py).
Nothing of the section is typed in by hand: rerun `make validate` and it changes with the code.
"""
import datetime
import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np

from coupler.reports.coupled import read_csv
from coupler.studies.runs import sphdem_run

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BEGIN = "<!-- make validate: the section below is written by coupler/studies/validate.py; do not edit it -->"
END = "<!-- make validate: end of the generated section -->"

# (case file, the paper's case, what the paper compared with: PAPER.md §7)
CASES = (
    ("dam_break_2d", "SPH dam break", "the surge front against Martin & Moyce (1952), column height 2 × width"),
    ("static_tank_2d", "static tank", "hydrostatic pressure ρ g (H − y), particle order after settling"),
    ("cantilever_2d", "cantilever beam", "Euler–Bernoulli δ = F L³ / (3 E I)"),
    ("dry_collapse_2d", "dry dam break", "snapshots at 0, 0.1, 0.3, 0.5 s (Zhang et al. 2009)"),
    ("impact_2d", "low-velocity impact", "momentum balance, no penetration, plausible rebound"),
    ("elastic_gate_2d", "elastic gate", "free-end displacement against time (Antoci et al. 2007)"),
    ("gate_failure_2d", "gate failure", "failure time and pattern"),
    ("sedimentation_2d", "single particle sedimentation", "settling velocity against time; the drag law's terminal velocity"),
    ("two_phase_dam_break_2d", "two-phase dam break", "front Z* against T* (Sun et al. 2013; the paper's Fig. 13 reaches Z* ≈ 4 at T* ≈ 4)"),
    ("fpsi_failure_2d", "FPSI with failure", "deformation, crack initiation near the base, debris motion (bond tensile strength 4.0e4 Pa; 2.0e4 Pa in `make demo`)"),
)


def commit():
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True).stdout.strip()
        return rev + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def static_tank_plot(run_dir, png):
    """The wall probes' pressure against ρ g d and the level gauge against H (probes.csv); returns
    the time-averaged errors over the second half of the run."""
    import yaml

    from coupler.reports.dem import _plt
    with open(os.path.join(run_dir, "scene.resolved.yaml")) as fh:
        sc = yaml.safe_load(fh)
    rho = sc["fluid"]["density"]
    g = 9.81 if sc["gravity"] is None else float(np.linalg.norm(sc["gravity"]))   # None: the default
    depth = sc["fluid_blocks"][0]["max"][1] - sc["fluid_blocks"][0]["min"][1]
    data = read_csv(os.path.join(run_dir, "probes.csv"))
    t = data["time_s"]
    late = t >= 0.5 * t.max()
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    errors = {}
    for p in sc["probes"]:
        if p["type"] != "pressure":
            continue
        d = depth - p["point"][1]
        col = f"pressure_{p['name']}_Pa"
        ax.plot(t, data[col] / (rho * g * d), label=f"{p['name']} (depth {d:g} m)")
        errors[p["name"]] = float(np.mean(data[col][late]) / (rho * g * d) - 1.0)
    ax.axhline(1.0, color="k", ls="--", label="ρ g d")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("p / (ρ g d)")
    ax.set_ylim(0.8, 1.2)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return errors


def impact_plot(run_dir, png):
    """The DEM's total momentum against time (dem_series.csv): no gravity, no walls, so it holds."""
    from coupler.reports.dem import _plt
    data = read_csv(os.path.join(run_dir, "dem_series.csv"))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for a in ("x", "y"):
        ax.plot(data["time_s"], data[f"momentum_{a}_Ns"], label=f"total momentum {a} [N s / m]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    p = np.vstack([data["momentum_x_Ns"], data["momentum_y_Ns"]]).T
    return {"momentum_change_over_initial": float(np.abs(p - p[0]).max() / max(np.linalg.norm(p[0]), 1e-300))}


def run_case(case, out, threads, python=sys.executable):
    """One case whole; (summary, the figures' lines, the plot's path in out)."""
    from coupler.reports import describe
    run_dir = os.path.join(out, case)
    sm = sphdem_run(os.path.join(ROOT, "cases", f"{case}.yaml"), run_dir, [], threads, case, python)
    rep = sm.get("report") or {}
    # the report's own lines, without the paths of its files (the section shows the plot)
    text = re.sub(r";?\s*plots?:?\s+\S+\.(?:png|pdf|svg)", "", describe(rep)) if rep else ""
    lines = [line.strip() for line in text.split("\n") if line.strip() and not line.strip().startswith(("plot", "output"))]
    png = os.path.join(run_dir, f"{case}_validation.png")
    if case == "static_tank_2d":
        errs = static_tank_plot(run_dir, png)
        lines.append("wall pressure over the second half of the run against ρ g d: "
                     + ", ".join(f"{k} {100 * v:+.2f}%" for k, v in errs.items()))
    elif case == "impact_2d":
        errs = impact_plot(run_dir, png)
        b = sm.get("bond_breaks", {})
        lines.append(f"total momentum: largest change {errs['momentum_change_over_initial']:.1e} of the initial; "
                     f"bond breaks {b.get('tension', 0)} tension, {b.get('shear', 0)} shear")
    else:
        png = rep.get("plot")
    return sm, lines, png


def section(results, threads, when, rev):
    """The generated markdown section (between BEGIN and END)."""
    out = [BEGIN, "", "## The paper's cases, as `make validate` last ran them", "",
           f"Run {when} at commit {rev}, each case whole as committed in cases/, on {threads} thread(s) of "
           f"this machine; the figures come from each run's report (coupler/reports/). "
           "Regenerate with `make validate`.", "",
           "| case | paper's case | particles | steps | wall | status |", "|---|---|---|---|---|---|"]
    for case, paper, _, sm, _, _ in results:
        parts = ", ".join(f"{n} {k}" for k, n in sm["particles"].items())
        out.append(f"| {case} | {paper} | {parts} | {sm['steps']} | {sm['wall_seconds']:.1f} s | {sm['status']} |")
    for case, paper, compare, sm, lines, png in results:
        out += ["", f"### {case} ({paper})", "",
                f"The paper compares with: {compare}.", "",
                f"- run: {sm['steps']} steps to t = {sm['time']:g} s, {sm['wall_seconds']:.1f} s "
                f"({sm['ns_per_particle_step']:.0f} ns per particle-step), status {sm['status']}"]
        out += [f"- {line}" for line in lines]
        if png:
            out += ["", f"![{case}](validation/{case}.png)"]
    out += ["", END]
    return "\n".join(out)


def validate(out, docs, threads=2, cases=None, log=print, python=sys.executable):
    """Run the cases into out/, copy their plots to <docs>/validation/ and rewrite the generated
    section of <docs>/validation.md.  Returns the results."""
    os.makedirs(out, exist_ok=True)
    figs = os.path.join(docs, "validation")
    os.makedirs(figs, exist_ok=True)
    results = []
    for case, paper, compare in CASES:
        if cases and case not in cases:
            continue
        sm, lines, png = run_case(case, out, threads, python)
        if png and os.path.exists(png):
            shutil.copyfile(png, os.path.join(figs, f"{case}.png"))
        log(f"{case}: {sm['status']} in {sm['wall_seconds']:.1f} s; " + "; ".join(lines))
        results.append((case, paper, compare, sm, lines, png))
    text = section(results, threads, datetime.date.today().isoformat(), commit())
    path = os.path.join(docs, "validation.md")
    old = open(path).read() if os.path.exists(path) else ""
    if BEGIN in old and END in old:
        head, rest = old.split(BEGIN, 1)
        new = head + text + rest.split(END, 1)[1]
    else:                                   # the first time: after the title line
        first, _, rest = old.partition("\n")
        new = first + "\n\n" + text + "\n" + rest
    with open(path, "w") as fh:
        fh.write(new)
    with open(os.path.join(out, "validation.json"), "w") as fh:
        json.dump([{"case": c, "summary": sm, "lines": lines} for c, _, _, sm, lines, _ in results], fh, indent=2,
                  default=str)
    return results
