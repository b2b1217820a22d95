"""Bonded structures: hexagonal packings of equal discs and the stiffness that makes the lattice
behave like an elastic solid of given E and ν (PAPER.md §4, eqs. 26–30; derivation in
docs/theory.md, "Hexagonal lattice").
"""
import math

import numpy as np

# linear-contact share of the total pair stiffness: K = A k̄ + k with k = 0.01 A k̄ (PAPER.md §4)
CONTACT_SHARE = 0.01


class StructureError(ValueError):
    """A structure the packing cannot represent (message names the scene key and value)."""


def hex_lattice_2d(lo, hi, radius):
    """Centres of touching discs of `radius` in rows along x (spacing 2R, rows √3 R apart, odd
    rows shifted by R) whose discs lie inside the box [lo, hi]; (N, 2)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    rows = int(math.floor((hi[1] - lo[1] - 2 * radius) / (math.sqrt(3.0) * radius) + 1e-9)) + 1
    pts = []
    for r in range(max(rows, 0)):
        y = lo[1] + radius + r * math.sqrt(3.0) * radius
        x0 = lo[0] + radius + (radius if r % 2 else 0.0)
        nx = int(math.floor((hi[0] - radius - x0) / (2 * radius) + 1e-9)) + 1
        pts.extend((x0 + 2 * radius * k, y) for k in range(max(nx, 0)))
    return np.array(pts, float).reshape(-1, 2)


def touching_pairs(x, radius, tol=1e-6):
    """Index pairs (i < j) of particles whose centres are within (r_i + r_j)(1 + tol); (M, 2)."""
    x = np.asarray(x, float)
    r = np.broadcast_to(np.asarray(radius, float), (x.shape[0],))
    cell = 2.0 * r.max() * (1 + tol)
    keys = np.floor((x - x.min(axis=0)) / cell).astype(np.int64)
    out = []
    # bin by cell and compare each cell with its half neighbourhood (each pair once)
    buckets = {}
    for i, k in enumerate(map(tuple, keys)):
        buckets.setdefault(k, []).append(i)
    dim = x.shape[1]
    offsets = [o for o in np.ndindex(*(3,) * dim)]
    for k, members in buckets.items():
        a = np.array(members)
        for o in offsets:
            nb = tuple(k[d] + o[d] - 1 for d in range(dim))
            if nb < k or nb not in buckets:
                continue
            b = np.array(buckets[nb])
            d = np.linalg.norm(x[a][:, None, :] - x[b][None, :, :], axis=2)
            lim = (r[a][:, None] + r[b][None, :]) * (1 + tol)
            ia, ib = np.nonzero((d <= lim) & (d > 0))
            for u, w in zip(a[ia], b[ib]):
                if nb != k or u < w:
                    out.append((min(u, w), max(u, w)))
    return np.array(sorted(set(out)), dtype=np.int64).reshape(-1, 2)


def lattice_stiffness_2d(youngs, poisson, thickness=1.0, key="structure"):
    """Total normal and shear pair stiffness (K_n, K_s) [N/m] of a 2D hexagonal lattice of
    thickness t that is an isotropic plane-stress solid of Young's modulus E [Pa] and Poisson's
    ratio ν (strain-energy equivalence):
        E t = 2√3 K_n (K_n + K_s) / (3 K_n + K_s),   ν = (K_n - K_s) / (3 K_n + K_s),
    so K_s = K_n (1 - 3ν)/(1 + ν) and K_n = E t (3 + r) / (2√3 (1 + r)) with r = K_s/K_n.
    The lattice can only represent -1 < ν ≤ 1/3."""
    if not (-1.0 < poisson <= 1.0 / 3.0):
        raise StructureError(
            f"scene key '{key}.poisson': ν = {poisson:g} cannot be represented by a 2D hexagonal lattice "
            "of normal and shear springs; allowed: -1 < ν ≤ 1/3 (K_s = K_n (1 - 3ν)/(1 + ν) must be ≥ 0).")
    if youngs <= 0:
        raise StructureError(f"scene key '{key}.youngs_modulus': E = {youngs:g} Pa; it must be > 0.")
    ratio = (1.0 - 3.0 * poisson) / (1.0 + poisson)
    kn = youngs * thickness * (3.0 + ratio) / (2.0 * math.sqrt(3.0) * (1.0 + ratio))
    return kn, kn * ratio


def split_stiffness(kn_total, ks_total, area):
    """Bond and contact parts of the total pair stiffness, K = A k̄ + k, k = 0.01 A k̄:
    returns (k̄n, k̄s) [Pa/m] of the bond and the per-particle contact stiffness (kn, ks) [N/m]
    (a pair of equal particles has kn/2 in series)."""
    bond_n = kn_total / (1.0 + CONTACT_SHARE)
    bond_s = ks_total / (1.0 + CONTACT_SHARE)
    return bond_n / area, bond_s / area, 2.0 * CONTACT_SHARE * bond_n, 2.0 * CONTACT_SHARE * bond_s


def tension_failure_stress_2d(sigma_c, poisson):
    """Macroscopic tensile stress [Pa] at which a 2D hexagonal block pulled along its rows first
    breaks a bond in tension (uniform strain, docs/theory.md): the bonds along the load carry
    f = (A k̄n) 2R ε and break at f/A = σ_c, so σ* = E ε* = σ_c 2√3 (1 + r)/(3 + r) with
    r = (1 - 3ν)/(1 + ν) (the contact share carries nothing in tension: E_tension = E/1.01,
    which cancels)."""
    r = (1.0 - 3.0 * poisson) / (1.0 + poisson)
    return sigma_c * 2.0 * math.sqrt(3.0) * (1.0 + r) / (3.0 + r)


def build_bonded_block_2d(dem, lo, hi, radius, density, youngs, poisson, sigma_c, tau_c, mu=0.5,
                          beta_n=0.0, beta_s=0.0, key="structure"):
    """Hexagonal bonded block in the box [lo, hi] added to a ReferenceDEM; returns its ids."""
    if radius <= 0:
        raise StructureError(f"scene key '{key}.radius': {radius:g} m; it must be > 0.")
    x = hex_lattice_2d(lo, hi, radius)
    if x.shape[0] < 2:
        raise StructureError(f"scene key '{key}': the box {list(lo)} .. {list(hi)} holds fewer than two "
                             f"particles of radius {radius:g} m.")
    kn_tot, ks_tot = lattice_stiffness_2d(youngs, poisson, key=key)
    area = 2.0 * radius
    kbn, kbs, kn, ks = split_stiffness(kn_tot, ks_tot, area)
    ids = dem.add_particles(x, radius, density, kn, ks, mu, beta_n, beta_s, kind=1)
    pairs = touching_pairs(x, radius)
    dem.add_bonds(ids[pairs], kbn, kbs, sigma_c, tau_c)
    return ids
