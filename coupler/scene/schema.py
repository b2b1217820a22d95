"""The typed scene schema: every key, its type, default, units and meaning, in one place.

A scene YAML only overrides these defaults.  `resolve(raw)` checks types and values and returns
the full scene as nested dicts; every error is a `SceneError` naming the key path, the value and
what is allowed (with the closest valid key for a typo).  `docs/scene_reference.md` is generated
from this module (`sphdem schema`).
"""
import difflib
import math

from dem_adapters.base import UNBONDED_CONTACTS
from dem_adapters.member_calibration import CALIBRATIONS

REQUIRED = object()


class SceneError(ValueError):
    """A scene that cannot run; the message names the key, the value and what is allowed."""


class F:
    """One scene key.  kind: float | int | str | bool | choice | vector | pair | bools | faces |
    points (list of vectors) | floats (list of numbers) | dofs (subset of x, y, z, spin)."""

    def __init__(self, default, kind, unit="-", doc="", positive=False, nonneg=False, choices=None, auto=False,
                 engine=None):
        self.default, self.kind, self.unit, self.doc = default, kind, unit, doc
        self.positive, self.nonneg, self._choices, self.auto = positive, nonneg, choices, auto
        self.engine = engine     # a key only this DEM engine reads (set on another: a scene error)

    @property
    def choices(self):
        """The allowed values; a callable is read when asked, so a list that lives in a registry
        (engines, drag laws, kernels, reports) is the registry's, including later additions."""
        return list(self._choices()) if callable(self._choices) else self._choices


def _registry(module, attr):
    """choices= for a name list held by a registry dict `module.attr` (read when checked)."""
    def names():
        import importlib
        return list(getattr(importlib.import_module(module), attr))
    return names


def _engines():
    from dem_adapters import registry
    return registry.names()


def _reports():
    from coupler import reports          # the report registry (imports nothing of the scene)
    return ["none", *reports.kinds()]


class Blocks:
    """A list of blocks, each a section (dict of F)."""

    def __init__(self, fields, doc=""):
        self.fields, self.doc = fields, doc


MOTION = {
    "type": F("fixed", "choice", doc="prescribed motion of the block", choices=["fixed", "linear", "sinusoidal"]),
    "velocity": F(None, "vector", "m/s", "linear: constant velocity"),
    "start": F(0.0, "float", "s", "linear/sinusoidal: time the motion starts", nonneg=True),
    "stop": F(math.inf, "float", "s", "linear: time the motion stops"),
    "amplitude": F(None, "vector", "m", "sinusoidal: displacement amplitude"),
    "frequency": F(None, "float", "Hz", "sinusoidal: frequency", positive=True),
}



def motion_params(m):
    """The sph.boundaries.make_motion spec of a resolved `motion` section."""
    if m["type"] == "fixed":
        return {"type": "fixed"}
    if m["type"] == "linear":
        return {"type": "linear", "velocity": m["velocity"], "start": m["start"], "stop": m["stop"]}
    return {"type": "sinusoidal", "amplitude": m["amplitude"], "frequency": m["frequency"], "start": m["start"]}


def check_motion(key, name, m):
    """The keys a resolved `motion` section needs for its type (errors name key.motion.x)."""
    needed = {"fixed": (), "linear": ("velocity",), "sinusoidal": ("amplitude", "frequency")}[m["type"]]
    for k in needed:
        if m[k] is None:
            raise SceneError(f"scene key '{key}.motion.{k}' ({name}): required for a {m['type']} "
                             f"motion [{ {'velocity': 'm/s', 'amplitude': 'm', 'frequency': 'Hz'}[k] }].")
    if m["type"] == "linear" and m["stop"] <= m["start"]:
        raise SceneError(f"scene key '{key}.motion.stop' ({name}): got {m['stop']}; it must exceed "
                         f"motion.start = {m['start']} s.")


