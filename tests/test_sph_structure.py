"""Structure particles in the SPH sums (PAPER.md §4, structure–fluid): the particles of an external
wall block are placed from outside (the DEM) and take back the force of the fluid, Newton's third
law of the fluid–wall pair terms of the momentum equation (eq. 43 with eqs. 44–45)."""

import numpy as np
import pytest

import plain_sph
from sph.geometry import hydrostatic_density, lattice_points, slab
from sph.solver import FluidSolver, SPHConfig, WallBlock

# pressure + anti-clump + Morris viscosity + artificial viscosity; and the inviscid cubic spline
MODELS = [dict(kernel="wendland_c2", viscosity="morris", artificial_alpha=0.1, clump="monaghan", clump_eps_pos=0.01),
          dict(kernel="cubic_spline", viscosity="none", artificial_alpha=0.0, clump="monaghan")]


def structure_scene(rng, dim, models, periodic=False, centre=None, radius_frac=0.4):
    """Jittered fluid lattice with a hole; an external block fills the hole (a lattice patch of
    radius ~2.5 dx) and moves rigidly with a translation + rotation; a fixed floor slab below.
    Random densities (some negative pressures: the anti-clump term is on)."""
    dx = 0.01
    lo, hi = np.zeros(dim), np.full(dim, 0.12)
    centre = np.full(dim, 0.06) if centre is None else np.asarray(centre, float)
    x = lattice_points(lo + np.eye(dim)[-1] * 0.03, hi, dx)
    x += rng.uniform(-0.25, 0.25, x.shape) * dx
    patch = lattice_points(centre - 0.025, centre + 0.025, dx)
    patch = patch[((patch - centre) ** 2).sum(1) < 0.025 ** 2]
    rel = patch - centre
    gap = x[:, None, :] - patch[None, :, :]
    if periodic:
        gap[..., 0] -= 0.12 * np.round(gap[..., 0] / 0.12)
    keep = np.sqrt((gap ** 2).sum(-1)).min(1) > 0.6 * dx
    x = x[keep]
    floor, boxes = slab(list(lo[:-1]) + [0.0], list(hi[:-1]) + [0.03], dx)
    cfg = SPHConfig(dim=dim, dx=dx, h=1.3 * dx, domain_lo=lo, domain_hi=hi,
                    periodic=(periodic,) + (False,) * (dim - 1), sound_speed=15.0,
                    gravity=np.eye(dim)[-1] * -9.81, **models)
    rho = 1000.0 * (1 + rng.uniform(-0.01, 0.015, x.shape[0]))
    v = rng.normal(0, 0.3, x.shape)
    ext = WallBlock("structure", patch % 0.12 if periodic else patch, external=True,
                    volumes=rng.uniform(0.8, 1.2, len(patch)) * dx ** dim,
                    inside_radius=np.full(len(patch), radius_frac * dx))
    s = FluidSolver(cfg, x, rho, v, [WallBlock("floor", floor, boxes), ext])
    # rigid motion: translation + rotation about the centre (about z); some acceleration
    omega = 3.0
    vel = np.tile(np.r_[0.2, -0.1, 0.05][:dim], (len(patch), 1))
    vel[:, 0] -= omega * rel[:, 1]
    vel[:, 1] += omega * rel[:, 0]
    acc = rng.normal(0, 2.0, patch.shape)
    s.set_external_block(1, ext.points, vel, acc)
    s.evaluate()
    return s


