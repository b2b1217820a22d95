"""Pictures and figures of coupled (fluid + DEM) runs (`report.type` in the scene, `output.snapshots`).

Everything is read back from the run's output folder (coupling_series.csv, breaks.csv, frames/),
so a report can be redone on a finished or interrupted run.  Each report writes a PNG and a small
CSV/JSON and returns a dict of plain floats (JSON-serialisable; nan is written as null).

- snapshot_png: particles coloured by phase and speed: fluid points (blues, by speed), free solids
  as discs to scale (reds, by speed), structure particles as grey discs with their intact bonds,
  boundary particles as small black dots, DEM walls as black lines; 3D in the plane of axis 0
  and the last axis.
- sedimentation: settling position and velocity vs time and the terminal velocity against the
  drag law at the measured voidage (coupler.coupling.forces.terminal_velocity).
- packed_bed: piezometric pressure along a periodic channel through a fixed bed; the measured
  drop per bed length against Ergun at the bed's voidage and superficial velocity, and against
  the global balance of the body force.
- two_phase_dam_break: the surge front Z* = z/a vs T* = t sqrt(2g/a) with Martin & Moyce and,
  optionally, the fluid-only run of the same column; the solids' centre of mass.
- elastic_gate: the free-end probe's displacement vs time: peak, its time, recovery.
- structure_failure: intact bonds and cumulative breaks vs time; first break; where the first
  breaks are (height fraction in the structure's box).
"""
import csv
import glob
import json
import math
import os

import numpy as np

from coupler.reports.dem import _plt, _save
from coupler.scene.derived import coupling_h, sph_h


# ------------------------------------------------------------------------------ reading
def read_csv(path):
    """Columns of a numeric CSV written by the drivers ('#' comment lines, one header line) as
    {name: array}; read by name, never by position."""
    with open(path) as fh:
        lines = [ln for ln in fh if ln.strip() and not ln.startswith("#")]
    header = lines[0].strip().split(",")
    data = np.array([[float(v) for v in ln.strip().split(",")] for ln in lines[1:]], dtype=float)
    data = data.reshape(-1, len(header))
    return {name: data[:, k] for k, name in enumerate(header)}


def read_series(out_dir):
    """coupling_series.csv as {column: array}; a row repeating the previous row's time (the
    driver records the final state once more at the end) is dropped, keeping the later one."""
    s = read_csv(os.path.join(out_dir, "coupling_series.csv"))
    t = s["time_s"]
    keep = np.ones(t.size, bool)
    keep[:-1] = t[:-1] != t[1:]
    return {k: v[keep] for k, v in s.items()}


def read_breaks(out_dir):
    """breaks.csv as a list of dicts (time_s float, id_a/id_b int, mode str, sigma_Pa/tau_Pa float),
    sorted by time; [] when no bond broke (the file is only written at the first break)."""
    path = os.path.join(out_dir, "breaks.csv")
    if not os.path.exists(path):
        return []
    with open(path) as fh:
        rows = list(csv.DictReader(ln for ln in fh if not ln.startswith("#")))
    out = [{"time_s": float(r["time_s"]), "id_a": int(r["id_a"]), "id_b": int(r["id_b"]), "mode": r["mode"],
            "sigma_Pa": float(r["sigma_Pa"]), "tau_Pa": float(r["tau_Pa"])} for r in rows]
    return sorted(out, key=lambda r: r["time_s"])


def frame_files(out_dir):
    """The run's regular frames in time order (failure_*.h5 state dumps left out)."""
    return sorted(glob.glob(os.path.join(out_dir, "frames", "frame_*.h5")))


def read_frame(path):
    from sph import output      # the only module importing h5py
    return output.read_frame(path)


def _gravity(scene):
    from coupler.scene.derived import gravity
    return gravity(scene)


