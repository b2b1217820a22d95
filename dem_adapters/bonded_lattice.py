"""The elastic theory of a bonded close packing, engine-independent: the pair stiffness that makes a
lattice of equal particles joined by the paper's parallel bonds (PAPER.md §4, eqs. 26–30; bond
plus a 1% linear-contact share) behave like an elastic solid of given E and ν, and the closed
forms the reports compare a run with (a block's equivalent depth or section, its tensile failure
stress, a beam's bending stiffness).  Hexagonal discs in 2D (isotropic), face-centred cubic spheres
with the cube axes along x, y, z in 3D (cubic: E and ν matched along the cube axes).  Derivations
in docs/theory.md, "Hexagonal lattice" and "Face-centred cubic lattice".

Any engine that maps our bonded structures (the reference DEM, YADE's cohesive contacts) and every
report reads these from here, not from an engine's module.
"""
import math

from dem_adapters.base import UNBONDED_CONTACTS

# linear-contact share of the total pair stiffness: K = A k̄ + k with k = 0.01 A k̄ (PAPER.md §4)
CONTACT_SHARE = 0.01


class StructureError(ValueError):
    """A structure the packing cannot represent (message names the scene key and value)."""


def shear_ratio(youngs, poisson, key, lattice):
    """r = K_s/K_n = (1 - 3ν)/(1 + ν) of a lattice of normal and shear springs with Poisson's ratio
    ν, after checking that the lattice can represent (E, ν): E > 0 and -1 < ν ≤ 1/3 (K_s ≥ 0)."""
    if not (-1.0 < poisson <= 1.0 / 3.0):
        raise StructureError(
            f"scene key '{key}.poisson': ν = {poisson:g} cannot be represented by {lattice} "
            "of normal and shear springs; allowed: -1 < ν ≤ 1/3 (K_s = K_n (1 - 3ν)/(1 + ν) must be ≥ 0).")
    if youngs <= 0:
        raise StructureError(f"scene key '{key}.youngs_modulus': E = {youngs:g} Pa; it must be > 0.")
    return (1.0 - 3.0 * poisson) / (1.0 + poisson)


def lattice_stiffness_2d(youngs, poisson, thickness=1.0, key="structure"):
    """Total normal and shear pair stiffness (K_n, K_s) [N/m] of a 2D hexagonal lattice of
    thickness t that is an isotropic plane-stress solid of Young's modulus E [Pa] and Poisson's
    ratio ν (strain-energy equivalence):
        E t = 2√3 K_n (K_n + K_s) / (3 K_n + K_s),   ν = (K_n - K_s) / (3 K_n + K_s),
    so K_s = K_n (1 - 3ν)/(1 + ν) and K_n = E t (3 + r) / (2√3 (1 + r)) with r = K_s/K_n.
    The lattice can only represent -1 < ν ≤ 1/3."""
    ratio = shear_ratio(youngs, poisson, key, "a 2D hexagonal lattice")
    kn = youngs * thickness * (3.0 + ratio) / (2.0 * math.sqrt(3.0) * (1.0 + ratio))
    return kn, kn * ratio


def bond_section(dim, radius):
    """(area A [m²], bending inertia I [m⁴], polar J [m⁴]) of a bond of `radius` (scalar or
    array; PAPER.md §4): 2D a strip 2R of unit thickness (A = 2R, I = 2R³/3, J = 0), 3D a disc of
    radius R (A = πR², I = πR⁴/4, J = πR⁴/2)."""
    if dim == 2:
        return 2.0 * radius, 2.0 * radius ** 3 / 3.0, 0.0
    return math.pi * radius ** 2, 0.25 * math.pi * radius ** 4, 0.5 * math.pi * radius ** 4


def split_stiffness(kn_total, ks_total, area):
    """Bond and contact parts of the total pair stiffness, K = A k̄ + k, k = 0.01 A k̄:
    returns (k̄n, k̄s) [Pa/m] of the bond and the per-particle contact stiffness (kn, ks) [N/m]
    (a pair of equal particles has kn/2 in series)."""
    bond_n = kn_total / (1.0 + CONTACT_SHARE)
    bond_s = ks_total / (1.0 + CONTACT_SHARE)
    return bond_n / area, bond_s / area, 2.0 * CONTACT_SHARE * bond_n, 2.0 * CONTACT_SHARE * bond_s


