"""A scene's run time before it runs (`sphdem check`, the setup lines of `sphdem run`), from the
measured cost of each stage of the parts the scene runs.

Every part of a run states its work per loop step in cost units (Part.cost_units):

  sph_fluid_neighbour_2d the fluid particles' neighbours inside the kernel support 2h, fluid and
  sph_fluid_neighbour_3d wall, counted on the initial particles (initial_neighbours; what the
                         solver's pair count counts each step): neighbour search,
                         continuity, momentum, EOS, integration and the loop's own work per step
                         (checks, series rows); apart for 2D and 3D (the cell stencil differs)
  sph_boundary_2d        boundary particles (their pressure and velocity, sph:boundary)
  sph_boundary_3d
  sph_step               one SPH step's fixed cost (Python and driver calls)
  coupling_free_solid    free solids coupled to the fluid (locating, voidage, drag, buoyancy,
                         lubrication, spreading the reaction)
  coupling_structure_solid  structure particles in the fluid (their placement as a moving wall
                         and the fluid's force on them, sph:structure_forces)
  coupling_step          one coupling step's fixed cost
  dem_particle_substep   DEM particles x DEM sub-steps in a coupled step
  dem_substep            one DEM sub-step's fixed cost
  dem_only_particle_step DEM particles x steps of a DEM-only run
  dem_only_step          one step's fixed cost in a DEM-only run (the steps run in batches)

A stage-cost table gives the seconds per unit at each thread count measured: run time = steps x
sum over units of count x cost + the start (the first steps' one-off work: loading the compiled
code from the cache; `start_seconds`).  `sphdem bench costs` measures the table on the machine it runs
on (coupler/studies/stage_costs.py) and writes it to <user cache>/sphdem/stage_costs.json; without
one, the table shipped beside this module (measured on the project's 2-core reference machine,
named in it) is used, and the estimate says so.  A thread count the table does not hold uses the
nearest one below it (the estimate is then an upper bound).

What the estimate leaves out: output (frames, checkpoints, series rows; a few percent at the
cases' rates), probes, the compile on a cold cache (`setup_seconds` in summary.json), and any
change of the time step or of the neighbour count as the flow develops (the cases' runs count
within 5% of their initial pairs per step, benchmarks/results/run_time_estimate.md;
summary.json's `fluid_pairs` is what a run counted).
"""
import json
import math
import os

UNITS = ("sph_fluid_neighbour_2d", "sph_fluid_neighbour_3d", "sph_boundary_2d", "sph_boundary_3d", "sph_step",
         "coupling_free_solid", "coupling_structure_solid", "coupling_step",
         "dem_particle_substep", "dem_substep", "dem_only_particle_step", "dem_only_step")
SHIPPED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "stage_costs.json")
FILE_NAME = "stage_costs.json"


def expected_neighbours(dim, h_over_dx):
    """Points of the square (cubic) lattice of spacing dx strictly inside the kernel support 2h
    around one of them, the point itself included: the neighbours of a fluid particle on the
    initial lattice (21 in 2D and 81 in 3D at h/dx = 1.3; the continuum values pi (2h/dx)^2 and
    4/3 pi (2h/dx)^3 are 1% and 9% off at that radius)."""
    r2 = (2.0 * h_over_dx) ** 2
    m = int(math.floor(2.0 * h_over_dx))

    def row(rest):                     # lattice points on a line inside a radius^2 of `rest`
        return 2 * int(math.floor(math.sqrt(rest) - 1e-12)) + 1 if rest > 0 else 0
    if dim == 2:
        return sum(row(r2 - i * i) for i in range(-m, m + 1))
    return sum(row(r2 - i * i - j * j) for i in range(-m, m + 1) for j in range(-m, m + 1))


