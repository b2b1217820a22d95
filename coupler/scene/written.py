"""The scene as a run saves it (scene.resolved.yaml, every checkpoint): every value its keys left
to 'auto' written out as the number or choice the run used, so the saved scene says exactly what
ran and a resume rebuilds the same values without deriving them again.

Written out: fluid.max_velocity and fluid.sound_speed, sph.pressure_form, walls[].layers,
coupling.smoothing_length (h_c), dem.dt (the DEM step the engine's critical step gave),
dem_particles[].kn, .ks and .spacing.  `time.dt: auto` stays: it names the adaptive step (a method,
not a value; the steps taken are in the series and checkpoints).
"""
import copy

from coupler.scene.dem import contact_stiffness
from coupler.scene.derived import coupling_h, max_velocity, pressure_form, sound_speed, wall_layers
from coupler.scene.schema import SceneError


def written_out(scene, dem_dt=None):
    """A copy of the resolved scene with its 'auto' values replaced (module docstring); dem_dt is
    the DEM step of the run [s] (None: no DEM part)."""
    out = copy.deepcopy(scene)
    if scene["fluid_blocks"]:
        try:
            out["fluid"]["max_velocity"] = float(max_velocity(scene))
        except SceneError:          # no gravity and an explicit sound speed: no estimate needed
            pass
        out["fluid"]["sound_speed"] = float(sound_speed(scene))
        out["sph"]["pressure_form"] = pressure_form(scene)
        for w_out, w in zip(out["walls"], scene["walls"]):
            w_out["layers"] = wall_layers(scene, w)
        out["coupling"]["smoothing_length"] = float(coupling_h(scene))
    if dem_dt is not None:
        out["dem"]["dt"] = float(dem_dt)
    for b_out, b in zip(out["dem_particles"], scene["dem_particles"]):
        kn, ks = contact_stiffness(scene["dim"], b)
        b_out["kn"], b_out["ks"] = float(kn), float(ks)
        if b["spacing"] == "auto":           # touching (unused by arrangement: list)
            b_out["spacing"] = 2.0 * b["radius"]
    return out
