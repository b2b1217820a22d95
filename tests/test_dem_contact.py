"""Reference DEM, linear contact: closed forms of the spring–dashpot impact, energy conservation
without dissipation, rolling and slipping on an incline (PAPER.md §3)."""
import math
import os

import numpy as np
import pytest

from dem_adapters.reference.engine import ReferenceDEM

KN = 1.0e6        # N/m
R = 0.01          # m
RHO = 2500.0      # kg/m³


def mass_of(dim, r=R, rho=RHO):
    return rho * math.pi * r * r if dim == 2 else rho * 4.0 / 3.0 * math.pi * r**3


def head_on(dim, beta, wall, attractive=True, pulls=None):
    """Two discs/spheres (or one and a wall) meeting at 1 m/s; returns (e, contact duration, k,
    m_eff, beta).  attractive: the engine's attractive_normal_force; pulls (a list): gets the
    force along x on particle 0 at each step it touches where that force pulls it forward (> 0)."""
    lo, hi = -np.full(dim, 0.05), np.full(dim, 0.05)      # a tight domain: the cell grid is O(cells)
    dem = ReferenceDEM(dim, lo, hi, gravity=None, attractive_normal_force=attractive)
    x = np.zeros((1 if wall else 2, dim))
    v = np.zeros_like(x)
    x[0, 0], v[0, 0] = -1.5 * R, 1.0
    if not wall:
        x[1, 0], v[1, 0] = 1.5 * R, -1.0
    else:
        # a wall through x = R/2 (normal along x), 2 R in front of the particle's surface
        axis = [0.0, 1.0] + [0.0] * (dim - 2)
        dem.walls.add("wall", [0.5 * R] + [0.0] * (dim - 1), axis, math.inf,
                      [0.0, 0.0, 1.0] if dim == 3 else None, math.inf if dim == 3 else 0.0)
    dem.add_particles(x, R, RHO, KN, KN, 0.0, beta_n=beta, v=v)
    m = mass_of(dim)
    m_eff = m if wall else 0.5 * m
    # the series stiffness of a pair is KN/2; a rigid wall gives KN
    k = KN if wall else 0.5 * KN
    period = math.pi / math.sqrt(k / m_eff * (1 - beta**2))
    dt = period / 1000
    v_in = 1.0 if wall else 2.0
    touching, steps = False, 0
    for _ in range(200000):
        dem.step(dt)
        c = dem.p.c_n.sum() > 0
        steps += c
        if pulls is not None and c:
            f0 = dem.by_id("force")[0, 0]
            if f0 > 0.0:
                pulls.append(f0)
        if touching and not c:
            break
        touching = touching or c
    vx = dem.by_id("v")[:, 0]
    v_out = -vx[0] if wall else vx[1] - vx[0]
    return v_out / v_in, steps * dt, k, m_eff, beta


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("beta", [0.0, 0.1, 0.4])
@pytest.mark.parametrize("wall", [False, True])
def test_normal_impact_restitution_and_duration(dim, beta, wall):
    e, duration, k, m_eff, beta = head_on(dim, beta, wall)
    e_exact = math.exp(-math.pi * beta / math.sqrt(1 - beta**2))
    t_exact = math.pi / math.sqrt(k / m_eff * (1 - beta**2))
    assert e == pytest.approx(e_exact, rel=0.01)
    assert duration == pytest.approx(t_exact, rel=0.01)


def test_clipped_restitution_solves_the_clipped_oscillator():
    """contact_law.clipped_restitution (Schwager & Pöschel's closed form) against the 1-DOF
    oscillator δ'' = -ω0² δ - 2βω0 δ' integrated here in small steps until its force ω0² δ +
    2βω0 δ' reaches zero: e and ω0 t_c to 1e-4, and the overlap's end after it (force-free);
    at β = 0 the undamped e = 1, ω0 t_c = π."""
    from coupler.reports.contact_law import clipped_overlap_time, clipped_restitution, linear_restitution
    assert clipped_restitution(0.0) == pytest.approx((1.0, math.pi), rel=1e-12)
    for beta in (0.1, 0.3, 0.5, 0.65):
        h, d, u, t = 2e-5, 0.0, 1.0, 0.0                   # ω0 = 1, v0 = 1
        while True:                                       # velocity Verlet (a depends on u: midpoint)
            a = -d - 2 * beta * u
            um = u + 0.5 * h * a
            d += h * um
            u = um + 0.5 * h * (-d - 2 * beta * um)
            t += h
            if d + 2 * beta * u <= 0.0 and t > 0.1:
                break
        e, tc = clipped_restitution(beta)
        assert e == pytest.approx(-u, rel=1e-4), beta
        assert tc == pytest.approx(t, rel=1e-4), beta
        assert e > math.exp(-math.pi * beta / math.sqrt(1 - beta * beta))   # the pull dropped: livelier
        # force-free from here: the overlap closes at t + d / |u|, contact_law.clipped_overlap_time
        assert clipped_overlap_time(beta) == pytest.approx(t + d / -u, rel=1e-4), beta
    assert clipped_overlap_time(0.0) == pytest.approx(math.pi, rel=1e-12)
    assert linear_restitution(0.3) == pytest.approx((math.exp(-0.3 * math.pi / math.sqrt(0.91)), math.pi / math.sqrt(0.91)))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("beta", [0.1, 0.4])