def material_stiffness(kn_total, ks_total, kn_share, ks_share, unbonded_contact, key="structure"):
    """Per-particle contact stiffness (kn, ks) [N/m] of a structure's particles against walls
    and in an unbonded pair of two structure particles (a broken bond's pair, fragments or two
    structures meeting); bonded pairs and free solids always use the paper's share
    kn_share = 2·0.01 A k̄ (in series 0.01 A k̄):
      'material'   — the lattice's whole pair stiffness K (per particle 2K, in series K): broken
                     pieces are as stiff in compression as the intact material, and land on a
                     wall as stiffly;
      'bond_share' — the paper's share (PAPER.md §4 read literally): 1/101 of the material's
                     stiffness, so fragments pressed together overlap ~100x more than the intact
                     solid deforms (measured: 0.93 R in a weak FPSI ensemble member), and a
                     falling fragment can sink through a floor."""
    if unbonded_contact == "material":
        return 2.0 * kn_total, 2.0 * ks_total
    if unbonded_contact == "bond_share":
        return kn_share, ks_share
    raise StructureError(f"scene key '{key}.unbonded_contact': {unbonded_contact!r}; allowed: "
                         f"{', '.join(UNBONDED_CONTACTS)}.")


def tension_failure_stress_2d(sigma_c, poisson):
    """Macroscopic tensile stress [Pa] at which a 2D hexagonal block pulled along its rows first
    breaks a bond in tension (uniform strain, docs/theory.md): the bonds along the load carry
    f = (A k̄n) 2R ε and break at f/A = σ_c, so σ* = E ε* = σ_c 2√3 (1 + r)/(3 + r) with
    r = (1 - 3ν)/(1 + ν) (the contact share carries nothing in tension: E_tension = E/1.01,
    which cancels)."""
    r = (1.0 - 3.0 * poisson) / (1.0 + poisson)
    return sigma_c * 2.0 * math.sqrt(3.0) * (1.0 + r) / (3.0 + r)


def block_depth_2d(rows, radius, poisson):
    """Depth H_n [m] of the continuum equivalent to an n-row hexagonal block loaded along its
    rows (docs/theory.md, "A finite block"): a section cuts n row bonds and n - 1 diagonals, each
    diagonal carrying (1 - 3ν)/2 of a row bond, so the axial stiffness is E H_n with
        H_n = √3 R [2n + (n - 1)(1 - 3ν)] / (3 (1 - ν)) = √3 R (n - c/(1 + c)),  c = (1 - 3ν)/2,
    slightly less than the n √3 R the rows occupy (the surface rows lack half their diagonals)."""
    c = 0.5 * (1.0 - 3.0 * poisson)
    return math.sqrt(3.0) * radius * (rows - c / (1.0 + c))


def beam_bending_stiffness_2d(rows, radius, youngs, poisson):
    """Bending stiffness EI [N m² per m of thickness] of an n-row hexagonal bonded beam bent in
    its plane (docs/theory.md, "Cantilever"), from the exact pure-bending state of the lattice:
        EI = E a³ / (12 (1 + c)) { [n(n² - 1) + c n(n - 1)(n - 2)] / (1 + s/2)
                                   + 2 (3n - 1) / (3 (1 + s)) },   a = √3 R, c = (1 - 3ν)/2,
    the first term from the row bonds and diagonals (axial springs, rows at their discrete
    heights; the contact share s = 0.01 acts on the compressed half only, hence 1 + s/2), the
    second from the bond moments k̄n I Δθ (Δθ = κ Δx; a section cuts n row bonds, Δx = 2R, and
    n - 1 diagonals, Δx = R).  Tends to E H_n³/12 (block_depth_2d) as n grows, with an error
    O(1/n²) from the discrete rows and the bond moments (which stiffen few-row beams)."""
    a = math.sqrt(3.0) * radius
    c = 0.5 * (1.0 - 3.0 * poisson)
    n = rows
    axial = (n * (n * n - 1) + c * n * (n - 1) * (n - 2)) / (1.0 + 0.5 * CONTACT_SHARE)
    moments = 2.0 * (3 * n - 1) / (3.0 * (1.0 + CONTACT_SHARE))
    return youngs * a**3 / (12.0 * (1.0 + c)) * (axial + moments)


