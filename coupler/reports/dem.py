"""Pictures and figures of DEM runs (`report.type` in the scene, `output.snapshots`).

- snapshot_png: the particles at one time (discs to scale, coloured by speed; structure
  particles outlined, intact bonds drawn as lines, walls in black).  3D scenes are drawn in the
  plane of axis 0 and the last axis.
- granular_collapse: front (max of x + r along axis 0) and centre of mass vs time
  (collapse.png, centre_of_mass.csv), whether the front advanced monotonically from
  report.monotonic_from on (it may retreat by at most 0.1% of the smallest radius).
- tension_test: stress (grip reaction / section) against strain (grip separation) of a block
  pulled by a moving grip: the Young's modulus and the peak stress, with the hexagonal-lattice
  predictions of docs/theory.md.
- cantilever: tip deflection (mean displacement of the loaded particles) against the
  Euler–Bernoulli value F L³ / (3 E I) and the lattice beam theory (2D).
- restitution: the coefficient of restitution and the contact time of two free particles meeting
  head-on, from their free flight before and after, against the linear spring-dashpot's closed
  forms (or the clipped law's, Schwager & Pöschel 2007).
"""
import json
import math
import os

import numpy as np

from sph.output import read_frame


def _plt():
    import warnings
    # Debian's python3-matplotlib (pulled in by yade) sits in the system site beside the venv's:
    # matplotlib then warns that the 3D projection cannot be imported; sphdem does not use it
    warnings.filterwarnings("ignore", message="Unable to import Axes3D")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, path, dpi=120):
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def read_series(out_dir):
    """Columns of dem_series.csv as {name: array}."""
    path = os.path.join(out_dir, "dem_series.csv")
    with open(path) as fh:
        header = [ln for ln in fh if not ln.startswith("#")][0].strip().split(",")
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=2, ndmin=2)
    return {name: data[:, k] for k, name in enumerate(header)}


def snapshot_png(path, st, t, wall_segments, scene):
    # wall_segments: list of outlines, each a list of points (DEMRun.wall_segments)
    """One picture of the particles at time t [s] (module docstring)."""
    plt = _plt()
    from matplotlib.collections import EllipseCollection, LineCollection
    dim = scene["dim"]
    ax_v = dim - 1
    xy = st.x[:, [0, ax_v]]
    speed = np.linalg.norm(st.v, axis=1)
    fig, ax = plt.subplots(figsize=(7, 4))
    lo, hi = scene["domain"]["min"], scene["domain"]["max"]
    d = 2 * st.radius
    vmax = max(float(speed.max()), 1e-12)
    coll = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=xy, offset_transform=ax.transData,
                             cmap="viridis", edgecolors=np.where(st.kind[:, None] == 1, [[0.6, 0.1, 0.1, 1.0]],
                                                                 [[0.2, 0.2, 0.2, 0.6]]), linewidths=0.3)
    coll.set_array(speed)
    coll.set_clim(0.0, vmax)
    ax.add_collection(coll)
    if st.bond_pairs is not None and st.bond_pairs.size:
        row = np.empty(st.id.max() + 1, dtype=np.int64)
        row[st.id] = np.arange(st.id.size)
        segs = np.stack([xy[row[st.bond_pairs[:, 0]]], xy[row[st.bond_pairs[:, 1]]]], axis=1)
        ax.add_collection(LineCollection(segs, colors="0.9", linewidths=0.4))
    for outline in wall_segments:
        pts = np.asarray(outline)
        ax.plot(pts[:, 0], pts[:, ax_v], "k-", lw=2)
    fig.colorbar(coll, ax=ax, label="speed [m/s]")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[ax_v], hi[ax_v])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel(f"{'xyz'[ax_v]} [m]")
    ax.set_title(f"{scene['name']}: t = {t:.4g} s")
    _save(plt, fig, path, dpi=130)


