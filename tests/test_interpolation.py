"""Local averaging between fluid and solid particles (coupler/interpolation.py): the sums over
the cell-list pair list equal an all-pairs numpy reference, and the averages have the properties the coupling
relies on — voidage 1 − φ inside a uniform solid fraction, Shepard exactness for linear fields at
symmetric points, a normalised pressure gradient exact for linear fields, and momentum
conservation of the impulse spreading."""
import numpy as np
import pytest

from coupler.coupling.interpolation import Averaging
from sph.cell_list import CellList, Grid
from sph.geometry import lattice_points
from sph.kernels import Kernel

H = 0.013          # coupling smoothing length h_c [m]


# ------------------------------------------------------------------ set-up helpers
def make(dim, lo, hi, periodic, split=2, name="wendland_c2"):
    k = Kernel(name, dim, H)
    grid = Grid(lo, hi, k.support, periodic, split)
    return grid, k, Averaging(grid, k, dim)


def cells(grid, x):
    c = CellList(grid, x.shape[0])
    c.update(x)
    return c


def run_all(avg, xf, vf, vol_f, m_f, eps_min, xs, vol_s, p_f, J_s):
    """Every driver once: (eps_f, wet, eps_s, u_s, gradp, dv_f)."""
    dim = xf.shape[1]
    cf, cs = cells(avg.grid, xf), cells(avg.grid, xs)
    eps_f = np.full(xf.shape[0], np.nan)
    avg.find_pairs(xs, cs, xf, cf)
    avg.voidage(vol_s, eps_min, eps_f)
    ns = xs.shape[0]
    wet, eps_s, u_s, gp = np.empty(ns), np.empty(ns), np.empty((ns, dim)), np.empty((ns, dim))
    avg.sample(xs, xf, vf, vol_f, eps_f, p_f, wet, eps_s, u_s, gp)
    dv = np.full(xf.shape, np.nan)
    avg.spread(m_f, vol_f, J_s, wet, dv)
    return eps_f, wet, eps_s, u_s, gp, dv


# ------------------------------------------------------------------ all-pairs numpy reference
def pair_geometry(xa, xb, kern, period):
    """d = x_a − x_b (minimum image), W and V-free ∇_a W for every pair (Na, Nb[, dim])."""
    d = xa[:, None, :] - xb[None, :, :]
    for k in range(xa.shape[1]):
        if period[k] > 0:
            d[..., k] -= period[k] * np.round(d[..., k] / period[k])
    q = np.sqrt(np.einsum("ijk,ijk->ij", d, d)) / kern.h
    f = np.vectorize(kern.f.py_func)(q)
    dfq = np.vectorize(kern.dfq.py_func)(q)
    return d, kern.w_scale * f, (kern.f_scale * dfq)[..., None] * d


def reference(kern, period, xf, vf, vol_f, m_f, eps_min, xs, vol_s, p_f, J_s):
    dim = xf.shape[1]
    _, w_fs, _ = pair_geometry(xf, xs, kern, period)
    eps_f = np.clip(1.0 - w_fs @ vol_s, eps_min, 1.0)
    d, w, gw = pair_geometry(xs, xf, kern, period)          # solid p, fluid f; ∇_p W_pf
    vw = w * vol_f[None, :]
    wet = vw.sum(axis=1)
    ok = wet > 0
    sw = np.where(ok, wet, 1.0)
    eps_s = np.where(ok, vw @ eps_f / sw, 1.0)
    u_s = np.where(ok[:, None], vw @ vf / sw[:, None], 0.0)
    pbar = vw @ p_f / sw
    # weighted least-squares slope: C G = Σ V W (r − r̄)(p − p̄), r = x_f − x_p
    r = -d
    rbar = np.einsum("pf,pfk->pk", vw, r) / sw[:, None]
    rc = r - rbar[:, None, :]
    cov = np.einsum("pf,pfk,pfl->pkl", vw, rc, rc)
    rhs = np.einsum("pf,pfk,pf->pk", vw, rc, p_f[None, :] - pbar[:, None])
    gp = np.zeros((xs.shape[0], dim))
    for k in np.flatnonzero(ok):
        gp[k] = np.linalg.solve(cov[k], rhs[k])
    share = np.where(ok[None, :], w_fs * vol_f[:, None] / sw[None, :], 0.0)   # (f, p)
    dv = -(share @ J_s) / m_f[:, None]
    return eps_f, wet, eps_s, u_s, gp, dv


