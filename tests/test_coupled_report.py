"""Reports of the coupled cases (coupler/coupled_report.py) on synthetic output folders whose
content is known in closed form: the reports must recover the numbers put in (terminal
velocity, pressure gradient, peak displacement and its time, first break and its height).

The series are written with the coupled driver's own header (CouplingPart.header) and
the frames with sph.output.write_frame, so the files have exactly the run's format."""
import json
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from coupler import reports
from coupler.reports import coupled as cr
from coupler.coupling import forces
from coupler.run.coupling_part import CouplingPart
from coupler.scene.schema import resolve
from dem_adapters.base import DEMState
from sph import output


def scene_of(raw):
    raw = dict(raw)
    raw.setdefault("time", {"end": 1.0})
    return resolve(raw)


def write_series(out, scene, columns, repeat_last=False):
    """coupling_series.csv with the run's header; columns not given are 0.  repeat_last: the
    final row twice (the driver records the end state again after the loop)."""
    text = CouplingPart.header(SimpleNamespace(dim=scene["dim"], scene=scene))
    names = text.splitlines()[1].split(",")
    n = len(next(iter(columns.values())))
    assert set(columns) <= set(names), set(columns) - set(names)
    rows = np.column_stack([np.asarray(columns.get(c, np.zeros(n)), float) for c in names])
    if repeat_last:
        rows = np.vstack([rows, rows[-1:]])
    with open(os.path.join(out, "coupling_series.csv"), "w") as fh:
        fh.write(text)
        for r in rows:
            fh.write(",".join(f"{v:.17g}" for v in r) + "\n")


def fluid_set(x, v, p, m, rho0=1000.0):
    n = x.shape[0]
    return SimpleNamespace(n=n, id=np.arange(n, dtype=np.int64), x=x, v=v, p=p, m=m, rhat=np.full(n, rho0),
                           eps=np.ones(n))


def boundary_set(dim):
    return SimpleNamespace(n=0, id=np.zeros(0, np.int64), x=np.zeros((0, dim)), v=np.zeros((0, dim)),
                           rho=np.zeros(0), p=np.zeros(0))


def dem_set(ids, x, radius, kind_code):
    n, dim = x.shape
    return SimpleNamespace(n=n, id=np.asarray(ids), x=x, v=np.zeros_like(x), omega=np.zeros((n, 3)),
                           radius=np.full(n, radius), mass=np.ones(n), kind_code=np.full(n, kind_code, np.int8),
                           bonds=np.zeros(n), force=np.zeros_like(x))


def write_frame(out, k, t, dim, fluid, dem):
    os.makedirs(os.path.join(out, "frames"), exist_ok=True)
    output.write_frame(os.path.join(out, "frames", f"frame_{k:05d}.h5"),
                       {"fluid": fluid, "boundary": boundary_set(dim), "dem": dem}, t, k, dim, {"git_revision": "test"})


def png_ok(path):
    with open(path, "rb") as fh:
        return fh.read(8) == b"\x89PNG\r\n\x1a\n" and os.path.getsize(path) > 5000


# ------------------------------------------------------------------------------ sedimentation
SED = {"name": "sed", "dim": 2, "domain": {"min": [-0.006, -0.006], "max": [0.026, 0.07]},
       "fluid": {"density": 1000.0, "viscosity": 0.01}, "sph": {"dx": 0.0015},
       "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.0195, 0.06]}],
       "walls": [{"name": "box", "type": "tank", "min": [0.0, 0.0], "max": [0.0195, 0.064], "open": ["y+"]}],
       "coupling": {"drag": "ergun_wen_yu"},
       "dem_particles": [{"arrangement": "list", "positions": [[0.00975, 0.04]], "radius": 0.00125,
                          "density": 1250.0, "youngs_modulus": 1e7}],
       "report": {"type": "sedimentation"}}


