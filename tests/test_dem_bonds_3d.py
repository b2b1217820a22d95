"""Reference DEM, bonded face-centred cubic blocks (PAPER.md §4 in 3D): pulled along a cube axis a
block has the Young's modulus and Poisson's ratio it was built from and first breaks in tension at
the stress the lattice predicts from the bond strength (docs/theory.md, 'Face-centred cubic
lattice').  With ν ≠ 0 the edges of a finite block are not balanced by the uniform strain (the
lateral bond (0, 1, 1) that an edge sphere lacks is strained), which raises the apparent ν and
lowers E and the strength by O(ν/N) for N node lines across; the tests measure that law."""
import math

import numpy as np
import pytest

from dem_adapters.reference import loading
from dem_adapters.reference.engine import FIX_X, FIX_Y, FIX_Z, ReferenceDEM
from dem_adapters.bonded_lattice import (StructureError, beam_bending_stiffness_3d, block_section_3d,
                                         lattice_stiffness_3d, tension_constants_3d, tension_failure_stress_3d)
from dem_adapters.reference.packing import build_bonded_block_3d, fcc_lattice_3d, touching_pairs

E, RHO, R = 1.0e7, 1000.0, 1.0e-3
H = math.sqrt(2.0) * R                 # node spacing (half the cube edge)
SIGMA_C, TAU_C = 5.0e3, 1.0e9          # shear strong: the block must fail in tension
STRONG = 1e12


def cut_force(dem, xc):
    """Axial force [N] carried across the plane x = xc by the bonds and by the normal springs of
    bonded pairs that overlap (the contact share; nonzero only where a pair is compressed)."""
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