def granular_collapse(scene, out_dir):
    s = read_series(out_dir)
    dim = scene["dim"]
    axes = "xyz"[:dim]
    t, front = s["time_s"], s["front_x_m"]
    r_min = min(b["radius"] for b in scene["dem_particles"]) if scene["dem_particles"] else 0.0
    after = t >= scene["report"]["monotonic_from"] - 1e-12
    drops = np.maximum.accumulate(front[after]) - front[after] if after.any() else np.zeros(1)
    tol = 1e-3 * r_min
    with open(os.path.join(out_dir, "centre_of_mass.csv"), "w") as fh:
        fh.write("# centre of mass of all DEM particles (from dem_series.csv)\n")
        fh.write("time_s," + ",".join(f"com_{a}_m" for a in axes) + ",front_x_m\n")
        for k in range(t.size):
            fh.write(f"{t[k]:.9g}," + ",".join(f"{s[f'com_{a}_m'][k]:.9g}" for a in axes) + f",{front[k]:.9g}\n")
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t, front, "k-", label="front (max x + r)")
    ax.plot(t, s["com_x_m"], "b-", label="centre of mass x")
    ax.plot(t, s[f"com_{axes[-1]}_m"], "r-", label=f"centre of mass {axes[-1]}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position [m]")
    ax.legend()
    ax.set_title(f"{scene['name']}: granular collapse")
    png = _save(plt, fig, os.path.join(out_dir, "collapse.png"))
    rep = {"type": "granular_collapse", "plot": png, "front_start_m": float(front[0]), "front_end_m": float(front[-1]),
           "runout_m": float(front[-1] - front[0]),
           "com_drop_m": float(s[f"com_{axes[-1]}_m"][0] - s[f"com_{axes[-1]}_m"][-1]),
           "largest_front_retreat_m": float(drops.max()), "front_monotonic": bool(drops.max() <= tol),
           "monotonic_tolerance_m": tol, "monotonic_from_s": scene["report"]["monotonic_from"]}
    with open(os.path.join(out_dir, "collapse.json"), "w") as fh:
        json.dump(rep, fh, indent=2)
    return rep


def tension_test(scene, out_dir):
    """E and peak stress of a block pulled by dem_constraints[grip] along its rows (axis 0),
    the opposite end held by the other constraint.  Stress = grip reaction / H_n with H_n the
    effective depth of an n-row hexagonal block (docs/theory.md, 'Finite block'); strain = grip
    separation change / initial separation."""
    from dem_adapters.bonded_lattice import block_depth_2d, tension_failure_stress_2d
    from dem_adapters.member_calibration import lattice_material
    rep_cfg = scene["report"]
    st = scene["dem_structures"][rep_cfg["structure"]]
    grip = scene["dem_constraints"][rep_cfg["grip"]]
    other = [c for k, c in enumerate(scene["dem_constraints"]) if k != rep_cfg["grip"]][0]
    s = read_series(out_dir)
    R, nu = st["radius"], st["poisson"]
    E, _ = lattice_material(st, 2)          # the lattice's E: the material's unless calibrate: bending rescaled it
    rows = int(math.floor((st["max"][1] - st["min"][1] - 2 * R) / (math.sqrt(3) * R) + 1e-9)) + 1
    height = block_depth_2d(rows, R, nu)
    gauge = 0.5 * (grip["min"][0] + grip["max"][0]) - 0.5 * (other["min"][0] + other["max"][0])
    gauge = abs(gauge)
    strain = (s[f"displacement_{grip['name']}_x_m"] - s[f"displacement_{other['name']}_x_m"]) / gauge
    stress = s[f"reaction_{grip['name']}_x_N"] / height * np.sign(strain[-1] if strain[-1] else 1.0)
    breaks = s["breaks_tension"] + s["breaks_shear"]
    intact = breaks == 0
    peak = float(stress[intact].max()) if intact.any() else float("nan")
    elastic = intact & (stress > 0.1 * peak) & (stress < 0.6 * peak)
    E_fit = float(np.polyfit(strain[elastic], stress[elastic], 1)[0]) if elastic.sum() >= 3 else float("nan")
    predicted = tension_failure_stress_2d(st["tensile_strength"], nu)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(strain, stress / 1e3, "k.-", ms=2, label="sphdem")
    ax.plot([0, predicted / E], [0, predicted / 1e3], "b--", label="E input, to the predicted failure stress")
    ax.axhline(predicted / 1e3, color="r", ls=":", label="predicted failure stress (lattice)")
    ax.set_xlabel("strain (grip separation)")
    ax.set_ylabel("stress [kPa]")
    ax.legend(fontsize=8)
    ax.set_title(f"{scene['name']}: uniaxial tension")
    png = _save(plt, fig, os.path.join(out_dir, "stress_strain.png"))
    rep = {"type": "tension_test", "plot": png, "youngs_modulus_input_Pa": E,       # the lattice's (see above)
           "youngs_modulus_material_Pa": st["youngs_modulus"], "youngs_modulus_measured_Pa": E_fit,
           "E_ratio": E_fit / E, "peak_stress_Pa": peak, "predicted_failure_stress_Pa": predicted,
           "peak_ratio": peak / predicted, "section_height_m": height, "gauge_m": gauge,
           "breaks_tension": int(s["breaks_tension"][-1]), "breaks_shear": int(s["breaks_shear"][-1])}
    with open(os.path.join(out_dir, "tension.json"), "w") as fh:
        json.dump(rep, fh, indent=2)
    return rep