def lattice_stiffness_3d(youngs, poisson, radius, key="structure"):
    """Total normal and shear pair stiffness (K_n, K_s) [N/m] of the FCC lattice of spheres of
    `radius` (fcc_lattice_3d) whose Young's modulus and Poisson's ratio along its cube axes are
    E [Pa] and ν (strain-energy equivalence, docs/theory.md): the lattice has cubic symmetry with
        C11 = (K_n + K_s)/(√2 R),  C12 = (K_n - K_s)/(2√2 R),  C44 = (K_n + K_s)/(2√2 R),
    so E_100 = √2 K_n (K_n + 3K_s) / (R (3K_n + K_s)) and ν_100 = (K_n - K_s)/(3K_n + K_s) (as in
    2D): K_s = K_n r, r = (1 - 3ν)/(1 + ν), K_n = E R (3 + r)/(√2 (1 + 3r)).  Isotropic only at
    ν = 0; otherwise the shear modulus C44 is A = 2(1 + r)/(1 + 3r) times (C11 - C12)/2 (Zener
    ratio; 4/3 at ν = 0.2).  The lattice can only represent -1 < ν ≤ 1/3."""
    ratio = shear_ratio(youngs, poisson, key, "a 3D face-centred cubic lattice")
    if radius <= 0:
        raise StructureError(f"scene key '{key}.radius': {radius:g} m; it must be > 0.")
    kn = youngs * radius * (3.0 + ratio) / (math.sqrt(2.0) * (1.0 + 3.0 * ratio))
    return kn, kn * ratio


def _uniaxial_3d(youngs, poisson, k_along, k_shear, k_lateral):
    """Modulus [Pa] and Poisson's ratio of the FCC lattice under uniaxial stress along a cube axis
    when its bonds have these pair stiffnesses (units of the K_n of lattice_stiffness_3d): normal
    k_along for the eight bonds with a component along the load, shear k_shear for them, normal
    k_lateral for the four lateral bonds (0, 1, ±1) (whose shear is not strained).  Energy per
    sphere W = d² [k_along (ε + e)²/2 + k_shear (ε - e)²/2 + k_lateral e²] (d = 2R, e the lateral
    strain) made stationary in e: ν = (k_along - k_shear)/(k_along + k_shear + 2 k_lateral),
    E ∝ k_along (1 - ν) + k_shear (1 + ν) (docs/theory.md)."""
    r = (1.0 - 3.0 * poisson) / (1.0 + poisson)
    nu = (k_along - k_shear) / (k_along + k_shear + 2.0 * k_lateral)
    e = youngs * (k_along * (1.0 - nu) + k_shear * (1.0 + nu)) / ((1.0 - poisson) + r * (1.0 + poisson))
    return e, nu


def tension_constants_3d(youngs, poisson):
    """Young's modulus [Pa] and Poisson's ratio an FCC block shows when pulled along a cube axis
    (docs/theory.md): the eight bonds with a component along the pull stretch, so their contact
    share carries nothing (stiffness K/(1 + s), s = 0.01), while for ν > 0 the four lateral bonds
    (0, 1, ±1) shorten by ν ε and keep theirs (K_n).  ν = 0.2: E_t = E/1.0093, ν_t = 0.1988."""
    r = (1.0 - 3.0 * poisson) / (1.0 + poisson)
    k1 = 1.0 / (1.0 + CONTACT_SHARE)
    return _uniaxial_3d(youngs, poisson, k1, k1 * r, 1.0 if poisson > 0 else k1)