def test_sedimentation_recovers_the_terminal_velocity(tmp_path):
    """w(t) = U (1 − e^{−t/τ}) until the disc is near the floor, then it stops: the report's
    terminal velocity is U to 2e-4 (the plateau window starts at twice the 95% time, where the
    exponential's deficit averages to ~1e-5), the window ends before the disc is within 3 d of
    the floor, the prediction is forces.terminal_velocity at the window's mean voidage with the
    scene's ρ_p, d, μ, g, and the ratios follow."""
    scene = scene_of(SED)
    U, tau, y0, R = 0.04, 0.02, 0.04, 0.00125
    t = np.arange(0.0, 1.0 + 1e-9, 0.002)
    w = U * (1.0 - np.exp(-t / tau))
    y = y0 - U * (t - tau * (1.0 - np.exp(-t / tau)))
    floor_rest = R                                         # centre of a disc resting on y = 0
    hit = y < floor_rest
    y = np.where(hit, floor_rest, y)
    w = np.where(hit, 0.0, w)
    eps = np.where(t < 0.3, 0.9, 0.95)
    slip = 0.97 * w
    write_series(str(tmp_path), scene, {"time_s": t, "solid_com_x_m": np.full(t.size, 0.00975), "solid_com_y_m": y,
                                        "solid_mean_v_y_m_s": -w, "solid_mean_voidage": eps,
                                        "solid_mean_slip_m_s": slip})
    rep = reports.make_report(scene, str(tmp_path))
    t95 = 3.0 * tau * 1.0                                  # 95% of U: t = τ ln 20 ≈ 3.0 τ
    assert rep["window_s"][0] == pytest.approx(2 * tau * math.log(20.0), abs=0.0021)
    gap = y - R
    k_end = np.nonzero(gap < 3 * 2 * R)[0][0] - 1
    assert rep["window_s"][1] == pytest.approx(t[k_end], abs=1e-12)
    assert rep["terminal_velocity_m_s"] == pytest.approx(U, rel=2e-4)
    win = (t >= rep["window_s"][0] - 1e-12) & (t <= rep["window_s"][1] + 1e-12)
    assert rep["mean_voidage"] == pytest.approx(eps[win].mean(), rel=1e-12)
    assert rep["mean_slip_m_s"] == pytest.approx(0.97 * w[win].mean(), rel=1e-12)
    pred = forces.terminal_velocity("ergun_wen_yu", 1250.0, 1000.0, 2 * R, 0.01, 9.81, rep["mean_voidage"])
    pred1 = forces.terminal_velocity("ergun_wen_yu", 1250.0, 1000.0, 2 * R, 0.01, 9.81, 1.0)
    assert rep["predicted_m_s"] == pytest.approx(pred, rel=1e-12)
    assert rep["predicted_eps1_m_s"] == pytest.approx(pred1, rel=1e-12)
    # ε = 1, Schiller–Naumann at μ = 0.01: 0.04694 m/s (reference-data/case5_terminal_velocity_analytic.csv)
    assert pred1 == pytest.approx(0.04694, rel=5e-4)
    assert rep["velocity_ratio"] == pytest.approx(rep["terminal_velocity_m_s"] / pred, rel=1e-12)
    assert rep["slip_ratio"] == pytest.approx(rep["mean_slip_m_s"] / pred, rel=1e-12)
    assert t95 < rep["window_s"][0]
    assert png_ok(tmp_path / "sedimentation.png")
    with open(tmp_path / "sedimentation.json") as fh:
        assert json.load(fh)["terminal_velocity_m_s"] == rep["terminal_velocity_m_s"]
    assert "terminal velocity" in cr.describe(rep)


