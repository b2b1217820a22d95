"""Engine-neutral particle arrangements for DEM scenes (positions only; no engine, no stiffness).

The coupler places free particles with these and hands the positions to any adapter; bonded
structures are built by the engine's own packing code (dem_adapters/reference/packing.py).
"""
import math

import numpy as np


def hex_packing(lo, hi, radius, spacing=None):
    """Centres of equal discs/spheres of `radius` filling the box [lo, hi] (every particle
    inside it) on a hexagonal lattice of centre spacing s (default 2R: touching): rows along
    axis 0 with spacing s, stacked √3 s/2 apart along the last axis (the vertical: axis 1 in 2D,
    axis 2 in 3D), odd rows shifted by s/2; in 3D such vertical layers repeat every s along
    axis 1.  (N, dim)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    dim = lo.size
    r = radius
    s = 2.0 * r if spacing is None else float(spacing)
    up = dim - 1
    n_rows = int(math.floor((hi[up] - lo[up] - 2 * r) / (0.5 * math.sqrt(3.0) * s) + 1e-9)) + 1
    depth = [None] if dim == 2 else list(lo[1] + r + s * np.arange(int(math.floor((hi[1] - lo[1] - 2 * r) / s + 1e-9)) + 1))
    pts = []
    for y in depth:
        for row in range(max(n_rows, 0)):
            z = lo[up] + r + row * 0.5 * math.sqrt(3.0) * s
            x0 = lo[0] + r + (0.5 * s if row % 2 else 0.0)
            nx = int(math.floor((hi[0] - r - x0) / s + 1e-9)) + 1
            for k in range(max(nx, 0)):
                pts.append((x0 + s * k, z) if dim == 2 else (x0 + s * k, y, z))
    return np.array(pts, float).reshape(-1, dim)


def square_grid(lo, hi, radius, spacing=None):
    """Centres of particles on a square (2D) / cubic (3D) lattice of spacing s (default 2R:
    touching) filling the box [lo, hi]; (N, dim)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    s = 2.0 * radius if spacing is None else float(spacing)
    axes = [lo[d] + radius + s * np.arange(int(math.floor((hi[d] - lo[d] - 2 * radius) / s + 1e-9)) + 1)
            for d in range(lo.size)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1) if all(a.size for a in axes) else np.zeros((0, lo.size))


def in_box(x, lo, hi, tol=1e-12):
    """Mask of the rows of x (N, dim) whose point lies in the closed box [lo, hi]."""
    x = np.asarray(x, float)
    return np.all((x >= np.asarray(lo, float) - tol) & (x <= np.asarray(hi, float) + tol), axis=1)