def brute_force_reaction(s, k):
    """Plain numpy (all pairs, no cell list): a_(i<-w) for every fluid i and particle w of external
    block k from the solver's per-step inputs (ρ, p/ρ̂² of the fluid; extrapolated wall state), and
    F_w = -Σ_i m_i a_(i<-w).  Returns (F (n_k, dim), -Σ_i m_i Σ_w a_(i<-w))."""
    cfg, f, w, kern = s.cfg, s.fluid, s.walls, s.kernel
    sel = s.block_slices[k]
    xw, vslip, rho_w, pr_w, m_w = w.x[sel], w.vslip[sel], w.rho[sel], w.pr[sel], w.m[sel]
    d, r, mask = plain_sph.pairs(f.x, xw, 2 * cfg.h, s.grid.period)
    F = plain_sph.grad_factor(kern, r) * mask

    def R(pr):
        return cfg.clump_eps_neg * np.maximum(-pr, 0) + cfg.clump_eps_pos * np.maximum(pr, 0)

    fq = plain_sph.on_support(lambda rr: kern.f.py_func(rr / cfg.h), r, kern.support)
    f_dp = kern.f.py_func(cfg.dx / cfg.h)
    Rij = (R(f.pr)[:, None] + R(pr_w)[None, :]) * (fq / f_dp) ** cfg.clump_n if cfg.clump == "monaghan" else 0.0
    coef = -m_w[None, :] * (f.pr[:, None] + pr_w[None, :] + Rij)
    r2, eta2 = r ** 2, 0.01 * cfg.h ** 2
    u = f.v[:, None, :] - vslip[None, :, :]
    rho_i = f.rho[:, None]
    if cfg.artificial_alpha > 0:
        ux = (u * d).sum(-1)
        coef = coef + np.where(ux < 0, m_w[None, :] * cfg.artificial_alpha * cfg.sound_speed * cfg.h * ux
                               / (0.5 * (rho_i + rho_w[None, :]) * (r2 + eta2)), 0.0)
    a = (coef * F)[..., None] * d
    if cfg.viscosity == "morris":
        cv = m_w[None, :] * 2 * cfg.mu * F * r2 / (rho_i * rho_w[None, :] * (r2 + eta2))
        a = a + cv[..., None] * u
    a *= mask[..., None]
    force = -(f.m[:, None, None] * a).sum(0)
    total = -(f.m[:, None] * a.sum(1)).sum(0)
    return force, total


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("k", [pytest.param(k, id=f"models{k}", marks=pytest.mark.xdist_group(f"structure_{m['kernel']}"))
                               for k, m in enumerate(MODELS)])
def test_force_on_structure_is_the_reaction_of_the_fluid_wall_terms(rng, dim, k):
    """F_w per structure particle equals the brute-force -Σ_i m_i a_(i<-w), and Σ_w F_w equals
    -Σ_i m_i Σ_w a_(i<-w), both to 1e-12 relative, in the parallel build (one per kernel shape
    serves every model of it: the models of one shape share a pytest-xdist worker)."""
    s = structure_scene(rng, dim, MODELS[k])
    force, total = brute_force_reaction(s, 1)
    got = s.external_force(1)
    assert np.abs(got).max() > 0 and s.structure.force.shape == (s.block_slices[1].stop - s.block_slices[1].start, dim)
    np.testing.assert_allclose(got, force, rtol=1e-12, atol=1e-12 * np.abs(force).max())
    np.testing.assert_allclose(got.sum(0), total, rtol=1e-12, atol=1e-12 * np.abs(total).max())
    # the net force is not a cancellation residue: it is a sizeable share of Σ|F_w|
    assert np.linalg.norm(total) > 0.05 * np.linalg.norm(force, axis=1).sum()


@pytest.mark.parametrize("dim", [2, 3])
def test_fluid_and_structure_momentum_balance_to_round_off(rng, dim):
    """Without gravity, external accelerations or other walls, every force on the fluid is a pair
    force: the fluid's momentum rate Σ_i m_i a_i (from momentum_rate itself) plus the force on the
    structure Σ_w F_w vanish to round-off; the block straddles the periodic seam (minimum image)."""
    s = structure_scene(rng, dim, MODELS[0], periodic=True, centre=[0.005] + [0.06] * (dim - 1))
    s.g3[:] = 0.0
    s.walls.x[s.block_slices[0]] += 10.0      # floor out of reach
    s.evaluate()
    f = s.fluid
    mom = (f.m[:, None] * f.acc).sum(0)
    ext = s.external_force(1).sum(0)
    scale = np.abs(f.m[:, None] * f.acc).sum(0)
    assert np.linalg.norm(ext) > 1e-2 * scale.sum()    # a real force, not a round-off residue
    np.testing.assert_array_less(np.abs(mom + ext), 1e-12 * scale)


def _tank(block):
    """2D water column W = H = 0.1 m, dx = 2.5 mm (h = 1.3 dx, c_s = 20 √(gH), δ-SPH Molteni), at
    hydrostatic density, in a tank of 3 particle layers; `block` ('side' or 'bottom') names the
    wall made an external block (volumes dx²) held in place: all wall material beyond the right face
    (x > W, corner included) or below the floor (y < 0, both corners included)."""
    dx, W, H, g = 0.0025, 0.1, 0.1, 9.81
    L, top = 3 * dx, 0.14
    cfg = SPHConfig(dim=2, dx=dx, h=1.3 * dx, domain_lo=np.array([-2 * L, -2 * L]), domain_hi=np.array([W + 2 * L, 0.16]),
                    periodic=(False, False), sound_speed=20 * np.sqrt(g * H), gravity=np.array([0.0, -g]),
                    diffusion="molteni")
    x = lattice_points([0, 0], [W, H], dx)
    rho = hydrostatic_density(H, x[:, 1], cfg.rho0, cfg.b, cfg.gamma, g)
    if block == "side":
        ext = lattice_points([W, -L], [W + L, top], dx)
        fixed = np.vstack([lattice_points([-L, -L], [0, top], dx), lattice_points([0, -L], [W, 0], dx)])
    else:
        ext = lattice_points([-L, -L], [W + L, 0], dx)
        fixed = np.vstack([lattice_points([-L, 0], [0, top], dx), lattice_points([W, 0], [W + L, top], dx)])
    blocks = [WallBlock("tank", fixed, []), WallBlock(block, ext, external=True, volumes=np.full(len(ext), dx * dx))]
    return FluidSolver(cfg, x, rho, np.zeros_like(x), blocks), ext