def _clean(obj):
    """JSON-safe copy: numpy scalars -> float/int/bool, nan/inf -> None."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def _write_json(path, rep):
    rep = _clean(rep)
    with open(path, "w") as fh:
        json.dump(rep, fh, indent=2)
    return rep


def _write_csv(path, comment, columns):
    """columns: {name: 1D array}, all the same length."""
    names = list(columns)
    n = len(columns[names[0]]) if names else 0
    with open(path, "w") as fh:
        fh.write(f"# {comment}\n" + ",".join(names) + "\n")
        for k in range(n):
            fh.write(",".join(f"{float(columns[c][k]):.10g}" for c in names) + "\n")
    return path


# ------------------------------------------------------------------------------ snapshot
def _cmap(name, lo=0.3, hi=1.0):
    """The upper part of a sequential colormap (its near-white end is invisible on white)."""
    import matplotlib
    from matplotlib.colors import ListedColormap
    base = matplotlib.colormaps[name]
    return ListedColormap(base(np.linspace(lo, hi, 256)), name=f"{name}_{lo:g}")


def snapshot_png(path, fluid_x, fluid_v, boundary_x, st, t, wall_segments, scene):
    """One picture of fluid, boundary and DEM particles at time t [s] (module docstring).

    fluid_x, fluid_v: (N_f, dim) fluid positions [m] and velocities [m/s]; boundary_x: (N_b, dim);
    st: dem_adapters.base.DEMState; wall_segments: DEM wall outlines, each a list of points."""
    plt = _plt()
    from matplotlib.collections import EllipseCollection, LineCollection
    dim = scene["dim"]
    ax_v = dim - 1
    cols = [0, ax_v]
    lo, hi = scene["domain"]["min"], scene["domain"]["max"]
    aspect = (hi[ax_v] - lo[ax_v]) / (hi[0] - lo[0])
    fig, ax = plt.subplots(figsize=(7, min(max(5.0 * aspect + 1.8, 3.5), 9.0)))
    fluid_x = np.asarray(fluid_x, float).reshape(-1, dim)
    fluid_v = np.asarray(fluid_v, float).reshape(-1, dim)
    boundary_x = np.asarray(boundary_x, float).reshape(-1, dim)
    if boundary_x.shape[0]:
        ax.plot(boundary_x[:, 0], boundary_x[:, ax_v], "k.", ms=1.0, zorder=1)
    sf = np.linalg.norm(fluid_v, axis=1)
    fluid_map = None
    if fluid_x.shape[0]:
        dx = scene["sph"]["dx"] or 0.0
        size = np.full(fluid_x.shape[0], dx if dx > 0 else 1e-3)
        fluid_map = EllipseCollection(size, size, np.zeros_like(size), units="xy", offsets=fluid_x[:, cols],
                                      offset_transform=ax.transData, cmap=_cmap("Blues"), linewidths=0, zorder=2)
        fluid_map.set_array(sf)
        fluid_map.set_clim(0.0, max(float(sf.max()), 1e-12))
        ax.add_collection(fluid_map)
    solid_map = None
    if st is not None and st.id.size:
        xy = st.x[:, cols]
        d = 2.0 * st.radius
        struct = st.kind == 1
        free = ~struct
        if struct.any():
            ax.add_collection(EllipseCollection(d[struct], d[struct], np.zeros(int(struct.sum())), units="xy",
                                                offsets=xy[struct], offset_transform=ax.transData,
                                                facecolors="0.6", edgecolors="0.3", linewidths=0.3, zorder=3))
            if st.bond_pairs is not None and st.bond_pairs.size:
                row = np.empty(st.id.max() + 1, dtype=np.int64)
                row[st.id] = np.arange(st.id.size)
                segs = np.stack([xy[row[st.bond_pairs[:, 0]]], xy[row[st.bond_pairs[:, 1]]]], axis=1)
                ax.add_collection(LineCollection(segs, colors="0.15", linewidths=0.3, zorder=4))
        if free.any():
            ss = np.linalg.norm(st.v[free], axis=1)
            solid_map = EllipseCollection(d[free], d[free], np.zeros(int(free.sum())), units="xy", offsets=xy[free],
                                          offset_transform=ax.transData, cmap=_cmap("OrRd", 0.4),
                                          edgecolors="0.2", linewidths=0.2, zorder=5)
            solid_map.set_array(ss)
            solid_map.set_clim(0.0, max(float(ss.max()), 1e-12))
            ax.add_collection(solid_map)
    for outline in wall_segments:
        pts = np.asarray(outline, float)
        ax.plot(pts[:, 0], pts[:, ax_v], "k-", lw=2, zorder=6)
    if solid_map is not None:        # two scales: solids to the right, fluid below
        fig.colorbar(solid_map, ax=ax, label="solid speed [m/s]", fraction=0.046, pad=0.02, shrink=0.8)
    if fluid_map is not None:
        fig.colorbar(fluid_map, ax=ax, label="fluid speed [m/s]", location="bottom", shrink=0.6, pad=0.15)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[ax_v], hi[ax_v])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel(f"{'xyz'[ax_v]} [m]")
    ax.set_title(f"{scene['name']}: t = {t:.4g} s")
    return _save(plt, fig, path, dpi=130)


# ------------------------------------------------------------------------------ sedimentation
def floor_height(scene):
    """The container's floor on the last axis [m]: the highest inner bottom of the tanks closed
    below, else the lowest DEM wall point, else the domain's lower bound."""
    ax = scene["dim"] - 1
    face = f"{'xyz'[ax]}-"
    tanks = [w["min"][ax] for w in scene["walls"] if w["type"] == "tank" and face not in w["open"]]
    if tanks:
        return float(max(tanks))
    return float(scene["domain"]["min"][ax])


STARTUP_RESPONSE_TIMES = 5.0    # the plateau starts no earlier than this many response times m/γ


def response_time(law, rho_p, rho_f, d, mu, g_abs, eps):
    """Drag response time m/γ = ρ_p / (γ/V_p) [s] of a particle settling at the drag law's terminal
    slip at voidage eps (V_p cancels: disc and sphere alike); inf without drag."""
    from coupler.coupling import forces
    if law == "none":
        return math.inf
    u = abs(forces.terminal_velocity(law, rho_p, rho_f, d, mu, g_abs, eps))
    return rho_p / forces.DRAG[law](eps, u, d, rho_f, mu)


