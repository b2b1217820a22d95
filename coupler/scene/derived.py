"""Values derived from a resolved scene, each computed in one place: gravity, the SPH smoothing
length h and the coupling's h_c, the expected largest speed, the sound speed, the pressure form,
the wall layers, the SPH step limits before step 1.  Imports nothing else of
the scene layer (the loader, the DEM checks and the run all read these from here).
"""
import math

import numpy as np

from coupler.scene.schema import SceneError
from sph.terms import dt_limits


def gravity(scene):
    if scene["gravity"] is not None:
        return np.asarray(scene["gravity"], float)
    g = np.zeros(scene["dim"])
    g[-1] = -9.81
    return g


def sph_h(scene):
    """The SPH smoothing length h = sph.h_over_dx x sph.dx [m] (eq. 41)."""
    return scene["sph"]["h_over_dx"] * scene["sph"]["dx"]


def coupling_h(scene):
    """The coupling smoothing length h_c of the voidage and the interpolation [m] (eqs. 18, 21,
    47): coupling.smoothing_length, or the SPH h when it is 'auto'."""
    hc = scene["coupling"]["smoothing_length"]
    return sph_h(scene) if hc == "auto" else hc


def pressure_form(scene):
    """The pressure term of eq. 43: sph.pressure_form, or when 'auto' volume with DEM particles
    (the voidage-weighted form) and density otherwise."""
    pf = scene["sph"]["pressure_form"]
    return pf if pf != "auto" else ("volume" if scene["dem_particles"] else "density")


def max_velocity(scene):
    """Expected largest speed [m/s]: the scene's value or 2 sqrt(|g| H), H = tallest fluid block."""
    v = scene["fluid"]["max_velocity"]
    if v != "auto":
        return v
    up = -gravity(scene)
    gabs = float(np.linalg.norm(up))
    if gabs == 0.0 or not scene["fluid_blocks"]:
        raise SceneError("scene key 'fluid.max_velocity': 'auto' needs gravity and a fluid block; "
                         "give the expected largest flow speed in m/s.")
    up /= gabs
    height = max(float(np.dot(np.subtract(b["max"], b["min"]), np.abs(up))) for b in scene["fluid_blocks"])
    return 2.0 * math.sqrt(gabs * height)


def sound_speed(scene):
    c = scene["fluid"]["sound_speed"]
    return c if c != "auto" else scene["fluid"]["sound_speed_factor"] * max_velocity(scene)


def wall_layers(scene, block):
    if block["layers"] != "auto":
        return block["layers"]
    return int(math.ceil(2.0 * scene["sph"]["h_over_dx"] - 1e-9))


def expected_velocity(scene):
    """The expected largest speed [m/s] (fluid.max_velocity, or its 'auto' estimate); 0 when
    neither is available (no gravity and an explicit sound speed)."""
    try:
        return max_velocity(scene)
    except SceneError:
        return 0.0


def initial_dt_limits(cfg, v_expected=0.0):
    """Stability limits before step 1: |v|max = the expected speed, |a|max = |g| [s]."""
    return dt_limits(cfg.h, cfg.sound_speed, v_expected, cfg.mu / cfg.rho0, float(np.linalg.norm(cfg.gravity)),
                     cfg.cfl, cfg.viscous_factor, cfg.force_factor)
