"""The numba drivers (cell list, prange loops, composed terms) equal a plain-Python brute-force
implementation of the same equations, on disordered particles, with walls, in 2D and 3D, with and
without periodic axes."""
import numpy as np
import pytest

import plain_sph
from sph.cell_list import brute_force_pairs
from sph.solver import FluidSolver, SPHConfig, WallBlock
from sph.geometry import lattice_points, slab

MODELS = [
    dict(kernel="wendland_c2", viscosity="morris", artificial_alpha=0.0, clump="monaghan", diffusion="molteni"),
    dict(kernel="cubic_spline", viscosity="none", artificial_alpha=0.1, clump="none", diffusion="none"),
    dict(kernel="wendland_c2", viscosity="morris", artificial_alpha=0.05, clump="monaghan", diffusion="none",
         clump_eps_pos=0.01),
]


def make_solver(rng, dim, periodic, models, split=2):
    dx = 0.01
    lo, hi = np.zeros(dim), np.full(dim, 0.12)
    hi[-1] = 0.1
    x = lattice_points(lo + np.array([0.0] * (dim - 1) + [0.03]), hi, dx)
    x += rng.uniform(-0.3, 0.3, x.shape) * dx
    wall_pts, boxes = slab(list(lo[:-1]) + [0.0], list(hi[:-1]) + [0.03], dx)
    cfg = SPHConfig(dim=dim, dx=dx, h=1.3 * dx, domain_lo=lo, domain_hi=hi, periodic=tuple(periodic),
                    sound_speed=15.0, gravity=np.eye(dim)[-1] * -9.81, cell_split=split, **models)
    rho = 1000.0 * (1 + rng.uniform(-0.01, 0.01, x.shape[0]))
    v = rng.normal(0, 0.3, x.shape)
    s = FluidSolver(cfg, x, rho, v, [WallBlock("floor", wall_pts, boxes,
                                               {"type": "linear", "velocity": [0.1] * dim})])
    s.walls.v[:] = rng.normal(0, 0.1, s.walls.v.shape)
    s.fluid.ext_acc[:] = rng.normal(0, 1.0, s.fluid.ext_acc.shape)
    s.fluid.eps[:] = rng.uniform(0.7, 1.0, s.fluid.n)
    return s


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("split", [1, 2])
def test_cell_list_equals_brute_force(rng, dim, periodic, split):
    s = make_solver(rng, dim, [periodic] * (dim - 1) + [False], MODELS[0], split)
    s.evaluate()
    bf = brute_force_pairs(s.fluid.x, np.vstack([s.fluid.x, s.walls.x]), 2 * s.cfg.h, s.grid.period)
    counts = np.zeros(s.fluid.n, dtype=int)
    for i, j in bf:
        counts[i] += i != j
    np.testing.assert_array_equal(s.fluid.n_pairs, counts)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("models", MODELS)
def test_drivers_equal_plain_python(rng, dim, models):
    s = make_solver(rng, dim, [True] * (dim - 1) + [False], models)
    s.evaluate()
    s._continuity()
    np.testing.assert_allclose(s.fluid.drho, plain_sph.continuity(s), rtol=1e-9, atol=1e-9 * np.abs(s.fluid.drho).max())
    p_w, _ = plain_sph.wall_pressure(s)
    np.testing.assert_allclose(s.walls.p, p_w, rtol=1e-9, atol=1e-6)
    acc, _ = plain_sph.momentum(s)
    np.testing.assert_allclose(s.fluid.acc, acc, rtol=1e-8, atol=1e-8 * np.abs(acc).max())


def test_threads_do_not_change_results(rng):
    """Gather-only loops: 1 and 2 threads give bit-identical accelerations."""
    import numba
    s = make_solver(rng, 2, [True, False], MODELS[0])
    n0 = numba.get_num_threads()
    numba.set_num_threads(1)
    s.evaluate()
    a1 = s.fluid.acc.copy()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    s.evaluate()
    numba.set_num_threads(n0)
    np.testing.assert_array_equal(a1, s.fluid.acc)