def settling_window(t, w, gap, d, tau=0.0):
    """(k0, k1): rows of the terminal-velocity plateau of settling speed w(t) [m/s] with the
    particle's lowest point `gap` [m] above the floor, d the diameter [m], tau the drag response
    time m/γ [s] (0: unknown).

    Ends at the last row before the particle comes within 3 d of the floor (the wall slows it
    there).  Starts at t0 + max(STARTUP_RESPONSE_TIMES τ, 2 t95): t95 is when w first reaches 95%
    of the plateau estimate, the median of w over the later half of the descent (not its largest
    value: one noisy spike near the end put t95, and with it the whole window, into the last
    8 ms of a 1 s run).  For a first-order approach w = U(1 − exp(−t/τ')) 95% is at 3τ', and
    from 6τ' on the deficit is below exp(−6) = 0.25%; the floor 5 m/γ keeps a noisy early
    crossing of the 95% level from starting the window inside the start-up (the linearised
    response time of a drag growing with the slip is below m/γ).  Falls back to the later half
    of the descent when that leaves fewer than 3 rows."""
    near = np.nonzero(gap < 3.0 * d)[0]
    k1 = int(near[0]) - 1 if near.size else t.size - 1
    k1 = max(k1, 0)
    half = int(np.searchsorted(t, 0.5 * (t[0] + t[k1])))
    plateau = float(np.median(w[half:k1 + 1]))
    above = np.nonzero(w[:k1 + 1] >= 0.95 * plateau)[0]
    t95 = t[above[0]] - t[0] if above.size else 0.0
    t_start = t[0] + max(STARTUP_RESPONSE_TIMES * tau, 2.0 * t95)
    k0 = int(np.searchsorted(t, t_start - 1e-12 * max(abs(t_start), 1.0)))
    if k1 - k0 + 1 < 3:
        k0 = min(half, max(k1 - 2, 0))
    return k0, k1


def sedimentation(scene, out_dir):
    """Settling of free solids (module docstring); settling speed w = v_mean · g/|g| [m/s].

    The terminal velocity is the median of w over the plateau window (settling_window; robust
    to the SPH noise in w), also given as the window's mean; the slip |ū_f − v_p| likewise.
    The drag law balances the net weight with the slip, not with the particle's velocity (the
    fluid around it is dragged along and the displaced fluid flows back up): `slip_ratio` is the
    drag law's statement, `velocity_ratio` what an observer of the particle sees."""
    from coupler.coupling import forces
    s = read_series(out_dir)
    dim = scene["dim"]
    a = "xyz"[dim - 1]
    g = _gravity(scene)
    g_abs = float(np.linalg.norm(g))
    ghat = g / g_abs
    t = s["time_s"]
    w = sum(s[f"solid_mean_v_{c}_m_s"] * ghat[k] for k, c in enumerate("xyz"[:dim]))
    y = s[f"solid_com_{a}_m"]
    blk = scene["dem_particles"][0]
    R, rho_p = blk["radius"], blk["density"]
    d = 2.0 * R
    rho_f, mu = scene["fluid"]["density"], scene["fluid"]["viscosity"]
    law = scene["coupling"]["drag"]
    floor = floor_height(scene)
    gap = y - R - floor
    descent = gap >= 3.0 * d
    eps_descent = float(np.median(s["solid_mean_voidage"][descent])) if descent.any() else 1.0
    tau = response_time(law, rho_p, rho_f, d, mu, g_abs, eps_descent)
    k0, k1 = settling_window(t, w, gap, d, tau if math.isfinite(tau) else 0.0)
    win = slice(k0, k1 + 1)
    U = float(np.median(w[win]))
    U_mean = float(np.mean(w[win]))
    eps = float(np.mean(s["solid_mean_voidage"][win]))
    slip = float(np.mean(s["solid_mean_slip_m_s"][win]))
    slip_median = float(np.median(s["solid_mean_slip_m_s"][win]))
    if law == "none":
        pred, pred1 = math.nan, math.nan
    else:
        pred = abs(forces.terminal_velocity(law, rho_p, rho_f, d, mu, g_abs, eps))
        pred1 = abs(forces.terminal_velocity(law, rho_p, rho_f, d, mu, g_abs, 1.0))
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ax1.plot(t, y, "k-")
    ax1.axhline(floor + R, color="0.5", ls=":", label="resting on the floor")
    ax1.axhline(floor + R + 3 * d, color="0.7", ls="--", label="3 d above the floor (window end)")
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel(f"centre of mass {a} [m]")
    ax1.legend(fontsize=7)
    ax1.set_title("settling position")
    ax2.plot(t, w, "k-", label="sphdem: settling velocity")
    ax2.plot(t, s["solid_mean_slip_m_s"], "0.5", lw=0.8, label="sphdem: slip |u_f − v_p|")
    ax2.axvspan(t[k0], t[k1], color="0.92", zorder=0,
                label=f"plateau window (from max(5 m/γ, 2 t95); m/γ = {tau:.3g} s)")
    ax2.axhline(U, color="k", ls=":", label=f"measured terminal (median) {U:.4g} m/s")
    ax2.axhline(slip_median, color="0.5", ls=":", label=f"measured slip (median) {slip_median:.4g} m/s")
    if math.isfinite(pred):
        ax2.axhline(pred, color="r", ls="--", label=f"{law} at ε = {eps:.3f}: {pred:.4g} m/s")
        ax2.axhline(pred1, color="b", ls="-.", label=f"{law} at ε = 1: {pred1:.4g} m/s")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("velocity along g [m/s]")
    ax2.legend(fontsize=7)
    ax2.set_title("settling velocity")
    png = _save(plt, fig, os.path.join(out_dir, "sedimentation.png"))
    _write_csv(os.path.join(out_dir, "sedimentation.csv"), "settling of the free solids (from coupling_series.csv)",
               {"time_s": t, f"com_{a}_m": y, "settling_velocity_m_s": w, "slip_m_s": s["solid_mean_slip_m_s"],
                "voidage": s["solid_mean_voidage"]})
    rep = {"type": "sedimentation", "plot": png, "window_s": [float(t[k0]), float(t[k1])],
           "window_rows": k1 - k0 + 1, "response_time_s": tau, "terminal_velocity_m_s": U,
           "terminal_velocity_mean_m_s": U_mean, "mean_voidage": eps, "mean_slip_m_s": slip,
           "median_slip_m_s": slip_median,
           "drag_law": law, "predicted_m_s": pred, "predicted_eps1_m_s": pred1,
           "velocity_ratio": U / pred if pred else math.nan, "slip_ratio": slip / pred if pred else math.nan,
           "velocity_ratio_eps1": U / pred1 if pred1 else math.nan,
           "final_position_m": float(y[-1]), "floor_m": floor, "diameter_m": d}
    return _write_json(os.path.join(out_dir, "sedimentation.json"), rep)


