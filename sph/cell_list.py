"""Cell-linked list by counting sort (serial, O(N)) and the neighbour-cell stencil.

The grid covers the scene's domain box with cells no smaller than the kernel support 2h, so all
neighbours of a particle lie in its own cell and the 3^d cells around it.  Along a periodic axis
the cells tile the period exactly (cell size = L / floor(L / 2h)) and the stencil wraps.

A cell list over one particle set is three arrays:
    cell[i]      the cell of particle i
    start[c]     first slot of cell c in `order` (start has ncells + 1 entries)
    order[k]     particle indices sorted by cell (stable, so the result is deterministic)
Drivers visit neighbours as: for each run (c0, c1) = stencil_run(cell[i], r, ...) (skip -1):
for k in start[c0]..start[c1 + 1]: j = order[k] (a run is a range of consecutive cells; no
per-cell neighbour table is stored, so memory is one int32 per cell).  Particle arrays are periodically permuted by `order` (ParticleSet.permute) so that
`order` stays close to the identity and memory access is local.
"""
import numpy as np

from sph.jit import kernel, serial


class Grid:
    """Cell grid over the domain box [lo, hi] (m) for interaction radius `radius` (m)."""

    def __init__(self, lo, hi, radius, periodic, split=1):
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        self.dim = lo.size
        length = hi - lo
        self.periodic = np.asarray(periodic, dtype=np.bool_)
        # split > 1: cells of radius/split and a (2 split + 1)^d stencil (fewer candidates to test)
        self.split = int(split)
        ncell = np.maximum(np.floor(length / radius * self.split).astype(np.int64), 1)
        for k in range(self.dim):
            if self.periodic[k] and ncell[k] < 2 * self.split + 1:
                raise ValueError(
                    f"periodic axis {k}: domain length {length[k]:.6g} m holds fewer than 3 cells "
                    f"of the kernel support {radius:.6g} m; make the domain at least {3 * radius:.6g} m long")
        self.lo, self.hi, self.ncell = lo, hi, ncell
        self.cell_size = length / ncell
        # period per axis, 0 for a non-periodic axis (drivers test `period[k] > 0`)
        self.period = np.where(self.periodic, length, 0.0)
        self.ncells = int(np.prod(ncell))
        self.nruns = n_runs(self.dim, self.split)

    def nbytes(self):
        return 0


@kernel
def stencil_run(c, r, ncell, periodic, split):
    """Run r of the neighbour cells of cell c: (first, last) cell index of a range of consecutive
    cells, or (-1, -1) if run r is empty.

    Cells are numbered row-major, so the 2 split + 1 neighbours along the last axis are
    consecutive and their particles contiguous in `order`.  Runs are enumerated as
    r = 2 a + part, a over the (2 split + 1)^(d-1) offsets of the other axes, part 1 holding the
    wrapped piece of a periodic last axis."""
    dim = ncell.size
    w = 2 * split + 1
    a = r // 2
    part = r - 2 * a
    last = ncell[dim - 1]
    base = 0
    rem = c // last
    cl = c - rem * last
    # coordinates of c on the leading axes, from the last-but-one backwards
    if dim == 3:
        c1 = rem % ncell[1]
        c0 = rem // ncell[1]
        o1 = a % w - split
        o0 = a // w - split
        x0 = c0 + o0
        x1 = c1 + o1
        if periodic[0]:
            x0 = x0 % ncell[0]
        elif x0 < 0 or x0 >= ncell[0]:
            return -1, -1
        if periodic[1]:
            x1 = x1 % ncell[1]
        elif x1 < 0 or x1 >= ncell[1]:
            return -1, -1
        base = (x0 * ncell[1] + x1) * last
    else:
        x0 = rem + a - split
        if periodic[0]:
            x0 = x0 % ncell[0]
        elif x0 < 0 or x0 >= ncell[0]:
            return -1, -1
        base = x0 * last
    lo = cl - split
    hi = cl + split
    if not periodic[dim - 1]:
        if part == 1:
            return -1, -1
        if lo < 0:
            lo = 0
        if hi > last - 1:
            hi = last - 1
        return base + lo, base + hi
    if lo < 0:
        if part == 0:
            return base, base + hi
        return base + lo + last, base + last - 1
    if hi >= last:
        if part == 0:
            return base + lo, base + last - 1
        return base, base + hi - last
    if part == 1:
        return -1, -1
    return base + lo, base + hi


@kernel
def n_runs(dim, split):
    """How many runs `stencil_run` enumerates per cell."""
    return 2 * (2 * split + 1) ** (dim - 1)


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
        self.start = np.zeros(grid.ncells + 1, dtype=np.int32)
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
