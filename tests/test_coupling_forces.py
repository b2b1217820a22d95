"""Fluid–particle force laws (coupler/forces.py): closed forms, the reference terminal velocities,
Newton's third law of lubrication, and the drivers against plain-Python loops."""
import csv
import math
import os

import numpy as np
import pytest

from coupler.coupling import forces as F

REF = "/work/shared/reference-data/case5_terminal_velocity_analytic.csv"
if not os.path.exists(REF):
    REF = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "reference-data",
                       "case5_terminal_velocity_analytic.csv")


def reference_rows():
    with open(REF) as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


# ----------------------------------------------------------------------------- drag
@pytest.mark.parametrize("law,ref_law", [("ergun_wen_yu", "Schiller-Naumann"), ("di_felice", "DiFelice")])
def test_terminal_velocity_matches_reference_table(law, ref_law):
    """Single particle at ε = 1: ρ_p 1250, d 2.5 mm, water (μ 1e-3) and the benchmark fluid (μ 1e-2)."""
    rows = [r for r in reference_rows() if r["law"] == ref_law]
    assert len(rows) == 2
    for r in rows:
        mu = float(r["mu_Pa_s"])
        u = F.terminal_velocity(law, 1250.0, 1000.0, 2.5e-3, mu, g=9.81, eps=1.0)
        assert u == pytest.approx(float(r["U_terminal_m_s"]), rel=5e-3)
        assert 1000.0 * u * 2.5e-3 / mu == pytest.approx(float(r["Re_p"]), rel=5e-3)
        # the root balances net weight and drag to round-off
        vp = math.pi * 2.5e-3**3 / 6.0
        drag = F.DRAG[law](1.0, u, 2.5e-3, 1000.0, mu) * vp * u
        assert drag == pytest.approx(250.0 * 9.81 * vp, rel=1e-13)


def test_terminal_velocity_rising_particle_is_negative():
    up = F.terminal_velocity("ergun_wen_yu", 750.0, 1000.0, 2.5e-3, 1e-2)
    down = F.terminal_velocity("ergun_wen_yu", 1250.0, 1000.0, 2.5e-3, 1e-2)
    assert up == pytest.approx(-down, rel=1e-14)


def test_wen_yu_stokes_limit():
    """ε = 1, Re → 0: γ = (γ/V_p) V_p → 3π μ d (sphere), the deviation being 0.15 Re^0.687."""
    d, rho, mu = 2.5e-3, 1000.0, 1e-3
    vp = math.pi * d**3 / 6.0
    stokes = 3.0 * math.pi * mu * d
    assert F.drag_ergun_wen_yu(1.0, 0.0, d, rho, mu) * vp == pytest.approx(stokes, rel=1e-15)
    for re in (1e-9, 1e-10, 1e-12):
        u = re * mu / (rho * d)
        ratio = F.drag_ergun_wen_yu(1.0, u, d, rho, mu) * vp / stokes
        assert abs(ratio - 1.0) < 1e-6
        assert ratio - 1.0 == pytest.approx(0.15 * re**0.687, rel=1e-6)


def test_di_felice_low_re_limit_is_finite():
    """Re → 0: C_d|u| → 4.8² μ/(ε ρ d), χ → 3.7: γ/V_p → 0.75·23.04 μ ε^-2.7 / d²."""
    d, rho, mu = 2.5e-3, 1000.0, 1e-3
    for eps in (1.0, 0.7):
        limit = 0.75 * 23.04 * mu * eps**-2.7 / d**2
        assert F.drag_di_felice(eps, 0.0, d, rho, mu) == pytest.approx(limit, rel=1e-14)
        assert F.drag_di_felice(eps, 1e-15, d, rho, mu) == pytest.approx(limit, rel=1e-6)


def test_ergun_branch_equals_ergun_pressure_drop():
    """Fixed bed at ε = 0.4, superficial U, interstitial slip u = U/ε: the drag per unit mixture
    volume, (1−ε)/V_p particles × (γ/V_p) V_p u = β u, divided by ε is Ergun's Δp/L."""
    eps, d, mu, rho = 0.4, 2.5e-3, 1e-3, 1000.0
    for U in (1e-5, 1e-3, 0.05, 0.7):
        u = U / eps
        drag_per_volume = (1.0 - eps) * F.drag_ergun_wen_yu(eps, u, d, rho, mu) * u
        assert drag_per_volume / eps == pytest.approx(F.ergun_pressure_gradient(U, eps, d, mu, rho), rel=1e-12)


