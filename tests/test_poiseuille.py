"""Plane Poiseuille flow (Morris et al. 1997): the steady profile of a body-force-driven periodic
channel between no-slip walls is u(y) = F y (L - y) / (2 ν)."""
import numpy as np

from conftest import case, run_scene


def test_steady_profile_within_2_percent(tmp_path):
    run = run_scene(case("poiseuille_2d.yaml"), tmp_path)
    s = run.solver
    F = run.scene["gravity"][0]
    L = 1.0e-3
    nu = run.scene["fluid"]["viscosity"] / run.scene["fluid"]["density"]
    y = s.fluid.x[:, 1]
    u_exact = F * y * (L - y) / (2 * nu)
    u_max = F * L * L / (8 * nu)
    err = np.abs(s.fluid.v[:, 0] - u_exact) / u_max
    assert err.max() < 0.02, f"max |u - u_exact| / u_max = {err.max():.4f}"
    # no cross-channel flow and the flow is steady (acceleration ~ 0 relative to F)
    assert np.abs(s.fluid.v[:, 1]).max() < 0.02 * u_max
    assert np.abs(s.fluid.acc[:, 0]).mean() < 0.02 * F
