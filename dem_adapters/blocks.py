"""What every engine adapter derives alike from the particle blocks of a scene's DEM section
(coupler/scene/dem.py): a particle's mass, and the stable step of an engine that cannot say
which contacts its particles have."""
import math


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