# ------------------------------------------------------------------------------ packed bed
def test_packed_bed_recovers_the_pressure_gradient_voidage_and_flux(tmp_path):
    """A periodic channel with a piezometric pressure constant up- and downstream and falling
    linearly by Δp* across the bed, uniform v_x = u0: the report gives Δp*/L_bed exactly
    (bins outside 2h of the bed), U = Σ m v_x/(ρ0 V), ε = 1 − n π R²/A_bed and Ergun at them."""
    gx, rho0, mu = 0.625, 1000.0, 1e-3
    raw = {"name": "bed", "dim": 2, "gravity": [gx, 0.0],
           "domain": {"min": [0.0, 0.0], "max": [0.06, 0.012], "periodic": [True, True]},
           "fluid": {"density": rho0, "viscosity": mu, "sound_speed": 20.0}, "sph": {"dx": 0.001},
           "fluid_blocks": [{"min": [0.0, 0.0], "max": [0.06, 0.012]}],
           "dem_particles": [{"name": "bed", "arrangement": "square", "min": [0.02, 0.0], "max": [0.04, 0.012],
                              "radius": 0.0002, "density": 2500.0, "kn": 1000.0, "spacing": 0.0005}],
           "report": {"type": "packed_bed", "bed": 0}}
    scene = scene_of(raw)
    dx = 0.001
    gx_, gy_ = np.meshgrid((np.arange(60) + 0.5) * dx, (np.arange(12) + 0.5) * dx, indexing="ij")
    x = np.column_stack([gx_.ravel(), gy_.ravel()])
    P_up, drop = 300.0, 37.5
    s = np.clip((x[:, 0] - 0.02) / 0.02, 0.0, 1.0)
    pstar = P_up - drop * s
    p = pstar + rho0 * gx * x[:, 0]
    u0 = 1.3e-3
    eps_true = 1.0 - 40 * 24 * math.pi * 0.0002**2 / (0.02 * 0.012)
    m = np.full(x.shape[0], rho0 * dx * dx * 0.9)          # masses need not be ρ0 dx²: U uses Σ m
    v = np.column_stack([np.full(x.shape[0], u0), np.zeros(x.shape[0])])
    bx, by = np.meshgrid(0.02 + 0.00025 + 0.0005 * np.arange(40), 0.00025 + 0.0005 * np.arange(24), indexing="ij")
    xb = np.column_stack([bx.ravel(), by.ravel()])
    write_frame(str(tmp_path), 0, 0.0, 2, fluid_set(x, np.zeros_like(v), np.zeros_like(p), m), dem_set(np.arange(960), xb, 0.0002, 2))
    write_frame(str(tmp_path), 1, 0.1, 2, fluid_set(x, v, p, m), dem_set(np.arange(960), xb, 0.0002, 2))
    rep = reports.make_report(scene, str(tmp_path))
    U = m.sum() * u0 / (rho0 * 0.06 * 0.012)
    assert rep["superficial_velocity_m_s"] == pytest.approx(U, rel=1e-12)
    assert U == pytest.approx(0.9 * u0, rel=1e-12)
    assert rep["bed_particles"] == 960
    assert rep["voidage"] == pytest.approx(eps_true, rel=1e-12)
    assert rep["upstream_Pa"] == pytest.approx(P_up, rel=1e-12)
    assert rep["downstream_Pa"] == pytest.approx(P_up - drop, rel=1e-12)
    assert rep["measured_gradient_Pa_m"] == pytest.approx(drop / 0.02, rel=1e-12)
    assert rep["ergun_gradient_Pa_m"] == pytest.approx(forces.ergun_pressure_gradient(U, eps_true, 0.0004, mu, rho0),
                                                       rel=1e-12)
    assert rep["balance_gradient_Pa_m"] == pytest.approx(rho0 * gx * 0.06 / 0.02, rel=1e-12)
    assert rep["ratio_to_ergun"] == pytest.approx(rep["measured_gradient_Pa_m"] / rep["ergun_gradient_Pa_m"], rel=1e-12)
    prof = np.loadtxt(tmp_path / "packed_bed_profile.csv", delimiter=",", comments="#", skiprows=2)
    assert prof.shape == (60, 3) and np.all(prof[:, 2] == 12)
    assert png_ok(tmp_path / "packed_bed.png")