@pytest.mark.parametrize("block", ["side", "bottom"])
def test_hydrostatic_force_on_an_external_wall(block):
    """Water at rest: the horizontal force on the right-hand wall is ½ ρ0 g H² per unit thickness,
    the vertical force on the floor plate is the weight of the water, both within 3%.
    Settling: the fluid is damped by an external acceleration -v/τ (τ = 0.05 s, through ext_acc;
    hydrostatic balance is unchanged by it) and the force is averaged over t = 0.2 .. 0.4 s.
    Measured (this geometry): side 0.9969, floor 1.0027; with the corner particles in the floor
    block instead of the side block the side force is 0.985 of ½ ρ0 g H²."""
    s, ext = _tank(block)
    z = np.zeros_like(ext)
    H, g = 0.1, 9.81
    total, n = np.zeros(2), 0
    while s.t < 0.4:
        s.set_external_block(1, ext, z, z)            # held in place by "the DEM"
        np.multiply(s.fluid.v, -1.0 / 0.05, out=s.fluid.ext_acc)
        dt, _, _ = s.next_dt()
        s.step(dt)
        if s.t >= 0.2:
            total += s.external_force(1).sum(0)
            n += 1
    s.check()
    assert n > 4000 and s.fluid_inside(1) == 0 and s.timers.total["structure_forces"] > 0
    force = total / n
    weight = s.fluid.m.sum() * g
    if block == "side":
        ratio, other = force[0] / (0.5 * s.cfg.rho0 * g * H ** 2), force[1] / weight
    else:
        ratio, other = -force[1] / weight, force[0] / weight
    assert abs(ratio - 1) < 0.03, f"{block}: force ratio {ratio:.4f}"
    assert abs(other) < 0.01, f"{block}: the other component is {other:.4f} of the weight"


def test_fluid_only_solver_never_runs_the_structure_path(rng):
    """No external block: no reaction driver is compiled or called, no 'structure_forces' stage,
    an empty structure set, the wall cell list is not rebuilt (walls fixed).  And an external block
    out of reach of the fluid changes nothing: the fluid state after 20 steps is bit-identical."""
    runs = []
    for with_block in (False, True):
        r = np.random.default_rng(3)
        dx = 0.01
        x = lattice_points([0.0, 0.03], [0.12, 0.1], dx) + r.uniform(-0.2, 0.2, (84, 2)) * dx
        floor, boxes = slab([0.0, 0.0], [0.12, 0.03], dx)
        cfg = SPHConfig(dim=2, dx=dx, h=1.3 * dx, domain_lo=np.zeros(2), domain_hi=np.array([0.12, 0.5]),
                        periodic=(True, False), sound_speed=15.0, gravity=np.array([0.0, -9.81]))
        blocks = [WallBlock("floor", floor, boxes)]
        if with_block:
            blocks.append(WallBlock("far", lattice_points([0.02, 0.4], [0.05, 0.43], dx), external=True))
        s = FluidSolver(cfg, x, 1000.0 * np.ones(len(x)), r.normal(0, 0.1, x.shape), blocks)
        rebuilt = []
        update = s.cell_w.update
        s.cell_w.update = lambda xw: (rebuilt.append(1), update(xw))
        for _ in range(20):
            s.step(s.next_dt()[0])
        if not with_block:
            assert s._wall_reaction is None and s.structure.n == 0 and not s.external
            assert "structure_forces" not in s.timers.total
            assert not rebuilt
        else:
            assert s.timers.total["structure_forces"] > 0 and len(rebuilt) == 20
            np.testing.assert_array_equal(s.external_force(1), 0.0)
        runs.append(s)
    for name in ("x", "v", "rhat", "acc", "p"):
        np.testing.assert_array_equal(getattr(runs[0].fluid, name), getattr(runs[1].fluid, name), err_msg=name)