def random_scene(rng, dim, periodic_axis):
    """Disordered fluid filling the lower part of the box, solids scattered through the fluid and
    just above it, and one solid far above the fluid (no fluid in its reach: S_p = 0)."""
    dx = 0.01
    lo, hi = np.zeros(dim), np.full(dim, 0.12)
    hi[-1] = 0.16
    periodic = [False] * dim
    if periodic_axis is not None:
        periodic[periodic_axis] = True
    top = np.array(hi)
    top[-1] = 0.07
    xf = lattice_points(lo, top, dx)
    xf += rng.uniform(-0.3, 0.3, xf.shape) * dx
    if periodic_axis is not None:   # put particles across the periodic face
        xf[:, periodic_axis] %= hi[periodic_axis]
    nf = xf.shape[0]
    vf = rng.normal(0.0, 0.5, xf.shape)
    rho = 1000.0 * (1 + rng.uniform(-0.02, 0.02, nf))
    m_f = np.full(nf, 1000.0 * dx**dim)
    vol_f = m_f / rho
    ns = 40 if dim == 2 else 60
    xs = rng.uniform(lo, top + 0.01, (ns, dim))
    xs[:, :-1] = rng.uniform(lo[:-1], hi[:-1], (ns, dim - 1))   # inside the box (wrapped on periodic axes)
    xs[0] = hi * 0.5
    xs[0, -1] = 0.115                     # > 2 h_c from the fluid (0 <= y <= 0.07 ± 0.003), also across
                                          # a periodic last axis
    d = 0.004
    vol_s = np.full(ns, np.pi * d**2 / 4 if dim == 2 else np.pi * d**3 / 6) * rng.uniform(0.5, 2.0, ns)
    p_f = rng.normal(2000.0, 500.0, nf)
    J_s = rng.normal(0.0, 1e-3, (ns, dim))
    J_s[0] = 0.0                         # the dry solid got no fluid force
    return lo, hi, periodic, (xf, vf, vol_f, m_f, 0.3, xs, vol_s, p_f, J_s)


# ------------------------------------------------------------------ tests
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic_axis", [None, 0, -1])
@pytest.mark.parametrize("split", [1, 2])
def test_drivers_equal_all_pairs_reference(rng, dim, periodic_axis, split):
    lo, hi, periodic, args = random_scene(rng, dim, None if periodic_axis is None else periodic_axis % dim)
    grid, kern, avg = make(dim, lo, hi, periodic, split)
    got = run_all(avg, *args)
    ref = reference(kern, grid.period, *args)
    names = ["eps_f", "wet_s", "eps_s", "u_s", "gradp_s", "dv_f"]
    for name, a, b in zip(names, got, ref):
        scale = np.max(np.abs(b))
        assert scale > 0, name
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale, err_msg=name)
    eps_f, wet = got[0], got[1]
    assert wet[0] == 0.0 and got[2][0] == 1.0 and np.all(got[3][0] == 0) and np.all(got[4][0] == 0)
    assert eps_f.min() < 0.99 and np.all(eps_f >= 0.3)      # the solids do reduce the voidage


def solid_lattice(dim, lo, hi, ds, phi):
    """Solids on a lattice of spacing ds filling [lo, hi], each of volume φ ds^d."""
    xs = lattice_points(lo, hi, ds)
    return xs, np.full(xs.shape[0], phi * ds**dim)