def test_drag_none_and_unknown_names():
    assert F.drag_none(0.5, 1.0, 1e-3, 1000.0, 1e-3) == 0.0
    with pytest.raises(ValueError, match="di_felice.*ergun_wen_yu.*none"):
        F.make_particle_forces("wen_yu", "pressure_gradient")
    with pytest.raises(ValueError, match="archimedes.*none.*paper_eq25.*pressure_gradient"):
        F.make_particle_forces("ergun_wen_yu", "eq25")
    with pytest.raises(ValueError, match="none.*reynolds"):
        F.make_lubrication("stokes")


# ----------------------------------------------------------------------------- buoyancy
def test_buoyancy_laws():
    vol, rho, eps = 0.125, 1000.0, 0.75           # dyadic values: the products are exact
    g = (0.0, -9.75, 0.0)
    gp = tuple(rho * gk for gk in g)               # hydrostatic: ∇p = ρ g
    archimedes = tuple(-rho * vol * gk for gk in g)
    assert F.buoyancy_pressure_gradient(vol, eps, 1.0, *gp, rho, *g) == archimedes
    # partly out of the fluid: the wetted share (wet fraction capped at 1)
    assert F.buoyancy_pressure_gradient(vol, eps, 0.5, *gp, rho, *g) == tuple(0.5 * a for a in archimedes)
    assert F.buoyancy_pressure_gradient(vol, eps, 1.3, *gp, rho, *g) == archimedes
    assert F.buoyancy_archimedes(vol, eps, 1.0, 0.0, 0.0, 0.0, rho, *g) == archimedes
    assert F.buoyancy_archimedes(vol, eps, 0.5, 0.0, 0.0, 0.0, rho, *g) == tuple(0.5 * a for a in archimedes)
    assert F.buoyancy_archimedes(vol, eps, 1.3, 0.0, 0.0, 0.0, rho, *g) == archimedes     # wet capped at 1
    b = F.buoyancy_paper_eq25(vol, eps, 1.0, 0.0, 0.0, 0.0, rho, *g)
    assert b == (0.0, eps * rho * vol * 9.75, 0.0)                                     # ε ρ V |g| upwards
    assert F.buoyancy_paper_eq25(vol, eps, 0.5, 0.0, 0.0, 0.0, rho, *g) == (0.0, 0.5 * b[1], 0.0)
    assert F.buoyancy_none(vol, eps, 1.0, *gp, rho, *g) == (0.0, 0.0, 0.0)
    # the docstring's reason for the default: under eq. 25 a neutrally buoyant particle sinks at (1−ε) g
    mass = rho * vol
    assert (mass * g[1] + b[1]) / mass == pytest.approx((1.0 - eps) * g[1], rel=1e-15)
    # a dry particle in a pressure-free region gets no pressure-gradient force
    assert F.buoyancy_pressure_gradient(vol, eps, 0.0, 0.0, 0.0, 0.0, rho, *g) == (-0.0, -0.0, -0.0)


# ----------------------------------------------------------------------------- lubrication
MU, CUT, GMIN = 1e-3, 5e-4, 1e-5


def lub_pair(xi, xj, vi, vj, di, dj):
    """Eq. 24 for one pair written out with numpy: (F_i, F_j)."""
    r = xi - xj
    n = r / np.linalg.norm(r)
    gap = np.linalg.norm(r) - 0.5 * (di + dj)
    if gap >= CUT:
        return np.zeros_like(xi), np.zeros_like(xi)
    c = 3.0 * math.pi * MU * (0.5 * (di + dj)) ** 2 / (8.0 * max(gap, GMIN))
    f = -c * np.dot(vi - vj, n) * n
    return f, -f


def run_lub(x, v, d, wet, pairs=None, period=None):
    if pairs is None:
        pairs = np.array([[0, 1]], dtype=np.int64)
    out = np.zeros_like(x)
    if period is None:
        F.lubrication_forces(pairs, x, v, d, wet, MU, CUT, GMIN, F.lubrication_reynolds, out)
    else:
        F.lubrication_forces(pairs, x, v, d, wet, MU, CUT, GMIN, F.lubrication_reynolds, out, period)
    return out


