"""The numba drivers (cell list, prange loops, composed terms) equal a plain-Python brute-force
implementation of the same equations, on disordered particles, with walls, in 2D and 3D, with and
without periodic axes.

Every term combination is checked against plain Python, in the parallel build users get: one
compiled driver per kernel shape serves every combination of the other terms (sph/terms.py, the
run-time choices), so the models of one kernel share a pytest-xdist worker and compile once.
The parallel build equals the serial one (sph.jit.serial_builds: `prange` as `range`) to the bit
(test_parallel_build_equals_the_serial_build_to_the_bit)."""
import contextlib

import numpy as np
import pytest

import plain_sph
from sph import jit
from sph.cell_list import brute_force_pairs
from sph.solver import FluidSolver, SPHConfig, WallBlock
from sph.geometry import lattice_points, slab

# every viscosity x anti-clump combination of the solver's registries, every density diffusion
MODELS = [
    dict(kernel="wendland_c2", viscosity="morris", artificial_alpha=0.0, clump="monaghan", diffusion="molteni"),
    dict(kernel="cubic_spline", viscosity="none", artificial_alpha=0.1, clump="none", diffusion="none"),
    dict(kernel="wendland_c2", viscosity="morris", artificial_alpha=0.05, clump="monaghan", diffusion="fourtakas",
         clump_eps_pos=0.01),
    dict(kernel="cubic_spline", viscosity="none", artificial_alpha=0.0, clump="monaghan", diffusion="fourtakas"),
    dict(kernel="wendland_c2", viscosity="morris", artificial_alpha=0.0, clump="none", diffusion="none"),
    dict(kernel="wendland_c2", viscosity="none", artificial_alpha=0.1, clump="monaghan", diffusion="molteni"),
    dict(kernel="cubic_spline", viscosity="morris", artificial_alpha=0.1, clump="none", diffusion="molteni"),
    dict(kernel="wendland_c2", viscosity="none", artificial_alpha=0.0, clump="none", diffusion="none"),
    # the volume form of the pressure term (coupled scenes with solids)
    dict(kernel="wendland_c2", viscosity="morris", artificial_alpha=0.05, clump="monaghan", diffusion="molteni",
         pressure_form="volume"),
]
# the models of one kernel shape on one pytest-xdist worker: they share its compiled drivers
MODEL_PARAMS = [pytest.param(k, id=f"models{k}", marks=pytest.mark.xdist_group(f"equivalence_{m['kernel']}"))
                for k, m in enumerate(MODELS)]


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
@pytest.mark.parametrize("k", MODEL_PARAMS)
def test_drivers_equal_plain_python(rng, dim, k):
    s = make_solver(rng, dim, [True] * (dim - 1) + [False], MODELS[k])
    s.evaluate()
    s._continuity()
    np.testing.assert_allclose(s.fluid.drho, plain_sph.continuity(s), rtol=1e-9, atol=1e-9 * np.abs(s.fluid.drho).max())
    p_w, _ = plain_sph.wall_pressure(s)
    np.testing.assert_allclose(s.walls.p, p_w, rtol=1e-9, atol=1e-6)
    acc, _ = plain_sph.momentum(s)
    np.testing.assert_allclose(s.fluid.acc, acc, rtol=1e-8, atol=1e-8 * np.abs(acc).max())


def test_fourtakas_diffusion_vanishes_on_a_hydrostatic_column():
    """Fourtakas et al. (2019) remove the hydrostatic density gradient from δ-SPH: on a column at
    hydrostatic density Molteni's form diffuses (mostly where the kernel is truncated, at the
    surface and the bottom), Fourtakas' does not to first order; what remains (measured 7%) is the
    second-order error of its ρ_j^H - ρ_i^H = ρ0[(1 + Δp/B)^(1/γ) - 1] against the exact
    difference of the Tait densities.  The sign error this guards against doubled the term."""
    from sph.geometry import hydrostatic_density
    rates = {}
    for model in ("molteni", "fourtakas"):
        dx = 0.01
        x = lattice_points([0.0, 0.0], [0.1, 0.3], dx)
        cfg = SPHConfig(dim=2, dx=dx, h=1.3 * dx, domain_lo=np.array([0.0, -0.05]), domain_hi=np.array([0.1, 0.4]),
                        periodic=(True, False), sound_speed=15.0, gravity=np.array([0.0, -9.81]), diffusion=model)
        rho = hydrostatic_density(0.3, x[:, 1], 1000.0, cfg.b, cfg.gamma, 9.81)
        s = FluidSolver(cfg, x, rho, np.zeros_like(x), [])
        s._continuity()
        rates[model] = np.abs(s.fluid.drho).max()
    assert rates["fourtakas"] < 0.1 * rates["molteni"]


@pytest.mark.xdist_group("equivalence_model0")
def test_parallel_build_equals_the_serial_build_to_the_bit(rng):
    """The serial build of model 0's drivers (the build the other models are checked in) gives
    the parallel build's accelerations, density rates and wall pressures to the last bit: each
    slab is summed in the same order whichever build or thread runs it."""
    out = []
    for ctx in (contextlib.nullcontext(), jit.serial_builds()):
        with ctx:
            s = make_solver(np.random.default_rng(7), 2, [True, False], MODELS[0])
        s.evaluate()
        s._continuity()
        out.append((s.fluid.acc.copy(), s.fluid.drho.copy(), s.walls.p.copy()))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


