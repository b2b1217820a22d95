"""Reference DEM bonds evaluated once per bond (loops.bond_forces: the lower-id side computes, the
partner takes the exact negatives) equal a plain-Python evaluation of every bond from both sides
(PAPER.md §4, eqs. 35-38): forces, moments, the stored histories of both sides, the stresses and
the break modes, over successive calls on a disordered, spinning 2D and 3D lattice in which some
bonds break.  Also Newton's third law (the bond forces on all particles sum to zero) and the same
result on 1 and 2 threads."""
import math

import numpy as np
import pytest

from dem_adapters.reference import loops
from dem_adapters.reference.engine import ReferenceDEM
from dem_adapters.reference.packing import build_bonded_block_2d, build_bonded_block_3d
from dem_adapters.reference.terms import bond_stresses, bond_update, cross, rotate_into_plane

R, RHO, E, NU = 1.0e-3, 1000.0, 1.0e7, 0.2


def two_sided(p, index_of, moment_factor, dt, hist):
    """Every bond slot of every particle evaluated from its own side (plain Python, the terms of
    eqs. 35-38): returns (force, torque, sigma, tau, broken) and updates hist = (fn, fs, m)."""
    fn_h, fs_h, m_h = hist
    n, nb = p.b_partner.shape
    dim = p.x.shape[1]
    force, torque = np.zeros((n, dim)), np.zeros((n, 3))
    sigma, tau, broken = np.zeros((n, nb)), np.zeros((n, nb)), np.zeros((n, nb), dtype=np.int8)
    x3 = np.zeros((n, 3))
    v3 = np.zeros((n, 3))
    x3[:, :dim], v3[:, :dim] = p.x, p.v
    for i in range(n):
        for b in range(nb):
            if p.b_partner[i, b] < 0:
                continue
            j = index_of[p.b_partner[i, b]]
            d = x3[j] - x3[i]
            dist = math.sqrt(float(d @ d))
            nrm = d * (1.0 / dist)
            ov = p.radius[i] + p.radius[j] - dist
            arms = loops.pair_arms(p.radius[i], p.radius[j], ov, *nrm)
            ai, aj = arms[:3], arms[3:]
            ci = np.array(loops.contact_velocity(*v3[i], p.w, i, *ai))
            cj = np.array(loops.contact_velocity(*v3[j], p.w, j, *aj))
            r = ci - cj
            vn = float(r @ nrm)
            fs = rotate_into_plane(*fs_h[i, b], *nrm, 1.0)
            fnb, fs0, fs1, fs2, m0, m1, m2 = bond_update(
                fn_h[i, b], *fs, *m_h[i, b], vn, *(r - vn * nrm), *(p.w[i] - p.w[j]), *nrm,
                p.bond_kn[i], p.bond_ks[i], p.bond_area[i], p.bond_inertia[i], p.bond_polar[i], dt)
            s, t = bond_stresses(fnb, fs0, fs1, fs2, m0, m1, m2, *nrm, p.bond_area[i], p.bond_inertia[i],
                                 p.bond_polar[i], p.bond_radius[i], moment_factor)
            sigma[i, b], tau[i, b] = s, t
            mode = 1 if s > min(p.sigma_c[i], p.sigma_c[j]) else 2 if t > min(p.tau_c[i], p.tau_c[j]) else 0
            if mode:
                broken[i, b] = mode
                fn_h[i, b], fs_h[i, b], m_h[i, b] = 0.0, 0.0, 0.0
                continue
            fn_h[i, b], fs_h[i, b], m_h[i, b] = fnb, (fs0, fs1, fs2), (m0, m1, m2)
            F = fnb * nrm + np.array([fs0, fs1, fs2])
            force[i] += F[:dim]
            torque[i] += np.array(cross(*ai, *F)) + np.array([m0, m1, m2])
    return force, torque, sigma, tau, broken


def lattice(dim, rng):
    """A small bonded block, disordered (centres moved by 1% of R), moving and spinning, with
    the tensile strength of two particles and the shear strength of two others low enough that
    some of their bonds break in each mode."""
    if dim == 2:
        dem = ReferenceDEM(2, np.full(2, -0.02), np.full(2, 0.04), gravity=None)
        build_bonded_block_2d(dem, [0.0, 0.0], [16 * R, 8 * R], R, RHO, E, NU, 1e9, 1e9)
    else:
        dem = ReferenceDEM(3, np.full(3, -0.02), np.full(3, 0.04), gravity=None)
        build_bonded_block_3d(dem, [0.0, 0.0, 0.0], [6 * R, 5 * R, 5 * R], R, RHO, E, NU, 1e9, 1e9)
    dem._prepare()                                      # the engine's lists and scratch
    p = dem.p
    p.x += rng.uniform(-0.01, 0.01, p.x.shape) * R
    p.v[:] = rng.normal(0.0, 0.05, p.v.shape)
    p.w[:] = rng.normal(0.0, 50.0, p.w.shape) if dim == 3 else 0.0
    if dim == 2:
        p.w[:, 2] = rng.normal(0.0, 50.0, p.n)
    weak = rng.choice(p.n, size=4, replace=False)
    p.sigma_c[weak[:2]] = 2.0e3                         # their bonds break in tension
    p.tau_c[weak[2:]] = 1.0e2                           # and these in shear
    return dem