def test_fluid_inside_the_structure(rng):
    """fluid_inside counts the fluid particles closer than inside_radius to a structure particle:
    0 for the scene (the fluid keeps 0.6 dx from the structure), 1 once a fluid particle is put
    0.2 dx from one structure particle (whose own count is then 1), as a brute-force count says."""
    s = structure_scene(rng, 2, MODELS[0], radius_frac=0.4)
    assert s.fluid_inside(1) == 0
    np.testing.assert_array_equal(s.structure.n_inside, 0)
    target = 3
    wx = s.walls.x[s.block_slices[1]][target]
    s.fluid.x[0] = wx + np.array([0.2, 0.0]) * s.cfg.dx
    s.evaluate()
    assert s.fluid_inside(1) == 1
    expected = np.zeros(s.structure.n, dtype=int)
    expected[target] = 1
    np.testing.assert_array_equal(s.structure.n_inside, expected)
    d = np.linalg.norm(s.fluid.x[:, None, :] - s.walls.x[s.block_slices[1]][None], axis=-1)
    assert int((d < s.structure.radius[None, :]).sum()) == 1


def test_restore_keeps_the_structure_state(rng, tmp_path):
    """Checkpoint (HDF5) + restore into a fresh solver: the external block's positions and the
    forces of the last step come back, and the next steps are bit-identical."""
    from sph.output import read_checkpoint, write_checkpoint
    a = structure_scene(rng, 2, MODELS[0])
    b = structure_scene(np.random.default_rng(12345), 2, MODELS[0])
    sel = a.block_slices[1]
    x0 = a.walls.x[sel].copy()
    v = np.tile([0.05, 0.0], (sel.stop - sel.start, 1))
    for n in range(5):
        a.set_external_block(1, x0 + v * a.t, v, 0 * v)
        a.step(2e-5)
    path = str(tmp_path / "c.h5")
    write_checkpoint(path, a.state_arrays(), {}, "", {})
    arrays, _, _ = read_checkpoint(path)
    b.restore_arrays(arrays, a.t, a.step_count, a.dt)
    np.testing.assert_array_equal(b.walls.x[sel], a.walls.x[sel])
    np.testing.assert_array_equal(b.external_force(1), a.external_force(1))
    for s in (a, b):
        for n in range(3):
            s.set_external_block(1, x0 + v * s.t, v, 0 * v)
            s.step(2e-5)
    np.testing.assert_array_equal(b.external_force(1), a.external_force(1))
    np.testing.assert_array_equal(b.fluid.x, a.fluid.x)
    assert a.memory_bytes() == (a.fluid.nbytes() + a.walls.nbytes() + a.structure.nbytes() + a.cell_f.nbytes()
                                + a.cell_w.nbytes()) and a.structure.nbytes() > 0


def test_external_block_rejects_boxes_motion_and_wrong_shapes():
    dx = 0.01
    x = lattice_points([0.0, 0.0], [0.05, 0.05], dx)
    cfg = SPHConfig(dim=2, dx=dx, h=1.3 * dx, domain_lo=np.zeros(2), domain_hi=np.full(2, 0.1), periodic=(False, False))
    pts = lattice_points([0.06, 0.0], [0.08, 0.02], dx)
    with pytest.raises(ValueError, match="no boxes"):
        FluidSolver(cfg, x.copy(), np.full(len(x), 1000.0), np.zeros_like(x),
                    [WallBlock("s", pts, [(np.zeros(2), np.ones(2))], external=True)])
    with pytest.raises(ValueError, match="motion"):
        FluidSolver(cfg, x.copy(), np.full(len(x), 1000.0), np.zeros_like(x),
                    [WallBlock("s", pts, motion={"type": "linear", "velocity": [1.0, 0.0]}, external=True)])
    with pytest.raises(ValueError, match="support"):
        FluidSolver(cfg, x.copy(), np.full(len(x), 1000.0), np.zeros_like(x),
                    [WallBlock("s", pts, external=True, inside_radius=3 * cfg.h)])
    s = FluidSolver(cfg, x.copy(), np.full(len(x), 1000.0), np.zeros_like(x),
                    [WallBlock("t", pts), WallBlock("s", pts + 0.001, external=True, volumes=2 * dx * dx)])
    np.testing.assert_array_equal(s.walls.m[s.block_slices[1]], 2000.0 * dx * dx)
    np.testing.assert_array_equal(s.walls.m[s.block_slices[0]], 1000.0 * dx * dx)
    with pytest.raises(ValueError, match="not external"):
        s.set_external_block(0, pts, 0 * pts, 0 * pts)
    with pytest.raises(ValueError, match="shape"):
        s.set_external_block(1, pts[:-1], 0 * pts, 0 * pts)