def pull(nodes, nu, strain_rate, until, sigma_c=SIGMA_C, strong_layers=0, every=20, hold_section=False):
    """Pull an nx x ny x nz-node FCC block (cube axes along x, y, z) along x at a uniform strain
    rate applied to two layers at each end (kinematic in x, free across; hold_section: kinematic
    across too, at rest — the exact uniform state when ν = 0), with local damping 0.7.
    `strong_layers` more layers next to each grip get unbreakable bonds (the grips, which hold
    the section's x displacement uniform, concentrate stress at the faces next to them).
    Samples every `every` steps: (ε_x, stress, ν_y, ν_z, breaks); the strain is the slope of a fit of
    the displacements of the middle half (ν from the spheres off the outer node lines) and the
    stress the force across the mid-plane over block_section_3d.  Returns (samples, dem, strong ids)."""
    nx, ny, nz = nodes
    lo = np.zeros(3)
    hi = (2 * R + (np.array(nodes) - 1) * H) * (1 + 1e-12)
    dem = ReferenceDEM(3, lo - 0.02, hi + 0.02, gravity=None, local_damping=0.7)
    ids = build_bonded_block_3d(dem, lo, hi, R, RHO, E, nu, sigma_c, TAU_C)
    x0 = dem.by_id("x")
    layer = np.rint((x0[:, 0] - R) / H).astype(int)
    ends = (layer < 2) | (layer > nx - 3)
    dem.p.fixed[dem.index(ids[ends])] = FIX_X | FIX_Y | FIX_Z if hold_section else FIX_X
    # every sphere starts on the uniform stretching flow (no start-up wave: its ringing, through
    # the local damping, would drag on the moving block and make the stress grow along x)
    dem.p.v[dem.index(ids), 0] = strain_rate * (x0[:, 0] - R)
    strong = ids[(layer < 2 + strong_layers) | (layer > nx - 3 - strong_layers)] if strong_layers else ids[:0]
    dem.p.sigma_c[dem.index(strong)] = STRONG
    xc = R + (nx // 2 - 0.5) * H
    mid = (layer >= nx // 4) & (layer <= nx - 1 - nx // 4)
    inner_y = (x0[:, 1] > R + 0.5 * H) & (x0[:, 1] < hi[1] - R - 0.5 * H)
    inner_z = (x0[:, 2] > R + 0.5 * H) & (x0[:, 2] < hi[2] - R - 0.5 * H)
    inner = mid & inner_y & inner_z
    area = block_section_3d(ny, nz, R)
    dt = 0.3 * dem.critical_dt()
    samples = []
    slots = np.count_nonzero(dem.p.b_partner >= 0)
    while True:
        dem.step(dt)
        # a break is seen by its slots too: a bond between spheres of different strengths breaks
        # on the weaker side only, and the engine logs it only from the lower id
        broke = np.count_nonzero(dem.p.b_partner >= 0) < slots
        if dem.step_count % every == 0 or broke:
            u = dem.by_id("x") - x0
            ex = np.polyfit(x0[mid, 0], u[mid, 0], 1)[0]
            ey = np.polyfit(x0[inner, 1], u[inner, 1], 1)[0]
            ez = np.polyfit(x0[inner, 2], u[inner, 2], 1)[0]
            stress = cut_force(dem, xc) / area
            samples.append((ex, stress, -ey / ex if ex > 0 else 0.0, -ez / ex if ex > 0 else 0.0, len(dem.breaks)))
            if broke or ex > until:
                break
    return np.array(samples), dem, set(strong.tolist())


def gauge_bond_stress(dem, nx, strong_layers):
    """Largest bond tensile stress [Pa] of the last evaluation among the bonds in the middle half
    of the breakable part of a pulled block (layers by current x; strains are small)."""
    p = dem.p
    rows, slots = np.nonzero(p.b_partner >= 0)
    j = dem.index(p.b_partner[rows, slots])
    first, last = 2 + strong_layers, nx - 3 - strong_layers
    quarter = (last - first) / 4.0
    layer = np.rint((p.x[:, 0] - R) / H)
    inside = (layer >= first + quarter) & (layer <= last - quarter)
    keep = inside[rows] & inside[j]
    return p.b_sigma[rows[keep], slots[keep]].max()


def test_fcc_packing_touches_twelve_neighbours():
    x = fcc_lattice_3d([0, 0, 0], [0.016, 0.016, 0.016], R)
    pairs = touching_pairs(x, R)
    counts = np.bincount(pairs.ravel(), minlength=x.shape[0])
    interior = np.all((x > 3 * R) & (x < 0.016 - 3 * R), axis=1)
    assert interior.any() and np.all(counts[interior] == 12)
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    np.testing.assert_allclose(d, 2 * R, rtol=1e-12)
    assert np.all(x >= R - 1e-15) and np.all(x <= 0.016 - R + 1e-15)


@pytest.mark.parametrize("nu", [-0.5, 0.0, 0.2, 1.0 / 3.0])
def test_lattice_stiffness_3d_inverts_the_cubic_elastic_constants(nu):
    """C11 = (Kn + Ks)/(√2 R), C12 = (Kn - Ks)/(2√2 R) give back E and ν along a cube axis."""
    kn, ks = lattice_stiffness_3d(E, nu, R)
    c11, c12 = (kn + ks) / (math.sqrt(2) * R), (kn - ks) / (2 * math.sqrt(2) * R)
    assert (c11 - c12) * (c11 + 2 * c12) / (c11 + c12) == pytest.approx(E)
    assert c12 / (c11 + c12) == pytest.approx(nu, abs=1e-12)


@pytest.mark.parametrize("nu", [0.4, 0.5, -1.0])
def test_poisson_ratio_beyond_the_3d_lattice_is_an_error(nu):
    with pytest.raises(StructureError, match=r"structure\.poisson.*1/3"):
        lattice_stiffness_3d(E, nu, R)


def test_tension_block_3d_without_poisson_effect_is_exact_up_to_failure():
    """ν = 0 (isotropic FCC, K_s = K_n): the uniform strain (no lateral motion) is the exact state
    of the finite block, edges included, once the grips hold their sections (free grips: the
    spheres on the edges of the end faces lack a strained bond and move, which loads the bonds
    next to them 4% above the rest).  So E = E/1.01 (tension: the contact share is open), ν = 0,
    and every bond with a component along the pull reaches σ_c together, at σ* = √2 π σ_c.
    Measured: E/E_t = 1.0000, ν = -0.0003, first break at 0.997 σ* (the 0.2% strain's geometry)."""
    samples, dem, _ = pull((24, 6, 6), 0.0, strain_rate=0.1, until=0.1, every=5, hold_section=True)
    elastic = samples[np.searchsorted(samples[:, 0], 2e-3)]
    e_t, _ = tension_constants_3d(E, 0.0)
    assert elastic[1] / elastic[0] == pytest.approx(e_t, rel=0.005)
    assert elastic[1] / elastic[0] == pytest.approx(E, rel=0.03)
    assert abs(elastic[2]) < 0.005 and abs(elastic[3]) < 0.005
    assert dem.breaks and all(b.mode == 1 for b in dem.breaks)
    peak = max(s[1] for s in samples[:-1])
    assert peak == pytest.approx(tension_failure_stress_3d(SIGMA_C, 0.0), rel=0.02)


def test_tension_block_3d_elastic_constants_and_the_edge_effect():
    """ν = 0.2, pulled to 0.2% strain (quasi-static: 0.1 /s), blocks of 5 x 5 and 8 x 8 node
    lines across: E within 3% of the input (measured 0.976, 0.982 E; E_t = E/1.0093 in tension).
    The apparent ν is 0.225 and 0.215: the unbalanced edges add ~0.13/N, as the corner-force
    estimate of docs/theory.md predicts; the 1/N extrapolation of the two blocks gives the bulk
    ν = 0.198 (ν_t = 0.1988 with the contact share of the shortened lateral bonds) and E."""
    measured = {}
    for n in (5, 8):
        samples, _, _ = pull((24, n, n), 0.2, strain_rate=0.1, until=2e-3, sigma_c=STRONG)
        ex, stress, nu_y, nu_z, _ = samples[-1]
        assert nu_y == pytest.approx(nu_z, rel=1e-3)          # the square section's symmetry
        measured[n] = (stress / ex, 0.5 * (nu_y + nu_z))
        assert stress / ex == pytest.approx(E, rel=0.03)
    e_t, nu_t = tension_constants_3d(E, 0.2)
    (e5, nu5), (e8, nu8) = measured[5], measured[8]
    assert nu5 > nu8 > nu_t                                  # edges raise ν, less so in wider blocks
    nu_bulk = (8 * nu8 - 5 * nu5) / 3.0                      # ν(N) = ν_bulk + b/N
    e_bulk = (8 * e8 - 5 * e5) / 3.0
    assert nu_bulk == pytest.approx(nu_t, rel=0.01)
    assert nu_bulk == pytest.approx(0.2, rel=0.03)
    assert e_bulk == pytest.approx(e_t, rel=0.01)


def test_tension_block_3d_fails_at_the_predicted_stress():
    """ν = 0.2, 8 x 8 node lines across, 48 layers long, the bonds of the grips and of the 12 layers
    next to each kept whole (the grips concentrate stress at the faces near them): the first
    bonds break in tension on the faces of the breakable part, at 0.987 σ* (σ* = 3.33 σ_c from
    the uniform strain; the edges' O(ν/N) effect lowers it by 1.3%).  The face bonds all along
    that part are then within 0.01% of σ_c — the failure stress is the section's, not a hot
    spot's — so which of them goes first is round-off; some of the first 16 join it to a kept
    layer (and break on the breakable side only: the engine's strengths are per sphere)."""
    samples, dem, strong = pull((48, 8, 8), 0.2, strain_rate=0.1, until=0.1, every=5, strong_layers=12)
    assert dem.breaks, "no bond broke"
    assert all(b.mode == 1 for b in dem.breaks)
    assert gauge_bond_stress(dem, 48, 12) > 0.995 * SIGMA_C
    peak = max(s[1] for s in samples[:-1])
    assert peak == pytest.approx(tension_failure_stress_3d(SIGMA_C, 0.2), rel=0.02)
    for b in dem.breaks:
        assert b.sigma >= SIGMA_C and b.tau < TAU_C


@pytest.mark.validate
def test_tension_block_3d_of_20_node_lines_has_the_input_poisson_ratio():
    """20 x 20 node lines across, 60 layers (12000 spheres, ~2 min with 1 thread): the edges' 1/N
    share is small enough for the block itself to show E and ν within 3% of the input."""
    samples, _, _ = pull((60, 20, 20), 0.2, strain_rate=0.1, until=2e-3, sigma_c=STRONG)
    ex, stress, nu_y, nu_z, _ = samples[-1]
    assert stress / ex == pytest.approx(E, rel=0.03)
    assert 0.5 * (nu_y + nu_z) == pytest.approx(0.2, rel=0.03)


@pytest.mark.validate
def test_tension_block_3d_of_12_node_lines_fails_at_the_predicted_stress():
    """As the 8-line block, 12 x 12 lines, 72 layers, 18 kept layers next to each grip (5184
    spheres, ~55 s with 1 thread): first break at 0.990 σ*."""
    samples, dem, _ = pull((72, 12, 12), 0.2, strain_rate=0.1, until=0.1, every=5, strong_layers=18)
    assert dem.breaks and all(b.mode == 1 for b in dem.breaks)
    assert gauge_bond_stress(dem, 72, 18) > 0.995 * SIGMA_C
    peak = max(s[1] for s in samples[:-1])
    assert peak == pytest.approx(tension_failure_stress_3d(SIGMA_C, 0.2), rel=0.02)


def cantilever_3d(lines, slenderness=10, clamp_layers=3, deflection=1e-3):
    """Static tip deflection of an FCC beam along x with `lines` x `lines` node lines across,
    clamped (every degree of freedom) in its first layers and loaded in -y, shared equally by the
    spheres of its last layer.  Its equivalent section is B = H = (lines - 1/2) h (the outer node
    lines count half, as in block_section_3d); L runs from the last clamped layer to the loaded
    one, L ≈ slenderness H.  Returns (δ / δ_EB with δ_EB = F L³/(3 E B H³/12), δ / δ_lattice with
    beam_bending_stiffness_3d and the shear of G = C44, the relaxation)."""
    depth = (lines - 0.5) * H
    nx = int(round(slenderness * depth / H)) + clamp_layers
    lo = np.zeros(3)
    hi = (2 * R + np.array([nx - 1, lines - 1, lines - 1]) * H) * (1 + 1e-12)
    span = 0.05 * slenderness * depth
    dem = ReferenceDEM(3, lo - [0.01, span + 0.01, 0.01], hi + [0.01, span + 0.01, 0.01], gravity=None)
    ids = build_bonded_block_3d(dem, lo, hi, R, RHO, E, 0.2, STRONG, STRONG)
    x0 = dem.by_id("x")
    layer = np.rint((x0[:, 0] - R) / H).astype(int)
    loading.clamp(dem, ids[layer < clamp_layers])
    tip = ids[layer == nx - 1]
    length = (nx - clamp_layers) * H
    inertia = depth**4 / 12.0
    force = deflection * 3.0 * E * inertia / length**2
    loading.apply_load(dem, tip, [0.0, -force, 0.0])
    ei = beam_bending_stiffness_3d(lines, lines, R, E, 0.2)
    omega = 1.875**2 * math.sqrt(ei / (dem.p.mass.sum() / (hi[0] - lo[0]) * length**4))
    relax = loading.relax_static(dem, 0.9 * dem.critical_dt(), omega,
                                 lambda d: -loading.work_conjugate_displacement(d, tip, x0, [0.0, 1.0, 0.0]))
    kn, ks = lattice_stiffness_3d(E, 0.2, R)
    c44 = (kn + ks) / (2 * math.sqrt(2) * R)
    lattice = force * length**3 / (3 * ei) + force * length / (5 / 6 * c44 * block_section_3d(lines, lines, R))
    return relax.value / (force * length**3 / (3 * E * inertia)), relax.value / lattice, relax


@pytest.mark.validate
def test_cantilever_3d_within_5_percent_of_euler_bernoulli_and_converging():
    """Square FCC beams, L/H = 10 (the ratio is the same at L/H = 20 to 0.1% with 4 lines), 4, 6
    and 8 node lines across (304, 1044, 2496 spheres; ~95 s with 1 thread): δ/δ_EB = 0.946,
    0.990, 1.002.  The pure-bending lattice theory (discrete lines, bond moments) is 3.0%, 1.8%
    and 1.2% too stiff: it leaves out the unbalanced edges (O(ν/N), as in tension)."""
    ratios = {}
    for lines in (4, 6, 8):
        ratio, corrected, relax = cantilever_3d(lines)
        assert relax.converged
        ratios[lines] = ratio
        assert corrected == pytest.approx(1.0, abs=0.04)
    errors = [abs(ratios[n] - 1.0) for n in (4, 6, 8)]
    assert errors[1] < 0.05 and errors[2] < 0.05
    assert errors[0] > errors[1] > errors[2]