# ------------------------------------------------------------------------------ packed bed
def particle_volume(scene, radius):
    """Solid volume of one particle in the voidage [m^d]: 4/3 π R³ in 3D; in 2D π R² per unit
    thickness (coupling.solid_volume_2d = disc, the default) or (2/3) π R² (sphere_layer), the
    same as the coupling step uses."""
    from coupler.coupling.step import solid_volumes
    return float(solid_volumes(scene["dim"], radius, scene["coupling"]["solid_volume_2d"])[1])


def _in_box(x, lo, hi, tol):
    return np.all((x >= np.asarray(lo) - tol) & (x <= np.asarray(hi) + tol), axis=1)


def _bed_extent(xc, lo, hi, tol):
    """(start, length) of a bed along the flow axis from its particles' centres xc [m].  A lattice
    bed (columns of several particles at distinct x) of n_c columns at pitch a = span/(n_c − 1)
    occupies n_c a, half a pitch beyond its outer columns: its own period, whatever gap the box
    [lo, hi] it was cut from leaves at its ends.  Otherwise (one column, or no column holding two
    particles: a random bed) the box."""
    xs = np.sort(np.asarray(xc, float))
    if xs.size < 2:
        return float(lo), float(hi - lo)
    n_col = 1 + int(np.count_nonzero(np.diff(xs) > tol))
    if n_col < 2 or 2 * n_col > xs.size:
        return float(lo), float(hi - lo)
    pitch = (xs[-1] - xs[0]) / (n_col - 1)
    return float(xs[0] - 0.5 * pitch), float(n_col * pitch)