def initial_neighbours(xf, xw, radius, period, sample=50_000, seed=0):
    """Sum over the fluid particles xf [m] of their neighbours closer than `radius` [m] (the kernel
    support 2h), among the other fluid particles and the wall particles xw: the count the solver
    adds to its pair count each step (sph/solver.py, momentum_rate's n_pairs), here on the given
    positions.  period[d] > 0 [m] makes axis d periodic.  Above `sample` fluid particles the
    count is taken over a fixed random sample of them and scaled (a tree over all of them is
    still built).  A surface, a thin layer or a corner has fewer neighbours than the lattice
    inside (expected_neighbours); a wall adds its own."""
    import numpy as np
    from scipy.spatial import cKDTree
    xf = np.asarray(xf, dtype=float)
    xw = np.asarray(xw, dtype=float).reshape(-1, xf.shape[1])
    if xf.shape[0] == 0:
        return 0.0
    dim = xf.shape[1]
    both = np.vstack([xf, xw])
    lo = both.min(axis=0)
    box = np.empty(dim)
    for d in range(dim):
        p = float(period[d]) if d < len(period) else 0.0
        # a periodic axis wraps at its period; any other gets a box wider than the points plus
        # the radius, so that no pair forms across its wrap
        box[d] = p if p > 0.0 else float(both[:, d].max() - lo[d]) + 3.0 * radius + 1.0
    wrap = lambda x: np.mod(x - lo, box)  # noqa: E731
    r = radius * (1.0 - 1e-12)            # the solver's test is r < 2h
    queries = wrap(xf)
    scale = 1.0
    if xf.shape[0] > sample:
        pick = np.random.default_rng(seed).choice(xf.shape[0], sample, replace=False)
        scale = xf.shape[0] / sample
        queries = queries[pick]
    fluid = cKDTree(wrap(xf), boxsize=box).query_ball_point(queries, r, return_length=True)
    count = float(np.sum(fluid) - queries.shape[0])          # each particle finds itself
    if xw.shape[0]:
        count += float(np.sum(cKDTree(wrap(xw), boxsize=box).query_ball_point(queries, r, return_length=True)))
    return count * scale


def machine_file():
    from sph.jit import user_cache_root
    return os.path.join(user_cache_root(), FILE_NAME)


def read_table(path):
    """The table at path, or None when it is missing or not a stage-cost table."""
    try:
        with open(path) as fh:
            table = json.load(fh)
    except (OSError, ValueError):
        return None
    costs = table.get("seconds_per_unit") if isinstance(table, dict) else None
    if not isinstance(costs, dict) or not costs:
        return None
    try:
        table["seconds_per_unit"] = {int(k): {u: float(v.get(u, 0.0)) for u in UNITS} for k, v in costs.items()}
        table["start_seconds"] = {int(k): float(v) for k, v in table.get("start_seconds", {}).items()}
    except (TypeError, ValueError, AttributeError):
        return None
    return table


def load_table():
    """(table, where it came from): this machine's measured table, else the shipped one."""
    own = read_table(machine_file())
    if own is not None:
        return own, f"stage costs measured on this machine ({own.get('measured', '?')})"
    shipped = read_table(SHIPPED)
    if shipped is None:
        return None, "no stage-cost table"
    return shipped, (f"stage costs of {shipped.get('machine', 'the reference machine')} ({shipped.get('measured', '?')}); "
                     "`sphdem bench costs` measures this machine's")


def costs_at(table, threads):
    """(seconds per unit, thread count used) for a run on `threads` threads."""
    have = sorted(table["seconds_per_unit"])
    below = [t for t in have if t <= threads]
    used = below[-1] if below else have[0]
    return table["seconds_per_unit"][used], used


def estimate(units, steps, threads, table):
    """{'SPH' | 'coupling' | 'DEM' | 'start': seconds} of a run of `steps` steps with `units`
    (unit -> count per step) on `threads` threads."""
    costs, used = costs_at(table, threads)
    out = {}
    for unit, count in units.items():
        g = unit_group(unit)
        out[g] = out.get(g, 0.0) + steps * count * costs[unit]
    out["start"] = table["start_seconds"].get(used, 0.0)
    return out


def unit_group(unit):
    """'SPH', 'coupling' or 'DEM': the part of the run a unit belongs to."""
    if unit.startswith("sph_"):
        return "SPH"
    if unit.startswith("coupling_"):
        return "coupling"
    return "DEM"


def describe(units, steps, threads, table=None, source=None):
    """The setup line: the estimate, its parts and where the stage costs came from."""
    if table is None:
        table, source = load_table()
    if table is None:
        return f"  estimated run time: unknown ({source})"
    _, used = costs_at(table, threads)
    groups = estimate(units, steps, threads, table)
    total = sum(groups.values())
    parts = ", ".join(f"{g} {v:.3g} s" for g, v in groups.items())
    note = "" if used == threads else f" (costs at {used} thread{'s' if used > 1 else ''})"
    return (f"  estimated run time ~ {_seconds(total)} on {threads} thread{'s' if threads > 1 else ''}{note}: {parts}; "
            f"{source}")


def _seconds(s):
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    return f"{s / 3600:.3g} h"