SCHEMA = {
    "name": F("scene", "str", doc="name of the scene (used for output file names)"),
    "extends": F(None, "str", doc="path of a scene this one overrides (relative to this file)"),
    "dim": F(2, "choice", doc="spatial dimension", choices=[2, 3]),
    "quality": F(None, "choice", doc="a measured resolution preset for fluid scenes: sets sph.dx (the smallest side "
                 "of the largest fluid block / 20, 40 or 80) and time.cfl, replacing the scene's values; its error "
                 "and run time are printed by `sphdem check` (coupler/scene/quality.py, docs/validation.md)",
                 choices=["draft", "standard", "fine"]),
    "gravity": F(None, "vector", "m/s^2", "gravitational acceleration; default (0, -9.81) in 2D, "
                                         "(0, 0, -9.81) in 3D; a body force for periodic channels"),
    "domain": {
        "min": F(REQUIRED, "vector", "m", "lower corner of the simulation box (must contain every block)"),
        "max": F(REQUIRED, "vector", "m", "upper corner of the simulation box"),
        "periodic": F(None, "bools", doc="periodic axes, e.g. [true, false]; default none"),
    },
    "time": {
        "end": F(REQUIRED, "float", "s", "simulated end time", positive=True),
        "dt": F("auto", "float", "s", "time step; 'auto' = adaptive from the limits below", positive=True, auto=True),
        "cfl": F(0.25, "float", doc="CFL number: dt <= cfl h / (c_s + |v|max)", positive=True),
        "viscous_factor": F(0.125, "float", doc="viscous limit: dt <= factor h^2 / nu", positive=True),
        "force_factor": F(0.25, "float", doc="force limit: dt <= factor sqrt(h / |a|max)", positive=True),
    },
    "fluid": {
        "density": F(1000.0, "float", "kg/m^3", "reference density rho0", positive=True),
        "viscosity": F(1.0e-3, "float", "Pa s", "dynamic viscosity mu", nonneg=True),
        "sound_speed": F("auto", "float", "m/s", "numerical sound speed c_s; 'auto' = "
                         "sound_speed_factor x max_velocity", positive=True, auto=True),
        "max_velocity": F("auto", "float", "m/s", "expected largest flow speed; 'auto' = 2 sqrt(|g| H) "
                          "with H the height of the tallest fluid block (dam-break front speed)",
                          positive=True, auto=True),
        "sound_speed_factor": F(10.0, "float", doc="c_s / max_velocity (>= 10 keeps density "
                                "variations near 1%)", positive=True),
        "gamma": F(7.0, "float", doc="Tait exponent (eq. 46)", positive=True),
        "background_pressure": F(0.0, "float", "Pa", "constant added to the Tait pressure (eq. 46) for flows "
                                 "without a free surface (periodic channels, packed beds): keeps the pressure "
                                 "positive where the flow lowers it, which prevents the tensile instability; "
                                 "0 with a free surface", nonneg=True),
    },
    "sph": {
        "dx": F(None, "float", "m", "particle spacing (required when the scene has fluid_blocks)", positive=True),
        "h_over_dx": F(1.3, "float", doc="smoothing length / particle spacing", positive=True),
        "kernel": F("wendland_c2", "choice", doc="smoothing kernel (eq. 41)", choices=_registry("sph.kernels", "KERNELS")),
        "viscosity": F("morris", "choice", doc="laminar viscosity model (eq. 44)", choices=["morris", "none"]),
        "artificial_viscosity": F(0.0, "float", doc="alpha of Monaghan's artificial viscosity, added to "
                                  "the laminar term when > 0 (not in the paper; stabilises thin jets)", nonneg=True),
        "pressure_form": F("auto", "choice", doc="pressure term of eq. 43: density (the paper's p_i/rho_i^2 + "
                           "p_j/rho_j^2), volume ((p_i + p_j)/(rho_i rho_j), Hu & Adams 2006: no error from the "
                           "voidage's curvature next to solids); auto = volume in scenes with free DEM particles, "
                           "else density", choices=["auto", "density", "volume"]),
        "anticlump": F("monaghan", "choice", doc="anti-clump / tensile-instability term (eq. 45)",
                       choices=["monaghan", "none"]),
        "anticlump_epsilon": F(0.2, "float", doc="eps_R of eq. 45 for negative pressure", nonneg=True),
        "anticlump_positive": F(0.0, "float", doc="factor of eq. 45 for positive pressure "
                                "(Monaghan 2000 uses 0.01)", nonneg=True),
        "anticlump_n": F(4, "int", doc="exponent n of eq. 45", positive=True),
        "tension": F("clip", "choice", doc="negative fluid pressure: clip (the fluid density is held at or above "
                     "the density of pressure -tension_limit x B, so free-surface fragments carry almost no tension and "
                     "cannot clump: the tensile instability) or keep (the plain Tait law, eq. 46, with tension)", choices=["clip", "keep"]),
        "tension_limit": F(0.01, "float", doc="tension: clip keeps pressures down to -tension_limit x B (B = c_s^2 "
                           "rho0 / gamma, eq. 46; 0.01 B holds rho >= 0.9986 rho0), below which the density is "
                           "floored", nonneg=True),
        "density_diffusion": F("none", "choice", doc="delta-SPH density diffusion (option beyond the paper)",
                               choices=["none", "molteni", "fourtakas"]),
        "delta": F(0.1, "float", doc="delta coefficient of the density diffusion", nonneg=True),
        "resort_every": F(50, "int", doc="steps between re-sorts of particle arrays by cell", positive=True),
    },
    "fluid_blocks": Blocks({
        "name": F("fluid", "str", doc="block name (in errors and output)"),
        "min": F(REQUIRED, "vector", "m", "lower corner of the fluid box"),
        "max": F(REQUIRED, "vector", "m", "upper corner of the fluid box"),
        "velocity": F(None, "vector", "m/s", "initial velocity; default at rest"),
        "initial_pressure": F("hydrostatic", "choice", doc="initial pressure: hydrostatic below the "
                              "block top, or zero", choices=["hydrostatic", "zero"]),
    }, doc="boxes filled with fluid particles on a square lattice of spacing sph.dx"),
    "walls": Blocks({
        "name": F("wall", "str", doc="block name"),
        "type": F(REQUIRED, "choice", doc="tank: boundary layers around an inner box (open faces "
                  "allowed); slab: a box filled with boundary particles (gate, plate, obstacle)",
                  choices=["tank", "slab"]),
        "min": F(REQUIRED, "vector", "m", "tank: inner lower corner; slab: lower corner"),
        "max": F(REQUIRED, "vector", "m", "tank: inner upper corner; slab: upper corner"),
        "open": F([], "faces", doc="tank faces without a wall: x-, x+, y-, y+, z-, z+"),
        "layers": F("auto", "int", doc="boundary layers; 'auto' = enough for the kernel support "
                    "ceil(2h/dx)", positive=True, auto=True),
        "motion": MOTION,
    }, doc="fixed or moving boundary particles (no-slip, Adami et al. 2012)"),
    "dem": {
        "engine": F("reference", "choice", doc="DEM engine behind the adapter (dem_adapters/)",
                    choices=_engines),
        "dt": F("auto", "float", "s", "DEM time step; 'auto' = dt_factor x the critical step 2/omega_max "
                "(stiffness and mass, checked again as contacts change)", positive=True, auto=True),
        "dt_factor": F(0.5, "float", doc="DEM step / critical step when dem.dt is auto (0 < f <= 1)", positive=True),
        "local_damping": F(0.0, "float", doc="PFC local (non-viscous) damping coefficient, 0 <= alpha < 1; "
                           "for quasi-static loading only", nonneg=True),
        "attractive_normal_force": F(True, "bool", doc="true: the linear spring-dashpot of PAPER.md eq. 9 as it is "
                                     "(the dashpot may pull at the end of a contact; restitution "
                                     "exp(-pi beta / sqrt(1 - beta^2))); false: each contact's normal force is clipped "
                                     "at zero, never attractive, as YADE's viscoelastic law (always) and LIGGGHTS' "
                                     "limitForce do (restitution of Schwager & Poeschel 2007)"),
        "resort_every": F(100, "int", doc="DEM steps between re-sorts of the particle arrays by cell", positive=True),
        "overlap_limit": F(0.5, "float", doc="a contact overlap above this fraction of the smaller radius "
                           "stops the run (too soft contacts or too large a step)", positive=True),
        "liggghts_input": F(None, "str", engine="liggghts", doc="engine liggghts only: a LIGGGHTS input file whose commands run "
                            "after the ones sphdem writes for the scene, before the first step (extra fixes, "
                            "computes, dumps); a path as given, relative to the working directory"),
        "liggghts_ranks": F(1, "int", engine="liggghts", doc="engine liggghts only: MPI ranks the LIGGGHTS process runs on (its own "
                            "MPI world under mpiexec, LIGGGHTS on a duplicate of it, with its own domain "
                            "decomposition; the SPH part stays in this process); 1 = no MPI", positive=True),
        "walls_from_sph": F(True, "bool", doc="scenes with fluid: add DEM walls on the wetted faces of the SPH "
                            "walls (the inner faces of each tank, the faces of each slab), moving with them, so "
                            "solids and structures meet the same container as the fluid"),
    },
    "coupling": {
        "drag": F("ergun_wen_yu", "choice", doc="fluid-particle drag law: ergun_wen_yu (Gidaspow: Ergun below "
                  "voidage 0.8, Wen-Yu above, PAPER.md eqs. 19-23), di_felice (Di Felice 1994), none",
                  choices=_registry("coupler.coupling.forces", "DRAG")),
        "buoyancy": F("pressure_gradient", "choice", doc="buoyancy on a solid: pressure_gradient (-V_p grad p "
                      "from the SPH pressure: Archimedes at rest, and the dynamic pressure drop through a bed); "
                      "archimedes (-rho_f V_p g times the wet fraction); paper_eq25 (eps_p rho_f V_p |g|, the "
                      "paper's eq. 25; a neutrally buoyant particle then sinks at (1 - eps_p) g); none",
                      choices=_registry("coupler.coupling.forces", "BUOYANCY")),
        "lubrication": F("reynolds", "choice", doc="lubrication between close wet solids: reynolds (eq. 24, "
                         "3 pi mu d^2 / (8 s) on the normal relative velocity), none", choices=_registry("coupler.coupling.forces", "LUBRICATION")),
        "lubrication_cutoff": F(0.1, "float", doc="lubrication acts below this gap, as a fraction of the largest "
                                "solid diameter", positive=True),
        "lubrication_min_gap": F(0.01, "float", doc="the gap in eq. 24 is at least this fraction of the smallest "
                                 "solid diameter (regularises contact)", positive=True),
        "smoothing_length": F("auto", "float", "m", "coupling smoothing length h_c of the voidage and the "
                              "interpolation (eqs. 18, 21, 47); 'auto' = the SPH h", positive=True, auto=True),
        "voidage_min": F(0.2, "float", doc="the fluid voidage is clipped to [voidage_min, 1] (eq. 18)", positive=True),
        "solid_volume_2d": F("disc", "choice", doc="2D scenes: the solid volume in the voidage: disc (pi R^2 per "
                             "unit thickness, as the paper; hexagonally packed discs leave a voidage of 0.09) or "
                             "sphere_layer (a sphere of diameter 2R in a layer 2R thick, 2/3 pi R^2: packed "
                             "voidage 0.40 as in 3D packings); forces always use the disc's volume",
                             choices=["disc", "sphere_layer"]),
        "structure_inside_radius": F(0.5, "float", doc="a fluid particle closer than this fraction of a structure "
                                     "particle's radius to its centre is reported as inside the structure",
                                     positive=True),
    },
    "dem_particles": Blocks({
        "name": F("particles", "str", doc="block name (in errors and output)"),
        "arrangement": F("hex", "choice", doc="hex: touching discs/spheres in rows (odd rows shifted by R, "
                         "rows sqrt(3) R apart; 3D: such layers stacked 2R apart) filling the box min..max; "
                         "square: a square/cubic lattice of spacing 2R; list: the given positions",
                         choices=["hex", "square", "list"]),
        "min": F(None, "vector", "m", "hex/square: lower corner of the box the particles fill"),
        "max": F(None, "vector", "m", "hex/square: upper corner of the box"),
        "positions": F(None, "points", "m", "list: particle centres"),
        "radius": F(REQUIRED, "float", "m", "particle radius (2D: a disc of unit thickness)", positive=True),
        "density": F(REQUIRED, "float", "kg/m^3", "solid density", positive=True),
        "kn": F("auto", "float", "N/m", "normal contact stiffness of one particle (a pair acts in series: "
                "kn/2 for equal particles); 'auto' = from youngs_modulus", positive=True, auto=True),
        "ks": F("auto", "float", "N/m", "shear contact stiffness of one particle; 'auto' = kn x "
                "2(1 - nu)/(2 - nu) (Mindlin's ratio)", nonneg=True, auto=True),
        "youngs_modulus": F(None, "float", "Pa", "with kn: auto, the pair stiffness is A E / L with A = 2R t, "
                            "L = 2R (2D: E t) or A = pi R^2 (3D: pi E R / 2), as PFC's deformability method",
                            positive=True),
        "poisson": F(0.3, "float", doc="Poisson's ratio for ks: auto"),
        "friction": F(0.5, "float", doc="Coulomb friction coefficient mu (eq. 13)", nonneg=True),
        "damping_normal": F(0.0, "float", doc="normal critical damping ratio beta_n (eq. 15), 0 <= beta < 1",
                            nonneg=True),
        "damping_shear": F(0.0, "float", doc="shear critical damping ratio beta_s (eq. 16), 0 <= beta < 1",
                           nonneg=True),
        "velocity": F(None, "vector", "m/s", "initial velocity; default at rest"),
        "spacing": F("auto", "float", "m", "hex/square: centre spacing of the lattice (>= 2 radius); 'auto' = "
                     "2 radius (touching particles); a looser lattice sets a packed bed's voidage",
                     positive=True, auto=True),
    }, doc="free solid particles (sediment, debris, granular columns) with linear contacts (PAPER.md §3)"),
    "dem_structures": Blocks({
        "name": F("structure", "str", doc="structure name"),
        "type": F("block", "choice", doc="block: a hexagonally packed bonded body filling the box min..max "
                  "(beams, walls, plates are blocks)", choices=["block"]),
        "min": F(REQUIRED, "vector", "m", "lower corner of the box"),
        "max": F(REQUIRED, "vector", "m", "upper corner of the box"),
        "radius": F(REQUIRED, "float", "m", "particle radius (= bond radius)", positive=True),
        "density": F(REQUIRED, "float", "kg/m^3", "particle density", positive=True),
        "youngs_modulus": F(REQUIRED, "float", "Pa", "Young's modulus E of the structure's material "
                            "(sets the bond and contact stiffness, PAPER.md §4)", positive=True),
        "poisson": F(REQUIRED, "float", doc="Poisson's ratio nu (2D hexagonal lattice: -1 < nu <= 1/3)"),
        "tensile_strength": F(REQUIRED, "float", "Pa", "bond tensile strength sigma_c", positive=True),
        "shear_strength": F(REQUIRED, "float", "Pa", "bond shear strength tau_c", positive=True),
        "friction": F(0.5, "float", doc="friction of the contacts (after a bond breaks)", nonneg=True),
        "damping_normal": F(0.0, "float", doc="normal critical damping ratio of the contacts", nonneg=True),
        "damping_shear": F(0.0, "float", doc="shear critical damping ratio of the contacts", nonneg=True),
        "calibrate": F("none", "choice", doc="none: the lattice is built with youngs_modulus and density as given "
                       "(a member of few rows then bends and weighs unlike its box: the check prints by how much); "
                       "bending (2D): the lattice's E and particle density are rescaled so that the member has the "
                       "bending stiffness E t^3/12 and the mass density x box area of its material and size, t its "
                       "thickness (dem_adapters/member_calibration.py, docs/theory.md 'Calibrated members')",
                       choices=list(CALIBRATIONS)),
        "unbonded_contact": F("material", "choice", doc="contact stiffness of the structure's particles against "
                              "walls and between two structure particles that are not bonded (the pair of a broken "
                              "bond, fragments, two structures meeting): material = the lattice's whole pair "
                              "stiffness (broken pieces as stiff as the solid); bond_share = the paper's 1% share "
                              "(soft fragments that can overlap ~100x the solid's strain). Bonded pairs and free "
                              "solids always use the 1% share (PAPER.md §4)",
                              choices=list(UNBONDED_CONTACTS)),
    }, doc="bonded structures that can crack (linear parallel bonds, PAPER.md §4)"),
    "dem_walls": Blocks({
        "name": F("wall", "str", doc="wall name"),
        "type": F(REQUIRED, "choice", doc="segment (2D: start..end), line (2D) / plane (3D): infinite, "
                  "through point with normal; rectangle (3D): centre, two in-plane axes, half lengths",
                  choices=["segment", "line", "plane", "rectangle"]),
        "start": F(None, "vector", "m", "segment: first end point"),
        "end": F(None, "vector", "m", "segment: second end point"),
        "point": F(None, "vector", "m", "line/plane: a point on it"),
        "normal": F(None, "vector", "-", "line/plane: normal direction (either side is solid)"),
        "centre": F(None, "vector", "m", "rectangle: centre"),
        "axis1": F(None, "vector", "-", "rectangle: first in-plane direction"),
        "axis2": F(None, "vector", "-", "rectangle: second in-plane direction"),
        "half_lengths": F(None, "pair", "m", "rectangle: half lengths along axis1 and axis2"),
        "friction": F(0.5, "float", doc="friction coefficient of the wall (a contact uses the smaller of "
                      "the wall's and the particle's)", nonneg=True),
        "motion": MOTION,
    }, doc="rigid DEM walls with the linear contact, fixed or moving (a gate lifted at a given speed)"),
    "dem_constraints": Blocks({
        "name": F("support", "str", doc="constraint name"),
        "min": F(REQUIRED, "vector", "m", "lower corner of the box; DEM particles whose centre lies in it are held"),
        "max": F(REQUIRED, "vector", "m", "upper corner of the box"),
        "fix": F(["x", "y", "z", "spin"], "dofs", doc="held degrees of freedom: x, y, z (velocity "
                 "components) and spin"),
        "velocity": F(None, "vector", "m/s", "prescribed velocity of the held components (a grip pulled "
                      "at a given speed); default 0"),
    }, doc="kinematic supports and grips; the reaction (sum of contact and bond forces on the held "
           "particles) is written to dem_series.csv"),
    "dem_loads": Blocks({
        "name": F("load", "str", doc="load name"),
        "min": F(REQUIRED, "vector", "m", "lower corner of the box; the load is shared equally by the DEM "
                 "particles whose centre lies in it"),
        "max": F(REQUIRED, "vector", "m", "upper corner of the box"),
        "force": F(REQUIRED, "vector", "N", "total force (2D: per metre of thickness, N/m)"),
        "start": F(0.0, "float", "s", "time the load starts", nonneg=True),
        "ramp": F(0.0, "float", "s", "the load rises linearly from 0 over this time (0: applied at once)",
                  nonneg=True),
    }, doc="prescribed external forces on DEM particles (a cantilever's tip load)"),
    "probes": Blocks({
        "name": F("probe", "str", doc="probe name (column names of probes.csv)"),
        "type": F(REQUIRED, "choice", doc="pressure: gauge pressure at `point`, the kernel (Shepard) average of the "
                  "fluid near it (a sensor on a wall face reads the fluid beside it); level: the free-surface height "
                  "along the line start..end (where the fluid's kernel sum crosses 1/2); force (2D): the pressure "
                  "force on the wall face start..end, along `normal` (sph/probes.py)",
                  choices=["pressure", "level", "force"]),
        "point": F(None, "vector", "m", "pressure: the sensor's position"),
        "start": F(None, "vector", "m", "level: lower end of the vertical line; force: first end of the face"),
        "end": F(None, "vector", "m", "level: upper end of the line; force: second end of the face"),
        "normal": F(None, "vector", "-", "force: the face's normal, pointing out of the fluid (into the wall)"),
    }, doc="fluid probes written to probes.csv every output.probe_every: pressure sensors, wave gauges, wall "
           "load cells"),
    "dem_probes": Blocks({
        "name": F("probe", "str", doc="probe name (column names of the series)"),
        "min": F(REQUIRED, "vector", "m", "lower corner of the box; the probe follows the DEM particles whose "
                 "centre lies in it at the start"),
        "max": F(REQUIRED, "vector", "m", "upper corner of the box"),
    }, doc="groups of DEM particles whose mean displacement is written to the series (a gate's free end)"),
    "stability": {
        "density_band": F([0.8, 1.2], "pair", doc="allowed rho/rho0 range for fluid particles"),
        "on_violation": F("exclude", "choice", doc="a fluid particle outside the density band, outside the "
                          "domain or inside a wall: exclude (it leaves the fluid, logged in excluded.csv and counted "
                          "in the summary; the run stops once the excluded mass passes exclude_cap) or stop (the "
                          "run stops at once with a diagnosis); a non-finite value always stops",
                          choices=["exclude", "stop"]),
        "exclude_cap": F(1e-3, "float", doc="on_violation exclude: the largest excluded share of the fluid mass "
                         "before the run stops", positive=True),
    },
    "perturbation": {
        "jitter": F(0.0, "float", doc="random displacement of every initial fluid particle, uniform in +-jitter x "
                    "sph.dx per axis (sphdem ensemble sets 1e-6: a perturbation that must not change the physics)",
                    nonneg=True),
        "dem_jitter": F(0.0, "float", doc="random displacement of every initial free DEM particle (dem_particles; "
                        "structures keep their lattice), uniform in +-dem_jitter x its radius per axis "
                        "(sphdem crossverify sets 1e-6 for the members of a chaotic scene)", nonneg=True),
        "seed": F(0, "int", doc="seed of the jitter's random numbers (fluid and DEM)", nonneg=True),
    },
    "output": {
        "every": F(0.01, "float", "s", "simulated time between frames", positive=True),
        "checkpoint_every": F(0.05, "float", "s", "simulated time between checkpoints", positive=True),
        "front_every": F(0.0, "float", "s", "time between surge-front samples (0 = every 10 steps)", nonneg=True),
        "front_axis": F(0, "int", doc="axis of the surge-front position (max of the fluid coordinate)", nonneg=True),
        "progress": F(True, "bool", doc="print a progress line on long runs"),
        "snapshots": F([], "floats", "s", "times at which a PNG picture of the particles is written "
                       "(snapshots/); a frame is also written at each"),
        "probe_every": F(0.0, "float", "s", "time between rows of probes.csv (0 = every SPH step: a pressure "
                         "peak lasts a few ms)", nonneg=True),
        "series_every": F(0.0, "float", "s", "DEM scenes: time between rows of dem_series.csv (centre of "
                          "mass, front, energy, bonds, reactions); 0 = every 100 DEM steps", nonneg=True),
    },
    "report": {
        "type": F("none", "choice", doc="plot and figures written after the run: dam_break_front (surge "
                  "front vs Martin & Moyce); granular_collapse (DEM pile front and centre of mass vs time); "
                  "tension_test (stress-strain of a gripped structure, E and failure stress); cantilever "
                  "(tip deflection vs F L^3 / (3 E I)); restitution (two particles head-on: restitution and "
                  "contact time vs the spring-dashpot's closed forms)",
                  choices=_reports),
        "column_width": F(None, "float", "m", "dam_break_front: initial column width a", positive=True),
        "structure": F(0, "int", doc="tension_test/cantilever: index of the structure in dem_structures",
                       nonneg=True),
        "grip": F(1, "int", doc="tension_test: index of the moving grip in dem_constraints", nonneg=True),
        "load": F(0, "int", doc="cantilever: index of the tip load in dem_loads", nonneg=True),
        "probe": F(0, "int", doc="elastic_gate: index of the free-end probe in dem_probes", nonneg=True),
        "bed": F(0, "int", doc="packed_bed: index of the bed in dem_particles", nonneg=True),
        "reference_run": F(None, "str", doc="two_phase_dam_break: output folder of the fluid-only dam break to "
                           "compare the front with (relative to the working directory); optional"),
        "monotonic_from": F(0.0, "float", "s", "granular_collapse: time from which the front must not "
                            "retreat (e.g. once a gate has cleared the pile; before that it holds the front)",
                            nonneg=True),
    },
}


