"""Particle lattices for scene blocks: fluid boxes, tanks and slabs of boundary particles.

All blocks sit on square (cubic) lattices of spacing Δx whose points are cell centres: a box
[lo, hi] holds the points lo + (k + 1/2) Δx inside it.  A wall's boundary particles lie *outside*
the wall surface, so a fluid box touching a tank wall starts Δx/2 from the wall surface and the
boundary layers at -Δx/2, -3Δx/2, ...: fluid and wall particles keep the lattice spacing.
"""
import numpy as np


def lattice_axes(lo, hi, dx):
    """Per-axis coordinates lo + (k + 1/2) dx inside [lo, hi] (m) of the cell-centre lattice."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    axes = []
    for k in range(lo.size):
        n = int(np.floor((hi[k] - lo[k]) / dx + 1e-9))
        axes.append(lo[k] + (np.arange(n) + 0.5) * dx)
    return axes


def lattice_points(lo, hi, dx):
    """Cell-centre lattice points of spacing dx filling the box [lo, hi] (m); (N, dim)."""
    return _product(lattice_axes(lo, hi, dx))


def _product(axes):
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def tank_outer_box(lo, hi, thick, open_faces=()):
    """(outer_lo, outer_hi) [m]: the inner box [lo, hi] grown by the wall thickness on every
    closed face (the box whose lattice, less the interior, is the tank's boundary particles)."""
    outer_lo, outer_hi = np.array(lo, float), np.array(hi, float)
    for k in range(outer_lo.size):
        if f"{'xyz'[k]}-" not in open_faces:
            outer_lo[k] -= thick
        if f"{'xyz'[k]}+" not in open_faces:
            outer_hi[k] += thick
    return outer_lo, outer_hi


def tank(lo, hi, dx, layers, open_faces=()):
    """Boundary particles of a container whose inner (wetted) box is [lo, hi].

    `open_faces` names faces without a wall, e.g. ("y+",) for an open top in 2D; face names are
    x-, x+, y-, y+, z-, z+.  Returns (points, solid_boxes): the particles and the boxes of wall
    material (each face's slab, `layers` Δx thick), used to detect fluid crossing the walls.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    dim = lo.size
    outer_lo, outer_hi = tank_outer_box(lo, hi, layers * dx, open_faces)
    boxes = []
    names = "xyz"
    for k in range(dim):
        for sign in "-+":
            if f"{names[k]}{sign}" in open_faces:
                continue
            blo, bhi = outer_lo.copy(), outer_hi.copy()
            if sign == "-":
                bhi[k] = lo[k]
            else:
                blo[k] = hi[k]
            boxes.append((blo, bhi))
    # the outer box's lattice minus the wetted interior, built one layer (axis 0) at a time so
    # the interior's points are never all held at once (setup memory ~ the wall particles)
    axes = lattice_axes(outer_lo, outer_hi, dx)
    layers_pts = []
    for x0 in axes[0]:
        pts = _product([np.array([x0])] + axes[1:])
        inside = np.all((pts > lo) & (pts < hi), axis=1)
        layers_pts.append(pts[~inside])
    return (np.concatenate(layers_pts) if layers_pts else np.zeros((0, dim))), boxes


def slab(lo, hi, dx):
    """Boundary particles filling the box [lo, hi] (a gate, a plate, an obstacle)."""
    return lattice_points(lo, hi, dx), [(np.asarray(lo, float), np.asarray(hi, float))]


def hydrostatic_density(y_top, y, rho0, b, gamma, g_abs):
    """ρ(y) = ρ0 (1 + ρ0 |g| (y_top - y) / B)^(1/γ): the inverse Tait law (eq. 46) of the
    hydrostatic pressure below a free surface at y_top [kg/m^d]."""
    return rho0 * (1.0 + rho0 * g_abs * np.maximum(y_top - y, 0.0) / b) ** (1.0 / gamma)
