"""`sphdem compare RUN_DIR ...`: runs of one scene side by side — broken bonds over time, first
break, break counts and the front, from each run's coupling_series.csv, breaks.csv and
summary.json (e.g. the FPSI case at its two bond strengths, `make demo`)."""
import json
import math
import os

from coupler.reports.coupled import read_breaks, read_series
from coupler.reports.dem import _plt, _save


def compare_runs(out_dirs, png):
    """One figure (broken bonds vs time per run) and a table of the figures per run; returns the
    rows as dicts."""
    rows = []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for d in out_dirs:
        s = read_series(d)
        with open(os.path.join(d, "scene.resolved.yaml")) as fh:
            import yaml
            scene = yaml.safe_load(fh)
        st = scene["dem_structures"][0] if scene.get("dem_structures") else None
        label = os.path.basename(os.path.normpath(d))
        if st:
            label += f" (sigma_c {st['tensile_strength']:g} Pa, tau_c {st['shear_strength']:g} Pa)"
        broken = s["breaks_tension"] + s["breaks_shear"]
        ax.plot(s["time_s"], broken, label=label)
        b = read_breaks(d)
        summary = json.load(open(os.path.join(d, "summary.json")))
        rows.append({"run": d, "label": label, "first_break_s": b[0]["time_s"] if b else math.nan,
                     "breaks": len(b), "breaks_tension": sum(x["mode"] == "tension" for x in b),
                     "breaks_shear": sum(x["mode"] == "shear" for x in b), "status": summary["status"],
                     "time_s": summary["time"], "fluid_front_m": float(s["fluid_front_x_m"][-1])})
    ax.set_xlabel("t [s]")
    ax.set_ylabel("broken bonds (cumulative)")
    ax.legend(fontsize=8)
    ax.set_title("broken bonds over time")
    _save(plt, fig, png)
    return rows


def describe(rows, png):
    lines = [f"{'run':<50} {'first break [s]':>15} {'breaks':>7} {'tension':>8} {'shear':>6}"]
    for r in rows:
        lines.append(f"{r['label'][:50]:<50} {r['first_break_s']:>15.4g} {r['breaks']:>7d} {r['breaks_tension']:>8d} "
                     f"{r['breaks_shear']:>6d}")
    lines.append(f"plot: {png}")
    return "\n".join(lines)