# ------------------------------------------------------------------------------ two-phase dam break
def test_two_phase_front_is_measured_from_the_tank_wall_and_compared(tmp_path):
    """The coupled front is 0.9 x the fluid-only front (both measured from their column's left
    edge, which sits at different absolute x): Z* = (x − x0)/a and the difference to the fluid-only
    run is −10% at every row with 1 <= T* <= 3; the fluid-only front is Martin & Moyce's
    (a = 2.25 in) curve through their points, so vs that series the coupled front is −10% too."""
    from coupler.reports import fluid as fluid_report
    a, g = 0.05, 9.81
    c = math.sqrt(2 * g / a)
    Tr, Zr = fluid_report.read_series("case1_martin_moyce_n2_2_a2.25in_front_pysph.csv")
    t = np.union1d(np.linspace(0.0, 3.2 / c, 161), Tr[Tr <= 3.2] / c)
    Z_fo = np.interp(t * c, np.concatenate([[0.0], Tr]), np.concatenate([[1.0], Zr]))
    ref = tmp_path / "fluid_only"
    ref.mkdir()
    with open(ref / "front.csv", "w") as fh:
        fh.write("# surge front\ntime_s,front_m\n")
        for ti, zi in zip(t, Z_fo):
            fh.write(f"{ti:.17g},{0.2 + a * zi:.17g}\n")      # the fluid-only column starts at x = 0.2
    with open(ref / "scene.resolved.yaml", "w") as fh:
        fh.write("fluid_blocks:\n- {min: [0.2, 0.0], max: [0.25, 0.1]}\n")
    out = tmp_path / "coupled"
    out.mkdir()
    raw = {"name": "tp", "dim": 2, "domain": {"min": [-0.1, -0.1], "max": [0.6, 0.3]}, "sph": {"dx": 0.0024},
           "fluid_blocks": [{"min": [0.01, 0.0], "max": [0.06, 0.1]}],
           "report": {"type": "two_phase_dam_break", "column_width": a, "reference_run": str(ref)}}
    scene = scene_of(raw)
    front = 0.01 + a * 0.9 * Z_fo
    com = 0.02 + 0.01 * t
    write_series(str(out), scene, {"time_s": t, "fluid_front_x_m": front, "solid_com_x_m": com})
    rep = reports.make_report(scene, str(out))
    assert rep["reference_run_found"]
    band = (t * c >= 1.0) & (t * c <= 3.0)
    assert rep["fluid_only_rows"] == int(band.sum()) > 50
    assert rep["fluid_only_mean_rel_diff"] == pytest.approx(-0.1, abs=1e-12)
    assert rep["fluid_only_max_abs_rel_diff"] == pytest.approx(0.1, abs=1e-12)
    assert rep["Z_star_end"] == pytest.approx(0.9 * Z_fo[-1], rel=1e-12)
    assert rep["T_star_end"] == pytest.approx(3.2, rel=1e-12)
    assert rep["solid_com_x_end_m"] == pytest.approx(com[-1], rel=1e-12)
    comp = cr.read_csv(str(out / "front_comparison.csv"))
    assert np.allclose(comp["Z_coupled"], 0.9 * Z_fo, rtol=1e-9) and np.allclose(comp["Z_fluid_only"], Z_fo, rtol=1e-9)
    assert png_ok(out / "two_phase_front.png")
    # the samples include Martin & Moyce's own T* points (n² = 2, a = 2.25 in): there the coupled
    # front is exactly 0.9 of theirs
    assert rep["mm_points"] > 10
    assert rep["mm_mean_rel_diff_by_series"]["case1_martin_moyce_n2_2_a2.25in_front_pysph.csv"] == \
        pytest.approx(-0.1, abs=1e-12)


