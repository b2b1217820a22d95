"""Single particles through the whole SPH–DEM coupling step (coupler/coupling.py): terminal
velocity against the drag law, neutral buoyancy, the acceleration at release, the momentum
exchange per step, and a dry particle.

The scenes are cases/sedimentation_2d.yaml (and _3d) made cheap: a shorter box, a numerical sound
speed of 5 m/s (fluid.max_velocity = 0.5: Mach ≤ 0.01 for these settling speeds) and a soft contact
stiffness (youngs_modulus 1e5: one DEM sub-step per SPH step; no contacts happen).  Steps are taken
by hand (solver.next_dt, coupling.advance, solver.step) so every step can be inspected.

Why the test compares the slip |ū_f − v_p| and not the particle velocity with the drag law's
terminal velocity: the drag law (eqs. 19–23) balances the net weight with γ (ū_f − v_p); the
particle's own velocity also contains the fluid velocity at the particle, which in the unresolved
model is the fluid dragged along by the reaction (eqs. 47–48) plus the displaced fluid flowing
back up, both set by the box and h_c, not by the drag law.  Both are reported.

The drag law at ε = 1 reproducing reference-data/case5_terminal_velocity_analytic.csv is
tests/test_coupling_forces.py::test_terminal_velocity_matches_reference_table.
"""
import math
import os

import numpy as np
import pytest

from coupler.coupling import forces
from coupler.reports.coupled import response_time
from coupler.run import make_run as CoupledRun
from coupler.scene.load import load_scene
from sph.kernels import Kernel

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASE_2D = os.path.join(ROOT, "cases", "sedimentation_2d.yaml")
CASE_3D = os.path.join(ROOT, "cases", "sedimentation_3d.yaml")
G = 9.81
FAST = ["dem_particles[0].youngs_modulus=1.0e5", "fluid.max_velocity=0.5", "output.snapshots=[]",
        "output.progress=false", "output.checkpoint_every=100.0", "output.every=100.0"]
# 2D: fluid 0.0195 x 0.045 m, the disc 12 mm (> 2 h_c = 10 mm) below the surface
BOX_2D = ["fluid_blocks[0].max=[0.0195,0.045]", "walls[0].max=[0.0195,0.05]", "domain.max=[0.026,0.055]",
          "dem_particles[0].positions=[[0.00975,0.033]]"]


def make_run(path, overrides, out):
    scene = load_scene(path, FAST + list(overrides))
    return scene, CoupledRun(scene, str(out), quiet=True)


def advance(run, t_end=None, n_steps=None, each=None):
    """Step the coupled run by hand to t_end or for n_steps; each(run, dt) after every step."""
    s, c = run.solver, run.coupling
    k = 0
    while (t_end is None or s.t < t_end - 1e-12) and (n_steps is None or k < n_steps):
        dt, _, _ = s.next_dt()
        if t_end is not None:
            dt = min(dt, t_end - s.t)
        c.advance(dt)
        s.step(dt)
        k += 1
        if each is not None:
            each(run, dt)


class Recorder:
    """Per step: t, the first solid's x, v, the slip ū_f − v_p, ε_p, S_p, buoyancy, γ, residual."""

    def __init__(self):
        self.rows = {k: [] for k in ("t", "x", "v", "slip", "eps", "wet", "fb", "gamma", "residual", "gradp")}

    def __call__(self, run, dt):
        st = run.adapter.state()
        c = run.coupling
        k = int(np.argsort(st.id)[0])
        r = self.rows
        r["t"].append(run.solver.t)
        r["x"].append(st.x[k].copy())
        r["v"].append(st.v[k].copy())
        r["slip"].append(c.slip[0].copy())
        r["eps"].append(c.eps_s[0])
        r["wet"].append(c.wet[0])
        r["fb"].append(c.f_explicit[0].copy())
        r["gamma"].append(c.gamma[0])
        r["residual"].append(c.last_residual)
        r["gradp"].append(c.gradp[0].copy())

    def arrays(self):
        return {k: np.array(v) for k, v in self.rows.items()}


def lattice_gradient_factor(kernel, dim, h_over_dx):
    """M = −Σ_j V_j (x_i − x_j)_a ∂_a W_ij on a square/cubic lattice (no sum over a): the factor by
    which the SPH pressure gradient of eq. 43 sees a linear pressure field (1 for an exact
    operator)."""
    k = Kernel(kernel, dim, h_over_dx)
    n = int(math.ceil(2 * h_over_dx)) + 1
    g = np.arange(-n, n + 1, dtype=float)
    pts = np.array(np.meshgrid(*([g] * dim))).reshape(dim, -1).T      # x_j − x_i, dx = 1
    r = np.linalg.norm(pts, axis=1)
    m = (r > 0) & (r < 2 * h_over_dx)
    dfq = np.array([k.dfq(q) for q in r[m] / h_over_dx])
    grad = (k.f_scale * dfq)[:, None] * (-pts[m])                       # ∇_i W_ij = f_scale dfq (x_i − x_j)
    return float(-np.sum(-pts[m][:, 0] * grad[:, 0]))