def cantilever(scene, out_dir):
    """Tip deflection δ (mean displacement of the loaded particles along the load: the
    work-conjugate one) at the end of the run against Euler–Bernoulli δ_EB = F L³ / (3 E I) with
    the 2D hexagonal beam's equivalent depth H_n (I = H_n³/12 per m) and L from the last held
    particle of each row (mean x) to the loaded particles (mean x), and against the lattice beam
    theory δ_lattice = F L³/(3 EI_lattice) + F L/(κ G H_n) (docs/theory.md, 'Cantilever')."""
    from dem_adapters.lattice import in_box
    if scene["dim"] == 3:
        return cantilever_3d(scene, out_dir)
    from dem_adapters.bonded_lattice import beam_bending_stiffness_2d, block_depth_2d
    from dem_adapters.member_calibration import lattice_material
    rep_cfg = scene["report"]
    st = scene["dem_structures"][rep_cfg["structure"]]
    load = scene["dem_loads"][rep_cfg["load"]]
    clamp = scene["dem_constraints"][0]
    R, E, nu = st["radius"], st["youngs_modulus"], st["poisson"]
    e_lattice, _ = lattice_material(st, 2)           # the lattice's own E (calibrate: bending rescales it)
    first = read_frame(os.path.join(out_dir, "frames", "frame_00000.h5"))["dem"]
    x0 = first["x"][:, :2][first["kind"] == 3]
    rows = np.rint((x0[:, 1] - x0[:, 1].min()) / (math.sqrt(3.0) * R)).astype(int)
    held = in_box(x0, clamp["min"], clamp["max"])
    x_root = np.mean([x0[held & (rows == r), 0].max() for r in np.unique(rows[held])])
    tip = in_box(x0, load["min"], load["max"])
    length = float(x0[tip, 0].mean() - x_root)
    n_rows = int(rows.max()) + 1
    depth = block_depth_2d(n_rows, R, nu)
    calibrated = st["calibrate"] == "bending"
    # Euler–Bernoulli for the continuum the run stands for: the lattice's equivalent depth H_n, or,
    # calibrated, the material's E and the box's thickness (what calibrate: bending matches)
    eb_depth = st["max"][1] - st["min"][1] if calibrated else depth
    s = read_series(out_dir)
    F = float(load["force"][1])
    delta = s[f"displacement_{load['name']}_y_m"]
    eb = F * length**3 / (3.0 * E * eb_depth**3 / 12.0)
    shear = e_lattice / (2.0 * (1.0 + nu))
    lattice = (F * length**3 / (3.0 * beam_bending_stiffness_2d(n_rows, R, e_lattice, nu))
               + F * length / (5.0 / 6.0 * shear * depth))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(s["time_s"], delta / eb, "k-", label="tip deflection / (F L³ / 3 E I)")
    ax.axhline(1.0, color="b", ls="--", label="Euler–Bernoulli")
    ax.axhline(lattice / eb, color="r", ls=":", label="lattice beam theory")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("δ / δ_EB")
    ax.legend()
    ax.set_title(f"{scene['name']}: {n_rows} rows, L/H = {length / eb_depth:.1f}"
                 + (" (calibrate: bending, H = t)" if calibrated else " (H = H_n)"))
    png = _save(plt, fig, os.path.join(out_dir, "cantilever.png"))
    tail = delta[int(0.9 * delta.size):]
    rep = {"type": "cantilever", "plot": png, "rows": n_rows, "tip_deflection_m": float(delta[-1]),
           "euler_bernoulli_m": eb, "ratio": float(delta[-1] / eb), "lattice_theory_m": lattice,
           "ratio_to_lattice": float(delta[-1] / lattice),
           "last_10pct_spread": float((tail.max() - tail.min()) / abs(eb)), "length_m": length, "depth_m": depth,
           "euler_bernoulli_depth_m": eb_depth, "calibrate": st["calibrate"]}
    with open(os.path.join(out_dir, "cantilever.json"), "w") as fh:
        json.dump(rep, fh, indent=2)
    return rep