# ------------------------------------------------------------------------------ elastic gate
GATE = {"name": "gate", "dim": 2, "domain": {"min": [0.0, 0.0], "max": [0.3, 0.2]}, "sph": {"dx": 0.002},
        "dem_probes": [{"name": "root", "min": [0.1, 0.1], "max": [0.11, 0.11]},
                       {"name": "tip", "min": [0.1, 0.0], "max": [0.11, 0.01]}],
        "report": {"type": "elastic_gate", "probe": 1}}


def test_elastic_gate_peak_time_and_recovery_of_a_damped_sine(tmp_path):
    """dx = A e^{−ζωt} sin(ωt): the peak |dx| is at t* = atan(1/ζ)/ω (tan ωt = ω/(ζω)) with
    value A e^{−ζωt*} sin(ωt*), recovered from samples 1 ms apart by the parabolic refinement;
    dy = −dx²/(2L) there; the final fraction of the peak is the last sample's."""
    scene = scene_of(GATE)
    A, om, zeta, Lg = 0.01, 2 * math.pi * 3.1, 0.3, 0.079
    t = np.arange(0.0, 1.5 + 1e-9, 1e-3)
    dx = A * np.exp(-zeta * om * t) * np.sin(om * t)
    dy = -dx**2 / (2 * Lg)
    write_series(str(tmp_path), scene, {"time_s": t, "displacement_tip_x_m": dx, "displacement_tip_y_m": dy,
                                        "displacement_root_x_m": 5 * dx},      # the other probe must not be read
                 repeat_last=True)
    assert cr.read_series(str(tmp_path))["time_s"].size == t.size      # the repeated end row is dropped
    rep = reports.make_report(scene, str(tmp_path))
    ts = math.atan(1.0 / zeta) / om
    peak = A * math.exp(-zeta * om * ts) * math.sin(om * ts)
    assert rep["peak_time_s"] == pytest.approx(ts, abs=2e-6)
    assert rep["peak_dx_m"] == pytest.approx(peak, rel=1e-6)
    assert rep["dy_at_peak_m"] == pytest.approx(-peak**2 / (2 * Lg), rel=1e-3)
    assert rep["final_fraction_of_peak"] == pytest.approx(abs(dx[-1]) / rep["peak_dx_m"], rel=1e-12)
    assert rep["recovers"] and rep["final_fraction_of_peak"] < 1e-3
    csv = np.loadtxt(tmp_path / "gate_displacement.csv", delimiter=",", comments="#", skiprows=2)
    assert np.allclose(csv[:, 1], dx, rtol=1e-9, atol=1e-18) and np.allclose(csv[:, 2], dy, rtol=1e-9, atol=1e-18)
    assert png_ok(tmp_path / "gate_displacement.png")
    # a gate that stays bent does not recover
    write_series(str(tmp_path), scene, {"time_s": t, "displacement_tip_x_m": A * (1 - np.exp(-t / 0.1)),
                                        "displacement_tip_y_m": 0 * t})
    rep = reports.make_report(scene, str(tmp_path))
    assert not rep["recovers"] and rep["final_fraction_of_peak"] == pytest.approx(1.0, abs=1e-12)