# ------------------------------------------------------------------------------ 1. terminal velocity
def settle(path, overrides, t_end, tmp_path):
    scene, run = make_run(path, overrides, tmp_path)
    rec = Recorder()
    advance(run, t_end=t_end, each=rec)
    r = rec.arrays()
    blk = scene["dem_particles"][0]
    d, rho_p = 2 * blk["radius"], blk["density"]
    rho_f, mu = scene["fluid"]["density"], scene["fluid"]["viscosity"]
    law = scene["coupling"]["drag"]
    eps0 = float(np.mean(r["eps"]))
    tau = response_time(law, rho_p, rho_f, d, mu, G, eps0)
    ax = scene["dim"] - 1
    steady = r["t"] >= 5.0 * tau                           # the report's start-up: 5 m/γ
    eps = float(np.mean(r["eps"][steady]))
    pred = forces.terminal_velocity(law, rho_p, rho_f, d, mu, G, eps)
    out = {"tau": tau, "eps": eps, "pred": pred, "pred_eps1": forces.terminal_velocity(law, rho_p, rho_f, d, mu, G),
           "slip": float(np.mean(r["slip"][steady, ax])), "velocity": float(-np.mean(r["v"][steady, ax])),
           "wet": float(np.mean(r["wet"][steady])), "rows": int(steady.sum()), "drop": float(r["x"][0, ax] - r["x"][-1, ax]),
           "d": d}
    print({k: round(v, 6) if isinstance(v, float) else v for k, v in out.items()})
    return out


def check_terminal(res):
    """The slip in the steady phase (from 5 m/γ) is the drag law's terminal velocity at the
    measured ε_p to 3%; the particle did not come near the floor (the box is tall enough)."""
    assert res["rows"] >= 50
    assert res["slip"] == pytest.approx(res["pred"], rel=0.03)


def test_terminal_velocity_2d_mu001(tmp_path):
    """2D disc, μ = 0.01 Pa s (Re ≈ 11), archimedes buoyancy, 0.16 s (m/γ = 0.022 s, so the steady
    phase is 0.11–0.16 s).  Measured: slip 0.04274 m/s vs the drag law at ε_p = 0.946:
    0.04245 m/s (1.007; the wet fraction S_p = 0.997 < 1 trims the buoyancy, +0.5% of the
    speed); particle velocity 0.04336 m/s (1.021: the fluid at the disc moves down at ~0.6 mm/s);
    at ε = 1 the law gives 0.04694 m/s (case5 table)."""
    res = settle(CASE_2D, BOX_2D + ["coupling.buoyancy=archimedes"], 0.16, tmp_path)
    check_terminal(res)
    assert res["pred_eps1"] == pytest.approx(0.04694, rel=5e-4)      # case5_terminal_velocity_analytic.csv


@pytest.mark.validate
def test_terminal_velocity_2d_water(tmp_path):
    """2D disc in water (μ = 1e-3 Pa s, Re ≈ 250, m/γ = 0.051 s): a taller box (0.1 m of fluid), 0.45 s.
    Measured: slip 0.10070 m/s vs the drag law at ε_p = 0.946: 0.09949 m/s (1.012); disc velocity
    0.09751 m/s (0.980); 0.10685 m/s at ε = 1 (case5 table)."""
    box = ["fluid_blocks[0].max=[0.0195,0.1]", "walls[0].max=[0.0195,0.105]", "domain.max=[0.026,0.11]",
           "dem_particles[0].positions=[[0.00975,0.088]]", "fluid.viscosity=0.001", "coupling.buoyancy=archimedes",
           "fluid.max_velocity=1.0"]
    res = settle(CASE_2D, box, 0.45, tmp_path)
    check_terminal(res)