@pytest.mark.xdist_group("equivalence_model0")
def test_threads_do_not_change_results(rng):
    """Slabs are fixed by the grid and each is summed serially in a fixed order, so 1 and 2
    threads give bit-identical accelerations."""
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads (NUMBA_NUM_THREADS < 2 here)")
    s = make_solver(rng, 2, [True, False], MODELS[0])
    n0 = numba.get_num_threads()
    numba.set_num_threads(1)
    s.evaluate()
    a1 = s.fluid.acc.copy()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    s.evaluate()
    numba.set_num_threads(n0)
    np.testing.assert_array_equal(a1, s.fluid.acc)


@pytest.mark.parametrize("dim", [2, 3])
def test_fluid_pair_forces_conserve_momentum(rng, dim):
    """Without walls, gravity or external forces the pair forces are equal and opposite:
    Σ m_i a_i = 0 to round-off (each pair is evaluated once and applied to both particles).
    Serial builds (drivers the serially checked models above compile too)."""
    dx = 0.01
    x = lattice_points(np.zeros(dim), np.full(dim, 0.1), dx)
    x += rng.uniform(-0.3, 0.3, x.shape) * dx
    cfg = SPHConfig(dim=dim, dx=dx, h=1.3 * dx, domain_lo=np.full(dim, -0.02), domain_hi=np.full(dim, 0.12),
                    periodic=(False,) * dim, sound_speed=15.0, gravity=np.zeros(dim), viscosity="morris",
                    artificial_alpha=0.1, clump="monaghan")
    rho = 1000.0 * (1 + rng.uniform(-0.02, 0.01, x.shape[0]))    # some negative pressures: anti-clump on
    s = FluidSolver(cfg, x, rho, rng.normal(0, 0.3, x.shape), [])
    force = s.fluid.m[:, None] * s.fluid.acc
    scale = np.abs(force).sum(axis=0)
    np.testing.assert_array_less(np.abs(force.sum(axis=0)), 1e-13 * scale)


def test_in_place_permutation_equals_fancy_indexing(rng):
    """ParticleSet.permute (cycle-following, no copies) equals new = old[order] for every array."""
    from sph.particles import fluid_set
    ps = fluid_set(3, 1000)
    ref = {}
    for name, a in ps.arrays().items():
        a[...] = rng.integers(0, 10**6, a.shape).astype(a.dtype)
    order = rng.permutation(1000).astype(np.int32)
    ref = {name: a[order].copy() for name, a in ps.arrays().items()}
    ps.permute(order)
    for name, a in ps.arrays().items():
        np.testing.assert_array_equal(a, ref[name], err_msg=name)


def test_parallel_loops_run_on_openmp():
    """sph.jit puts OpenMP first: with the TBB that Debian's LIGGGHTS/YADE install, numba's TBB
    layer slowed every parallel call the longer a process ran (2 µs -> 635 µs per call over
    8000 calls, growing memory), which a test suite or a long run then pays."""
    import os
    import numba
    from sph import integrator
    if "NUMBA_THREADING_LAYER" in os.environ:
        pytest.skip("threading layer chosen by the environment (NUMBA_THREADING_LAYER)")
    integrator.max_norm(np.ones((4, 2)))
    assert numba.threading_layer() in ("omp", "workqueue")


def test_every_registered_term_is_a_run_time_choice():
    """The solver's registries and the drivers' run-time choices (sph/terms.py, `*_TERMS` and the
    `*_choice` kernels) list the same terms, so a term added to a registry cannot be silently run
    as another (the plain-Python checks above cover each choice's dispatch)."""
    from sph import solver, terms
    for registry, choices in ((solver.VISCOSITY, terms.VISCOSITY_TERMS), (solver.CLUMP, terms.CLUMP_TERMS),
                              (solver.PRESSURE, terms.PRESSURE_TERMS), (solver.DIFFUSION, terms.DIFFUSION_TERMS)):
        assert set(registry.values()) == set(choices)
    used = {(m["viscosity"], m["artificial_alpha"] > 0) for m in MODELS}
    assert used == set(solver.VISCOSITY)
    assert {m["clump"] for m in MODELS} == set(solver.CLUMP)
    assert {m["diffusion"] for m in MODELS} == set(solver.DIFFUSION)
    assert {m.get("pressure_form", "density") for m in MODELS} == set(solver.PRESSURE)
    # each index runs its own term (the *_choice kernels, called here from Python)
    rng = np.random.default_rng(5)
    for chooser, choices, n_args in ((terms.viscosity_choice, terms.VISCOSITY_TERMS, 10),
                                     (terms.clump_choice, terms.CLUMP_TERMS, 3),
                                     (terms.pressure_choice, terms.PRESSURE_TERMS, 4),
                                     (terms.diffusion_choice, terms.DIFFUSION_TERMS, 11)):
        args = tuple(rng.uniform(0.5, 2.0, n_args))
        if chooser is terms.viscosity_choice:
            args = args[:7] + (-1.0,) + args[8:]           # an approaching pair: the artificial term acts
        for k, term in enumerate(choices):
            assert chooser(k, *args) == term(*args), (chooser, k)
