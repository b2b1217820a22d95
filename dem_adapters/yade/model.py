"""How a scene's DEM section becomes a YADE scene: materials, wall bodies, the stable step.
Pure Python and numpy: nothing here imports YADE (the adapter does), so the mapping is tested on
any machine.

The contact is the reference DEM's linear spring-dashpot with Coulomb friction (PAPER.md §3,
dem_adapters/reference/terms.py), as YADE's `ViscElMat` + `Law2_ScGeom_ViscElPhys_Basic`.  YADE
combines two materials' k_n and k_s in series (a b / (a + b)), the dashpots c_n and c_s as
1 / (1/c_a + 1/c_b) over the non-zero ones (a zero dashpot drops out; both zero give 0), and
friction as min(μ_a, μ_b).  So each particle block gets its own k_n, k_s and the dashpot
c = 2 β √(m k) (its mass m), and a wall a material far stiffer than any particle (WALL_STIFF)
with no dashpot: a wall contact then has exactly the particle's k and c, also for an undamped
block (a wall dashpot would be taken whole against a particle without one),
and a pair of one block exactly the reference's c = (β + β) √(m_eff k_pair).

Known differences from the reference (docs/engines.md):
- the normal force is clipped at zero (Law2_ScGeom_ViscElPhys_Basic: never attractive, so the
  dashpot's pull at the end of a contact is dropped): the reference's and LIGGGHTS' law with
  `dem.attractive_normal_force: false`; with the default (true) the restitution and contact time
  differ (crossverify, normal impact: 0.451 against 0.372 at beta_n 0.3);
- a pair from two blocks of different mass or stiffness gets c_a c_b / (c_a + c_b), not the
  reference's (β_a + β_b) √(m_eff k); the same when only one block has shear damping;
- YADE limits the tangential force by μ |F_n| with the normal dashpot included (the reference:
  μ k_n δ, the elastic part), as LIGGGHTS does;
- the fluid drag is held over a coupling step (explicit, `supports_implicit_drag` False): the
  coupler then checks the particle response time against the step;
- `dem.local_damping` α is NewtonIntegrator's damping (Cundall's non-viscous damping, gravity
  included as in the reference): each component of the acceleration reduced by α |a| against the
  velocity; YADE takes the sign of the velocity predicted at the force's time, v^{n-1/2} + h a/2,
  the reference that of the velocity at each half kick, so the two differ where a velocity
  changes sign;
- held particles (a block's `fixed` bits, `dem_constraints`) are YADE's blocked DOFs: a blocked
  component keeps its velocity, as in the reference;
- `dem_loads` are permanent forces, shared equally and ramped as in the reference; the reference
  places them at every step, YADE at every step of a ramp and once per batch of steps otherwise;
- a 2D scene runs as spheres held in the z = 0 plane (translation z and rotations about x and y
  blocked) with the disc's mass and moment of inertia (0.5 m r²) per metre of thickness.

Bonded structures (`bond_material`) are YADE's cohesive contact, `CohFrictMat` with
`Ip2_CohFrictMat_CohFrictMat_CohFrictPhys` and `Law2_ScGeom6D_CohFrictPhys_CohesionMoment`
(incremental moments), fragile, on the reference's lattice and touching pairs.  YADE gives a pair
of equal spheres k_n = E_Y R, k_s = ν_Y k_n, k_r = R² k_s α_r, k_tw = R² k_s α_tw, adhesions
(normal, shear) = cohesion x R²; so with the reference's bond stiffness A k̄ (A = 2R in 2D, πR²
in 3D) and strengths σ_c, τ_c: E_Y = A k̄_n / R, ν_Y = k̄_s / k̄_n, α_r = k̄_n I / (R² A k̄_s),
α_tw = J / (R² A), normal cohesion σ_c A / R², shear cohesion τ_c A / R², the shear limit without
friction while bonded (`cohesionDisablesFriction`) and no rolling or twisting plasticity
(η = -1): the reference's β̄ = 0 criterion, tension first, then shear.  Differences (docs/engines.md):
- one stiffness for the bond and the contact: a bonded pair is A k̄ in tension and compression
  (the reference: A k̄ + the contact share 0.01 A k̄ in compression), and a broken pair meets at
  A k̄ (the reference: its `unbonded_contact` stiffness, by default the material's A k̄ + k);
- no dashpot on structure contacts (the reference: β_n, β_s of the block); `dem.local_damping` acts
  on both engines;
- a free particle or a wall meets a structure particle through YADE's FrictPhys fallback (no
  functor joins ViscElMat and CohFrictMat): no dashpot; the free particle at the reference's
  stiffness (structure_contact), a wall at 2 A k̄_n (the reference: the unbonded_contact stiffness);
- a break is found by scanning the bonds: every bond every BOND_SCAN_STEPS steps, and after
  every step the bonds near a strength (at 0.95 of it, or set to reach it before the next full
  scan); a break's time is then its step's and its stresses those of the step before (the
  reference logs those of the step that broke it).
"""
import math