# ---------------------------------------------------------------------------------- resolving
def _err(path, value, allowed):
    return SceneError(f"scene key '{path}': got {value!r}; {allowed}.")


def _suggest(key, valid):
    close = difflib.get_close_matches(str(key), list(valid), n=1, cutoff=0.5)
    return f" Did you mean '{close[0]}'?" if close else ""


def _number(path, v, spec, integer=False):
    if isinstance(v, str):
        # PyYAML (YAML 1.1) reads 1e-3 (no dot) as a string: accept what float() accepts
        try:
            v = float(v)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _err(path, v, f"expected {'an integer' if integer else 'a number'}"
                            f"{' or auto' if spec.auto else ''} [{spec.unit}]")
    try:
        float(v)
    except OverflowError:
        raise SceneError(f"scene key '{path}': got an integer of {len(str(abs(v)))} digits; expected a number "
                         f"below 1e308 [{spec.unit}].") from None
    if integer and not float(v).is_integer():
        raise _err(path, v, "expected an integer")
    if not math.isfinite(v) and not (v == math.inf and path.endswith("stop")):
        raise _err(path, v, "expected a finite number")
    if spec.positive and v <= 0:
        raise _err(path, v, f"must be > 0 [{spec.unit}]")
    if spec.nonneg and v < 0:
        raise _err(path, v, f"must be >= 0 [{spec.unit}]")
    return int(v) if integer else float(v)


