"""Small DEM scenes that every engine behind the adapter contract is checked on against the
reference DEM (tests/test_liggghts.py, tests/test_yade.py): two spheres in contact, a particle
resting on a wall (both built by coupler/studies/crossverify.py, which `sphdem crossverify` runs),
a restart in the middle of a contact."""
import math

import numpy as np

from dem_adapters import registry

from coupler.studies.crossverify import KN, KS, R, RHO, record, resting_on_a_wall, two_spheres  # noqa: F401


def history(engine, section, h, steps):
    """Contact force on particle 0 and both spins after each step, by id."""
    f, w = record(engine, section, h, steps, "force", "omega")
    return f[:, 0], w


def settle(engine, section, seconds=0.3):
    """The state after `seconds` of DEM steps at 0.2 of the engine's critical step."""
    a = registry.create(engine)
    a.initialize(section)
    try:
        h = 0.2 * a.critical_dt()
        a.advance_steps(h, int(seconds / h))
        return a.state()
    finally:
        a.finalize()


def restart_in_contact(engine):
    """Two spheres checkpointed in the middle of an oblique, sticking contact: the force history
    of the 40 steps after the checkpoint, as run, and again after restore()."""
    sec = two_spheres([[0.2, 0.1, 0], [-0.2, -0.1, 0]], 0.3, 0.4 * R)
    a = registry.create(engine)
    a.initialize(sec)
    try:
        for _ in range(80):
            a.advance(1e-6, 1)
        assert np.abs(a.state().force).max() > 0
        saved = a.checkpoint()
        first = []
        for _ in range(40):
            a.advance(1e-6, 1)
            first.append(a.state().force.copy())
        a.restore(saved)
        again = []
        for _ in range(40):
            a.advance(1e-6, 1)
            again.append(a.state().force.copy())
    finally:
        a.finalize()
    return np.array(first), np.array(again)


def refusals(holds=False):
    """(section, the key the refusal must name) for what the engines other than the reference do
    not run yet (dem_adapters/blocks.py, refuse_for_engine): a DEM load, and unless the engine
    `holds` particles, a DEM constraint and a held particle."""
    base = two_spheres([[0, 0, 0], [0, 0, 0]], 0.0, 0.0)
    out = [(dict(base, loads=[{"name": "l", "min": [-1] * 3, "max": [1] * 3, "force": [1, 0, 0], "start": 0.0}]),
            "dem_loads")]
    if not holds:
        out.append((dict(base, constraints=[{"name": "c", "min": [-1] * 3, "max": [1] * 3, "fix": ["x"]}]),
                    "dem_constraints"))
        held = dict(base, particles=[dict(base["particles"][0], fixed=np.array([1], np.int8)), base["particles"][1]])
        out.append((held, "dem_particles[0].fixed"))
    return out


def bonded_pair(pull=(0.0, 0.0), radius=0.001, sigma_c=1e5, tau_c=2e5):
    """A 2D section: two bonded discs in a row (a bonded block of 4R x 2R), the left one held in
    x, y and spin, the right one held moving at `pull` [m/s] (x along the bond)."""
    R = radius
    return {"dim": 2, "domain": {"min": [-0.01, -0.01], "max": [0.02, 0.01]}, "gravity": None,
            "bonded_blocks": [{"min": [0.0, 0.0], "max": [4 * R, 2 * R], "radius": R, "density": 1000.0,
                               "youngs_modulus": 1e7, "poisson": 0.2, "tensile_strength": sigma_c,
                               "shear_strength": tau_c, "friction": 0.5}],
            "constraints": [{"name": "a", "min": [-1e-4, -1.0], "max": [1.5 * R, 1.0], "fix": ["x", "y", "spin"]},
                            {"name": "b", "min": [2.5 * R, -1.0], "max": [1.0, 1.0], "fix": ["x", "y", "spin"],
                             "velocity": list(pull)}]}


def on_a_held_sphere(dim, lift=0.0):
    """(section, m g / k_n / 2): a sphere (a disc in 2D) dropped from 0.1% of R above another held
    by a dem_constraints box in every component and its spin (fix x, y[, z], spin), under
    gravity, without dashpots; the held one rises at `lift` m/s (the box's velocity).  The
    pair's spring is the two blocks' k_n in series, k_n / 2."""
    up = dim - 1
    x = np.zeros((2, dim))
    x[1, up] = 2.002 * R
    g = [0.0] * dim
    g[up] = -9.81
    vel = [0.0] * dim
    vel[up] = lift
    blk = {"radius": R, "density": RHO, "kn": KN, "ks": KS, "mu": 0.3, "beta_n": 0.0, "beta_s": 0.0}
    box = 0.5 * R
    sec = {"dim": dim, "domain": {"min": [-0.05] * dim, "max": [0.05] * dim}, "gravity": g,
           "particles": [dict(blk, x=x[:1]), dict(blk, x=x[1:])],
           "constraints": [{"name": "base", "min": [-box] * dim, "max": [box] * dim,
                            "fix": ["x", "y", "z", "spin"] if dim == 3 else ["x", "y", "spin"],
                            "velocity": vel}]}
    mass = RHO * (math.pi * R * R if dim == 2 else 4.0 / 3.0 * math.pi * R ** 3)
    return sec, mass * 9.81 / (0.5 * KN)


def trajectory(engine, section, h, steps):
    """Positions and velocities of both particles (by id) after each step."""
    return record(engine, section, h, steps, "x", "v")