import numpy as np

from dem_adapters.base import DEMInputError
from dem_adapters.bonded_lattice import (CONTACT_SHARE, bond_section, lattice_stiffness_2d, lattice_stiffness_3d,
                                      split_stiffness)
from dem_adapters.blocks import close_packed_dt, particle_mass, refuse_for_engine

BOND_SCAN_STEPS = 20      # steps between full scans of the bonds for breaks
WALL_STIFF = 1e250        # a wall's k [N/m]: in series with any particle's, the particle's
DISC_INERTIA = 0.5        # I = 0.5 m r² (a disc about its axis)
SPHERE_INERTIA = 0.4      # I = 0.4 m r²
MOTIONS = ("fixed", "linear", "sinusoidal")


def refuse_unsupported(section):
    """DEMInputError naming the first scene key this backend cannot run yet."""
    refuse_for_engine(section, "yade", MOTIONS, None, holds=True, loads=True)


def blocked_dofs(dim, bits):
    """YADE's `blockedDOFs` string for a particle holding the reference's kinematic bits (1 x,
    2 y, 4 z velocity, 8 spin): a blocked DOF keeps its velocity, as a held component does in
    the reference engine.  2D: always z and the rotations about x and y (the plane)."""
    out = "zXY" if dim == 2 else ""
    for bit, name in ((1, "x"), (2, "y"), (4, "z")):
        if bits & bit and name not in out:
            out += name
    if bits & 8:
        out += "Z" if dim == 2 else "XYZ"
    return out


def block_material(dim, blk, bonded=(), key="dem_particles"):
    """ViscElMat parameters of one particle block (see the module docstring); with bonded blocks,
    also the E and ν by which it meets their particles (structure_contact)."""
    m = particle_mass(dim, blk["radius"], blk["density"])
    young, poisson = structure_contact(dim, blk, bonded, key)
    return {"kn": float(blk["kn"]), "ks": float(blk["ks"]),
            "cn": 2.0 * blk.get("beta_n", 0.0) * math.sqrt(m * blk["kn"]),
            "cs": 2.0 * blk.get("beta_s", 0.0) * math.sqrt(m * blk["ks"]),
            "frictionAngle": math.atan(blk["mu"]), "density": float(blk["density"]),
            "young": young, "poisson": poisson}


def structure_contact(dim, blk, bonded, key="dem_particles"):
    """(E, ν) of a free block's ViscElMat that give its contacts with structure particles the
    reference's stiffness.  No YADE functor joins ViscElMat and CohFrictMat, so such a contact
    falls back to FrictPhys (Ip2_FrictMat_FrictMat_FrictPhys, Cundall-Strack): k_n the series of
    2 E_a R_a and 2 E_b R_b, k_s the series of 2 E_a R_a ν_a and 2 E_b R_b ν_b, and no dashpot.
    The structure's side is fixed by its bonds (2 E_Y R = 2 A k̄_n, 2 E_Y R ν_Y = 2 A k̄_s); the
    reference meets a free particle with the structure's contact share (2 · 0.01 A k̄ per
    particle, split_stiffness) in series with the free particle's k.  So the free side gets
    1 / (2 E R) = 1/k_n + 1/k_share - 1/(2 A k̄_n), and the same in shear for 2 E R ν: then the pair
    has the reference's k_n and k_s exactly.  Structures of different stiffness beside one free
    block cannot all be matched: a DEMInputError naming the key."""
    r = float(blk["radius"])
    kn, ks = float(blk["kn"]), float(blk["ks"])
    if not bonded:
        return kn / (2.0 * r), ks / kn
    sides = set()
    for b in bonded:
        bond_n, bond_s = bond_stiffness(dim, b)
        share_n, share_s = 2.0 * CONTACT_SHARE * bond_n, 2.0 * CONTACT_SHARE * bond_s   # per particle (split_stiffness)
        sides.add((round(share_n, 6), round(share_s, 6), round(2.0 * bond_n, 6), round(2.0 * bond_s, 6)))
    if len(sides) > 1:
        raise DEMInputError(f"scene key '{key}': free particles beside bonded structures of different stiffness are "
                            "not supported on the yade engine (one material cannot meet each of them at the "
                            "reference's stiffness); give the structures one youngs_modulus and poisson, or run "
                            "the scene on the reference engine (dem: {engine: reference}).")
    share_n, share_s, yade_n, yade_s = sides.pop()
    side_n = 1.0 / (1.0 / kn + 1.0 / share_n - 1.0 / yade_n)
    side_s = 1.0 / (1.0 / ks + 1.0 / share_s - 1.0 / yade_s)
    return side_n / (2.0 * r), side_s / side_n