def compression_constants_3d(youngs, poisson):
    """As tension_constants_3d for a compression along a cube axis: the eight bonds along the load
    shorten and keep their contact's normal share (its shear share, ≤ 1% of K_s and limited by
    friction, is left out: ±0.1% on E), the lateral bonds stretch and lose theirs (ν > 0).
    ν = 0.2: E_c = E/1.0047."""
    r = (1.0 - 3.0 * poisson) / (1.0 + poisson)
    k1 = 1.0 / (1.0 + CONTACT_SHARE)
    return _uniaxial_3d(youngs, poisson, 1.0, k1 * r, k1 if poisson > 0 else 1.0)


def tension_failure_stress_3d(sigma_c, poisson):
    """Macroscopic tensile stress [Pa] at which an FCC block pulled along a cube axis first breaks
    a bond in tension (uniform strain, docs/theory.md).  No bond lies along the pull: the eight
    bonds h(±1, ±1, 0), h(±1, 0, ±1) stretch by R ε (1 - ν_t) and carry f = (K_n/(1 + s)) R ε (1 - ν_t);
    they break at f/(π R²) = σ_c, where the block carries
        σ* = E_t ε* = σ_c (π/√2) [1 + r (1 + ν_t)/(1 - ν_t)],   r = (1 - 3ν)/(1 + ν)
    (ν_t from tension_constants_3d; ν = 0.2: σ* = 3.329 σ_c).  Their shear stress is then
    r (1 + ν_t)/(1 - ν_t) σ_c (0.50 σ_c at ν = 0.2)."""
    r = (1.0 - 3.0 * poisson) / (1.0 + poisson)
    _, nu_t = tension_constants_3d(1.0, poisson)
    return sigma_c * math.pi / math.sqrt(2.0) * (1.0 + r * (1.0 + nu_t) / (1.0 - nu_t))


def block_section_3d(ny, nz, radius):
    """Cross-section [m²] of the continuum equivalent to an FCC block with ny × nz node lines
    across (fcc_lattice_3d) loaded along x: a section normal to x cuts one bond per edge of the
    ny × nz square grid of nodes (spacing h = √2 R), each carrying σ h²/2 under a uniaxial stress
    σ, so A = h² [ny nz - (ny + nz)/2] (≈ (ny - 1/2)(nz - 1/2) h²: the surface lines lack bonds)."""
    h2 = 2.0 * radius * radius
    return h2 * (ny * nz - 0.5 * (ny + nz))


def beam_bending_stiffness_3d(ny, nz, radius, youngs, poisson):
    """Bending stiffness EI [N m²] of an FCC beam along x with ny × nz node lines across, bent in
    the x-y plane (about z), from the pure-bending state of the lattice (docs/theory.md):
        EI = E_b (h⁴/24) [nz (ny - 1) ny (ny - 2) + (nz - 1) ny (ny² - 1)]
             + h [k_θ nz (ny - 1) + (k_θ + k_t)/2 ny (nz - 1)],
    the first term from the bonds crossing a section (one per grid edge, σ h²/2 each, at the
    heights of the edges' midpoints), with E_b the mean of the tension and compression moduli of
    the lattice (the contact share acts on the compressed bonds only), the second from the bond
    moments: bending k_θ = k̄n I = K_n R²/(4(1 + s)) and twist k_t = k̄s J = K_s R²/(2(1 + s)), the
    relative rotation across a bond being κ h.  It leaves out the edges' O(ν/N) softening
    (docs/theory.md) and is measured 3.0% / 1.8% / 1.2% too stiff for 4 / 6 / 8 lines."""
    h = math.sqrt(2.0) * radius
    kn, ks = lattice_stiffness_3d(youngs, poisson, radius)
    e_b = 0.5 * (tension_constants_3d(youngs, poisson)[0] + compression_constants_3d(youngs, poisson)[0])
    axial = e_b * h**4 / 24.0 * (nz * (ny - 1) * ny * (ny - 2) + (nz - 1) * ny * (ny * ny - 1))
    k_bend = kn * radius**2 / (4.0 * (1.0 + CONTACT_SHARE))
    k_twist = ks * radius**2 / (2.0 * (1.0 + CONTACT_SHARE))
    moments = h * (k_bend * nz * (ny - 1) + 0.5 * (k_bend + k_twist) * ny * (nz - 1))
    return axial + moments