@pytest.mark.parametrize("wall", [False, True])
def test_a_normal_force_clipped_at_zero_never_pulls_and_restitutes_as_schwager_poeschel(dim, beta, wall):
    """dem.attractive_normal_force false: no step of the contact pulls the particles together
    (with the default law the dashpot does, at its end), and the restitution is the clipped
    oscillator's (Schwager & Pöschel 2007) to 1% (1000 steps per contact)."""
    from coupler.reports.contact_law import clipped_restitution
    pulls_linear, pulls_clipped = [], []
    head_on(dim, beta, wall, attractive=True, pulls=pulls_linear)
    e, _, _, _, _ = head_on(dim, beta, wall, attractive=False, pulls=pulls_clipped)
    assert pulls_linear and not pulls_clipped
    assert e == pytest.approx(clipped_restitution(beta)[0], rel=0.01)


def test_head_on_impact_conserves_momentum():
    """Unequal masses, with damping: total momentum is conserved to round-off every step."""
    dem = ReferenceDEM(2, [-0.1, -0.1], [0.1, 0.1], gravity=None)
    dem.add_particles([[-0.0131, 0.001], [0.0131, -0.002]], [0.01, 0.015], RHO, KN, KN, 0.5, beta_n=0.3, beta_s=0.2,
                      v=[[1.0, 0.2], [-0.5, 0.0]])
    p0 = (dem.p.mass[:, None] * dem.p.v).sum(axis=0)
    scale = np.abs(dem.p.mass[:, None] * dem.p.v).sum()
    for _ in range(3000):
        dem.step(2e-6)
        p = (dem.p.mass[:, None] * dem.p.v).sum(axis=0)
        # exact pair antisymmetry leaves only the rounding of v += h F/m (~1e-16 per step)
        np.testing.assert_allclose(p, p0, rtol=0, atol=1e-13 * scale)
    assert dem.p.c_n.sum() == 0 and dem.p.v[0, 0] < 0      # they met and separated


def total_energy(dem):
    """Kinetic + rotational + elastic contact energy, computed here from positions (no engine
    bookkeeping): ½ k ov² per particle pair (series stiffness) and per wall contact."""
    p = dem.p
    ke = 0.5 * (p.mass * (p.v**2).sum(axis=1)).sum() + 0.5 * (p.inertia * (p.w**2).sum(axis=1)).sum()
    d = p.x[:, None, :] - p.x[None, :, :]
    dist = np.sqrt((d**2).sum(axis=2))
    ov = (p.radius[:, None] + p.radius[None, :]) - dist
    np.fill_diagonal(ov, 0.0)
    k = p.kn[:, None] * p.kn[None, :] / (p.kn[:, None] + p.kn[None, :])
    pe = 0.25 * (k * np.maximum(ov, 0.0)**2).sum()        # each pair counted twice
    for o, e1 in zip(dem.walls.o, dem.walls.e1):
        normal = np.array([e1[1], -e1[0]])
        s = np.abs((p.x - o[:2]) @ normal)
        pe += 0.5 * (p.kn * np.maximum(p.radius - s, 0.0)**2).sum()
    return ke + pe


def test_energy_is_conserved_without_damping_or_friction(rng):
    """100 discs bouncing in a closed box, no gravity, damping or friction: the total energy
    drifts < 0.1% over 10^5 steps at a tenth of the critical step (measured 0.05%; the error is
    a random walk of the contact onset/exit errors and scales ~dt²: 0.19% at 0.2, 0.003% at
    0.05 of the critical step)."""
    box = 0.3
    dem = ReferenceDEM(2, [-0.01, -0.01], [box + 0.01, box + 0.01], gravity=None)
    for name, c, a in [("bottom", [box / 2, 0], [1, 0]), ("top", [box / 2, box], [1, 0]),
                       ("left", [0, box / 2], [0, 1]), ("right", [box, box / 2], [0, 1])]:
        dem.walls.add(name, c, a, box)
    g = (np.arange(10) + 0.5) * box / 10
    x = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    dem.add_particles(x, rng.uniform(0.008, 0.012, 100), RHO, KN, KN, 0.0, v=rng.normal(0, 1.0, (100, 2)))
    dt = 0.1 * dem.critical_dt()
    e0 = total_energy(dem)
    collisions = 0
    for _ in range(100000):
        dem.step(dt)
        collisions += int(dem.p.c_n.sum() > 0)
    assert collisions > 1000                    # the box is busy
    assert abs(total_energy(dem) - e0) / e0 < 1e-3


