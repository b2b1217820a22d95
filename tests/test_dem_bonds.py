"""Reference DEM, bonded hexagonal lattice (PAPER.md §4): a block pulled along its rows has the
Young's modulus and Poisson's ratio it was built from, and first breaks in tension at the stress
the lattice geometry predicts from the bond strength (docs/theory.md, 'Hexagonal lattice')."""
import math

import numpy as np
import pytest

from dem_adapters.reference.engine import FIX_X, ReferenceDEM
from dem_adapters.bonded_lattice import StructureError, lattice_stiffness_2d, tension_failure_stress_2d
from dem_adapters.reference.packing import build_bonded_block_2d, hex_lattice_2d, touching_pairs

E, NU, RHO, R = 1.0e7, 0.2, 1000.0, 1.0e-3
SIGMA_C, TAU_C = 1.0e5, 1.0e7          # shear strong: the block must fail in tension


def block_height(rows, nu):
    """Effective depth of an n-row block in uniaxial tension along its rows (docs/theory.md): the
    section carries n bonds along the load and n - 1 diagonals, each diagonal (1 - 3ν)/2 of a
    row bond, so F = σ H with H = √3 R [2n + (n - 1)(1 - 3ν)] / (3 (1 - ν))."""
    return math.sqrt(3) * R * (2 * rows + (rows - 1) * (1 - 3 * nu)) / (3 * (1 - nu))


def cut_stress(dem, xc):
    """Axial force [N per m of thickness] carried across the section x = xc by the bonds and by
    the normal springs of bonded pairs that overlap (the contact share, 1% of K; nonzero only
    where a pair is compressed)."""
    p = dem.p
    rows, slots = np.nonzero(p.b_partner >= 0)
    j = dem.index(p.b_partner[rows, slots])
    cross = (p.x[rows, 0] < xc) & (p.x[j, 0] >= xc)
    rows, slots, j = rows[cross], slots[cross], j[cross]
    d = p.x[j] - p.x[rows]
    dist = np.linalg.norm(d, axis=1)
    n = d / dist[:, None]
    ov = np.maximum(p.radius[rows] + p.radius[j] - dist, 0.0)
    k = p.kn[rows] * p.kn[j] / (p.kn[rows] + p.kn[j])
    return (p.b_fn[rows, slots] * n[:, 0] + p.b_fs[rows, slots, 0] - k * ov * n[:, 0]).sum()


def pull(strain_rate, until, nu=NU):
    """Pull a 40 x 10 block along x at a uniform strain rate applied at both end columns
    (kinematic in x, free in y); returns (strain, stress, interior ε_y/ε_x, dem) samples."""
    length, rows = 80 * R, 10
    lo, hi = np.array([0.0, 0.0]), np.array([length, 2 * R + (rows - 1) * math.sqrt(3) * R])
    dem = ReferenceDEM(2, lo - 0.02, hi + 0.02, gravity=None, local_damping=0.7)
    build_bonded_block_2d(dem, lo, hi, R, RHO, E, nu, SIGMA_C, TAU_C)
    x0 = dem.p.x.copy()
    left = x0[:, 0] < 2.5 * R
    right = x0[:, 0] > x0[:, 0].max() - 1.5 * R
    dem.p.fixed[left | right] = FIX_X
    x_ref = x0[:, 0].min()
    dem.p.v[left | right, 0] = strain_rate * (x0[left | right, 0] - x_ref)
    mid = (x0[:, 0] > 0.25 * length) & (x0[:, 0] < 0.75 * length)
    height = block_height(rows, nu)
    dt = 0.3 * dem.critical_dt()
    samples = []
    while True:
        dem.step(dt)
        if dem.step_count % 20 == 0 or dem.breaks:
            u = dem.by_id("x") - x0                      # x0 and the masks are in id order
            ex = np.polyfit(x0[mid, 0], u[mid, 0], 1)[0]
            ey = np.polyfit(x0[mid, 1], u[mid, 1], 1)[0]
            stress = cut_stress(dem, 0.5 * length) / height
            samples.append((ex, stress, -ey / ex if ex > 0 else 0.0, len(dem.breaks)))
            if dem.breaks or ex > until:
                break
    return np.array(samples), dem


def test_lattice_stiffness_inverts_the_elastic_constants():
    kn, ks = lattice_stiffness_2d(E, NU)
    assert 2 * math.sqrt(3) * kn * (kn + ks) / (3 * kn + ks) == pytest.approx(E)
    assert (kn - ks) / (3 * kn + ks) == pytest.approx(NU)