def packed_bed(scene, out_dir, average_from=0.5):
    """Pressure drop of the fixed bed dem_particles[report.bed] in a periodic channel, averaged
    over the frames of the last part of the run (time >= average_from × the last frame's time).

    Piezometric pressure p* = p − ρ0 g_x x; U = Σ m v_x / (ρ0 V_domain) (the superficial
    velocity: the mean flux over the whole section).  The bed's voidage is its interior value
    ε = 1 − n V_p / (A L_bed), with L_bed = n_c a the length its n_c particle columns (pitch a)
    occupy (`_bed_extent`) and A the section of its box: Ergun's law is a law of the bed's bulk,
    and this is also what the coupling sees inside it (eq. 18 averaged over the fluid in the
    interior, reported as voidage_fluid_interior) and what its drag law gets there (ε_p).  The
    box value 1 − n V_p / V_box (voidage_box) also counts as voidage the part of the box the
    lattice leaves empty at its ends, and the pressure gradient is the drop per bed length:
    both must refer to the same length.
    p* is binned along x (bins of sph.dx) and averaged over the frames; the drop is the mean of
    the bins wholly upstream (before the bed, farther than 2h from its edge) minus the mean of
    those wholly downstream (after it), per bed length.  In the periodic box the bed carries the
    whole body force in steady state: drop = ρ0 g_x L_x.  Steadiness over the averaged frames:
    velocity_spread = (max − min)/mean of the frames' U, velocity_drift = the change of U over
    the window from a straight-line fit, relative to the mean; the same for the gradient."""
    from coupler.coupling import forces
    dim = scene["dim"]
    files = frame_files(out_dir)
    frames = [read_frame(f) for f in files]
    t_last = float(frames[-1]["time"])
    use = [fr for fr in frames if float(fr["time"]) >= average_from * t_last and (float(fr["time"]) > 0.0 or t_last == 0.0)]
    rho0, mu = scene["fluid"]["density"], scene["fluid"]["viscosity"]
    gx = float(_gravity(scene)[0])
    lo_d, hi_d = np.asarray(scene["domain"]["min"], float), np.asarray(scene["domain"]["max"], float)
    L = hi_d - lo_d
    blk = scene["dem_particles"][scene["report"]["bed"]]
    blo, bhi = np.asarray(blk["min"], float), np.asarray(blk["max"], float)
    R = blk["radius"]
    tol = 1e-9 * float(L.max())
    dem = frames[-1]["dem"]
    inside = _in_box(dem["x"][:, :dim], blo, bhi, tol) & (dem["kind"] == 2)
    n = int(inside.sum())
    vp = particle_volume(scene, R)
    section = float(np.prod((bhi - blo)[1:]))
    x0, L_bed = _bed_extent(dem["x"][inside, 0], blo[0], bhi[0], tol)
    x1 = x0 + L_bed
    eps = 1.0 - n * vp / (section * L_bed)
    eps_box = 1.0 - n * vp / float(np.prod(bhi - blo))
    dx = scene["sph"]["dx"]
    h, h_c = sph_h(scene), coupling_h(scene)
    nb = max(1, int(round(L[0] / dx)))
    edges = lo_d[0] + L[0] * np.arange(nb + 1) / nb
    centres = 0.5 * (edges[:-1] + edges[1:])
    up = edges[1:] <= x0 - 2.0 * h + 1e-12 * L[0]
    down = edges[:-1] >= x1 + 2.0 * h - 1e-12 * L[0]
    times, Us, grads, profs, counts, eps_f = [], [], [], [], [], []
    for fr in use:
        fl = fr["fluid"]
        x = fl["x"][:, :dim]
        pstar = fl["pressure"] - rho0 * gx * x[:, 0]
        k = np.clip(np.searchsorted(edges, x[:, 0], side="right") - 1, 0, nb - 1)
        count = np.bincount(k, minlength=nb)
        total = np.bincount(k, weights=pstar, minlength=nb)
        with np.errstate(invalid="ignore", divide="ignore"):
            prof = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        pu, pd = prof[up & (count > 0)], prof[down & (count > 0)]
        grads.append((pu.mean() - pd.mean()) / L_bed if pu.size and pd.size else math.nan)
        Us.append(float(np.sum(fl["mass"] * fl["velocity"][:, 0]) / (rho0 * np.prod(L))))
        interior = (x[:, 0] >= x0 + 2.0 * h_c) & (x[:, 0] <= x1 - 2.0 * h_c)
        eps_f.append(float(fl["voidage"][interior].mean()) if interior.any() and "voidage" in fl else math.nan)
        times.append(float(fr["time"]))
        profs.append(prof)
        counts.append(count)
    times, Us, grads = np.array(times), np.array(Us), np.array(grads)
    with np.errstate(invalid="ignore"):
        prof = np.nanmean(np.array(profs), axis=0) if len(profs) > 1 else profs[0]
    count = np.mean(np.array(counts, float), axis=0)
    p_up = float(prof[up & (count > 0)].mean()) if (up & (count > 0)).any() else math.nan
    p_down = float(prof[down & (count > 0)].mean()) if (down & (count > 0)).any() else math.nan
    grad = (p_up - p_down) / L_bed
    U = float(Us.mean())

    def spread_drift(y):
        m = float(np.mean(y))
        if y.size < 2 or m == 0.0:
            return 0.0, 0.0
        slope = np.polyfit(times, y, 1)[0] if y.size > 2 else (y[-1] - y[0]) / (times[-1] - times[0])
        return float((y.max() - y.min()) / abs(m)), float(slope * (times[-1] - times[0]) / m)

    u_spread, u_drift = spread_drift(Us)
    g_spread, g_drift = spread_drift(grads)
    d = 2.0 * R
    ergun = forces.ergun_pressure_gradient(U, eps, d, mu, rho0)
    ergun_viscous = forces.ergun_pressure_gradient(U, eps, d, mu, 0.0)
    balance = rho0 * gx * float(L[0]) / L_bed
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(centres, prof, "k.-", ms=3, label="sphdem: piezometric p − ρ0 g_x x (bins of dx)")
    ax.axvspan(x0, x1, color="0.88", zorder=0, label="bed")
    xb = np.array([x0, x1])
    if math.isfinite(p_up):
        ax.plot(xb, p_up - ergun * (xb - x0), "r--", label=f"Ergun slope {ergun:.4g} Pa/m")
        ax.plot(xb, p_up - balance * (xb - x0), "b:", label=f"global balance {balance:.4g} Pa/m")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("piezometric pressure [Pa]")
    ax.legend(fontsize=7)
    ax.set_title(f"{scene['name']}: ε = {eps:.4f}, U = {U:.4g} m/s, mean of {len(use)} frames, "
                 f"t = {times[0]:.3g}–{times[-1]:.3g} s", fontsize=9)
    png = _save(plt, fig, os.path.join(out_dir, "packed_bed.png"))
    _write_csv(os.path.join(out_dir, "packed_bed_profile.csv"),
               f"piezometric pressure p - rho0 g_x x, mean per bin along x over {len(use)} frames "
               f"(t = {times[0]:.6g} .. {times[-1]:.6g} s); particles = mean count per frame",
               {"x_m": centres, "piezometric_Pa": prof, "particles": count})
    Re = rho0 * U * d / mu
    rep = {"type": "packed_bed", "plot": png, "time_s": t_last, "window_start_s": float(times[0]),
           "frames_averaged": len(use), "superficial_velocity_m_s": U,
           "voidage": eps, "voidage_box": eps_box, "voidage_fluid_interior": float(np.mean(eps_f)),
           "bed_particles": n, "diameter_m": d, "bed_start_m": x0, "bed_length_m": L_bed,
           "particle_reynolds": Re, "ergun_inertial_share": 1.0 - ergun_viscous / ergun if ergun else math.nan,
           "upstream_Pa": p_up, "downstream_Pa": p_down, "measured_gradient_Pa_m": grad,
           "ergun_gradient_Pa_m": ergun, "balance_gradient_Pa_m": balance,
           "ratio_to_ergun": grad / ergun if ergun else math.nan,
           "ratio_to_balance": grad / balance if balance else math.nan,
           "ergun_to_balance": ergun / balance if balance else math.nan,
           "velocity_spread": u_spread, "velocity_drift": u_drift,
           "gradient_spread": g_spread, "gradient_drift": g_drift,
           "frame_times_s": times.tolist(), "frame_velocity_m_s": Us.tolist(), "frame_gradient_Pa_m": grads.tolist()}
    return _write_json(os.path.join(out_dir, "packed_bed.json"), rep)


