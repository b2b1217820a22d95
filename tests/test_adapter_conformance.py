"""The DEM adapter contract (dem_adapters/base.py), checked for every engine in the registry
(dem_adapters/registry.py) that can run on this machine, and for the scripted fake engine: state
keyed by id, the impulse handed back equals what the fluid gave, drag stable at any β,
checkpoint/restore continues identically.  An engine joins this suite by its registry entry."""
import math

import numpy as np
import pytest

from dem_adapters import fake as fake_engine
from dem_adapters import registry
from dem_adapters.base import FluidCoupling
from tests.engine_checks import bonded_pair

X = np.array([[0.1, 0.1], [0.3, 0.12], [0.5, 0.1]])
R = 0.01
RHO = 2500.0
MASS = RHO * math.pi * R * R
SECTION = {"dim": 2, "domain": {"min": [0.0, 0.0], "max": [0.6, 0.3]}, "gravity": None,
           "particles": [{"x": X, "radius": R, "density": RHO, "kn": 1e6, "ks": 1e6, "mu": 0.5}]}


def _engines():
    fake_engine.register()
    try:
        return {name: e for name, e in registry.ENGINES.items() if e.unavailable() is None}
    finally:
        registry.unregister("fake")


ENGINES = _engines()


@pytest.fixture(params=sorted(ENGINES))
def engine(request):
    a = ENGINES[request.param].load()()
    a.initialize(SECTION)
    yield a
    a.finalize()


def test_every_registered_engine_is_checked():
    assert {"reference", "fake"} <= set(ENGINES)


def coupling(state, force, beta, u, rng):
    """A FluidCoupling in shuffled id order (engines must match by id, not by position)."""
    order = rng.permutation(state.id.size)
    ids = state.id[order]
    n = ids.size
    return FluidCoupling(ids, np.broadcast_to(force, (n, 2))[order].copy(), np.zeros((n, 1)),
                         np.broadcast_to(beta, (n,))[order].copy(), np.broadcast_to(u, (n, 2))[order].copy()), ids


def by_id(ids, a):
    out = np.empty_like(a)
    out[ids] = a
    return out


def test_state_is_keyed_by_id(engine):
    s = engine.state()
    assert sorted(s.id.tolist()) == list(range(3))
    np.testing.assert_array_equal(by_id(s.id, s.x), X)
    np.testing.assert_allclose(s.mass, MASS, rtol=1e-12)
    assert engine.critical_dt() > 0 and math.isfinite(engine.critical_dt())


def test_kinematics_is_the_state_s_id_x_v_and_mass(engine, rng):
    """kinematics() (the coupling's per-step read) gives state()'s id, x, v and mass, also after
    the particles have moved."""
    force = np.array([[0.3, -0.1], [0.0, 0.2], [-0.5, 0.0]])
    c, _ = coupling(engine.state(), force, 0.0, 0.0, rng)
    c.force = force[c.id]
    engine.apply_fluid_coupling(c)
    engine.advance(1e-4, 3)
    k, s = engine.kinematics(), engine.state()
    for name in ("x", "v", "mass"):
        np.testing.assert_array_equal(by_id(k.id, getattr(k, name)), by_id(s.id, getattr(s, name)), err_msg=name)


def test_impulse_equals_the_fluid_force_times_dt(engine, rng):
    force = np.array([[0.3, -0.1], [0.0, 0.2], [-0.5, 0.0]])
    c, _ = coupling(engine.state(), force, 0.0, 0.0, rng)
    c.force = force[c.id]
    engine.apply_fluid_coupling(c)
    dt = 1e-4
    ids, impulse = engine.advance(dt, 4)
    np.testing.assert_allclose(by_id(ids, impulse), force * dt, rtol=1e-12)
    s = engine.state()
    np.testing.assert_allclose(by_id(s.id, s.v), force * dt / MASS, rtol=1e-9)


def test_drag_is_stable_at_any_beta(engine, rng):
    """β h/m = 25 per sub-step (h = dt/4, below the critical step): an explicit update would
    overshoot and diverge; the contract asks an engine with `supports_implicit_drag` for the
    implicit one, so v relaxes towards u_f without passing it and the impulse is m Δv.  An
    engine without it holds β (u_f - v) at the step's start over the step (the coupler then
    checks the response time m/β against the step): impulse β (u_f - v_0) dt, here from rest."""
    u = np.array([1.0, -0.5])
    if not type(engine).capabilities.supports_implicit_drag:
        beta = 0.3 * MASS / 1e-3
        c, _ = coupling(engine.state(), 0.0, beta, u, rng)
        engine.apply_fluid_coupling(c)
        ids, impulse = engine.advance(1e-3, 4)
        np.testing.assert_allclose(by_id(ids, impulse), np.broadcast_to(beta * u * 1e-3, (3, 2)), rtol=1e-12)
        s = engine.state()
        np.testing.assert_allclose(by_id(s.id, s.v), by_id(ids, impulse) / MASS, rtol=1e-9)
        return
    beta = 100.0 * MASS / 1e-3
    c, _ = coupling(engine.state(), 0.0, beta, u, rng)
    engine.apply_fluid_coupling(c)
    ids, impulse = engine.advance(1e-3, 4)
    s = engine.state()
    v = by_id(s.id, s.v)
    assert np.all(np.abs(v) <= np.abs(u) + 1e-15) and np.all(v * u >= 0)
    np.testing.assert_allclose(by_id(ids, impulse), MASS * v, rtol=1e-12)


def test_checkpoint_and_restore_continue_identically(engine, rng):
    c, _ = coupling(engine.state(), np.array([0.2, 0.1]), 0.01, np.array([0.1, 0.0]), rng)
    engine.apply_fluid_coupling(c)
    engine.advance(1e-4, 3)
    saved = engine.checkpoint()
    engine.advance(1e-4, 3)
    a = engine.state()
    engine.restore(saved)
    engine.apply_fluid_coupling(c)
    engine.advance(1e-4, 3)
    b = engine.state()
    np.testing.assert_array_equal(by_id(a.id, a.x), by_id(b.id, b.x))
    np.testing.assert_array_equal(by_id(a.id, a.v), by_id(b.id, b.v))


@pytest.mark.parametrize("name", sorted(n for n, e in ENGINES.items() if e.capabilities.supports_bonds))
def test_an_engine_with_bonds_reports_a_break_once_and_its_bonds(name):
    """Every engine that says supports_bonds: a bonded pair (tests/engine_checks.bonded_pair)
    pulled apart reports its one bond in state() (bonds per particle, the pair, its stresses)
    until the bond breaks in tension, then a single BondBreak with the pair's ids, and no bonds."""
    from dem_adapters.base import TENSION
    a = ENGINES[name].load()()
    a.initialize(bonded_pair((0.01, 0.0)))
    try:
        s = a.state()
        np.testing.assert_array_equal(s.bonds, [1, 1])
        np.testing.assert_array_equal(np.sort(s.bond_pairs, axis=1), [[0, 1]])
        breaks = []
        for _ in range(400):
            a.advance_steps(1e-6, 10)
            s = a.state()
            breaks += s.breaks
            if s.bonds.sum() == 0:
                break
        assert len(breaks) == 1 and breaks[0].mode == TENSION, breaks
        assert {breaks[0].id_a, breaks[0].id_b} == {0, 1}
        assert breaks[0].sigma > 0.9e5                       # σ_c = 1e5 Pa
        assert s.bond_pairs.shape[0] == 0
        a.advance_steps(1e-6, 10)
        assert a.state().breaks == []                         # reported once
    finally:
        a.finalize()