@pytest.mark.parametrize("gap", [2e-4, 3e-5, GMIN / 10.0, -1e-5])
def test_lubrication_two_approaching_particles(gap):
    di, dj = 2e-3, 3e-3
    n = np.array([0.6, -0.48, 0.64])                         # unit vector
    xj = np.array([0.01, 0.02, 0.03])
    xi = xj + (0.5 * (di + dj) + gap) * n
    vi, vj = np.array([-0.3, 0.1, -0.2]), np.array([0.05, -0.02, 0.1])
    vn = np.dot(vi - vj, n)
    assert vn < 0.0                                          # approaching
    out = run_lub(np.array([xi, xj]), np.array([vi, vj]), np.array([di, dj]), np.ones(2))
    s = max(gap, GMIN)
    magnitude = 3.0 * math.pi * MU * (0.5 * (di + dj)) ** 2 * abs(vn) / (8.0 * s)
    np.testing.assert_allclose(out[0], magnitude * n, rtol=1e-12)       # along +n: pushes i away
    np.testing.assert_array_equal(out[1], -out[0])
    assert F.lubrication_coefficient(gap, di, dj, MU, CUT, GMIN) == pytest.approx(magnitude / abs(vn), rel=1e-14)


def test_lubrication_cutoff_dry_and_null_model():
    di = dj = 2e-3
    x = np.array([[0.0, 0.0], [di + CUT, 0.0]])             # gap = cutoff exactly: no force
    v = np.array([[1.0, 0.0], [-1.0, 0.0]])
    d = np.array([di, dj])
    assert not run_lub(x, v, d, np.ones(2)).any()
    x[1, 0] = di + 0.99 * CUT
    assert run_lub(x, v, d, np.ones(2))[0, 0] < 0.0           # inside: i pushed towards -x, away from j
    assert not run_lub(x, v, d, np.array([1.0, 0.0])).any()   # one dry partner: no force
    out = np.zeros_like(x)
    F.lubrication_forces(np.array([[0, 1]]), x, v, d, np.ones(2), MU, CUT, GMIN, F.lubrication_none, out)
    assert not out.any()
    assert F.lubrication_coefficient(CUT * 1.01, di, dj, MU, CUT, GMIN) == 0.0


def brute_pairs(x, radius, cutoff, period=None):
    dx = x[:, None, :] - x[None, :, :]
    if period is not None:
        p = np.asarray(period, dtype=float)
        per = p > 0
        dx[..., per] -= p[per] * np.floor(dx[..., per] / p[per] + 0.5)
    gap = np.linalg.norm(dx, axis=-1) - radius[:, None] - radius[None, :]
    i, j = np.nonzero(np.triu(gap < cutoff, k=1))
    return np.stack([i, j], axis=1).astype(np.int64)


@pytest.mark.parametrize("dim", [2, 3])
def test_candidate_pairs_equal_brute_force(rng, dim):
    n = 300
    box = np.array([0.03, 0.02, 0.025])[:dim]
    x = rng.random((n, dim)) * box + 0.01                     # domain [0.01, 0.01 + box)
    radius = rng.uniform(0.5e-3, 1.5e-3, n)
    got = F.candidate_pairs(x, radius, CUT)
    want = brute_pairs(x, radius, CUT)
    assert got.dtype == np.int64 and len(want) > 20
    np.testing.assert_array_equal(got, want)
    # periodic along axis 0 only (and along every axis)
    for period in (np.r_[box[0], np.zeros(dim - 1)], box):
        got = F.candidate_pairs(x, radius, CUT, period=period)
        want = brute_pairs(x, radius, CUT, period)
        np.testing.assert_array_equal(got, want)
        raw = np.abs(x[want[:, 0], 0] - x[want[:, 1], 0])
        assert (raw > 0.5 * box[0]).any()                     # some pairs wrap around
    assert F.candidate_pairs(x[:1], radius[:1], CUT).shape == (0, 2)


