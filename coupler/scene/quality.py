"""`quality: draft | standard | fine`: a fluid scene's resolution and time step picked from the
measured run time against error of the dam break (`sphdem bench accuracy dam_break_2d`,
benchmarks/results/accuracy/dam_break_2d/dam_break_2d.csv).

A preset sets
  sph.dx   = L / n, with L the resolution length: the smallest side of the scene's largest fluid
             block (a dam break's column width a; a tank's depth or width, whichever is smaller)
  time.cfl = the preset's CFL number
and replaces the scene's own values of these two keys (`sphdem check` prints both).  Where a
tank's boundary layers at the new spacing would reach past the domain, the domain grows to hold
them.  Every other key is the scene's.

Each preset is the cheapest measured run whose error is within the preset's bound, among the runs
that change only the resolution and the CFL number: a preset leaves the physics model (artificial
viscosity, δ-SPH, kernel, h/dx) to the scene, so that a scene stays as stable as its author made
it (the dam break's α = 0.02 run is more accurate at a/dx = 40 but is not a preset).  The error a preset controls is the method's: the largest
relative distance of the surge front Z*(T*), 1 <= T* <= 3, from the converged SPH front
(Richardson-extrapolated from a/dx = 20, 40, 80).  It is not the distance to Martin & Moyce's
experiment: the converged front leads the experiment by about 20% (the experiment's offset, which
no resolution removes), so a finer preset moves the front away from that experiment.  The errors
were measured on the dam break; on a scene of another kind they are an indication, not a
measurement, and `sphdem check` says so.
"""
from collections import namedtuple

import numpy as np

from coupler.scene.schema import SceneError

Preset = namedtuple("Preset", "per_length cfl bound measured_error sweep_run")
# per_length = L / dx; bound: the stated error; measured_error: the sweep's err_converged of the
# run named sweep_run (tests/test_quality_presets.py checks both against the sweep's CSV)
PRESETS = {
    "draft": Preset(20, 0.4, 0.15, 0.14216, "a/dx=20 time.cfl=0.4"),
    "standard": Preset(40, 0.4, 0.105, 0.098382, "a/dx=40 time.cfl=0.4"),
    "fine": Preset(80, 0.4, 0.07, 0.062635, "a/dx=80 time.cfl=0.4"),
}
MEASURED_ON = "dam_break_2d"


def resolution_length(scene):
    """(L [m], the block's name): the smallest side of the largest fluid block."""
    blocks = scene["fluid_blocks"]
    sides = [np.asarray(b["max"], float) - np.asarray(b["min"], float) for b in blocks]
    k = int(np.argmax([np.prod(s) for s in sides]))
    return float(sides[k].min()), blocks[k]["name"]


def apply(scene):
    """Set sph.dx and time.cfl from scene['quality'] (module docstring).  A scene without quality
    is unchanged; applying a preset twice (a resumed run's saved scene) gives the same values."""
    level = scene.get("quality")
    if level is None:
        return
    if not scene["fluid_blocks"]:
        raise SceneError(f"scene key 'quality': got {level!r}; a preset sets the fluid's particle spacing, and this "
                         "scene has no fluid_blocks (DEM-only scenes set their particle sizes and dem.dt_factor).")
    p = PRESETS[level]
    length, _ = resolution_length(scene)
    scene["sph"]["dx"] = length / p.per_length
    scene["time"]["cfl"] = p.cfl
    hold_tank_layers(scene)


def hold_tank_layers(scene):
    """Grow the domain where a tank's boundary layers at the preset's spacing would reach past
    it (a coarser spacing makes thicker layers): each closed face's layers reach (layers - 1/2) dx
    beyond the tank's box; the domain then holds them with half a spacing to spare."""
    from coupler.scene.derived import wall_layers
    dx = scene["sph"]["dx"]
    lo, hi = list(scene["domain"]["min"]), list(scene["domain"]["max"])
    for w in scene["walls"]:
        if w["type"] != "tank":
            continue
        reach = (wall_layers(scene, w) - 0.5) * dx + 0.5 * dx
        for a, axis in enumerate("xyz"[:scene["dim"]]):
            if f"{axis}-" not in w["open"]:
                lo[a] = min(lo[a], w["min"][a] - reach)
            if f"{axis}+" not in w["open"]:
                hi[a] = max(hi[a], w["max"][a] + reach)
    scene["domain"]["min"], scene["domain"]["max"] = lo, hi


def describe(scene):
    """The setup lines of a preset (none without one)."""
    level = scene.get("quality")
    if level is None:
        return []
    p = PRESETS[level]
    length, block = resolution_length(scene)
    lines = [f"  quality: {level} sets sph.dx = {scene['sph']['dx']:.4g} m (L/{p.per_length}, L = {length:.4g} m, the "
             f"smallest side of fluid block '{block}') and time.cfl = {p.cfl:g}, in place of the scene's own values "
             "(the domain holds the tanks' layers at that spacing)",
             f"  expected error: the surge front within {100 * p.bound:.3g}% of the converged front (measured "
             f"{100 * p.measured_error:.3g}% on {MEASURED_ON}"
             + ("" if scene["name"] == MEASURED_ON else "; this scene is not the measured case, so this is an indication")
             + ")"]
    return lines
