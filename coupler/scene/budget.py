"""The size of a scene before anything is allocated: particle counts from the block boxes, the
memory they need, and the number of steps to time.end.  A scene that cannot fit this machine, or
that would take more than MAX_STEPS steps, is refused with the numbers (`check_budget`).

Bytes per particle are upper bounds of what the solver holds (measured RSS: 218 B per fluid
particle in 2D, docs/validation.md), with room for the cell lists and the output buffers.
"""
import math
import os

from coupler.scene.schema import SceneError

BYTES_PER_FLUID = 400          # [B] fluid particle (arrays, cell list, frame buffers)
BYTES_PER_BOUNDARY = 300       # [B] boundary particle
BYTES_PER_DEM = 2000           # [B] DEM particle (contact and bond slots)
MAX_PARTICLES = 2**31 - 1      # int32 ids and cell indices
MAX_STEPS = 1e9                # more steps than any run of this code can finish


def _box_count(lo, hi, dx):
    """Lattice points of spacing dx in the box (as geometry.lattice_axes places them), as a float
    (a huge count stays representable: inf at worst)."""
    n = 1.0
    for l, h in zip(lo, hi):
        n *= max(0.0, math.floor(min((h - l) / dx + 1e-9, 1e300)))
    return n


def fluid_count(scene):
    dx = scene["sph"]["dx"]
    return sum(_box_count(b["min"], b["max"], dx) for b in scene["fluid_blocks"]) if dx else 0


def wall_count(scene):
    """Boundary particles: a tank's outer box less its wetted interior, a slab's box."""
    from coupler.scene.derived import wall_layers
    from sph.geometry import tank_outer_box
    dx = scene["sph"]["dx"]
    if not dx:
        return 0
    n = 0
    for w in scene["walls"]:
        if w["type"] == "slab":
            n += _box_count(w["min"], w["max"], dx)
            continue
        olo, ohi = tank_outer_box(w["min"], w["max"], min(wall_layers(scene, w) * dx, 1e300), tuple(w["open"]))
        n += max(0.0, _box_count(olo, ohi, dx) - _box_count(w["min"], w["max"], dx))
    return n


def dem_count(scene):
    """DEM particles: touching discs/spheres filling each box (hex or square; list: as given)."""
    dim = scene["dim"]
    n = 0
    for b in list(scene["dem_particles"]) + list(scene["dem_structures"]):
        if b.get("arrangement") == "list":
            n += len(b["positions"] or [])
            continue
        if b.get("min") is None or b.get("max") is None:
            continue
        n += _box_count(b["min"], b["max"], 2.0 * b["radius"]) * (2 if dim == 2 else 4)  # hex packs denser
    return n


def machine_memory():
    """Physical memory of this machine [B] (MemTotal), or None where it cannot be read."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def estimate(scene):
    """{'fluid', 'boundary', 'dem': counts, 'bytes': memory estimate [B]}."""
    nf, nw, nd = fluid_count(scene), wall_count(scene), dem_count(scene)
    return {"fluid": nf, "boundary": nw, "dem": nd,
            "bytes": nf * BYTES_PER_FLUID + nw * BYTES_PER_BOUNDARY + nd * BYTES_PER_DEM}


def _gib(b):
    return f"{b / 2**30:.3g} GiB"


def check_budget(scene, memory=None):
    """Refuse a scene whose particles cannot fit this machine's memory (or int32 indices), or whose
    run would take more than MAX_STEPS steps at its initial stable step."""
    est = estimate(scene)
    total = est["fluid"] + est["boundary"] + est["dem"]
    if total > MAX_PARTICLES:
        raise SceneError(f"scene key 'sph.dx' = {scene['sph']['dx']}: the scene would hold {total:.3g} particles "
                         f"(fluid {est['fluid']:.3g}, boundary {est['boundary']:.3g}, DEM {est['dem']:.3g}); at most "
                         f"{MAX_PARTICLES} fit the solver's indices. Use a larger spacing or smaller blocks.")
    memory = machine_memory() if memory is None else memory
    if memory and est["bytes"] > 0.8 * memory:
        key = "sph.dx" if est["fluid"] + est["boundary"] >= est["dem"] else "dem_particles / dem_structures radius"
        raise SceneError(f"scene key '{key}': the scene would hold {est['fluid']:.4g} fluid, {est['boundary']:.4g} "
                         f"boundary and {est['dem']:.4g} DEM particles, needing about {_gib(est['bytes'])}; this machine has "
                         f"{_gib(memory)} (at most 80% usable). Use a larger spacing or smaller blocks.")
    if scene["fluid_blocks"] and scene["sph"]["dx"]:
        steps = expected_steps(scene)
        if steps > MAX_STEPS:
            raise SceneError(f"scene key 'time.end' = {scene['time']['end']:g} s: at the initial stable step the run "
                             f"needs about {steps:.3g} steps (more than {MAX_STEPS:.0e}); check time.end, gravity and "
                             "the fluid's speeds.")
    return est


def expected_steps(scene):
    """time.end over the initial stable (or fixed) step of the fluid."""
    import numpy as np

    from coupler.scene.derived import expected_velocity, gravity, sph_h, sound_speed
    from sph.terms import dt_limits
    t = scene["time"]
    if t["dt"] != "auto":
        return t["end"] / t["dt"]
    try:
        c = sound_speed(scene)
    except SceneError:
        return 0.0                     # no speed estimate: the run's own checks apply
    g = float(np.linalg.norm(gravity(scene)))
    lim = dt_limits(sph_h(scene), c, expected_velocity(scene),
                    scene["fluid"]["viscosity"] / scene["fluid"]["density"], g, t["cfl"], t["viscous_factor"],
                    t["force_factor"])
    dt = min(lim.values())
    return t["end"] / dt if dt > 0 else math.inf
