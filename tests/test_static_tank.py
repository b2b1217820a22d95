"""Static tank: water at rest keeps hydrostatic pressure ρ g (H - y) and stays inside the tank."""
import numpy as np
import pytest

from conftest import case, run_scene


@pytest.fixture(scope="module")
def static_tank_run(tmp_path_factory):
    """The case to t = 0.5 s, once for both tests (tests/conftest.py SHARED_RUNS keeps them on one
    worker): (the run, the fluid's positions and ids at 0.5 s).  The pressure test steps the same
    solver on to 1 s; the order test reads the copies taken at 0.5 s."""
    run = run_scene(case("static_tank_2d.yaml"), tmp_path_factory.mktemp("static_tank"), ["time.end=0.5"])
    return run, run.solver.fluid.x.copy(), run.solver.fluid.id.copy()


def test_hydrostatic_pressure_after_settling(static_tank_run):
    """Layer-averaged pressure, time-averaged over t = 0.5 .. 1 s, within 2% of ρ g (H - y).
    The released lattice rings acoustically (a global compression mode of period ~0.03 s
    whose instantaneous layer error swings by about ±6% and decays slowly), so a single
    snapshot measures the phase of that mode, not the settled state: the test averages over
    ~17 periods (sampled every 20 steps, ~25 samples per period)."""
    run = static_tank_run[0]
    s = run.solver
    f = s.fluid
    assert s.t >= 0.5 - 1e-12
    H, rho0, g = 0.2, 1000.0, 9.81
    # layers 2 dx thick, away from the surface (depth >= 0.1 H)
    edges = np.arange(0.1 * H, H, 2 * s.cfg.dx)
    p_sum = np.zeros(len(edges) - 1)
    exact_sum = np.zeros(len(edges) - 1)
    samples = 0
    while s.t < 1.0:
        dt, _, _ = s.next_dt()
        s.step(dt)
        s.check()
        if s.step_count % 20 == 0:
            depth = H - f.x[:, 1]
            idx = np.digitize(depth, edges)
            for k in range(1, len(edges)):
                sel = idx == k
                p_sum[k - 1] += f.p[sel].mean()
                exact_sum[k - 1] += rho0 * g * depth[sel].mean()
            samples += 1
    assert samples > 300
    err = np.abs(p_sum - exact_sum) / exact_sum
    assert err.max() < 0.02, f"worst time-averaged layer pressure error {err.max():.4f}"
    # the fluid is nearly at rest (what moves is the re-packing of the square start lattice:
    # measured rms speed 1.5% of sqrt(gH) at t = 1 s) and never left the tank
    rms = np.sqrt((f.v ** 2).sum(axis=1).mean())
    assert rms < 0.03 * np.sqrt(g * H), f"rms speed {rms / np.sqrt(g * H):.4f} sqrt(gH)"
    assert f.x[:, 0].min() > 0 and f.x[:, 0].max() < 0.2 and f.x[:, 1].min() > 0


def test_particles_keep_their_order(static_tank_run):
    """A fluid at rest does not convect: the square start lattice re-packs (particles shift by up
    to about one spacing), but no particle travels further than 1.5 spacings, the surface stays
    level and nothing crosses the walls."""
    run, x, ids = static_tank_run
    s = run.solver
    order = np.argsort(ids)
    from sph.geometry import lattice_points
    x0 = lattice_points([0, 0], [0.2, 0.2], s.cfg.dx)
    disp = np.linalg.norm(x[order] - x0, axis=1)
    assert disp.max() < 1.5 * s.cfg.dx, f"max displacement {disp.max() / s.cfg.dx:.2f} dx"
    # the free surface (highest particle of each column one spacing wide) stays level
    col = np.floor(x[:, 0] / s.cfg.dx).astype(int)
    top = np.array([x[col == c, 1].max() for c in np.unique(col)])
    assert top.max() - top.min() < s.cfg.dx, f"surface height range {(top.max() - top.min()) / s.cfg.dx:.2f} dx"
    assert x[:, 1].min() > 0.0