@pytest.mark.parametrize("dim, moment_factor", [(2, 0.0), (2, 1.0), (3, 1.0)])
def test_one_sided_bonds_equal_the_two_sided_evaluation(dim, moment_factor):
    rng = np.random.default_rng(3 + dim)
    dem = lattice(dim, rng)
    p = dem.p
    dt = 0.3 * dem.critical_dt()
    hist = (p.b_fn.copy(), p.b_fs.copy(), p.b_m.copy())
    seen = {1: 0, 2: 0}
    for call in range(6):
        ref = two_sided(p, dem.index_of, moment_factor, dt, hist)
        p.force[:] = 0.0
        p.torque[:] = 0.0
        n_broken = loops.bond_forces(p.x, p.v, p.w, p.radius, p.id, dem.index_of, p.b_partner, p.b_fn, p.b_fs,
                                     p.b_m, p.bond_kn, p.bond_ks, p.bond_area, p.bond_inertia, p.bond_polar,
                                     p.bond_radius, p.sigma_c, p.tau_c, moment_factor, dt, p.force, p.torque,
                                     p.b_sigma, p.b_tau, dem._broken, dem._bond_pair)
        force, torque, sigma, tau, broken = ref
        scale_f, scale_t = np.abs(force).max(), np.abs(torque).max()
        np.testing.assert_array_equal(dem._broken, broken)
        assert n_broken == int((broken > 0).sum())
        bonded = p.b_partner >= 0
        np.testing.assert_allclose(p.force, force, rtol=1e-12, atol=1e-13 * scale_f)
        np.testing.assert_allclose(p.torque, torque, rtol=1e-12, atol=1e-13 * scale_t)
        np.testing.assert_allclose(p.b_sigma[bonded], sigma[bonded], rtol=1e-12, atol=1e-13 * np.abs(sigma).max())
        np.testing.assert_allclose(p.b_tau[bonded], tau[bonded], rtol=1e-12, atol=1e-13 * np.abs(tau).max())
        for mine, theirs in zip((p.b_fn, p.b_fs, p.b_m), hist):
            np.testing.assert_allclose(mine[bonded], theirs[bonded], rtol=1e-12, atol=1e-13 * np.abs(theirs).max())
        # action equals reaction: the bonds' forces on all particles sum to zero
        assert np.abs(p.force.sum(axis=0)).max() < 1e-12 * scale_f * p.n
        for mode in seen:
            seen[mode] += int((broken == mode).sum())
        # the broken bonds leave both particles (as the engine's break log does); then the
        # lattice moves on by one step of its velocities and spins its histories further
        rows, slots = np.nonzero(dem._broken)
        p.b_partner[rows, slots] = -1
        p.x += dt * p.v
    assert seen[1] > 0 and seen[2] > 0, seen           # tension and shear breaks were both checked


def test_bonds_do_not_depend_on_the_thread_count():
    """1 and 2 threads give the same forces, moments, histories and breaks to the bit (each slot
    is written by its own particle, each sum taken in slot order)."""
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads (NUMBA_NUM_THREADS < 2 here)")
    dem = lattice(3, np.random.default_rng(11))
    p = dem.p
    dt = 0.3 * dem.critical_dt()
    names = ("force", "torque", "b_fn", "b_fs", "b_m", "b_sigma", "b_tau")
    out = []
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            arrays = {k: getattr(p, k).copy() for k in names}
            broken = dem._broken.copy()
            arrays["force"][:] = 0.0
            arrays["torque"][:] = 0.0
            loops.bond_forces(p.x, p.v, p.w, p.radius, p.id, dem.index_of, p.b_partner, arrays["b_fn"],
                              arrays["b_fs"], arrays["b_m"], p.bond_kn, p.bond_ks, p.bond_area, p.bond_inertia,
                              p.bond_polar, p.bond_radius, p.sigma_c, p.tau_c, 1.0, dt, arrays["force"],
                              arrays["torque"], arrays["b_sigma"], arrays["b_tau"], broken, dem._bond_pair.copy())
            arrays["broken"] = broken
            out.append(arrays)
    finally:
        numba.set_num_threads(before)
    assert out[0]["broken"].any()
    for k in out[0]:
        np.testing.assert_array_equal(out[0][k], out[1][k], err_msg=k)
