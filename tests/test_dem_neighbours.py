"""Reference DEM neighbour list (dem_adapters/reference/neighbours.py): the skin list holds exactly
the pairs a brute-force O(N²) search finds within r_i + r_j + skin; after particles move up to half
the skin (no rebuild) the contact loop finds exactly the brute-force contacts and forces; a move
past half the skin rebuilds; results do not depend on the thread count; a checkpoint taken
between rebuilds resumes bit-for-bit through rebuilds and re-sorts."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from dem_adapters.reference.engine import ReferenceDEM

R = 0.005         # m
RHO = 2500.0      # kg/m³
KN = 1e6          # N/m


def loose_packing(rng, dim, n, r_min=0.97 * R, spacing=2.02 * R, jitter=0.005 * R):
    """n polydisperse particles (radius r_min .. R) on a jittered lattice: with the defaults the
    gaps along the lattice axes range from about 0.003 R to 0.08 R (the skin is 0.1 R), and none
    overlap."""
    side = math.ceil(n ** (1.0 / dim))
    g = (np.arange(side) + 0.5) * spacing
    x = np.stack(np.meshgrid(*[g] * dim, indexing="ij"), axis=-1).reshape(-1, dim)[:n]
    radius = rng.uniform(r_min, R, n)
    x += rng.uniform(-jitter, jitter, x.shape)
    return x, radius


def engine(dim, x, radius, v=None, gravity=None, mu=0.5, beta=0.2):
    lo = x.min(axis=0) - 3 * R
    hi = x.max(axis=0) + 3 * R
    dem = ReferenceDEM(dim, lo, hi, gravity=gravity)
    dem.add_particles(x, radius, RHO, KN, KN, mu, beta_n=beta, beta_s=beta, v=v)
    return dem


def brute_pairs(x, radius, extra=0.0):
    """Index pairs (i < j) closer than r_i + r_j + extra."""
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    reach = radius[:, None] + radius[None, :] + extra
    i, j = np.nonzero(np.triu(d < reach, k=1))
    return set(zip(i.tolist(), j.tolist()))


def listed_pairs(dem):
    """Id pairs (low, high) in the neighbour list, asserting each appears once."""
    p = dem.p
    out = []
    for i in range(p.n):
        for s in range(p.c_slots[i]):
            a, b = int(p.id[i]), int(p.c_partner[i, s])
            out.append((min(a, b), max(a, b)))
    assert len(out) == len(set(out)), "a pair is listed twice"
    return set(out)


def brute_normal_forces(x, radius):
    """Σ_j -k ov n_ij on each particle (k = KN/2 in series), for particles at rest."""
    f = np.zeros_like(x)
    counts = np.zeros(x.shape[0], dtype=int)
    for i, j in brute_pairs(x, radius):
        d = x[j] - x[i]
        dist = np.linalg.norm(d)
        fn = 0.5 * KN * (radius[i] + radius[j] - dist)
        f[i] -= fn * d / dist
        f[j] += fn * d / dist
        counts[i] += 1
        counts[j] += 1
    return f, counts


@pytest.mark.parametrize("dim", [2, 3])
def test_list_holds_the_brute_force_pairs_within_the_skin(rng, dim):
    x, radius = loose_packing(rng, dim, 400 if dim == 2 else 512)
    dem = engine(dim, x, radius)
    dem.critical_dt()                                   # prepares: builds the list
    skin = dem.nlist.skin
    ids = dem.p.id
    expected = {(min(ids[i], ids[j]), max(ids[i], ids[j])) for i, j in brute_pairs(dem.p.x, dem.p.radius, skin)}
    assert len(expected) > dem.p.n // 4                 # many pairs, not a trivial list
    assert listed_pairs(dem) == expected


@pytest.mark.parametrize("dim", [2, 3])
def test_contacts_after_moves_up_to_half_the_skin_equal_brute_force(rng, dim):
    """Every particle moves by up to half the skin (a third of them by exactly half), without a
    rebuild, mostly along ±x by the parity of its lattice column so that neighbouring columns
    close their gaps by up to a whole skin: the contact loop finds exactly the brute-force
    contacts, with their forces."""
    x, radius = loose_packing(rng, dim, 400 if dim == 2 else 512)
    dem = engine(dim, x, radius, mu=0.0, beta=0.0)
    dem.critical_dt()
    half = 0.5 * dem.nlist.skin
    p = dem.p
    u = 0.3 * rng.normal(size=p.x.shape)
    u[:, 0] += np.where(np.floor(p.x[:, 0] / (2.02 * R)) % 2 == 0, 1.0, -1.0)
    u /= np.linalg.norm(u, axis=1)[:, None]
    length = rng.uniform(0.0, half, p.n)
    length[::3] = half
    p.x += u * length[:, None] * (1 - 1e-12)
    builds = dem.nlist.builds
    dem.forces(0.0)
    assert dem.nlist.builds == builds                   # no rebuild happened
    f, counts = brute_normal_forces(p.x, p.radius)
    assert counts.sum() > p.n // 4                      # the moves made many contacts
    np.testing.assert_array_equal(p.c_n, counts)
    scale = 0.5 * KN * half
    np.testing.assert_allclose(p.force, f, rtol=0, atol=1e-9 * scale)


def test_pairs_just_inside_the_skin_touch_after_half_skin_moves():
    """Two pairs closing head-on by half the skin each: the pair whose gap was just under the skin
    at the build touches (a listed candidate), the one just over it does not (not listed, and
    correctly so); neither needed a rebuild."""
    dem = engine(3, np.array([[0.0, 0.0, 0.0], [2 * R, 0.0, 0.0], [0.0, 4 * R, 0.0], [2 * R, 4 * R, 0.0]]),
                 np.full(4, R))
    skin = 0.1 * R                                       # neighbours.skin_for: 0.1 r_max
    p = dem.p
    p.x[1, 0] += skin * (1 - 1e-6)
    p.x[3, 0] += skin * (1 + 1e-6)
    dem.critical_dt()
    assert dem.nlist.skin == pytest.approx(skin)
    assert listed_pairs(dem) == {(0, 1)}
    rows = dem.index([0, 1, 2, 3])
    h = 0.5 * skin
    p.x[rows[0], 0] += h
    p.x[rows[1], 0] -= h
    p.x[rows[2], 0] += h
    p.x[rows[3], 0] -= h
    dem.forces(0.0)
    n = dem.by_id("c_n")
    assert n.tolist() == [1, 1, 0, 0]
    assert dem.by_id("force")[0, 0] < 0 < dem.by_id("force")[1, 0]


def test_a_move_past_half_the_skin_rebuilds_the_list():
    """Two particles approaching at constant speed: the list is rebuilt once one has moved half
    the skin, before the step whose forces need it, and the contact is found when they touch."""
    dem = engine(2, np.array([[0.0, 0.0], [2 * R + 3 * 0.1 * R, 0.0]]), np.full(2, R),
                 v=np.array([[0.5, 0.0], [-0.5, 0.0]]), beta=0.0)
    dt = 0.2 * dem.critical_dt()
    skin = dem.nlist.skin
    builds = [dem.nlist.builds]
    touched = False
    for _ in range(2000):
        dem.step(dt)
        builds.append(dem.nlist.builds)
        gap = np.linalg.norm(dem.p.x[0] - dem.p.x[1]) - 2 * R
        assert (dem.p.c_n.sum() > 0) == (gap < 0)       # touching exactly when they overlap
        moved = np.abs(dem.p.x - dem.p.x_list).max()
        assert moved <= 0.5 * skin                      # the list is never stale at a force evaluation
        touched = touched or gap < 0
        if touched and gap > 0:
            break
    assert touched and builds[-1] > builds[0] + 2


def granular_flow(dim, n, seed, steps):
    """A polydisperse packing falling in a walled box with friction and damping: rebuilds,
    re-sorts, wall contacts and sliding; returns the engine after `steps` steps."""
    rng = np.random.default_rng(seed)
    x, radius = loose_packing(rng, dim, n, r_min=0.9 * R, spacing=2.08 * R, jitter=0.02 * R)
    g = np.zeros(dim)
    g[1] = -9.81
    v = rng.normal(0.0, 0.3, x.shape)
    dem = engine(dim, x, radius, v=v, gravity=g)
    lo, hi = dem.lo + 2 * R, dem.hi - 2 * R
    mid = 0.5 * (lo + hi)
    for k in range(dim):
        for side in (lo[k], hi[k]):
            centre = mid.copy()
            centre[k] = side
            a1 = np.zeros(dim)
            a1[(k + 1) % dim] = 1.0
            a2 = None
            if dim == 3:
                a2 = np.zeros(3)
                a2[(k + 2) % 3] = 1.0
            dem.walls.add(f"w{k}{side:.3f}", centre, a1, math.inf, a2, math.inf if dim == 3 else 0.0)
    dt = 0.2 * dem.critical_dt()
    for _ in range(steps):
        dem.step(dt)
    dem.flow_dt = dt                # the step the flow was run with
    return dem


def _thread_results(dim):
    import numba
    out = []
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            dem = granular_flow(dim, 2000 if dim == 2 else 1500, 7, 300)
            assert dem.nlist.grid.slabs.size > 5 and dem.nlist.builds > 3
            out.append({k: v.copy() for k, v in dem.p.arrays().items()})
    finally:
        numba.set_num_threads(before)
    return out


def _assert_thread_independent(dim):
    one, two = _thread_results(dim)
    for name in one:
        np.testing.assert_array_equal(one[name], two[name], err_msg=name)


@pytest.mark.parametrize("dim", [2, 3])
def test_results_do_not_depend_on_the_thread_count(dim):
    """1 and 2 threads give bit-identical particle arrays after 300 steps of granular flow with
    rebuilds and re-sorts (the scatter is coloured by slabs and summed in a fixed order).  Run in
    a child process with 2 threads when this one has fewer."""
    import numba
    if numba.config.NUMBA_NUM_THREADS >= 2:
        _assert_thread_independent(dim)
        return
    here = os.path.dirname(os.path.abspath(__file__))
    code = (f"import sys; sys.path.insert(0, {here!r}); sys.path.insert(0, {os.path.dirname(here)!r}); "
            f"import test_dem_neighbours as t; t._assert_thread_independent({dim})")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(os.environ, NUMBA_NUM_THREADS="2"), cwd=os.path.dirname(here))
    assert out.returncode == 0, out.stderr[-3000:]


@pytest.mark.parametrize("dim", [2, 3])
def test_resume_between_rebuilds_is_bit_for_bit(dim):
    """A checkpoint taken while the list is older than the current positions (x_list != x), with
    wall contacts and shear histories, continues through rebuilds and a re-sort exactly as the
    uninterrupted run."""
    from dem_adapters.reference.adapter import ReferenceAdapter
    dem = granular_flow(dim, 600, 3, 450)
    dt = dem.flow_dt
    while np.all(dem.p.x == dem.p.x_list):          # not right after a build
        dem.step(dt)
    a = ReferenceAdapter()
    a.dem = dem
    assert dem.p.c_wall.any() and np.abs(dem.p.c_shear).max() > 0
    saved = a.checkpoint()
    builds = dem.nlist.builds
    a.advance(120 * dt, 120)                       # crosses the re-sort at step 500
    assert dem.nlist.builds > builds
    ref = {k: v.copy() for k, v in dem.p.arrays().items()}
    a.restore(saved)
    a.advance(120 * dt, 120)
    for name, arr in dem.p.arrays().items():
        np.testing.assert_array_equal(arr, ref[name], err_msg=name)


@pytest.mark.parametrize("late_wall", [False, True])
def test_wall_contacts_are_not_missed_between_builds(late_wall):
    """A particle falling onto a fixed floor from 3 skins above it: wall contacts are checked only
    for particles a build flagged as near a wall, yet the contact starts exactly when the particle
    reaches the floor, also for a floor added after the first step (checked by every particle
    until the next build)."""
    dem = engine(2, np.array([[0.0, R + 0.3 * R], [4 * R, R + 0.3 * R]]), np.full(2, R),
                 v=np.array([[0.0, -0.5], [0.0, -0.5]]), beta=0.0)
    add_floor = lambda: dem.walls.add("floor", [0.0, 0.0], [1.0, 0.0], math.inf)
    if not late_wall:
        add_floor()
    dt = 0.2 * dem.critical_dt()
    dem.step(dt)
    if late_wall:
        add_floor()
    touched = False
    for _ in range(4000):
        dem.step(dt)
        gap = dem.p.x[:, 1] - R
        np.testing.assert_array_equal(dem.p.c_n > 0, gap < 0)
        touched = touched or bool((gap < 0).any())
        if touched and (gap > 0).all():
            break
    assert touched and dem.by_id("v")[0, 1] > 0          # bounced off the floor


def test_substeps_records_match_its_parameters():
    """engine.py passes loops.substeps four records unpacked in order: their fields must line up
    with the compiled function's parameters (a shifted field would pass the wrong array)."""
    import inspect

    from dem_adapters.reference import loops
    params = list(inspect.signature(loops.substeps.py_func).parameters)
    params = params[params.index("gravity") + 1:]          # the scalars first, then the records
    fields = [*loops.ParticleArrays._fields, *loops.ContactList._fields,
              *("wall_" + f if f not in ("near", "lin", "lin_u", "lin_start", "lin_stop") else f
                for f in loops.WallArrays._fields),
              *loops.BondArrays._fields]
    assert len(params) == len(fields)
    renamed = {"wall_length": "wall_len", "wall_near": "near_wall", "near": "near_wall"}
    bond = {"partner", "fn", "fs", "m", "kn", "ks", "area", "inertia", "polar", "radius", "sigma", "tau", "pair"}
    for k, (p, f) in enumerate(zip(params, fields)):
        if k >= len(params) - len(loops.BondArrays._fields) and f in bond:
            f = "bond_" + f
        assert p == renamed.get(f, f), (k, p, f)