# ------------------------------------------------------------------------------ structure failure
def test_structure_failure_first_break_and_its_height(tmp_path):
    """A 10 x 20 square lattice of structure particles in a box 0.01 x 0.02 m starting at
    z = 0.05, bonds between vertical neighbours; 30 bonds break, the first three (10%) between
    rows 0-1, 1-2 and 0-1 (centres at (j + 1/2) h, so midpoints 1, 2, 1 spacings up): the report
    gives their height fraction (mean (4/3)/20, min 1/20), the first break time, the counts by mode and
    the largest fluid-inside count."""
    raw = {"name": "fail", "dim": 2, "domain": {"min": [0.0, 0.0], "max": [0.1, 0.1]}, "sph": {"dx": 0.002},
           "dem_structures": [{"min": [0.04, 0.05], "max": [0.05, 0.07], "radius": 0.0005, "density": 1100.0,
                               "youngs_modulus": 1e7, "poisson": 0.3, "tensile_strength": 4e4,
                               "shear_strength": 4e4}],
           "report": {"type": "structure_failure"}}
    scene = scene_of(raw)
    h = 0.001
    ii, jj = np.meshgrid(np.arange(10), np.arange(20), indexing="ij")
    ids = (ii * 20 + jj).ravel() + 7                       # ids need not start at 0
    x = np.column_stack([0.04 + h * (ii.ravel() + 0.5), 0.05 + h * (jj.ravel() + 0.5)])
    rng = np.random.default_rng(3)
    perm = rng.permutation(ids.size)                       # frames are sorted by id; the report must not rely on it
    write_frame(str(tmp_path), 0, 0.0, 2, fluid_set(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0)),
                dem_set(ids[perm], x[perm], 0.0005, 3))
    pid = lambda i, j: i * 20 + j + 7
    first = [(0.0123, pid(3, 0), pid(3, 1), "tension"), (0.0150, pid(4, 1), pid(4, 2), "shear"),
             (0.0151, pid(5, 0), pid(5, 1), "tension")]
    later = [(0.02 + 0.001 * k, pid(k % 10, 10 + k % 9), pid(k % 10, 11 + k % 9), "tension" if k % 3 else "shear")
             for k in range(27)]
    rows = later[::-1] + first                             # file order need not be time order
    with open(tmp_path / "breaks.csv", "w") as fh:
        fh.write("# broken bonds\ntime_s,id_a,id_b,mode,sigma_Pa,tau_Pa\n")
        for tb, a, b, mode in rows:
            fh.write(f"{tb:.9g},{a},{b},{mode},4e4,1e3\n")
    t = np.linspace(0.0, 0.05, 51)
    times = np.array([r[0] for r in rows])
    tens = np.array([(times[[r[3] == "tension" for r in rows]] <= tk).sum() for tk in t])
    shear = np.array([(times[[r[3] == "shear" for r in rows]] <= tk).sum() for tk in t])
    inside = np.where(t > 0.03, 4.0, 0.0)
    inside[40] = 9.0
    write_series(str(tmp_path), scene, {"time_s": t, "intact_bonds": 190 - tens - shear, "breaks_tension": tens,
                                        "breaks_shear": shear, "fluid_inside_structure": inside})
    rep = reports.make_report(scene, str(tmp_path))
    assert rep["first_break_s"] == pytest.approx(0.0123, abs=1e-15)
    assert rep["breaks"] == 30
    assert rep["breaks_tension"] + rep["breaks_shear"] == 30 and rep["breaks_shear"] == 1 + 9
    assert rep["first_breaks_counted"] == 3
    assert rep["first_breaks_height_fraction_mean"] == pytest.approx((1.0 + 2.0 + 1.0) * h / 3 / 0.02, rel=1e-12)
    assert rep["first_breaks_height_fraction_min"] == pytest.approx(1.0 * h / 0.02, rel=1e-12)
    assert rep["fluid_inside_structure_max"] == 9.0
    assert rep["intact_bonds_end"] == 160
    assert png_ok(tmp_path / "broken_bonds.png")
    assert "first at" in cr.describe(rep)


def test_structure_failure_without_breaks(tmp_path):
    """No breaks.csv (nothing broke): no first break, counts 0, and the JSON holds null, not NaN."""
    raw = {"name": "intact", "dim": 2, "domain": {"min": [0.0, 0.0], "max": [0.1, 0.1]}, "sph": {"dx": 0.002},
           "dem_structures": [{"min": [0.04, 0.05], "max": [0.05, 0.07], "radius": 0.0005, "density": 1100.0,
                               "youngs_modulus": 1e7, "poisson": 0.3, "tensile_strength": 4e4,
                               "shear_strength": 4e4}],
           "report": {"type": "structure_failure"}}
    scene = scene_of(raw)
    t = np.linspace(0.0, 0.01, 11)
    write_series(str(tmp_path), scene, {"time_s": t, "intact_bonds": np.full(t.size, 190.0)})
    rep = reports.make_report(scene, str(tmp_path))
    assert rep["breaks"] == 0 and rep["first_break_s"] is None and rep["first_breaks_height_fraction_mean"] is None
    with open(tmp_path / "structure_failure.json") as fh:
        assert "NaN" not in fh.read()


