"""Cell-linked list by counting sort (serial, O(N)) and the neighbour-cell stencil.

The grid covers the scene's domain box with cells of at least 2h/split (split = 2 by default:
cells of size h), so all neighbours of a particle lie in the (2 split + 1)^d cells around its
own.  Along a periodic axis the cells tile the period exactly and the stencil wraps; the axis
must hold at least 2 split + 1 cells.

A cell list over one particle set is three arrays:
    cell[i]      the cell of particle i
    start[c]     first slot of cell c in `order` (start has ncells + 1 entries)
    order[k]     particle indices sorted by cell (stable, so the result is deterministic)
Drivers visit neighbours row by row: row-major numbering makes the 2 split + 1 neighbour cells
along the last axis consecutive, so their particles are contiguous in `order`.  For each row
offset on the leading axes (`Grid.row_offsets`), `lead_base` gives the row and `last_run` the cell
range (two pieces where a periodic last axis wraps); then for k in start[lo]..start[hi + 1]:
j = order[k].  No per-cell neighbour table is stored: memory is one int32 per cell.  Particle arrays are periodically permuted by `order` (ParticleSet.permute) so that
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
                    f"periodic axis {k}: domain length {length[k]:.6g} m holds fewer than {2 * self.split + 1} "
                    f"cells of {radius / self.split:.6g} m; it must be at least "
                    f"{(2 * self.split + 1) * radius / self.split:.6g} m long")
        self.lo, self.hi, self.ncell = lo, hi, ncell
        self.cell_size = length / ncell
        # period per axis, 0 for a non-periodic axis (drivers test `period[k] > 0`); always
        # three entries (0 for a missing third axis) so drivers can read them without a branch
        self.period = np.zeros(3)
        self.period[:self.dim] = np.where(self.periodic, length, 0.0)
        self.ncells = int(np.prod(ncell))
        # offsets of the neighbour rows on the leading axes, (n_rows, 2); o1 = 0 in 2D
        reach = np.arange(-self.split, self.split + 1)
        if self.dim == 3:
            o0, o1 = np.meshgrid(reach, reach, indexing="ij")
            self.row_offsets = np.stack([o0.ravel(), o1.ravel()], axis=1).astype(np.int64)
        else:
            self.row_offsets = np.stack([reach, np.zeros_like(reach)], axis=1).astype(np.int64)
        self.parts = 2 if self.periodic[-1] else 1
        # half stencil for symmetric pair loops: the rows after the own row in row-major order
        # (with the rest of the own row, `half_segment`), so each unordered pair of cells is
        # visited once
        ahead = np.arange(1, self.split + 1)
        if self.dim == 3:
            rows = [(0, o1) for o1 in ahead] + [(o0, o1) for o0 in ahead for o1 in reach]
        else:
            rows = [(o0, 0) for o0 in ahead]
        self.half_row_offsets = np.array(rows, dtype=np.int64).reshape(-1, 2)
        self.slabs = self._slabs()

    def _slabs(self):
        """Cell-index bounds of the slabs (layers along axis 0, each >= split layers thick) that
        the symmetric pair loops colour alternately: a pair loop writes only into its own slab
        and the next one, so slabs of one colour never write the same particle.  A periodic
        axis 0 needs an even slab count (the last slab writes into the first): merge if odd."""
        n0, w = int(self.ncell[0]), self.split
        layers = list(range(0, n0, w)) + [n0]
        if len(layers) > 2 and layers[-1] - layers[-2] < w:
            del layers[-2]
        if self.periodic[0] and (len(layers) - 1) % 2 == 1 and len(layers) > 2:
            del layers[-2]
        per_layer = self.ncells // n0
        return np.array(layers, dtype=np.int64) * per_layer



@kernel
def cell_coords(c, ncell):
    """Integer coordinates (c0, c1, c_last) of row-major cell c (c1 = 0 in 2D)."""
    last = ncell[ncell.size - 1]
    rem = c // last
    cl = c - rem * last
    if ncell.size == 3:
        c1 = rem % ncell[1]
        return rem // ncell[1], c1, cl
    return rem, 0, cl


@kernel
def lead_base(c0, c1, o0, o1, ncell, periodic):
    """First cell index of the row (along the last axis) at offset (o0, o1) on the leading axes
    from cell (c0, c1, ·), wrapped on periodic axes; -1 outside the grid."""
    x0 = c0 + o0
    if periodic[0]:
        x0 = x0 % ncell[0]
    elif x0 < 0 or x0 >= ncell[0]:
        return -1
    if ncell.size == 3:
        x1 = c1 + o1
        if periodic[1]:
            x1 = x1 % ncell[1]
        elif x1 < 0 or x1 >= ncell[1]:
            return -1
        return (x0 * ncell[1] + x1) * ncell[2]
    return x0 * ncell[1]


@kernel
def last_run(cl, part, last, periodic_last, split):
    """Cells cl - split .. cl + split along the last axis as (lo, hi) offsets within a row:
    part 0 is the in-range piece, part 1 the wrapped piece on a periodic axis; (-1, -1) if empty."""
    lo = cl - split
    hi = cl + split
    if not periodic_last:
        if part == 1:
            return -1, -1
        return max(lo, 0), min(hi, last - 1)
    if lo < 0:
        if part == 0:
            return 0, hi
        return lo + last, last - 1
    if hi >= last:
        if part == 0:
            return lo, last - 1
        return 0, hi - last
    if part == 1:
        return -1, -1
    return lo, hi


@kernel
def neighbour_row(q0, q1, ql, s, ncell, periodic, split, row_offsets, parts):
    """Cell range [c, c1) of neighbour row s of the cell at (q0, q1, ql), or (-1, -1) if empty:
    row s // parts of `row_offsets`, piece s % parts of a periodic last axis."""
    row = s // parts
    base = lead_base(q0, q1, row_offsets[row, 0], row_offsets[row, 1], ncell, periodic)
    if base < 0:
        return -1, -1
    dim = ncell.size
    lo, hi = last_run(ql, s - row * parts, ncell[dim - 1], periodic[dim - 1], split)
    if lo < 0:
        return -1, -1
    return base + lo, base + hi + 1


