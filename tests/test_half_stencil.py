"""The symmetric pair loops visit each unordered pair once (half stencil) and colour the slabs
so that two slabs processed at the same time never write the same particle.  Checked on random
particles against brute force for odd and even slab counts, periodic leading and last axes,
split 1 and 2, in 2D and 3D."""
import itertools

import numpy as np
import pytest

from sph.cell_list import CellList, Grid, brute_force_pairs, cell_coords, half_segment, slab_groups

RADIUS = 0.1

CASES = [
    # dim, cells per axis (in units of RADIUS / split), periodic per axis, split
    (2, (9, 7), (False, False), 2),      # 4 slabs (last one 3 layers thick)
    (2, (10, 7), (False, False), 2),     # 5 slabs: odd, non-periodic
    (2, (10, 7), (True, False), 2),      # 5 slabs on a periodic axis -> merged to 4
    (2, (5, 7), (True, True), 2),        # fewest cells a periodic axis allows, last axis wraps
    (2, (7, 5), (False, True), 1),       # split 1: slabs one layer thick
    (3, (7, 5, 6), (True, False, True), 2),
    (3, (6, 5, 5), (False, True, True), 1),
]


def visit_half_stencil(grid, cl):
    """Run the drivers' traversal in Python: (pair -> visits, slab -> particles written)."""
    visits, writes = {}, {}
    half, parts = grid.half_row_offsets, grid.parts
    n_seg = 2 + half.shape[0] * parts
    for sl in range(grid.slabs.size - 1):
        touched = set()
        for k in range(cl.start[grid.slabs[sl]], cl.start[grid.slabs[sl + 1]]):
            i = int(cl.order[k])
            ci = int(cl.cell[i])
            q0, q1, ql = cell_coords(ci, grid.ncell)
            for seg in range(n_seg):
                k_lo, k_hi = half_segment(seg, k, q0, q1, ql, ci - ql, cl.start, grid.ncell, grid.periodic,
                                          grid.split, half, parts)
                for kk in range(k_lo, k_hi):
                    j = int(cl.order[kk])
                    key = (min(i, j), max(i, j))
                    visits[key] = visits.get(key, 0) + 1
                    touched.update((i, j))
            touched.add(i)
        writes[sl] = touched
    return visits, writes


@pytest.mark.parametrize("dim, cells, periodic, split", CASES)
def test_half_stencil_visits_each_pair_once(rng, dim, cells, periodic, split):
    hi = np.array(cells, float) * RADIUS / split + 1e-9
    grid = Grid(np.zeros(dim), hi, RADIUS, periodic, split)
    assert tuple(grid.ncell) == cells
    x = rng.uniform(0.0, 1.0, (350 if dim == 2 else 700, dim)) * hi
    cl = CellList(grid, x.shape[0])
    cl.update(x)
    visits, writes = visit_half_stencil(grid, cl)
    # no candidate pair is visited twice, no particle meets itself
    assert max(visits.values()) == 1
    assert all(i != j for i, j in visits)
    # every neighbour pair inside the radius is among the candidates
    within = {(i, j) for i, j in brute_force_pairs(x, x, RADIUS, grid.period) if i < j}
    assert within <= set(visits)
    # slabs of one colour write disjoint particle sets (the loops run them concurrently)
    nslab = grid.slabs.size - 1
    for a, b in itertools.combinations(range(nslab), 2):
        if a % 2 == b % 2:
            assert not (writes[a] & writes[b]), f"slabs {a} and {b} of one colour share particles"
    if periodic[0]:
        assert nslab % 2 == 0


def test_slab_groups_cover_each_slab_once():
    """Load-balancing groups: every slab of a colour in exactly one group, groups contiguous."""
    start = np.array([0, 10, 10, 40, 41, 41, 90, 100, 100, 130, 131], dtype=np.int32)
    slabs = np.array([0, 2, 3, 5, 6, 8, 10], dtype=np.int64)     # 6 slabs
    for colour in (0, 1):
        for ngroups in (1, 2, 3, 5):
            bounds = np.zeros(ngroups + 1, dtype=np.int64)
            slab_groups(start, slabs, colour, bounds)
            assert bounds[0] == 0 and bounds[-1] == 3 and np.all(np.diff(bounds) >= 0)