# ------------------------------------------------------------------------------ two-phase dam break
def _fluid_only_front(path, x0_default):
    """(t, front from its block's left edge) of a fluid-only run folder, or None."""
    f = os.path.join(path, "front.csv")
    if not os.path.isfile(f):
        return None
    s = read_csv(f)
    x0 = x0_default
    resolved = os.path.join(path, "scene.resolved.yaml")
    if os.path.isfile(resolved):
        import yaml
        with open(resolved) as fh:
            sc = yaml.safe_load(fh)
        if sc.get("fluid_blocks"):
            x0 = float(sc["fluid_blocks"][0]["min"][0])
    return s["time_s"], s["front_m"] - x0


def two_phase_dam_break(scene, out_dir):
    """Front Z* = (x_front − x_0)/a vs T* = t √(2g/a) (x_0 the left edge of fluid_blocks[0],
    the tank's wall; a = report.column_width or that block's width), with Martin & Moyce n² = 2
    and the fluid-only run report.reference_run (its front at the coupled run's times).
    Relative differences (Z − Z_ref)/Z_ref: vs Martin & Moyce at their points with
    1 <= T* <= 3, vs the fluid-only run at the coupled rows with 1 <= T* <= 3."""
    from coupler.reports import fluid as fluid_report
    s = read_series(out_dir)
    blk = scene["fluid_blocks"][0]
    x0 = float(blk["min"][0])
    a = scene["report"]["column_width"] or float(blk["max"][0] - blk["min"][0])
    g = float(np.linalg.norm(_gravity(scene)))
    c = math.sqrt(2.0 * g / a)
    t = s["time_s"]
    T, Z = t * c, (s["fluid_front_x_m"] - x0) / a
    com = s["solid_com_x_m"]
    ref_names = fluid_report.MM_N2_2 if fluid_report.reference_dir() else []
    mm = fluid_report.front_errors(t, Z * a, a, g, ref_names) if ref_names else []
    Z_fo = np.full(t.size, np.nan)
    ref_run = scene["report"]["reference_run"]
    fo = _fluid_only_front(ref_run, x0) if ref_run else None
    if fo is not None:
        inside = (t >= fo[0][0]) & (t <= fo[0][-1])
        Z_fo[inside] = np.interp(t[inside], fo[0], fo[1]) / a
    band = (T >= 1.0) & (T <= 3.0) & np.isfinite(Z_fo)
    rel_fo = (Z[band] - Z_fo[band]) / Z_fo[band]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(T, Z, "k-", lw=1.5, label=f"sphdem coupled ({scene['name']})")
    if fo is not None:
        ax.plot(fo[0] * c, fo[1] / a, "g--", lw=1.2, label="sphdem fluid only")
    t_lim = max(4.0, 1.05 * float(T.max()))
    z_top = max(float(np.nanmax(Z)), float(np.nanmax(Z_fo)) if np.isfinite(Z_fo).any() else 0.0)
    for name, mk in zip(ref_names, "os^"):
        Tr, Zr = fluid_report.read_series(name)
        ax.plot(Tr, Zr, mk, mfc="none", ms=4, label=name.replace("case1_", "").replace(".csv", ""))
        z_top = max(z_top, float(Zr[Tr <= t_lim].max(initial=0.0)))
    ax.set_xlim(0.0, t_lim)
    ax.set_ylim(0.5, 1.1 * z_top + 0.1)
    ax.set_xlabel("T* = t sqrt(2g/a)")
    ax.set_ylabel("Z* = z/a")
    ax2 = ax.twinx()
    ax2.plot(T, com, "r:", lw=1.2, label="solids' centre of mass x")
    ax2.set_ylabel("solids' centre of mass x [m]", color="r")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper left")
    ax.set_title(f"two-phase dam break, a = {a:g} m")
    png = _save(plt, fig, os.path.join(out_dir, "two_phase_front.png"))
    _write_csv(os.path.join(out_dir, "front_comparison.csv"),
               f"surge front from the tank wall x0 = {x0:g} m, a = {a:g} m; fluid-only run: {ref_run or 'none'}",
               {"time_s": t, "T_star": T, "Z_coupled": Z, "Z_fluid_only": Z_fo, "solid_com_x_m": com})
    err = [r["rel_error"] for r in mm]
    rep = {"type": "two_phase_dam_break", "plot": png, "column_width_m": a, "T_star_end": float(T[-1]),
           "Z_star_end": float(Z[-1]), "solid_com_x_start_m": float(com[0]), "solid_com_x_end_m": float(com[-1]),
           "mm_points": len(mm), "mm_mean_rel_diff": float(np.mean(err)) if err else math.nan,
           "mm_max_abs_rel_diff": float(np.max(np.abs(err))) if err else math.nan,
           "mm_mean_rel_diff_by_series": {n: float(np.mean([r["rel_error"] for r in mm if r["series"] == n]))
                                          for n in ref_names if any(r["series"] == n for r in mm)},
           "reference_run": ref_run, "reference_run_found": fo is not None,
           "fluid_only_rows": int(band.sum()),
           "fluid_only_mean_rel_diff": float(rel_fo.mean()) if rel_fo.size else math.nan,
           "fluid_only_max_abs_rel_diff": float(np.abs(rel_fo).max()) if rel_fo.size else math.nan}
    return _write_json(os.path.join(out_dir, "two_phase_front.json"), rep)