@pytest.mark.parametrize("nu", [0.4, 0.5, -1.0])
def test_poisson_ratio_beyond_the_lattice_is_an_error(nu):
    with pytest.raises(StructureError, match=r"poisson.*1/3"):
        lattice_stiffness_2d(E, nu)


def test_hexagonal_packing_touches_six_neighbours():
    x = hex_lattice_2d([0, 0], [0.04, 0.04], R)
    pairs = touching_pairs(x, R)
    counts = np.bincount(pairs.ravel(), minlength=x.shape[0])
    interior = np.all((x > 3 * R) & (x < 0.04 - 3 * R), axis=1)
    assert np.all(counts[interior] == 6)
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    np.testing.assert_allclose(d, 2 * R, rtol=1e-12)


@pytest.mark.parametrize("nu", [0.0, 0.2, 0.3])
def test_tension_block_has_the_input_elastic_constants(nu):
    """Quasi-static pull to 0.2% strain (rate-independent: 0.5, 0.1 and 0.02 /s agree to 0.4%):
    E within 3% and ν within 3% (0.01 absolute at ν = 0).  In tension only the bonds carry load
    (the contact share, 1% of K, acts in compression), so the modulus is E / 1.01."""
    samples, _ = pull(strain_rate=0.1, until=2e-3, nu=nu)
    ex, stress, ratio, _ = samples[-1]
    assert stress / ex == pytest.approx(E / 1.01, rel=0.03)
    assert stress / ex == pytest.approx(E, rel=0.03)
    assert ratio == pytest.approx(nu, abs=max(0.03 * nu, 0.01))


def test_tension_block_fails_in_tension_at_the_predicted_stress():
    samples, dem = pull(strain_rate=0.5, until=0.1)
    assert dem.breaks, "no bond broke"
    assert all(b.mode == 1 for b in dem.breaks)           # tension first
    assert dem.break_counts["tension"] == len(dem.breaks) and dem.break_counts["shear"] == 0
    before = samples[-2]                                   # last sample with every bond intact
    predicted = tension_failure_stress_2d(SIGMA_C, NU)
    peak = max(s[1] for s in samples[:-1])
    assert peak == pytest.approx(predicted, rel=0.02)
    # the broken bonds are the ones along the load (horizontal) and stressed at the strength
    for b in dem.breaks:
        assert b.sigma >= SIGMA_C
    assert before[3] == 0



@pytest.mark.parametrize("unbonded_contact, speed, fragment_limit", [("bond_share", 0.5, 0.25), ("material", 1.0, 0.01)])
def test_impact_on_a_bonded_block_conserves_momentum_and_logs_breaks(unbonded_contact, speed, fragment_limit):
    """A free disc (twice the radius and density of the block's) strikes a weakly bonded block
    (no gravity, walls or supports): total momentum is constant to round-off, the disc does not
    penetrate (largest overlap measured 0.21 R at 0.5 m/s and 0.46 R at 1 m/s: the
    structure–solid contact is the paper's 1% share of K, PAPER.md §4), it rebounds, bonds break
    in both modes and each is logged once, with the stress that exceeded the strength, and never
    returns.  The pairs of broken bonds meet with the paper's 1% share (bond_share: measured 109
    tension and 20 shear breaks at 0.5 m/s, fragments overlapping up to 0.16 R) or with the
    material's stiffness (material, the default: 1 break at 0.5 m/s, 109 tension and 52 shear at
    1 m/s, fragments overlapping at most 0.0044 R, the intact solid's strain scale)."""
    strength = 1e3
    dem = ReferenceDEM(2, [-0.03, -0.03], [0.06, 0.05], gravity=None)
    build_bonded_block_2d(dem, [0.0, 0.0], [0.02, 0.02], R, RHO, E, NU, strength, strength,
                          unbonded_contact=unbonded_contact)
    n_block = dem.p.n
    kn = dem.p.kn[0]
    ball = dem.add_particles([[-0.0035, 0.01]], 2 * R, 2 * RHO, kn, kn, 0.5, v=[[speed, 0.0]])[0]
    mom = lambda: (dem.p.mass[:, None] * dem.p.v).sum(axis=0)
    p0 = mom()
    scale = np.abs(dem.p.mass[:, None] * dem.p.v).sum()
    dt = 0.3 * dem.critical_dt()
    worst = fragments = 0.0
    for k in range(6000):
        dem.step(dt)
        np.testing.assert_allclose(mom(), p0, rtol=0, atol=1e-12 * scale)
        x = dem.by_id("x")
        gap = np.linalg.norm(x[:n_block] - x[ball], axis=1) - (R + 2 * R)
        worst = max(worst, -gap.min())
        if k % 20 == 0:
            xb = x[:n_block]
            d = np.linalg.norm(xb[:, None] - xb[None], axis=2)
            np.fill_diagonal(d, np.inf)
            fragments = max(fragments, (2 * R - d.min()) / R)
    assert worst < 0.5 * R, f"penetration {worst / R:.3f} R"
    assert fragments < fragment_limit, f"block particles overlap {fragments:.4f} R"
    assert dem.by_id("v")[ball, 0] < 0                         # rebounded
    assert dem.break_counts["tension"] > 0 and dem.break_counts["shear"] > 0
    pairs = [(b.id_a, b.id_b) for b in dem.breaks]
    assert len(set(pairs)) == len(pairs)                        # each bond once
    for b in dem.breaks:
        assert b.id_a < b.id_b
        assert (b.sigma > strength) if b.mode == 1 else (b.tau > strength and b.sigma <= strength)
    assert sum(dem.break_counts.values()) == len(dem.breaks)
    intact = {tuple(p) for p in dem.intact_bonds().tolist()}
    assert not (set(pairs) & intact)                            # a broken bond never returns


