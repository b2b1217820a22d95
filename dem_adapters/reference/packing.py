"""Bonded structures in the reference DEM: close packings of equal particles (hexagonal discs in
2D, face-centred cubic spheres in 3D) built into the engine with the paper's parallel bonds
(PAPER.md §4).  The pair stiffness and the closed forms of the lattice's elasticity live in
dem_adapters/bonded_lattice.py (engine-independent) and are imported from there.
"""
import math

import numpy as np

from dem_adapters.bonded_lattice import (StructureError, lattice_stiffness_2d, lattice_stiffness_3d, material_stiffness,
                                         split_stiffness)
from dem_adapters.lattice import hex_packing


def hex_lattice_2d(lo, hi, radius):
    """Centres of touching discs of `radius` in rows along x (spacing 2R, rows √3 R apart, odd
    rows shifted by R) whose discs lie inside the box [lo, hi]; (N, 2) (dem_adapters.lattice)."""
    return hex_packing(np.asarray(lo, float)[:2], np.asarray(hi, float)[:2], radius)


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


def build_bonded_block_2d(dem, lo, hi, radius, density, youngs, poisson, sigma_c, tau_c, mu=0.5,
                          beta_n=0.0, beta_s=0.0, key="structure", unbonded_contact="material"):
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
    kn_f, ks_f = material_stiffness(kn_tot, ks_tot, kn, ks, unbonded_contact, key)
    ids = dem.add_particles(x, radius, density, kn, ks, mu, beta_n, beta_s, kind=1, kn_material=kn_f,
                            ks_material=ks_f)
    pairs = touching_pairs(x, radius)
    dem.add_bonds(ids[pairs], kbn, kbs, sigma_c, tau_c)
    return ids


def build_bonded_beam_2d(dem, origin, length, rows, radius, density, youngs, poisson, sigma_c, tau_c, mu=0.5,
                         beta_n=0.0, beta_s=0.0, key="structure", unbonded_contact="material"):
    """Hexagonal bonded beam of `rows` rows along x, its lower-left corner at `origin`, at most
    `length` [m] long (discs inside the box; the even rows start at origin + R, the odd ones at
    origin + 2R); returns its ids.  Its equivalent depth is block_depth_2d(rows, R, ν) and its
    bending stiffness beam_bending_stiffness_2d(rows, R, E, ν)."""
    if int(rows) != rows or rows < 1:
        raise StructureError(f"scene key '{key}.rows': {rows!r}; it must be a whole number >= 1.")
    lo = np.asarray(origin, float)
    hi = lo + np.array([length, 2.0 * radius + (rows - 1) * math.sqrt(3.0) * radius * (1 + 1e-12)])
    return build_bonded_block_2d(dem, lo, hi, radius, density, youngs, poisson, sigma_c, tau_c, mu, beta_n,
                                 beta_s, key, unbonded_contact)


# ---------------------------------------------------------------------------------------- 3D

def fcc_lattice_3d(lo, hi, radius):
    """Centres of touching spheres of `radius` on a face-centred cubic lattice with its cube axes
    along x, y, z, whose spheres lie inside the box [lo, hi]; (N, 3).  The centres are the nodes
    lo + R + h (i, j, k) with i + j + k even, h = √2 R (half the cube edge a = 2√2 R), so each
    sphere touches 12 neighbours at h (±1, ±1, 0) and permutations; layers normal to x are h apart."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    h = math.sqrt(2.0) * radius
    counts = [int(math.floor((hi[d] - lo[d] - 2 * radius) / h + 1e-9)) + 1 for d in range(3)]
    if min(counts) <= 0:
        return np.zeros((0, 3))
    i, j, k = np.meshgrid(*(np.arange(c) for c in counts), indexing="ij")
    keep = (i + j + k) % 2 == 0
    nodes = np.stack([i[keep], j[keep], k[keep]], axis=1)
    return lo + radius + h * nodes


def build_bonded_block_3d(dem, lo, hi, radius, density, youngs, poisson, sigma_c, tau_c, mu=0.5,
                          beta_n=0.0, beta_s=0.0, key="structure", unbonded_contact="material"):
    """Face-centred cubic bonded block (cube axes along x, y, z) in the box [lo, hi] added to a 3D
    ReferenceDEM, with E and ν matched along the cube axes (lattice_stiffness_3d); bonds of
    radius R (A = π R², I = π R⁴/4, J = π R⁴/2); returns its ids."""
    if radius <= 0:
        raise StructureError(f"scene key '{key}.radius': {radius:g} m; it must be > 0.")
    x = fcc_lattice_3d(lo, hi, radius)
    if x.shape[0] < 2:
        raise StructureError(f"scene key '{key}': the box {list(lo)} .. {list(hi)} holds fewer than two "
                             f"particles of radius {radius:g} m.")
    kn_tot, ks_tot = lattice_stiffness_3d(youngs, poisson, radius, key=key)
    area = math.pi * radius**2
    kbn, kbs, kn, ks = split_stiffness(kn_tot, ks_tot, area)
    kn_f, ks_f = material_stiffness(kn_tot, ks_tot, kn, ks, unbonded_contact, key)
    ids = dem.add_particles(x, radius, density, kn, ks, mu, beta_n, beta_s, kind=1, kn_material=kn_f,
                            ks_material=ks_f)
    pairs = touching_pairs(x, radius)
    dem.add_bonds(ids[pairs], kbn, kbs, sigma_c, tau_c)
    return ids