@pytest.mark.parametrize("dim", [2, 3])
def test_lubrication_random_set_newton_and_reference(rng, dim):
    n = 200
    box = np.array([0.02, 0.015, 0.012])[:dim]
    x = rng.random((n, dim)) * box
    v = rng.normal(0.0, 0.1, (n, dim))
    d = rng.uniform(1.5e-3, 2.5e-3, n)
    wet = np.where(rng.random(n) < 0.15, 0.0, rng.uniform(0.2, 1.2, n))
    for period in (None, box):
        pairs = F.candidate_pairs(x, 0.5 * d, CUT, period)
        assert len(pairs) > 50
        out = run_lub(x, v, d, wet, pairs, period)
        # Newton's third law: the forces sum to zero to round-off
        assert np.abs(out.sum(axis=0)).max() <= 1e-14 * np.abs(out).sum()
        # the same forces pair by pair in numpy (minimum image done here by shifting x_j)
        ref = np.zeros_like(x)
        for i, j in pairs:
            if wet[i] > 0.0 and wet[j] > 0.0:
                xj = x[j].copy()
                if period is not None:
                    xj += period * np.round((x[i] - xj) / period)
                fi, fj = lub_pair(x[i], xj, v[i], v[j], d[i], d[j])
                ref[i] += fi
                ref[j] += fj
        assert np.abs(ref).max() > 0.0
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
        assert not out[wet == 0.0].any()


# ----------------------------------------------------------------------------- particle_forces
def python_particle_forces(drag, buoyancy, eps, u_f, v, grad_p, wet, d, vol, rho_f, mu, g3):
    n, dim = v.shape
    gamma = np.zeros(n)
    force = np.zeros((n, dim))
    for i in range(n):
        if wet[i] <= 0.0:
            continue
        slip = np.linalg.norm(u_f[i] - v[i])
        gamma[i] = drag.py_func(eps[i], slip, d[i], rho_f, mu) * vol[i] * min(wet[i], 1.0)   # wetted share
        gp = np.zeros(3)
        gp[:dim] = grad_p[i]
        force[i] = buoyancy.py_func(vol[i], eps[i], wet[i], *gp, rho_f, *g3)[:dim]
    return gamma, force


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("drag,buoyancy", [("ergun_wen_yu", "pressure_gradient"), ("di_felice", "archimedes"),
                                           ("ergun_wen_yu", "paper_eq25"), ("none", "none")])
def test_particle_forces_equal_python_loop(rng, dim, drag, buoyancy):
    n = 400
    rho_f, mu = 1000.0, 1e-3
    d = rng.uniform(1e-3, 3e-3, n)
    vol = math.pi * d**3 / 6.0 if dim == 3 else math.pi * d**2 / 4.0
    eps = rng.uniform(0.4, 1.0, n)                          # both Gidaspow branches
    u_f = rng.normal(0.0, 0.5, (n, dim))
    v = rng.normal(0.0, 0.5, (n, dim))                      # Re from ~0 to > 1000
    v[:5] = u_f[:5]                                         # zero slip
    grad_p = rng.normal(0.0, 1e4, (n, dim))
    wet = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0.05, 1.3, n))
    g3 = np.array([0.0, -9.81, 0.0]) if dim == 2 else np.array([0.3, -0.2, -9.81])
    gamma = np.full(n, np.nan)
    force = np.full((n, dim), np.nan)
    fn = F.make_particle_forces(drag, buoyancy)
    fn(None, None, eps, u_f, v, grad_p, wet, d, vol, rho_f, mu, g3, gamma, force)
    ref_gamma, ref_force = python_particle_forces(F.DRAG[drag], F.BUOYANCY[buoyancy], eps, u_f, v, grad_p,
                                                  wet, d, vol, rho_f, mu, g3)
    np.testing.assert_allclose(gamma, ref_gamma, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(force, ref_force, rtol=1e-12, atol=0.0)
    dry = wet == 0.0
    assert dry.sum() > 20
    assert not gamma[dry].any() and not force[dry].any()
    if drag != "none":
        assert (gamma[~dry] > 0.0).all()
    re = eps * rho_f * d * np.linalg.norm(u_f - v, axis=1) / mu
    assert re.max() > 1000.0 and (eps < 0.8).any() and (eps >= 0.8).any()