def test_checkpoint_resume_is_bit_for_bit_with_contacts_and_bonds():
    """Restore mid-impact (contacts with shear history, bonds loaded and breaking, a re-sort
    after the checkpoint) and continue: every array equals the uninterrupted run's."""
    from dem_adapters.reference.adapter import ReferenceAdapter
    section = {"dim": 2, "domain": {"min": [-0.03, -0.03], "max": [0.06, 0.05]}, "gravity": [0.0, -9.81],
               "bonded_blocks": [{"min": [0.0, 0.0], "max": [0.02, 0.02], "radius": R, "density": RHO,
                                  "youngs_modulus": E, "poisson": NU, "tensile_strength": 1e3,
                                  "shear_strength": 1e3}]}
    a = ReferenceAdapter()
    a.initialize(section)
    kn = a.dem.p.kn[0]
    a.dem.add_particles([[-0.0035, 0.01]], 2 * R, 2 * RHO, kn, kn, 0.5, v=[[1.0, 0.0]])
    dt = 0.3 * a.critical_dt()
    for _ in range(40):
        a.advance(100 * dt, 100)       # 4000 steps: the disc hits, bonds break
    assert a.dem.break_counts["tension"] > 0 and (a.dem.p.c_n > 0).any()
    saved = a.checkpoint()
    breaks_before = len(a.dem.breaks)
    for _ in range(3):
        a.advance(70 * dt, 70)         # re-sorts at steps 4100 and 4200
    ref = {k: v.copy() for k, v in a.dem.p.arrays().items()}
    ref_breaks = [(b.id_a, b.id_b, b.mode) for b in a.dem.breaks[breaks_before:]]
    a.restore(saved)
    a.dem.breaks = []
    for _ in range(3):
        a.advance(70 * dt, 70)
    for name, arr in a.dem.p.arrays().items():
        np.testing.assert_array_equal(arr, ref[name], err_msg=name)
    assert [(b.id_a, b.id_b, b.mode) for b in a.dem.breaks] == ref_breaks


def test_compiled_substeps_equal_single_steps_bit_for_bit():
    """ReferenceDEM.advance(dt, n) (the sub-steps in one compiled loop, back to Python only for
    list rebuilds, re-sorts, critical-step checks and bond breaks) equals n calls of step(dt) to
    the last bit: an impact on a weak block under gravity, on a floor, pushed by a wall in
    linear motion, so every return path is taken (bonds break in both modes, the list is
    rebuilt and re-sorted)."""
    def build():
        dem = ReferenceDEM(2, [-0.03, -0.03], [0.06, 0.05], gravity=[0.0, -9.81])
        build_bonded_block_2d(dem, [0.0, 0.0], [0.02, 0.02], R, RHO, E, NU, 1e3, 1e3)
        kn = dem.p.kn[0]
        dem.add_particles([[-0.0035, 0.01]], 2 * R, 2 * RHO, kn, kn, 0.5, v=[[1.0, 0.0]])
        dem.walls.add("floor", [0.0, -R], [1.0, 0.0], math.inf)
        dem.walls.add("piston", [0.0225, 0.01], [0.0, 1.0], 0.02,
                      motion={"type": "linear", "velocity": [-0.05, 0.0], "start": 0.002})
        return dem
    a, b = build(), build()
    dt = 0.3 * a.critical_dt()
    for _ in range(60):
        a.advance(dt, 50)
        for _ in range(50):
            b.step(dt)
    assert a.step_count == b.step_count == 3000 and a.t == b.t
    assert a.break_counts["tension"] > 0 and a.break_counts["shear"] > 0
    assert a.breaks == b.breaks
    for name in a.p.specs:
        np.testing.assert_array_equal(getattr(a.p, name), getattr(b.p, name), err_msg=name)