@pytest.mark.parametrize("dim", [2, 3])
def test_voidage_of_a_uniform_solid_fraction(dim):
    """Solids of volume φ ds^d on a lattice of spacing ds ≈ h_c/4 (tiling the periodic axis): ε = 1 − φ inside (the kernel
    sum Σ ds^d W = 1 to well under 1%; measured worst deviation 2.7e-5 relative in 2D, 4.6e-6 in 3D),
    ε = 1 far from the solids, clipped at ε_min where φ > 1 − ε_min."""
    lo, hi = np.zeros(dim), np.full(dim, 0.16)
    grid, kern, avg = make(dim, lo, hi, [True] * (dim - 1) + [False])
    ds = 0.16 / 50
    shi = hi.copy()
    shi[-1] = 0.08
    xf = lattice_points(lo, hi, 0.01)
    inside = xf[:, -1] < 0.08 - 2 * H - 0.002
    inside &= xf[:, -1] > 2 * H + 0.002           # periodic leading axes: no edge there
    outside = xf[:, -1] > 0.08 + 2 * H
    assert inside.sum() > 10 and outside.sum() > 10
    eps = np.empty(xf.shape[0])
    for phi in (0.3, 0.55):
        xs, vol_s = solid_lattice(dim, lo, shi, ds, phi)
        avg.find_pairs(xs, cells(grid, xs), xf, cells(grid, xf))
        avg.voidage(vol_s, 0.05, eps)
        np.testing.assert_allclose(eps[inside], 1 - phi, rtol=0.01)
        assert np.all(eps[outside] == 1.0)
    xs, vol_s = solid_lattice(dim, lo, shi, ds, 0.8)
    avg.find_pairs(xs, cells(grid, xs), xf, cells(grid, xf))
    avg.voidage(vol_s, 0.35, eps)
    assert np.all(eps[inside] == 0.35)


def fluid_block(dim, dx, top):
    """A fluid lattice (spacing dx, V = dx^d) filling [0, 0.16]^(d-1) × [0, top], periodic on the
    leading axes so the only edge is the free surface at y = top (and the floor at 0)."""
    lo, hi = np.zeros(dim), np.full(dim, 0.16)
    ftop = hi.copy()
    ftop[-1] = top
    xf = lattice_points(lo, ftop, dx)
    vol_f = np.full(xf.shape[0], dx**dim)
    return lo, hi, [True] * (dim - 1) + [False], xf, vol_f


def sample(avg, xs, xf, vf, vol_f, p_f):
    dim = xf.shape[1]
    ns = xs.shape[0]
    wet, eps_s, u_s, gp = np.empty(ns), np.empty(ns), np.empty((ns, dim)), np.empty((ns, dim))
    avg.find_pairs(xs, cells(avg.grid, xs), xf, cells(avg.grid, xf))
    avg.sample(xs, xf, vf, vol_f, np.full(xf.shape[0], 0.7), p_f, wet, eps_s, u_s, gp)
    return wet, eps_s, u_s, gp


def symmetric_points(dim, dx, sites, mids):
    """Points with the full square/cubic symmetry of the fluid lattice (sites (k + 1/2) dx): lattice
    sites (every coordinate a site) at heights `sites`, and dual-lattice centres (every coordinate
    a multiple of dx) at heights `mids`; three columns each, away from the periodic seams."""
    pts = [[a] * (dim - 1) + [z] for z in sites for a in (0.055, 0.085, 0.115)]
    pts += [[a] * (dim - 1) + [z] for z in mids for a in (0.05, 0.08, 0.11)]
    return np.array(pts)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("name", ["wendland_c2", "cubic_spline"])