def _value(path, v, spec, dim):
    if v is None:
        return None
    if spec.auto and v == "auto":
        return "auto"
    k = spec.kind
    if k == "float":
        return _number(path, v, spec)
    if k == "int":
        return _number(path, v, spec, integer=True)
    if k == "str":
        if not isinstance(v, str):
            raise _err(path, v, "expected a string")
        return v
    if k == "bool":
        if not isinstance(v, bool):
            raise _err(path, v, "expected true or false")
        return v
    if k == "choice":
        if v not in spec.choices:
            raise _err(path, v, f"allowed: {', '.join(map(str, spec.choices))}")
        return v
    if k in ("vector", "pair", "bools"):
        n = 2 if k == "pair" else dim
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise _err(path, v, f"expected a list of {n} {'booleans' if k == 'bools' else 'numbers'}")
        if k == "bools":
            if not all(isinstance(e, bool) for e in v):
                raise _err(path, v, "expected booleans")
            return list(v)
        return [_number(f"{path}[{i}]", e, F(0, "float", spec.unit)) for i, e in enumerate(v)]
    if k == "points":
        if not isinstance(v, (list, tuple)) or not v:
            raise _err(path, v, f"expected a non-empty list of points, each a list of {dim} numbers")
        return [_value(f"{path}[{i}]", e, F(0, "vector", spec.unit), dim) for i, e in enumerate(v)]
    if k == "floats":
        if not isinstance(v, (list, tuple)):
            raise _err(path, v, "expected a list of numbers")
        return [_number(f"{path}[{i}]", e, F(0, "float", spec.unit, nonneg=True)) for i, e in enumerate(v)]
    if k == "dofs":
        names = ["x", "y", "z"][:dim] + ["spin"]
        if not isinstance(v, (list, tuple)) or not v or any(e not in names for e in v):
            raise _err(path, v, f"expected a list from {names}")
        return list(v)
    if k == "faces":
        names = [f"{a}{s}" for a in "xyz"[:dim] for s in "-+"]
        if not isinstance(v, (list, tuple)) or any(e not in names for e in v):
            raise _err(path, v, f"expected a list of faces from {names}")
        return list(v)
    raise AssertionError(k)


