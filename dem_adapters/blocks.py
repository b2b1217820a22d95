"""What the engine adapters other than the reference derive alike from a scene's DEM section
(coupler/scene/dem.py): what of it they refuse, a particle's mass, and the stable step of an
engine that cannot say which contacts its particles have."""
import math

import numpy as np

from dem_adapters.base import DEMInputError
from dem_adapters.lattice import in_box


def refuse_for_engine(section, engine, motions, no_bonds, holds=False, loads=False):
    """DEMInputError naming the first scene key engine `engine` cannot run: bonded structures
    (`no_bonds` says why; None: the engine has them), a wall motion not in `motions`, unless the
    engine `holds` particles dem_constraints and held particles, and unless it takes `loads`
    dem_loads."""
    if section.get("bonded_blocks") and no_bonds is not None:
        raise DEMInputError(f"scene key 'dem_structures': {no_bonds}; run bonded structures on the reference "
                            "engine (dem: {engine: reference}).")
    for key in [k for k, ok in (("constraints", holds), ("loads", loads)) if not ok]:
        if section.get(key):
            raise DEMInputError(f"scene key 'dem_{key}': not supported on the {engine} engine yet; allowed there: "
                                f"free particles and walls (motions: {', '.join(motions)}).")
    for k, blk in enumerate(section.get("particles", [])):
        if not holds and blk.get("fixed") is not None and np.any(blk["fixed"]):
            raise DEMInputError(f"scene key 'dem_particles[{k}].fixed': held particles are not supported on the "
                                f"{engine} engine yet.")
    for w in section.get("walls", []):
        m = (w.get("motion") or {"type": "fixed"})["type"]
        if m not in motions:
            raise DEMInputError(f"scene key 'dem_walls.{w['name']}.motion.type': got '{m}'; the {engine} engine "
                                f"moves walls with: {', '.join(motions)}.")


def particle_mass(dim, radius, density):
    """Mass of one particle [kg] (2D: a disc of unit thickness, kg/m)."""
    return density * (math.pi * radius ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * radius ** 3)


def close_packed_dt(dim, blocks, inertia_factor):
    """2/ω_max with ω² bounded by Gershgorin as for a close-packed particle (6 contacts in 2D, 12
    in 3D) at its own (wall) stiffness, k_n and k_s through the contact lever (1/m + r²/I), with
    I = inertia_factor m r² [s].  The reference engine bounds the contacts it has instead."""
    contacts = 6 if dim == 2 else 12
    lim = math.inf
    for b in blocks:
        m = particle_mass(dim, b["radius"], b["density"])
        inertia = inertia_factor * m * b["radius"] ** 2
        omega2 = 2.0 * contacts * max(b["kn"] / m, b["ks"] * (1.0 / m + b["radius"] ** 2 / inertia))
        lim = min(lim, 2.0 / math.sqrt(omega2))
    return lim


FIX_BITS = {"x": 1, "y": 2, "z": 4, "spin": 8}      # the reference engine's kinematic bits


def constraint_holds(constraints, x):
    """(bits (N,) int8, velocity (N, dim)) that the `constraints` boxes give the particles at
    centres x: each box adds its `fix` components (bits 1 x, 2 y, 4 z velocity, 8 spin) to the
    particles whose centre lies inside [min, max], held at its `velocity` (default 0; a later
    box overrides an earlier one).  `velocity` is NaN where no box prescribes one."""
    dim = x.shape[1]
    bits = np.zeros(x.shape[0], dtype=np.int8)
    vel = np.full(x.shape, np.nan)
    for c in constraints:
        inside = in_box(x, c["min"], c["max"])
        v = np.zeros(dim) if c.get("velocity") is None else np.asarray(c["velocity"], float)
        for d, name in enumerate("xyz"[:dim]):
            if name in c["fix"]:
                bits[inside] |= FIX_BITS[name]
                vel[inside, d] = v[d]
        if "spin" in c["fix"]:
            bits[inside] |= FIX_BITS["spin"]
    return bits, vel