# ------------------------------------------------------------------------------ elastic gate
def _peak(t, y):
    """(t*, y*) of the largest |y| sample refined by the parabola through it and its neighbours
    (sampling error O(Δt³) instead of O(Δt²) in the value)."""
    k = int(np.argmax(np.abs(y)))
    if 0 < k < y.size - 1:
        t0, t1, t2 = t[k - 1:k + 2]
        y0, y1, y2 = y[k - 1:k + 2]
        den = (t0 - t1) * (t0 - t2) * (t1 - t2)
        if den == 0.0:
            return float(t[k]), float(y[k])
        A = (t2 * (y1 - y0) + t1 * (y0 - y2) + t0 * (y2 - y1)) / den
        B = (t2**2 * (y0 - y1) + t1**2 * (y2 - y0) + t0**2 * (y1 - y2)) / den
        if A != 0.0:
            tv = -B / (2.0 * A)
            if t0 <= tv <= t2:
                C = y1 - A * t1**2 - B * t1
                return float(tv), float(A * tv**2 + B * tv + C)
    return float(t[k]), float(y[k])


def elastic_gate(scene, out_dir):
    """Free-end displacement of dem_probes[report.probe] (horizontal: axis 0, vertical: the
    last axis): peak |dx| and its time (parabolic refinement of the largest sample), dy there,
    and the recovery: final |dx| / peak, 'recovers' when below 0.5."""
    s = read_series(out_dir)
    dim = scene["dim"]
    av = "xyz"[dim - 1]
    probe = scene["dem_probes"][scene["report"]["probe"]]["name"]
    t = s["time_s"]
    dx, dy = s[f"displacement_{probe}_x_m"], s[f"displacement_{probe}_{av}_m"]
    t_pk, dx_pk = _peak(t, dx)
    dy_pk = float(np.interp(t_pk, t, dy))
    peak = abs(dx_pk)
    frac = abs(float(dx[-1])) / peak if peak > 0 else math.nan
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, dx, "k-", label="horizontal dx")
    ax.plot(t, dy, "b-", label=f"vertical d{av}")
    ax.plot([t_pk], [dx_pk], "ro", mfc="none", label=f"peak |dx| {peak:.4g} m at {t_pk:.4g} s")
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("free-end displacement [m]")
    ax.legend(fontsize=8)
    ax.set_title(f"{scene['name']}: probe {probe}")
    png = _save(plt, fig, os.path.join(out_dir, "gate_displacement.png"))
    _write_csv(os.path.join(out_dir, "gate_displacement.csv"), f"mean displacement of the probe '{probe}'",
               {"time_s": t, "dx_m": dx, f"d{av}_m": dy})
    rep = {"type": "elastic_gate", "plot": png, "probe": probe, "peak_dx_m": peak, "peak_dx_signed_m": dx_pk,
           "peak_time_s": t_pk, f"d{av}_at_peak_m": dy_pk, "final_dx_m": float(dx[-1]),
           "final_fraction_of_peak": frac, "recovers": bool(frac < 0.5)}
    return _write_json(os.path.join(out_dir, "gate_displacement.json"), rep)