@pytest.mark.validate
@pytest.mark.parametrize("mu,t_end", [(0.01, 0.25), (0.001, 0.45)])
def test_terminal_velocity_3d(tmp_path, mu, t_end):
    """3D sphere (cases/sedimentation_3d.yaml), μ = 0.01 and water; water in a box 0.1 m tall.
    Measured at μ = 0.01: slip 0.04580 m/s vs the drag law at ε_p = 0.981: 0.04534 m/s (1.010);
    sphere velocity 0.04344 m/s (0.958).  Water: slip 0.10616 m/s vs 0.10425 m/s at ε_p = 0.981
    (1.018); sphere velocity 0.10637 m/s (1.020).  (make validate: ~34 min for the three on a
    loaded 2-core machine, most of it the 3D water run.)"""
    tall = ["fluid_blocks[0].max=[0.02,0.02,0.1]", "walls[0].max=[0.02,0.02,0.105]", "domain.max=[0.028,0.028,0.11]",
            "dem_particles[0].positions=[[0.01,0.01,0.088]]"] if mu < 0.005 else []
    res = settle(CASE_3D, tall + [f"fluid.viscosity={mu}", "fluid.max_velocity=1.0"], t_end, tmp_path)
    check_terminal(res)


# ------------------------------------------------------------------------------ 2. neutral buoyancy
def neutral(buoyancy, tmp_path, t_end=0.2):
    scene, run = make_run(CASE_2D, BOX_2D + [f"coupling.buoyancy={buoyancy}", "dem_particles[0].density=1000.0",
                                             "fluid.max_velocity=1.5"],   # c_s = 15 m/s: quieter fluid
                          tmp_path)
    rec = Recorder()
    advance(run, t_end=t_end, each=rec)
    return scene, rec.arrays()


def test_neutrally_buoyant_particle_stays_put_archimedes(tmp_path):
    """ρ_p = ρ_f with Archimedes' buoyancy: the particle moves less than 0.05 d in 0.2 s of still
    water (measured: 0.016 d)."""
    scene, r = neutral("archimedes", tmp_path)
    d = 2 * scene["dem_particles"][0]["radius"]
    disp = np.max(np.linalg.norm(r["x"] - r["x"][0], axis=1))
    print("max displacement / d", disp / d)
    assert disp < 0.05 * d


@pytest.fixture(scope="module")
def neutral_pressure_gradient(tmp_path_factory):
    return neutral("pressure_gradient", tmp_path_factory.mktemp("neutral_pg"))


def test_pressure_gradient_buoyancy_bias_is_the_sph_gradient_normalisation(neutral_pressure_gradient):
    """Why the pressure-gradient buoyancy lifts a neutral particle: the fluid settles into the
    equilibrium of eq. 43's discrete gradient, which on the initial square lattice at h/dx = 1.3
    sees a linear field at M = 0.974 of its slope (lattice_gradient_factor), so the true pressure
    gradient becomes ρ_f g / M; the least-squares fit at the solid (exact for linear fields) then
    gives −V_p ∇p = ρ_f V_p g / M, 2.7% more than Archimedes.  Over the first 0.05 s the sampled
    gradient is 1/M of ρ_f g to 1% (measured 1.030 vs 1/M = 1.027); it relaxes later as the
    lattice disorders."""
    scene, r = neutral_pressure_gradient
    early = r["t"] <= 0.05
    ratio = float(np.mean(r["gradp"][early, 1]) / (-scene["fluid"]["density"] * G))
    M = lattice_gradient_factor(scene["sph"]["kernel"], 2, scene["sph"]["h_over_dx"])
    print("sampled grad p / (rho g)", ratio, "1/M", 1 / M)
    assert M == pytest.approx(0.97392, abs=1e-5)
    assert ratio == pytest.approx(1.0 / M, rel=0.01)
    assert ratio > 1.015                                     # not 1: the bias is there


@pytest.mark.xfail(strict=True, reason="pressure_gradient buoyancy lifts a neutral particle by 0.26 d in 0.2 s: "
                   "the fluid's equilibrium gradient is rho_f g / M, M = 0.974 the SPH gradient factor at "
                   "h/dx = 1.3 (test above), plus the pressure field of the particle's own buoyancy reaction; "
                   "taking grad p from the fluid's own acceleration, rho_f (g - a_f), was tried and is worse "
                   "(1.059 rho_f g, 0.9 d): a_f holds up that reaction too. Needs the self-field removed")
def test_neutrally_buoyant_particle_stays_put_pressure_gradient(neutral_pressure_gradient):
    scene, r = neutral_pressure_gradient
    d = 2 * scene["dem_particles"][0]["radius"]
    disp = np.max(np.linalg.norm(r["x"] - r["x"][0], axis=1))
    print("max displacement / d", disp / d)
    assert disp < 0.05 * d