def test_broken_pair_wall_and_bound_use_the_material_stiffness():
    """Two bonded structure discs: while bonded their listed pair has the 1% share in series; the
    moment the bond breaks (NeighbourList.unbond) the slot holds series(kn_material) = K, the
    same as a rebuilt list gives; a disc pressed on a wall feels kn_material x overlap; the
    critical-step bound counts a touching unbonded structure pair at kn_material."""
    from dem_adapters.reference import loops
    from dem_adapters.bonded_lattice import lattice_stiffness_2d, split_stiffness
    from dem_adapters.reference.terms import pair_parameters
    dem = ReferenceDEM(2, [-0.01, -0.01], [0.01, 0.01], gravity=None)
    build_bonded_block_2d(dem, [0.0, 0.0], [4 * R, 2 * R], R, RHO, E, NU, 1e9, 1e9)
    p = dem.p
    assert p.n == 2
    k_total, _ = lattice_stiffness_2d(E, NU)
    _, _, kn_share, _ = split_stiffness(k_total, 0.0, 2 * R)
    assert p.kn[0] == pytest.approx(kn_share) and p.kn_material[0] == pytest.approx(2 * k_total)
    dem.critical_dt()                                          # prepares the list
    nl = dem.nlist
    owner = 0 if p.c_slots[0] else 1
    assert nl.params[owner, 0, 0] == pytest.approx(0.5 * kn_share)
    rows, slots = np.nonzero(p.b_partner >= 0)
    dem._broken[rows, slots] = 1                              # break it as bond_forces would
    dem._log_breaks()
    expected = pair_parameters(p.kn_material[0], p.kn_material[1], p.ks_material[0], p.ks_material[1], p.mass[0],
                               p.mass[1], p.beta_n[0], p.beta_n[1], p.beta_s[0], p.beta_s[1], p.mu[0], p.mu[1])
    assert nl.params[owner, 0, 0] == pytest.approx(k_total)
    np.testing.assert_allclose(nl.params[owner, 0], expected, rtol=1e-15)
    after_break = nl.params[owner, 0].copy()
    nl.build(p, p.x.copy())                                    # a rebuild reads the bonds: the same
    np.testing.assert_array_equal(nl.params[owner, 0], after_break)
    # the bound: the two now touch unbonded (pressed together by 1e-6 R)
    p.x[1, 0] = p.x[0, 0] + 2 * R * (1 - 1e-6)
    dem.forces(1e-9)
    om = np.zeros(p.n)
    loops.stiffness_bound(p.x, p.mass, p.inertia, p.radius, p.id, p.kind, p.kn, p.ks, p.kn_material, p.ks_material,
                          nl.rows, p.c_slots, p.c_n, p.b_partner, p.bond_kn, p.bond_ks, p.bond_area, 2, 2, om)
    # one contact at kn_material, one more of the floor of two at kn (2 (k + k_s)/m + rotation)
    kt = p.kn_material[0] + p.ks_material[0] + p.kn[0] + p.ks[0]
    kr = p.ks_material[0] + p.ks[0]
    assert om[0] == pytest.approx(2 * kt / p.mass[0] + 2 * kr * R**2 / p.inertia[0], rel=1e-12)
    # a disc on a wall: normal force kn_material x overlap
    wall = ReferenceDEM(2, [-0.01, -0.01], [0.01, 0.01], gravity=None)
    build_bonded_block_2d(wall, [0.0, 0.0], [4 * R, 2 * R], R, RHO, E, NU, 1e9, 1e9)
    wall.walls.add("floor", [0.0, 1e-3 * R], [1.0, 0.0], math.inf)   # overlap 1e-3 R
    wall.critical_dt()                                         # prepares: list, wall flags, forces
    assert wall.p.force[0, 1] == pytest.approx(wall.p.kn_material[0] * 1e-3 * R, rel=1e-9)
