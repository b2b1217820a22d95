"""Engine-neutral particle arrangements for DEM scenes (positions only; no engine, no stiffness).

The coupler places free particles with these and hands the positions to any adapter; bonded
structures are built by the engine's own packing code (dem_adapters/reference/packing.py).
"""
import math

import numpy as np


def hex_packing(lo, hi, radius):
    """Centres of touching equal discs/spheres of `radius` filling the box [lo, hi] (every
    particle inside it): rows along axis 0 with spacing 2R, stacked √3 R apart along the last
    axis (the vertical: axis 1 in 2D, axis 2 in 3D), odd rows shifted by R; in 3D such vertical
    layers repeat every 2R along axis 1.  (N, dim)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    dim = lo.size
    r = radius
    up = dim - 1
    n_rows = int(math.floor((hi[up] - lo[up] - 2 * r) / (math.sqrt(3.0) * r) + 1e-9)) + 1
    depth = [None] if dim == 2 else list(lo[1] + r + 2 * r * np.arange(int(math.floor((hi[1] - lo[1]) / (2 * r) + 1e-9))))
    pts = []
    for y in depth:
        for row in range(max(n_rows, 0)):
            z = lo[up] + r + row * math.sqrt(3.0) * r
            x0 = lo[0] + r + (r if row % 2 else 0.0)
            nx = int(math.floor((hi[0] - r - x0) / (2 * r) + 1e-9)) + 1
            for k in range(max(nx, 0)):
                pts.append((x0 + 2 * r * k, z) if dim == 2 else (x0 + 2 * r * k, y, z))
    return np.array(pts, float).reshape(-1, dim)


def square_grid(lo, hi, radius):
    """Centres of touching particles on a square (2D) / cubic (3D) lattice of spacing 2R filling
    the box [lo, hi]; (N, dim)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    axes = [lo[d] + radius + 2 * radius * np.arange(int(math.floor((hi[d] - lo[d]) / (2 * radius) + 1e-9)))
            for d in range(lo.size)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1) if all(a.size for a in axes) else np.zeros((0, lo.size))


def in_box(x, lo, hi, tol=1e-12):
    """Mask of the rows of x (N, dim) whose point lies in the closed box [lo, hi]."""
    x = np.asarray(x, float)
    return np.all((x >= np.asarray(lo, float) - tol) & (x <= np.asarray(hi, float) + tol), axis=1)