def _section(path, raw, fields, dim):
    raw = {} if raw is None else raw
    if not isinstance(raw, dict):
        raise _err(path, raw, "expected a mapping of keys")
    for key in raw:
        if key not in fields:
            raise SceneError(f"scene key '{path}{key}' is unknown.{_suggest(key, fields)} "
                             f"Valid keys here: {', '.join(fields)}.")
    out = {}
    for key, spec in fields.items():
        p = f"{path}{key}"
        if isinstance(spec, dict):
            out[key] = _section(p + ".", raw.get(key), spec, dim)
        elif isinstance(spec, Blocks):
            items = raw.get(key, [])
            if not isinstance(items, list):
                raise _err(p, items, "expected a list of blocks")
            out[key] = [_section(f"{p}[{i}].", it, spec.fields, dim) for i, it in enumerate(items)]
        else:
            if key in raw:
                if raw[key] is None and spec.default is not None:
                    if spec.default is REQUIRED:
                        raise SceneError(f"scene key '{p}' is required and got no value: {spec.doc} [{spec.unit}].")
                    raise _err(p, None, f"it needs a value ({spec.kind}, default {spec.default!r}); remove the key "
                                        "to use the default")
                out[key] = _value(p, raw[key], spec, dim)
            elif spec.default is REQUIRED:
                raise SceneError(f"scene key '{p}' is required: {spec.doc} [{spec.unit}].")
            elif spec.kind == "dofs":       # the default holds every axis: keep this dimension's
                out[key] = [d for d in spec.default if d in ["x", "y", "z"][:dim] + ["spin"]]
            else:
                out[key] = list(spec.default) if isinstance(spec.default, list) else spec.default
    return out