def wall_material(wall, blocks):
    """ViscElMat parameters of a wall: stiff beyond any particle and without a dashpot (so the
    contact takes the particle's c, zero included); its friction, or (none given) the largest of
    the blocks' so that min(μ, μ_wall) is the particle's."""
    mu = wall.get("friction", math.inf)
    if not math.isfinite(mu):
        mu = max(b["mu"] for b in blocks) if blocks else 0.5
    return {"kn": WALL_STIFF, "ks": WALL_STIFF, "cn": 0.0, "cs": 0.0,
            "frictionAngle": math.atan(mu), "density": 1000.0, "young": WALL_STIFF, "poisson": 1.0}


def wall_body(dim, wall, span):
    """How to build a wall: ('wall', position (3), axis) for an unbounded axis-aligned one (YADE's
    infinite `Wall`, two-sided), else ('box', centre (3), half extents (3), rotation (3x3)) for
    a zero-thickness box whose closest point to a centre is the reference's clamped point on the
    segment or rectangle.  Unbounded walls off the axes become boxes 4 domain spans long; a 2D
    wall reaches ±span in z (the spheres sit at z = 0)."""
    c = np.zeros(3)
    c[:dim] = wall["centre"]
    e1 = np.zeros(3)
    e1[:dim] = wall["axis"]
    e1 /= np.linalg.norm(e1)
    h1 = wall.get("half_length", math.inf)
    if dim == 2:
        e2, h2 = np.array([0.0, 0.0, 1.0]), math.inf
    else:
        e2 = np.asarray(wall["axis2"], float) / np.linalg.norm(wall["axis2"])
        h2 = wall.get("half_length2", math.inf)
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n)
    k = int(np.argmax(np.abs(n)))
    if not math.isfinite(h1) and (dim == 2 or not math.isfinite(h2)) and abs(abs(n[k]) - 1.0) < 1e-12:
        return ("wall", c, k)
    h1 = min(h1, 2.0 * span)
    h2 = min(h2, 2.0 * span)
    rot = np.stack([e1, e2, n], axis=1)          # columns: the box's x, y, z axes in the scene
    return ("box", c, np.array([h1, h2, 0.0]), rot)


def critical_dt(dim, blocks, bonded=()):
    """The close-packed bound of dem_adapters/blocks.py (as the LIGGGHTS adapter's), with the
    disc's inertia in 2D; bonded blocks by bonded_dt."""
    lim = close_packed_dt(dim, blocks, DISC_INERTIA if dim == 2 else SPHERE_INERTIA)
    for blk in bonded:
        lim = min(lim, bonded_dt(dim, blk))
    return lim


def bond_stiffness(dim, blk):
    """(A k̄_n, A k̄_s) [N/m], the reference's bond stiffness of a bonded block's pairs."""
    key = blk.get("key", "dem_structures")
    if dim == 2:
        kn_tot, ks_tot = lattice_stiffness_2d(blk["youngs_modulus"], blk["poisson"], key=key)
    else:
        kn_tot, ks_tot = lattice_stiffness_3d(blk["youngs_modulus"], blk["poisson"], blk["radius"], key=key)
    area = bond_section(dim, blk["radius"])[0]
    kbn, kbs, _, _ = split_stiffness(kn_tot, ks_tot, area)
    return kbn * area, kbs * area


def bond_material(dim, blk):
    """CohFrictMat parameters of a bonded block (the module docstring says how they map)."""
    r = float(blk["radius"])
    area, inertia, polar = bond_section(dim, r)
    kn, ks = bond_stiffness(dim, blk)
    return {"young": kn / r, "poisson": ks / kn, "density": float(blk["density"]),
            "frictionAngle": math.atan(blk.get("friction", 0.5)),
            "normalCohesion": float(blk["tensile_strength"]) * area / r ** 2,
            "shearCohesion": float(blk["shear_strength"]) * area / r ** 2,
            "isCohesive": True, "fragile": True, "momentRotationLaw": True,
            "alphaKr": (kn / area) * inertia / (r * r * ks), "alphaKtw": polar / (r * r * area),
            "etaRoll": -1.0, "etaTwist": -1.0}


def bonded_dt(dim, blk):
    """The close-packed bound (close_packed_dt) at the bond's k_n, k_s, with the bending spring
    k_r = k̄_n I on the spin [s]."""
    kn, ks = bond_stiffness(dim, blk)
    area, inertia, _ = bond_section(dim, blk["radius"])
    m = particle_mass(dim, blk["radius"], blk["density"])
    inert = (DISC_INERTIA if dim == 2 else SPHERE_INERTIA) * m * blk["radius"] ** 2
    contacts = 6 if dim == 2 else 12
    kr = kn / area * inertia
    omega2 = 2.0 * contacts * max(kn / m, ks * (1.0 / m + blk["radius"] ** 2 / inert) + kr / inert)
    return 2.0 / math.sqrt(omega2)