def test_shepard_and_gradient_on_a_fluid_lattice(dim, name):
    dx = 0.01
    top = 0.1
    lo, hi, periodic, xf, vol_f = fluid_block(dim, dx, top)
    grid, kern, avg = make(dim, lo, hi, periodic, name=name)
    # bulk: > 2 h_c from the surface and the floor
    xs = symmetric_points(dim, dx, [0.045, 0.055], [0.05])
    rng = np.random.default_rng(7)
    a = rng.normal(size=dim)
    B = rng.normal(size=(dim, dim)) * 10.0
    G = rng.normal(size=dim) * 1e4                 # Pa/m
    p0 = 1.3e5
    nf = xf.shape[0]
    # constant velocity and pressure: exact everywhere; ε_p = ε_f
    wet, eps_s, u_s, gp = sample(avg, xs, xf, np.tile(a, (nf, 1)), vol_f, np.full(nf, p0))
    np.testing.assert_allclose(u_s, np.tile(a, (xs.shape[0], 1)), rtol=1e-12)
    np.testing.assert_allclose(eps_s, 0.7, rtol=1e-12)
    assert np.all(gp == 0.0)                        # constant pressure: exactly zero (offset cancels)
    # wet ≈ 1 inside: the lattice sum Σ dx^d W at h_c/dx = 1.3, measured at sites / centres:
    # Wendland 2D 1.0105 / 0.9932, 3D 1.0095 / 0.9944; cubic spline 2D 0.99995 / 1.0011, 3D 0.9973 / 1.0044
    assert np.all(np.abs(wet - 1.0) < 0.012), wet
    # linear fields: Shepard reproduces u exactly, the normalised gradient gives G exactly
    vf = a + xf @ B.T
    wet, eps_s, u_s, gp = sample(avg, xs, xf, vf, vol_f, p0 + xf @ G)
    np.testing.assert_allclose(u_s, a + xs @ B.T, rtol=0, atol=1e-12 * np.abs(vf).max())
    np.testing.assert_allclose(gp, np.tile(G, (xs.shape[0], 1)), rtol=0, atol=1e-10 * np.abs(G).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_exact_for_linear_pressure_anywhere(dim):
    """The least-squares slope reproduces a linear pressure field at any point: generic bulk
    points (where a normalised kernel-gradient sum was measured 2.9% (2D) / 3.2% (3D) off on this
    lattice, which as buoyancy would be a spurious force of 3% of the weight) and points within
    h of the free surface, where half the kernel is empty."""
    dx = 0.01
    lo, hi, periodic, xf, vol_f = fluid_block(dim, dx, 0.1)
    grid, kern, avg = make(dim, lo, hi, periodic)
    rng = np.random.default_rng(3)
    xs = rng.uniform(0.03, 0.13, (200, dim))       # away from the periodic seams (p is not periodic)
    xs[:100, -1] = rng.uniform(0.035, 0.065, 100)   # bulk
    xs[100:, -1] = rng.uniform(0.09, 0.1, 100)     # at the free surface
    G = rng.normal(size=dim) * 1e4
    wet, _, _, gp = sample(avg, xs, xf, np.zeros_like(xf), vol_f, 1e5 + xf @ G)
    assert wet[100:].min() < 0.6 and wet[100:].mean() < 0.85   # the kernels there really are cut by the surface
    np.testing.assert_allclose(gp, np.tile(G, (xs.shape[0], 1)), rtol=0, atol=1e-9 * np.abs(G).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_wet_fraction_at_a_free_surface_and_beyond(dim):
    """S_p = Σ_f V_f W_pf is about 1/2 on a flat free surface (half the kernel filled; the lattice's
    last layer sits dx/2 below the surface; measured 0.4966 in 2D, 0.4972 in 3D) and exactly 0 more
    than 2 h_c above the fluid, where the sampled state is the dry default."""
    dx = 0.01
    top = 0.1
    lo, hi, periodic, xf, vol_f = fluid_block(dim, dx, top)
    hi[-1] = 0.2
    grid, kern, avg = make(dim, lo, hi, periodic)
    xs = symmetric_points(dim, dx, [], [top, top + 2 * H + 0.01])
    nf = xf.shape[0]
    wet, eps_s, u_s, gp = sample(avg, xs, xf, np.ones_like(xf), vol_f, np.full(nf, 5.0))
    surf, far = slice(0, 3), slice(3, 6)
    np.testing.assert_allclose(wet[surf], 0.5, atol=0.01)
    np.testing.assert_allclose(u_s[surf], 1.0, rtol=1e-12)     # Shepard: a constant stays exact
    assert np.all(wet[far] == 0.0) and np.all(eps_s[far] == 1.0)
    assert np.all(u_s[far] == 0.0) and np.all(gp[far] == 0.0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic_axis", [None, 0])
def test_spread_conserves_momentum(rng, dim, periodic_axis):
    """Σ_i m_i dv_i = −Σ_p J_p to round-off, with a dry solid (S_p = 0, J_p = 0) skipped."""
    lo, hi, periodic, args = random_scene(rng, dim, periodic_axis)
    grid, kern, avg = make(dim, lo, hi, periodic)
    xf, vf, vol_f, m_f, eps_min, xs, vol_s, p_f, J_s = args
    eps_f, wet, eps_s, u_s, gp, dv = run_all(avg, *args)
    assert wet[0] == 0.0 and np.all(wet[1:] > 0.0)
    assert np.all(np.isfinite(dv))
    total = (m_f[:, None] * dv).sum(axis=0) + J_s.sum(axis=0)
    assert np.all(np.abs(total) <= 1e-13 * np.abs(J_s).sum(axis=0)), total


@pytest.mark.parametrize("dim", [2, 3])
def test_walls_complete_the_wet_fraction_next_to_a_floor(dim):
    """A solid resting on a floor below still fluid: the fluid fills only part of its kernel
    support (S_p ≈ 0.8 for a bead on the floor), the wall particles the rest, so the fluid's share
    of the open support S_p / (1 − S^w_p), which scales the forces, is 1 to the lattice's
    partition of unity (1%); away from walls and at the free surface it is S_p itself, and a
    solid above the water next to a wall stays dry (0)."""
    from coupler.coupling.interpolation import wet_fraction_of_open_support
    dx = 0.004
    lo, hi, periodic, xf, vol_f = fluid_block(dim, dx, 0.08)
    lo = lo.copy()
    lo[-1] = -0.03
    grid, kern, avg = make(dim, lo, hi, periodic)
    wlo, whi = np.zeros(dim), np.full(dim, 0.16)
    wlo[-1], whi[-1] = -8 * dx, 0.0                     # 8 layers on the fluid lattice: thicker than 2 h_c
    xw = lattice_points(wlo, whi, dx)
    vol_w = np.full(xw.shape[0], dx**dim)
    r = 0.002
    pts = [[0.08] * (dim - 1) + [r], [0.08] * (dim - 1) + [0.5 * r], [0.08] * (dim - 1) + [0.04],
           [0.08] * (dim - 1) + [0.08], [0.08] * (dim - 1) + [0.2]]
    xs = np.array(pts)
    cw = cells(grid, xw)
    avg.find_pairs(xs, cells(grid, xs), xf, cells(grid, xf), (xw, vol_w, cw))
    ns = xs.shape[0]
    wet, eps_s, u_s, gp = np.empty(ns), np.empty(ns), np.empty((ns, dim)), np.empty((ns, dim))
    avg.sample(xs, xf, np.zeros_like(xf), vol_f, np.ones(xf.shape[0]), np.zeros(xf.shape[0]), wet, eps_s, u_s, gp)
    _, w_ref, _ = pair_geometry(xs, xw, kern, grid.period)
    np.testing.assert_allclose(avg.wall_support, w_ref @ vol_w, rtol=1e-12, atol=1e-15)
    out = np.empty(ns)
    wet_fraction_of_open_support(wet, avg.wall_support, out)
    print("S_p", wet, "S_w", avg.wall_support, "open", out)
    assert wet[0] < 0.9 and wet[1] < 0.9                       # the floor cuts the kernel
    np.testing.assert_allclose(out[:3], 1.0, atol=0.01)       # on the floor and in the bulk
    assert avg.wall_support[2] == 0.0 and out[3] == wet[3] and 0.3 < wet[3] < 0.7   # free surface
    assert wet[4] == 0.0 and out[4] == 0.0                      # dry