def incline(dim, theta, mu):
    """A disc/sphere released on a plane inclined at θ (gravity tilted instead of the plane):
    acceleration along the slope from a fit of v(t) over the last half of the run."""
    g = 9.81
    grav = np.zeros(dim)
    grav[0], grav[1] = g * math.sin(theta), -g * math.cos(theta)
    dem = ReferenceDEM(dim, [-0.02] * dim, [0.4, 0.05] + [0.02] * (dim - 2), gravity=grav)
    if dim == 2:
        dem.walls.add("slope", [0.0, 0.0], [1.0, 0.0], math.inf)
    else:
        dem.walls.add("slope", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], math.inf, [0.0, 0.0, 1.0], math.inf)
    m = mass_of(dim)
    ov = m * g * math.cos(theta) / KN                        # resting overlap
    x0 = np.zeros((1, dim))
    x0[0, 1] = R - ov
    dem.add_particles(x0, R, RHO, KN, KN, mu, beta_n=0.5, beta_s=0.5)
    dt = 0.05 * dem.critical_dt()
    ts, vs = [], []
    while dem.t < 0.2:
        dem.step(dt)
        ts.append(dem.t)
        vs.append(dem.p.v[0, 0])
    half = len(ts) // 2
    return np.polyfit(ts[half:], vs[half:], 1)[0] / g


@pytest.mark.parametrize("dim, roll, mu_factor", [(2, 2.0 / 3.0, 3.0), (3, 5.0 / 7.0, 3.5)])
@pytest.mark.parametrize("tan_theta_over_limit", [0.5, 0.95, 1.5])
def test_rolling_and_slipping_on_an_incline(dim, roll, mu_factor, tan_theta_over_limit):
    """Rolls without slipping at (2/3) g sin θ (disc; sphere 5/7) while tan θ ≤ 3μ (sphere 7μ/2),
    and slips beyond, at g (sin θ - μ cos θ)."""
    mu = 0.2
    theta = math.atan(tan_theta_over_limit * mu_factor * mu)
    a = incline(dim, theta, mu)
    if tan_theta_over_limit <= 1.0:
        expected = roll * math.sin(theta)
    else:
        expected = math.sin(theta) - mu * math.cos(theta)
    assert a == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize("beta_s", [0.0, 0.2])
def test_a_wall_that_starts_sliding_under_a_touching_particle_gives_no_impulse_without_normal_force(beta_s):
    """Coulomb at the first step: a sphere touching (zero overlap) a plate that starts moving at
    1 m/s at t = 0 feels no tangential force, whatever its shear dashpot.  The start-state force
    evaluation (dt = 0) used to count such a contact as sticking and applied c_s v_t (449 N for
    dry_collapse_3d's spheres) in the first half kick: a start velocity of 0.04 m/s ∝ dt."""
    from dem_adapters import registry
    r, rho, kn = 0.005, 2700.0, 1.08e9
    sec = {"dim": 3, "domain": {"min": [-0.1] * 3, "max": [0.1] * 3}, "gravity": [0.0, 0.0, 0.0],
           "particles": [{"x": np.array([[0.055, 0.015, 0.04]]), "radius": r, "density": rho, "kn": kn,
                          "ks": 0.8 * kn, "mu": 0.45, "beta_n": 0.2, "beta_s": beta_s}],
           "walls": [{"name": "plate", "centre": np.array([0.06, 0.015, 0.04]), "axis": np.array([0.0, 0.0, 1.0]),
                      "half_length": 0.04, "axis2": np.array([0.0, 1.0, 0.0]), "half_length2": 0.015,
                      "friction": 0.45, "motion": {"type": "linear", "velocity": [0.0, 0.0, 1.0], "start": 0.0,
                                                   "stop": math.inf}}]}
    a = registry.create("reference")
    a.initialize(sec)
    a.advance(2.5e-7, 1)
    assert np.abs(a.state().v).max() < 1e-9


def test_a_close_packed_start_is_bounded_with_its_touching_neighbours():
    """dry_collapse_3d's hex pile starts with every neighbour touching to round-off: the critical
    step at the start must already count those contacts, or dt_factor 0.9 of it exceeds the
    critical step once gravity has settled the pile (it did, a few hundred steps in: 3.35e-7 s
    at the start against 2.90e-7 s settled)."""
    from coupler.scene.dem import build_dem_section
    from coupler.scene.load import load_scene
    from dem_adapters import registry
    cases = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "cases")
    a = registry.create("reference")
    a.initialize(build_dem_section(load_scene(os.path.join(cases, "dry_collapse_3d.yaml"), [])))
    start = a.critical_dt()
    a.advance_steps(0.5 * start, 400)
    assert a.critical_dt() >= start * (1.0 - 1e-9)