def restitution(scene, out_dir):
    """Two free particles meeting head-on (cases/restitution_2d.yaml).  From the first and the last
    frame (both outside the contact): the closing speed v_in and the opening speed v_out along the
    line of centres, e = v_out / v_in, and the contact time t_c = t_end − t_start (the overlap's
    duration) with t_start = g_0 / v_in and t_end = t_last − g_last / v_out (g the surface gap; free
    flight before and after).
    Against the damped oscillator of the overlap (PAPER.md eqs. 9, 15; k = K^n_i K^n_j/(K^n_i + K^n_j),
    m = m_i m_j/(m_i + m_j), ω0 = √(k/m)): e = exp(−π β/√(1 − β²)), t_c = π/(ω0 √(1 − β²)); with
    dem.attractive_normal_force false, or on an engine whose law is always clipped (YADE), the clipped
    law's (coupler/reports/contact_law.py)."""
    import glob

    from coupler.reports.contact_law import clipped_overlap_time, clipped_restitution, linear_restitution
    from dem_adapters.registry import ENGINES
    frames = sorted(glob.glob(os.path.join(out_dir, "frames", "frame_*.h5")))
    first, last = read_frame(frames[0]), read_frame(frames[-1])
    dim = scene["dim"]
    blocks = scene["dem_particles"]              # two single particles (checked at load: scene/load.py)

    def line(fr):
        """(surface gap, relative normal velocity, masses) of the two particles, ordered by id."""
        order = np.argsort(fr["dem"]["id"])
        x, v = fr["dem"]["x"][order, :dim], fr["dem"]["velocity"][order, :dim]
        r = fr["dem"]["radius"][order]
        d = x[1] - x[0]
        n = d / np.linalg.norm(d)
        return float(np.linalg.norm(d) - r.sum()), float(np.dot(v[1] - v[0], n)), fr["dem"]["mass"][order]
    g0, w0_rel, mass = line(first)
    g1, w1_rel, _ = line(last)
    t0, t1 = float(first["time"]), float(last["time"])
    v_in, v_out = -w0_rel, w1_rel
    # free flight before and after: apart and closing at the first frame, apart and opening at the
    # last; otherwise the run did not see a whole contact and e and t_c are NaN
    whole = g0 > 0.0 and v_in > 0.0 and g1 > 0.0 and v_out > 0.0
    e = v_out / v_in if whole else math.nan
    t_start = t0 + g0 / v_in if whole else math.nan
    t_end = t1 - g1 / v_out if whole else math.nan
    a, b = blocks
    k = a["kn"] * b["kn"] / (a["kn"] + b["kn"])
    m = float(mass[0] * mass[1] / (mass[0] + mass[1]))
    beta = a["damping_normal"]
    omega0 = math.sqrt(k / m)
    # YADE's law is clipped whatever the scene says (docs/engines.md): compare with the law that ran
    attractive = scene["dem"]["attractive_normal_force"] and not ENGINES[scene["dem"]["engine"]].capabilities.clips_normal_force
    if attractive:
        e_exact, w0_tc = linear_restitution(beta)
    else:
        # the clipped force vanishes with the overlap still open, which then closes force-free:
        # the overlap's duration is what the free flight measures (contact_law.clipped_overlap_time)
        e_exact, w0_tc = clipped_restitution(beta)[0], clipped_overlap_time(beta)
    tc_exact = w0_tc / omega0
    tc = t_end - t_start
    rep = {"type": "restitution", "restitution": e, "restitution_exact": e_exact, "ratio": e / e_exact,
           "contact_time_s": tc, "contact_time_exact_s": tc_exact, "contact_time_ratio": tc / tc_exact,
           "closing_speed_m_s": v_in, "opening_speed_m_s": v_out, "contact_start_s": t_start,
           "contact_end_s": t_end, "beta_n": beta, "omega0_rad_s": omega0, "attractive_normal_force": attractive,
           "after_contact": bool(whole and t_end < t1)}
    with open(os.path.join(out_dir, "restitution.json"), "w") as fh:
        json.dump(rep, fh, indent=2)
    return rep