def resolve(raw):
    """Check a raw scene mapping (after `extends:`) against SCHEMA; return the full scene."""
    if raw is not None and not isinstance(raw, dict):
        raise SceneError(f"the scene's top level must be a mapping of keys; got {type(raw).__name__}.")
    if not raw:
        raise SceneError("the scene is empty: it needs at least domain, time, sph and one fluid "
                         "block or wall (see docs/scene_reference.md).")
    dim = raw.get("dim", 2)
    if isinstance(dim, bool) or not isinstance(dim, int) or dim not in (2, 3):
        raise _err("dim", dim, "allowed: 2, 3")
    return _section("", raw, SCHEMA, dim)


# ---------------------------------------------------------------------------------- reference
def reference_markdown():
    """The scene reference (docs/scene_reference.md), generated from SCHEMA."""
    lines = ["# Scene reference", "",
             "Generated from `coupler/scene/schema.py` by `sphdem schema`; do not edit by hand.", "",
             "A scene is a YAML file whose keys override these defaults. Unknown keys are errors.", ""]

    def emit(prefix, fields):
        rows = []
        for key, spec in fields.items():
            if isinstance(spec, dict):
                emit(f"{prefix}{key}.", spec)
            elif isinstance(spec, Blocks):
                lines.extend([f"## `{prefix}{key}` (list)", "", spec.doc, ""])
                emit(f"{prefix}{key}[].", spec.fields)
            else:
                d = "required" if spec.default is REQUIRED else repr(spec.default)
                ch = f" One of: {', '.join(map(str, spec.choices))}." if spec.choices else ""
                rows.append(f"| `{prefix}{key}` | {spec.kind} | {spec.unit} | {d} | {spec.doc}.{ch} |")
        if rows:
            lines.extend([f"### `{prefix.rstrip('.') or 'top level'}`", "",
                          "| key | type | units | default | meaning |", "|---|---|---|---|---|", *rows, ""])

    emit("", SCHEMA)
    return "\n".join(lines)
