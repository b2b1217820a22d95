"""PySPH's own 2D dam break as a peer on the dam-break accuracy plot (`sphdem bench accuracy
dam_break_2d`): the same column aspect (height 2a, Martin & Moyce n² = 2), its runs' surge
fronts in the same norms as sphdem's, and their wall time beside sphdem's.

PySPH runs in its own venv (<repo>/.venv-pysph, made by benchmarks/peers/setup_pysph.sh), through
the harness benchmarks/peers/pysph_dam_break.py (PySPH 1.0b2's `pysph.examples.dam_break_2d`,
WCSPH, patched only so that h and m follow --dx; its README says what runs).  Here each spacing
runs once on one thread (the serial build) to t = 0.7 s with its particles written every 100
steps; the front is the largest fluid x less the wall face (half-way between the wall's inner
layer and the first fluid column), Z* = front / a and T* = t sqrt(2 g / a) with a the column's
width from that face to half a spacing beyond its last column.  PySPH's example fills its 1 m x
2 m column with 1/dx + 1 by 2/dx + 1 particles (both ends included), so a = 1 m + dx and the
column is 2 m + dx high (aspect 1.95-1.98 at these spacings, against Martin & Moyce's 2).  The
tank is 4 m long, so Z* stays below 4 (Martin & Moyce reach 3.7 at T* = 3).  0.7 s is T* = 3.10: PySPH's example
goes unstable beyond that at these spacings and below dx = 0.02 m before it (the harness's
README), so the norm's window 1 <= T* <= 3 is covered; sphdem's runs go to T* = 3.24.

The wall time is PySPH's own `Run took` (its solver loop: the steps and an output dump every 100 steps;
sphdem's `wall_seconds` is its stepping loop with its series rows), both on one thread.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HARNESS = os.path.join(ROOT, "benchmarks", "peers", "pysph_dam_break.py")
VENV = os.path.join(ROOT, ".venv-pysph")
SPACINGS = (0.05, 0.04, 0.03, 0.02)     # [m]: a/dx = 20, 25, 33, 50 (1 m column)
END = 0.7                               # [s]
FRONT_EVERY = 100                       # steps between PySPH's output dumps
G = 9.81


def available():
    """Whether PySPH's venv and the harness are here (the venv: benchmarks/peers/setup_pysph.sh)."""
    return os.path.isfile(HARNESS) and os.path.isfile(os.path.join(VENV, "bin", "python"))


def run(dx, out_dir, python=sys.executable):
    """One PySPH run at spacing dx [m] on one thread; the harness's JSON (with 'front')."""
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"pysph_dx_{dx:g}.json")
    proc = subprocess.run([python, HARNESS, "--dx", repr(dx), "--threads", "1", "--tf", repr(END),
                           "--front-every", str(FRONT_EVERY), "--json", path], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"PySPH at dx = {dx:g} m failed (exit {proc.returncode}): {proc.stderr[-1500:]}")
    with open(path) as fh:
        return json.load(fh)


def front(res):
    """(t [s], front [m] from the wall face, column width a [m]) of a harness result."""
    f = res["front"]
    t = np.asarray(f["t"], dtype=float)
    x = np.asarray(f["x_max"], dtype=float) - f["wall_face_x"]
    order = np.argsort(t)
    return t[order], x[order], float(f["column_width"])


def row(res, t_grid, reference, front_errors, mm, ko):
    """A row of the PySPH table: size, steps, wall time, and the front's errors against Martin &
    Moyce, Koshizuka & Oka (front_errors, coupler/reports/fluid.py) and the converged sphdem
    front `reference` on t_grid (T*)."""
    t, x, a = front(res)
    T = t * math.sqrt(2.0 * G / a)
    z = np.where(t_grid <= T.max(), np.interp(t_grid, T, x / a), np.nan)
    rows_mm, rows_ko = front_errors(t, x, a, G, mm), front_errors(t, x, a, G, ko)
    return {"run": f"PySPH a/dx={a / res['dx']:.0f}", "dx_m": res["dx"], "a_over_dx": a / res["dx"],
            "particles": res["particles_total"], "steps": res["steps"], "wall_s": res["wall_run_s"],
            "ns_per_particle_step": res["ns_per_particle_step"], "T_end": float(T.max()),
            "err_martin_moyce": max(abs(r["rel_error"]) for r in rows_mm),
            "mean_err_martin_moyce": float(np.mean([r["rel_error"] for r in rows_mm])),
            "err_koshizuka_oka": max(abs(r["rel_error"]) for r in rows_ko),
            "err_converged": float(np.nanmax(np.abs(z - reference) / reference)),
            "pysph_version": res["pysph_version"]}