def cantilever_3d(scene, out_dir):
    """As cantilever for an FCC beam along x (dem_adapters/bonded_lattice.py): equivalent
    section B x H = (n_z - 1/2) h x (n_y - 1/2) h with n node lines across (h = √2 R, the outer
    lines count half), loaded along y; L from the last held layer to the loaded one; the lattice
    theory is beam_bending_stiffness_3d plus the shear F L/(κ C44 A)."""
    from dem_adapters.lattice import in_box
    from dem_adapters.bonded_lattice import beam_bending_stiffness_3d, block_section_3d, lattice_stiffness_3d
    rep_cfg = scene["report"]
    st = scene["dem_structures"][rep_cfg["structure"]]
    load = scene["dem_loads"][rep_cfg["load"]]
    clamp = scene["dem_constraints"][0]
    R, E, nu = st["radius"], st["youngs_modulus"], st["poisson"]
    h = math.sqrt(2.0) * R
    first = read_frame(os.path.join(out_dir, "frames", "frame_00000.h5"))["dem"]
    x0 = first["x"][first["kind"] == 3]
    ny = np.unique(np.rint(x0[:, 1] / h)).size
    nz = np.unique(np.rint(x0[:, 2] / h)).size
    depth, width = (ny - 0.5) * h, (nz - 0.5) * h
    length = float(x0[in_box(x0, load["min"], load["max"]), 0].mean() - x0[in_box(x0, clamp["min"], clamp["max"]), 0].max())
    F = float(load["force"][1])
    s = read_series(out_dir)
    delta = s[f"displacement_{load['name']}_y_m"]
    eb = F * length**3 / (3.0 * E * width * depth**3 / 12.0)
    kn, ks = lattice_stiffness_3d(E, nu, R)
    c44 = (kn + ks) / (2.0 * math.sqrt(2.0) * R)
    lattice = F * length**3 / (3.0 * beam_bending_stiffness_3d(ny, nz, R, E, nu)) + \
        F * length / (5.0 / 6.0 * c44 * block_section_3d(ny, nz, R))
    tail = delta[int(0.9 * delta.size):]
    rep = {"type": "cantilever", "rows": ny, "node_lines": [ny, nz], "tip_deflection_m": float(delta[-1]),
           "euler_bernoulli_m": eb, "ratio": float(delta[-1] / eb), "lattice_theory_m": lattice,
           "ratio_to_lattice": float(delta[-1] / lattice),
           "last_10pct_spread": float((tail.max() - tail.min()) / abs(eb)), "length_m": length, "depth_m": depth,
           "plot": None}
    with open(os.path.join(out_dir, "cantilever.json"), "w") as fh:
        json.dump(rep, fh, indent=2)
    return rep


def describe(rep):
    if rep["type"] == "granular_collapse":
        return (f"collapse: front {rep['front_start_m']:.4g} -> {rep['front_end_m']:.4g} m (runout {rep['runout_m']:.4g} m), "
                f"monotonic: {rep['front_monotonic']}; plot {rep['plot']}")
    if rep["type"] == "tension_test":
        return (f"tension: E measured / input = {rep['E_ratio']:.3f}; peak stress / lattice prediction = "
                f"{rep['peak_ratio']:.3f}; breaks {rep['breaks_tension']} tension, {rep['breaks_shear']} shear; "
                f"plot {rep['plot']}")
    if rep["type"] == "cantilever":
        return (f"cantilever ({rep['rows']} rows): tip deflection / (F L³/3EI) = {rep['ratio']:.4f}, / lattice theory "
                f"= {rep['ratio_to_lattice']:.4f} (last 10% of the run spans {rep['last_10pct_spread']:.1e} of δ_EB); "
                f"plot {rep['plot']}")
    if rep["type"] == "restitution":
        return (f"restitution: e = {rep['restitution']:.5f} vs {rep['restitution_exact']:.5f} (ratio {rep['ratio']:.5f}); "
                f"contact time {1e3 * rep['contact_time_s']:.5f} ms vs {1e3 * rep['contact_time_exact_s']:.5f} ms "
                f"(ratio {rep['contact_time_ratio']:.5f})")
    return ""
