"""Plots and error figures written after a run (`report.type` in the scene).

dam_break_front: surge front Z* = z/a against T* = t sqrt(2g/a) (a = column width) with the
Martin & Moyce (1952) n² = 2 series and Koshizuka & Oka (1996), and the relative error of the run
at every data point with 1 <= T* <= 3 (interpolating the run's front in time; no time shift).
"""
import json
import math
import os

import numpy as np

# reference data ship with the repository (reference-data/, copied from the project's shared
# folder with their sources in each file's header); SPHDEM_REFERENCE_DATA overrides the folder
_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))   # the checkout
REF_CANDIDATES = [os.environ.get("SPHDEM_REFERENCE_DATA", ""),
                  os.path.join(_ROOT, "reference-data"),
                  os.path.join(_ROOT, "..", "shared", "reference-data")]
MM_N2_2 = ["case1_martin_moyce_n2_2_a1.125in_front_pysph.csv", "case1_martin_moyce_n2_2_a2.25in_front_pysph.csv",
           "case1_martin_moyce_n2_2_front_lethe.csv"]
KO = ["case1_koshizuka_oka_1996_front_pysph.csv"]


def reference_dir():
    for d in REF_CANDIDATES:
        if d and os.path.isfile(os.path.join(d, MM_N2_2[0])):
            return os.path.abspath(d)
    return None


def read_series(name):
    """(x, y) columns of a reference CSV (lines starting with '#' and the column header skipped)."""
    d = reference_dir()
    if d is None:
        raise FileNotFoundError("reference data not found: set SPHDEM_REFERENCE_DATA to the folder holding "
                                f"{MM_N2_2[0]}")
    rows = []
    with open(os.path.join(d, name)) as fh:
        for line in fh:
            parts = line.strip().split(",")
            try:
                rows.append((float(parts[0]), float(parts[1])))
            except (ValueError, IndexError):
                continue
    data = np.array(rows)
    return data[:, 0], data[:, 1]


def front_series(out_dir):
    data = np.loadtxt(os.path.join(out_dir, "front.csv"), delimiter=",", comments="#", skiprows=2, ndmin=2)
    return data[:, 0], data[:, 1]


def front_errors(t, x, a, g, names, t_range=(1.0, 3.0)):
    """Relative errors (Z_run - Z_ref)/Z_ref at every reference point with T* in t_range."""
    T = t * math.sqrt(2.0 * g / a)
    Z = x / a
    rows = []
    for name in names:
        Tr, Zr = read_series(name)
        for tr, zr in zip(Tr, Zr):
            if t_range[0] <= tr <= t_range[1] and tr <= T.max():
                z = float(np.interp(tr, T, Z))
                rows.append({"series": name, "T": float(tr), "Z_ref": float(zr), "Z_run": z, "rel_error": (z - zr) / zr})
    return rows


def dam_break_front(scene, out_dir):
    from coupler.reports.dem import _plt
    plt = _plt()
    a = scene["report"]["column_width"]
    g = 9.81 if scene["gravity"] is None else float(np.linalg.norm(scene["gravity"]))
    t, x = front_series(out_dir)
    rows = front_errors(t, x, a, g, MM_N2_2)
    rows_ko = front_errors(t, x, a, g, KO)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(t * math.sqrt(2 * g / a), x / a, "k-", lw=1.5, label=f"sphdem ({scene['name']}, dx = {scene['sph']['dx']:g} m)")
    for name, mk in zip(MM_N2_2 + KO, "os^d"):
        Tr, Zr = read_series(name)
        ax.plot(Tr, Zr, mk, mfc="none", label=name.replace("case1_", "").replace(".csv", ""))
    ax.axvspan(1, 3, color="0.9", zorder=0, label="checked range 1 <= T* <= 3")
    ax.set_xlabel("T* = t sqrt(2g/a)")
    ax.set_ylabel("Z* = z/a")
    ax.set_xlim(0, max(4.0, float((t * math.sqrt(2 * g / a)).max())))
    ax.set_ylim(0.8, 1.15 * float((x / a).max()) + 0.2)
    ax.legend(fontsize=7)
    ax.set_title("Dam break surge front vs Martin & Moyce (1952), n² = 2")
    fig.tight_layout()
    png = os.path.join(out_dir, "front.png")
    fig.savefig(png, dpi=120)
    plt.close(fig)
    err = [abs(r["rel_error"]) for r in rows]
    rep = {"type": "dam_break_front", "plot": png, "points": rows, "points_koshizuka_oka": rows_ko,
           "max_abs_rel_error": max(err) if err else None, "mean_abs_rel_error": float(np.mean(err)) if err else None,
           "mean_signed_rel_error": float(np.mean([r["rel_error"] for r in rows])) if rows else None,
           "max_abs_rel_error_koshizuka_oka": max((abs(r["rel_error"]) for r in rows_ko), default=None)}
    with open(os.path.join(out_dir, "front_errors.json"), "w") as fh:
        json.dump(rep, fh, indent=2)
    return rep


def describe(rep):
    if rep["type"] == "dam_break_front":
        if rep["max_abs_rel_error"] is None:
            return f"front plot: {rep['plot']} (run too short to compare with 1 <= T* <= 3)"
        return (f"front vs Martin & Moyce n²=2, 1 <= T* <= 3: max |error| {100 * rep['max_abs_rel_error']:.1f}%, "
                f"mean {100 * rep['mean_signed_rel_error']:+.1f}% ({len(rep['points'])} points); plot: {rep['plot']}")
    return ""

