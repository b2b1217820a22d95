"""Cell-linked list by counting sort (serial, O(N)) and the neighbour-cell stencil.

The grid covers the scene's domain box with cells no smaller than the kernel support 2h, so all
neighbours of a particle lie in its own cell and the 3^d cells around it.  Along a periodic axis
the cells tile the period exactly (cell size = L / floor(L / 2h)) and the stencil wraps.

A cell list over one particle set is three arrays:
    cell[i]      the cell of particle i
    start[c]     first slot of cell c in `order` (start has ncells + 1 entries)
    order[k]     particle indices sorted by cell (stable, so the result is deterministic)
Drivers visit neighbours as: for c2 in stencil[cell[i]] (skip -1): for k in start[c2]..start[c2+1]:
j = order[k].  Particle arrays are periodically permuted by `order` (ParticleSet.permute) so that
`order` stays close to the identity and memory access is local.
"""
import numpy as np

from sph.jit import serial


class Grid:
    """Cell grid over the domain box [lo, hi] (m) for interaction radius `radius` (m)."""

    def __init__(self, lo, hi, radius, periodic):
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        self.dim = lo.size
        length = hi - lo
        self.periodic = np.asarray(periodic, dtype=np.bool_)
        ncell = np.maximum(np.floor(length / radius).astype(np.int64), 1)
        for k in range(self.dim):
            if self.periodic[k] and ncell[k] < 3:
                raise ValueError(
                    f"periodic axis {k}: domain length {length[k]:.6g} m holds fewer than 3 cells "
                    f"of the kernel support {radius:.6g} m; make the domain at least {3 * radius:.6g} m long")
        self.lo, self.hi, self.ncell = lo, hi, ncell
        self.cell_size = length / ncell
        # period per axis, 0 for a non-periodic axis (drivers test `period[k] > 0`)
        self.period = np.where(self.periodic, length, 0.0)
        self.ncells = int(np.prod(ncell))
        self.stencil = _build_stencil(ncell, self.periodic)

    def nbytes(self):
        return self.stencil.nbytes


def _build_stencil(ncell, periodic):
    """stencil[c, k]: the k-th of the 3^d cells around cell c (including c), -1 outside."""
    dim = ncell.size
    offsets = np.array(np.meshgrid(*([[-1, 0, 1]] * dim), indexing="ij")).reshape(dim, -1).T
    coords = np.array(np.unravel_index(np.arange(int(np.prod(ncell))), ncell)).T  # (nc, dim)
    nb = coords[:, None, :] + offsets[None, :, :]
    valid = np.ones(nb.shape[:2], dtype=bool)
    for k in range(dim):
        if periodic[k]:
            nb[..., k] %= ncell[k]
        else:
            valid &= (nb[..., k] >= 0) & (nb[..., k] < ncell[k])
    nbc = np.ravel_multi_index(tuple(np.clip(nb[..., k], 0, ncell[k] - 1) for k in range(dim)), ncell)
    return np.where(valid, nbc, -1).astype(np.int32)


@serial
def assign_cells(x, lo, cell_size, ncell, cell):
    """cell[i] = row-major index of the cell holding x[i]; positions outside are clamped."""
    n, dim = x.shape
    for i in range(n):
        c = 0
        for k in range(dim):
            ck = int(np.floor((x[i, k] - lo[k]) / cell_size[k]))
            if ck < 0:
                ck = 0
            elif ck >= ncell[k]:
                ck = ncell[k] - 1
            c = c * ncell[k] + ck
        cell[i] = c


@serial
def counting_sort(cell, ncells, start, order):
    """Stable counting sort of particles by cell: fills start (ncells+1) and order (N)."""
    start[:] = 0
    for i in range(cell.size):
        start[cell[i] + 1] += 1
    for c in range(ncells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(cell.size):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1


class CellList:
    """Cell list of one particle set on a Grid; `update(x)` rebuilds it in O(N)."""

    def __init__(self, grid, n):
        self.grid = grid
        self.cell = np.zeros(n, dtype=np.int32)
        self.start = np.zeros(grid.ncells + 1, dtype=np.int64)
        self.order = np.arange(n, dtype=np.int64)

    def update(self, x):
        if self.cell.size != x.shape[0]:
            self.cell = np.zeros(x.shape[0], dtype=np.int32)
            self.order = np.arange(x.shape[0], dtype=np.int64)
        if x.shape[0] == 0:
            self.start[:] = 0
            return
        g = self.grid
        assign_cells(x, g.lo, g.cell_size, g.ncell, self.cell)
        counting_sort(self.cell, g.ncells, self.start, self.order)

    def nbytes(self):
        return self.cell.nbytes + self.start.nbytes + self.order.nbytes


def brute_force_pairs(x, y, radius, period):
    """All (i, j) with |x_i - y_j| < radius (minimum image on periodic axes); reference for tests."""
    d = x[:, None, :] - y[None, :, :]
    for k in range(x.shape[1]):
        if period[k] > 0:
            d[..., k] -= period[k] * np.round(d[..., k] / period[k])
    r2 = np.einsum("ijk,ijk->ij", d, d)
    i, j = np.nonzero(r2 < radius * radius)
    return set(zip(i.tolist(), j.tolist()))