@kernel
def half_segment(seg, k, q0, q1, ql, base, start, ncell, periodic, split, half_offsets, parts):
    """Slots [k_lo, k_hi) of `order` in segment `seg` of the half stencil of the particle at slot
    k of cell (q0, q1, ql), whose row starts at cell `base`: seg 0 = the rest of its own cell and
    the next `split` cells of its row, seg 1 = their wrapped piece on a periodic last axis,
    seg >= 2 = the full runs of the later rows (`Grid.half_row_offsets`).  There are
    2 + len(half_offsets) * parts segments; each unordered pair is in exactly one of them."""
    dim = ncell.size
    last = ncell[dim - 1]
    if seg == 0:
        hi = min(ql + split, last - 1)
        return k + 1, start[base + hi + 1]
    if seg == 1:
        if periodic[dim - 1] and ql + split >= last:
            return start[base], start[base + ql + split - last + 1]
        return 0, 0
    c, c1 = neighbour_row(q0, q1, ql, seg - 2, ncell, periodic, split, half_offsets, parts)
    if c < 0:
        return 0, 0
    return start[c], start[c1]


@kernel
def slab_groups(start, slabs, colour, bounds):
    """Split the slabs colour, colour + 2, ... into len(bounds) - 1 contiguous runs holding about
    equal numbers of particles (load balance): run g is entries bounds[g] .. bounds[g+1] of that
    list.  The grouping changes only which thread does a slab, never the result."""
    ngroups = bounds.size - 1
    m = (slabs.size - colour) // 2
    total = 0
    for t in range(m):
        sl = colour + 2 * t
        total += start[slabs[sl + 1]] - start[slabs[sl]]
    bounds[0] = 0
    g = 1
    acc = 0
    for t in range(m):
        sl = colour + 2 * t
        acc += start[slabs[sl + 1]] - start[slabs[sl]]
        while g < ngroups and acc * ngroups >= g * total:
            bounds[g] = t + 1
            g += 1
    while g <= ngroups:
        bounds[g] = m
        g += 1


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
    """Stable counting sort of particles by cell: fills start (ncells+1) and order (N) in place
    (no scratch array: memory is what the cell list holds)."""
    start[:] = 0
    for i in range(cell.size):
        start[cell[i] + 1] += 1
    for c in range(ncells):
        start[c + 1] += start[c]
    # start[c + 1] is now the end of cell c; fill each cell from its end, last particle first
    # (stable), which leaves start[c + 1] at the beginning of cell c ...
    for i in range(cell.size - 1, -1, -1):
        c = cell[i] + 1
        start[c] -= 1
        order[start[c]] = i
    # ... so shift down by one entry
    for c in range(ncells):
        start[c] = start[c + 1]
    start[ncells] = cell.size


class CellList:
    """Cell list of one particle set on a Grid; `update(x)` rebuilds it in O(N)."""

    def __init__(self, grid, n):
        self.grid = grid
        self.cell = np.zeros(n, dtype=np.int32)
        self.start = np.zeros(grid.ncells + 1, dtype=np.int32)
        self.order = np.arange(n, dtype=np.int32)

    def update(self, x):
        if self.cell.size != x.shape[0]:
            self.cell = np.zeros(x.shape[0], dtype=np.int32)
            self.order = np.arange(x.shape[0], dtype=np.int32)
        if x.shape[0] == 0:
            self.start[:] = 0
            return
        g = self.grid
        assign_cells(x, g.lo, g.cell_size, g.ncell, self.cell)
        counting_sort(self.cell, g.ncells, self.start, self.order)

    def sorted(self):
        """The particle arrays were just permuted by `order`: the list stays valid with
        cell <- cell[order] and order <- identity (start is unchanged)."""
        self.cell = self.cell[self.order]
        self.order = np.arange(self.cell.size, dtype=np.int32)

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