# ------------------------------------------------------------------------------ structure failure
def structure_failure(scene, out_dir):
    """Bond failure of dem_structures[0] under the flow.  Heights of the first breaks, those
    within the first 10% of the time from the first break to the end of the run (at least one):
    bond midpoint from the particles' positions in the first frame, on the last axis, as a
    fraction of the structure's box height ((z − min) / (max − min)); "crack initiation near the
    base" is a small fraction.  A time window, not a share of all breaks: how many bonds break
    later, when the toppled structure lands and shatters, must not move the initiation figure
    (the first 10% of the weak FPSI wall's ~230 breaks reach the second crack at mid-height)."""
    s = read_series(out_dir)
    dim = scene["dim"]
    ax_v = dim - 1
    breaks = read_breaks(out_dir)
    t = s["time_s"]
    st = scene["dem_structures"][0]
    z_lo, z_hi = float(st["min"][ax_v]), float(st["max"][ax_v])
    n = len(breaks)
    frac_mean = frac_min = math.nan
    n_first = 0
    if n:
        fr = read_frame(frame_files(out_dir)[0])
        ids, x = fr["dem"]["id"], fr["dem"]["x"][:, :dim]
        row = np.full(int(ids.max()) + 1, -1, dtype=np.int64)
        row[ids] = np.arange(ids.size)
        t_first = float(breaks[0]["time_s"])
        window = t_first + 0.1 * (float(t[-1]) - t_first)
        n_first = max(1, sum(float(b["time_s"]) <= window for b in breaks))
        first = breaks[:n_first]
        a = row[[b["id_a"] for b in first]]
        b_ = row[[b["id_b"] for b in first]]
        zmid = 0.5 * (x[a, ax_v] + x[b_, ax_v])
        frac = (zmid - z_lo) / (z_hi - z_lo)
        frac_mean, frac_min = float(frac.mean()), float(frac.min())
    cum = s["breaks_tension"] + s["breaks_shear"]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, s["breaks_tension"], "r-", label="breaks: tension (cumulative)")
    ax.plot(t, s["breaks_shear"], "b-", label="breaks: shear (cumulative)")
    ax.plot(t, cum, "k--", label="breaks: all")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("broken bonds")
    ax2 = ax.twinx()
    ax2.plot(t, s["intact_bonds"], "g-", lw=1.5, label="intact bonds")
    ax2.set_ylabel("intact bonds", color="g")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="center left")
    ax.set_title(f"{scene['name']}: bond failure" + (f", first break at {breaks[0]['time_s']:.4g} s" if n else ""))
    png = _save(plt, fig, os.path.join(out_dir, "broken_bonds.png"))
    _write_csv(os.path.join(out_dir, "broken_bonds.csv"), "bond failure (from coupling_series.csv)",
               {"time_s": t, "intact_bonds": s["intact_bonds"], "breaks_tension": s["breaks_tension"],
                "breaks_shear": s["breaks_shear"], "fluid_inside_structure": s["fluid_inside_structure"]})
    rep = {"type": "structure_failure", "plot": png, "first_break_s": breaks[0]["time_s"] if n else math.nan,
           "breaks": n, "breaks_tension": sum(b["mode"] == "tension" for b in breaks),
           "breaks_shear": sum(b["mode"] == "shear" for b in breaks),
           "intact_bonds_start": float(s["intact_bonds"][0]), "intact_bonds_end": float(s["intact_bonds"][-1]),
           "first_breaks_counted": n_first, "first_breaks_height_fraction_mean": frac_mean,
           "first_breaks_height_fraction_min": frac_min,
           "fluid_inside_structure_max": float(np.max(s["fluid_inside_structure"]))}
    return _write_json(os.path.join(out_dir, "structure_failure.json"), rep)


def _f(v, fmt=".4g"):
    return "n/a" if v is None else format(v, fmt)


def describe(rep):
    """A few human-readable lines of a coupled report."""
    if not rep:
        return ""
    k = rep["type"]
    if k == "sedimentation":
        return (f"sedimentation: terminal velocity {_f(rep['terminal_velocity_m_s'])} m/s over "
                f"{_f(rep['window_s'][0])}..{_f(rep['window_s'][1])} s at mean voidage {_f(rep['mean_voidage'])}; "
                f"{rep['drag_law']} predicts {_f(rep['predicted_m_s'])} m/s there (ratio {_f(rep['velocity_ratio'])}; "
                f"slip ratio {_f(rep['slip_ratio'])}), {_f(rep['predicted_eps1_m_s'])} m/s at ε = 1\n"
                f"  plot {rep['plot']}")
    if k == "packed_bed":
        return (f"packed bed: ε = {_f(rep['voidage'])}, U = {_f(rep['superficial_velocity_m_s'])} m/s; pressure "
                f"gradient {_f(rep['measured_gradient_Pa_m'])} Pa/m vs Ergun {_f(rep['ergun_gradient_Pa_m'])} "
                f"(ratio {_f(rep['ratio_to_ergun'])}) and the body-force balance {_f(rep['balance_gradient_Pa_m'])} "
                f"(ratio {_f(rep['ratio_to_balance'])})\n  plot {rep['plot']}")
    if k == "two_phase_dam_break":
        return (f"two-phase dam break: Z* = {_f(rep['Z_star_end'])} at T* = {_f(rep['T_star_end'])}; vs Martin & Moyce "
                f"(1 <= T* <= 3) mean {_f(rep['mm_mean_rel_diff'], '+.3f')}; vs the fluid-only run "
                f"mean {_f(rep['fluid_only_mean_rel_diff'], '+.3f')} ({rep['fluid_only_rows']} rows); solids' "
                f"centre of mass x {_f(rep['solid_com_x_start_m'])} -> {_f(rep['solid_com_x_end_m'])} m\n"
                f"  plot {rep['plot']}")
    if k == "elastic_gate":
        return (f"elastic gate: peak |dx| {_f(rep['peak_dx_m'])} m at {_f(rep['peak_time_s'])} s; final |dx| = "
                f"{_f(rep['final_fraction_of_peak'], '.2f')} of the peak (recovers: {rep['recovers']})\n"
                f"  plot {rep['plot']}")
    if k == "structure_failure":
        return (f"structure failure: {rep['breaks']} bonds broke ({rep['breaks_tension']} tension, "
                f"{rep['breaks_shear']} shear), first at {_f(rep['first_break_s'])} s; first "
                f"{rep['first_breaks_counted']} at height fraction mean {_f(rep['first_breaks_height_fraction_mean'], '.3f')}"
                f", min {_f(rep['first_breaks_height_fraction_min'], '.3f')}; fluid inside the structure at most "
                f"{_f(rep['fluid_inside_structure_max'], '.0f')}\n  plot {rep['plot']}")
    return ""