# ------------------------------------------------------------------------------ dispatch, snapshot
def test_the_report_registry_is_the_one_list_of_report_types(tmp_path):
    """report.type's choices are the registry's; each entry names a function that exists; 'none'
    writes no report."""
    from coupler.scene.schema import SCHEMA
    assert SCHEMA["report"]["type"].choices == ["none", *reports.REPORTS]
    for r in reports.REPORTS.values():
        assert callable(getattr(r.module, r.target.split(":")[1])) and r.kind in ("fluid", "dem", "coupled")
    assert reports.kinds()["structure_failure"] == "coupled" and reports.kinds()["cantilever"] == "dem"
    scene = scene_of({"domain": {"min": [0, 0], "max": [1, 1]}, "report": {"type": "none"}})
    assert reports.make_report(scene, str(tmp_path)) is None
    assert cr.describe(None) == "" and reports.describe(None) == ""


@pytest.mark.parametrize("dim", [2, 3])
def test_snapshot_draws_every_phase(tmp_path, dim):
    """A picture with fluid, boundary, free solids, a bonded structure and walls, 2D and 3D
    (drawn in the x-last-axis plane): a valid PNG whose pixels hold the fluid blue, the solids'
    red/orange and the structure grey."""
    from matplotlib import image
    rng = np.random.default_rng(0)
    lo, hi = [0.0] * dim, [0.1] * dim
    scene = scene_of({"name": "snap", "dim": dim, "domain": {"min": lo, "max": hi}, "sph": {"dx": 0.004}})
    fx = rng.uniform(0.0, 0.05, (300, dim))
    fv = rng.normal(0.0, 0.3, (300, dim))
    bx = np.column_stack([np.linspace(0, 0.1, 50)] + [np.zeros(50)] * (dim - 1))
    nf, ns = 12, 6
    x = np.vstack([rng.uniform(0.06, 0.09, (nf, dim)),
                   np.column_stack([np.full(ns, 0.05)] + [np.full(ns, 0.05)] * (dim - 2) + [0.01 + 0.006 * np.arange(ns)])])
    kind = np.array([0] * nf + [1] * ns, np.int8)
    ids = np.arange(nf + ns, dtype=np.int32)[::-1].copy()
    pairs = np.column_stack([ids[nf:-1], ids[nf + 1:]])
    st = DEMState(id=ids, x=x, v=rng.normal(0, 0.1, x.shape), omega=np.zeros((nf + ns, 1 if dim == 2 else 3)),
                  radius=np.full(nf + ns, 0.003), mass=np.ones(nf + ns), kind=kind, bond_pairs=pairs)
    walls = [[[0.0] * dim, [0.0] * (dim - 1) + [0.1]], [[0.0] * dim, [0.1] + [0.0] * (dim - 1)]]
    path = str(tmp_path / f"snap{dim}.png")
    assert cr.snapshot_png(path, fx, fv, bx, st, 0.25, walls, scene) == path
    assert png_ok(path)
    img = image.imread(path)[..., :3]
    blue = (img[..., 2] > img[..., 0] + 0.2).sum()
    red = (img[..., 0] > img[..., 2] + 0.3).sum()
    grey = ((np.ptp(img, axis=2) < 0.03) & (img[..., 0] > 0.45) & (img[..., 0] < 0.75)).sum()
    assert blue > 500 and red > 50 and grey > 20