# ------------------------------------------------------------------------------ 3. release
@pytest.mark.parametrize("buoyancy", ["archimedes", "pressure_gradient"])
@pytest.mark.parametrize("rho_p", [1250.0, 2500.0])
def test_acceleration_at_release(tmp_path, buoyancy, rho_p):
    """Released at rest, the particle accelerates at (1 − ρ_f/ρ_p) g (no added mass in the model)
    before the drag grows: v(t)/t over the first 3 steps (t ≈ 3e-4 s ≪ m/γ ≈ 0.02 s; the drag
    deficit is ≈ t/(2 m/γ) < 1%) within 2%."""
    scene, run = make_run(CASE_2D, BOX_2D + [f"coupling.buoyancy={buoyancy}", f"dem_particles[0].density={rho_p}"],
                          tmp_path)
    rec = Recorder()
    advance(run, n_steps=3, each=rec)
    r = rec.arrays()
    a = -r["v"][-1, 1] / r["t"][-1]
    expect = (1.0 - 1000.0 / rho_p) * G
    print(buoyancy, rho_p, "a / expected", a / expect, "t", r["t"][-1])
    assert a == pytest.approx(expect, rel=0.02)
    assert abs(r["v"][-1, 0]) < 1e-3 * abs(r["v"][-1, 1])


# ------------------------------------------------------------------------------ 4. momentum exchange
def test_momentum_exchange_sums_to_zero_every_step(tmp_path):
    """Five particles (different densities and radii, one near a side wall, one half out of the
    water, supports overlapping), 150 steps: at every step the coupling's own per-step residual
    |ΣJ + Σ m Δv| / Σ|J| (coupling.last_residual, computed in advance() from that step's J and Δv
    only) is below 1e-12, and so is an independent balance: the fluid momentum change during
    advance() against the DEM's momentum change less gravity (no contacts)."""
    pos = "[[0.00975,0.033],[0.0135,0.030],[0.0022,0.02],[0.008,0.044],[0.0165,0.012]]"
    ov = BOX_2D + ["coupling.buoyancy=pressure_gradient", f"dem_particles[0].positions={pos}",
                   "coupling.lubrication=none", "dem_particles[0].density=1600.0"]
    scene, run = make_run(CASE_2D, ov, tmp_path)
    s, c = run.solver, run.coupling
    f = s.fluid
    assert c.free_ids.size == 5
    wet = []
    for _ in range(150):
        dt, _, _ = s.next_dt()
        st0 = run.adapter.state()
        pf0 = (f.m[:, None] * f.v).sum(axis=0)
        pd0 = (st0.mass[:, None] * st0.v).sum(axis=0)
        c.advance(dt)
        st1 = run.adapter.state()
        pf1 = (f.m[:, None] * f.v).sum(axis=0)
        pd1 = (st1.mass[:, None] * st1.v).sum(axis=0)
        gravity = st1.mass.sum() * dt * np.array([0.0, -G])
        scale = float(np.abs(st1.mass[:, None] * st1.v).sum() + np.abs(pd1 - pd0 - gravity).sum())   # Σ|m v| + |ΣJ|
        assert c.last_residual < 1e-12
        assert np.abs((pd1 - pd0 - gravity) + (pf1 - pf0)).max() < 1e-12 * scale
        wet.append(c.wet.copy())
        s.step(dt)
    assert np.abs(c.momentum_to_dem + c.momentum_from_fluid).max() < 1e-12 * np.abs(c.momentum_to_dem).max()
    wet = np.array(wet)
    assert wet[:, 3].max() < 0.9 and wet[:, 3].min() > 0.1          # the one at the surface is partly wet


# ------------------------------------------------------------------------------ 5. dry particle
def test_dry_particle_feels_no_fluid_and_falls_at_g(tmp_path):
    """A particle 12 mm (> 2 h_c) above the free surface: S_p = 0, no drag, no buoyancy, the fluid
    gets nothing back, and it falls at g: v = −g t to round-off over 100 steps."""
    ov = BOX_2D + ["coupling.buoyancy=pressure_gradient", "dem_particles[0].positions=[[0.00975,0.058]]",
                   "domain.max=[0.026,0.07]", "walls[0].max=[0.0195,0.065]"]
    scene, run = make_run(CASE_2D, ov, tmp_path)
    c = run.coupling
    v0 = run.solver.fluid.v.copy()
    rec = Recorder()
    dv_max = []
    advance(run, n_steps=100, each=lambda r_, dt: (rec(r_, dt), dv_max.append(float(np.abs(c.dv).max()))))
    r = rec.arrays()
    assert np.all(r["wet"] == 0.0) and np.all(r["gamma"] == 0.0) and np.all(r["fb"] == 0.0)
    assert max(dv_max) == 0.0
    assert np.allclose(r["v"][:, 1], -G * r["t"], rtol=1e-12, atol=1e-15)
    assert np.all(r["v"][:, 0] == 0.0)
    assert run.solver.fluid.v.shape == v0.shape
