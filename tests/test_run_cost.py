"""The run-time estimate (coupler/scene/run_cost.py, `sphdem check`): the neighbour count it
scales with, the work each part states, the steps it expects against a real run, the fit of the
stage costs (coupler/studies/stage_costs.py) on data with a known answer, and which table it uses."""
import json
import math
import os

import numpy as np
import pytest

from conftest import case, run_scene
from coupler.run import make_run
from coupler.run.fluid_part import expected_dt
from coupler.scene import run_cost
from coupler.scene.load import load_scene
from coupler.studies import stage_costs


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("h_over_dx", [1.3, 1.6, 2.0])
def test_expected_neighbours_count_the_lattice_inside_the_support(dim, h_over_dx):
    """The row-by-row count against a brute-force count of the square (cubic) lattice's points
    strictly inside the support radius 2h, the particle itself included, and within the
    geometric bounds of a lattice count in a ball."""
    r = 2.0 * h_over_dx
    k = np.arange(-int(r) - 1, int(r) + 2)
    grid = np.stack(np.meshgrid(*([k] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    inside = int(((grid**2).sum(axis=1) < r * r - 1e-9).sum())
    assert run_cost.expected_neighbours(dim, h_over_dx) == inside
    # each point's unit cell lies within half a cell diagonal of the point: the cells of the
    # points inside r cover the ball of radius r - d/2 and lie within the ball of radius r + d/2
    half_diag = math.sqrt(dim) / 2.0
    ball = (lambda q: math.pi * q * q) if dim == 2 else (lambda q: 4.0 / 3.0 * math.pi * q**3)
    assert ball(r - half_diag) <= inside <= ball(r + half_diag)


def _inputs(scene_file, sets=()):
    scene = load_scene(case(scene_file), list(sets))
    run = make_run(scene, os.devnull, quiet=True)
    try:
        return scene, run, run.cost_estimate_inputs()
    finally:
        for p in run.parts:
            p.close()


def test_a_coupled_run_states_the_work_of_each_part():
    """gate_failure_2d: fluid x neighbours, the boundary, every DEM particle coupled, the DEM
    sub-steps of the step the run starts with; the steps are time.end over that step."""
    scene, run, (units, steps, threads) = _inputs("gate_failure_2d.yaml")
    s = run.solver
    cpl = run.part("coupling").step_
    dt = expected_dt(scene, s.cfg)
    n_sub = cpl.n_substeps(dt)
    pairs = run_cost.initial_neighbours(s.fluid.x, s.walls.x, 2.0 * s.cfg.h, s.grid.period)
    assert units["sph_fluid_neighbour_2d"] == pairs
    # a lattice particle inside the water has 20 neighbours (expected_neighbours less itself); the
    # free surface has fewer, the walls add theirs
    assert 0.7 * 20 * s.fluid.n < pairs < 1.2 * 20 * s.fluid.n
    assert units["sph_boundary_2d"] == s.walls.n and units["sph_step"] == 1
    assert units["coupling_structure_solid"] == run.part("dem").n == 161 and units["coupling_free_solid"] == 0
    assert units["dem_particle_substep"] == 161 * n_sub and units["dem_substep"] == n_sub > 1
    assert steps == math.ceil(scene["time"]["end"] / dt - 1e-9)


@pytest.mark.parametrize("scene_file, sets", [
    ("dam_break_2d.yaml", ["sph.dx=0.005715", "domain.min=[-0.04, -0.04]", "domain.max=[0.4972, 0.2]"]),
    ("poiseuille_2d.yaml", []),                # periodic along x
    ("static_tank_2d.yaml", ["probes=[]"])])
def test_the_initial_neighbours_are_the_pairs_the_solver_counts(scene_file, sets):
    """initial_neighbours (a k-d tree over the initial particles) against the solver's own count
    of the same state (momentum_rate's n_pairs, summed into its pair count each step): equal."""
    scene = load_scene(case(scene_file), list(sets) + ["output.progress=false"])
    run = make_run(scene, os.devnull, quiet=True)
    try:
        s = run.solver
        s.evaluate()
        assert run_cost.initial_neighbours(s.fluid.x, s.walls.x, 2.0 * s.cfg.h, s.grid.period) == \
            float(s.fluid.n_pairs.sum())
        # the sampled count (a large scene): half the particles give the whole count within 3%
        whole = run_cost.initial_neighbours(s.fluid.x, s.walls.x, 2.0 * s.cfg.h, s.grid.period)
        part = run_cost.initial_neighbours(s.fluid.x, s.walls.x, 2.0 * s.cfg.h, s.grid.period,
                                           sample=s.fluid.n // 2)
        assert part == pytest.approx(whole, rel=0.03)
    finally:
        for p in run.parts:
            p.close()


def test_a_dem_only_run_states_its_steps_and_steps_on_one_thread():
    """cantilever_2d: particles x steps of the fixed DEM step; fewer than 4000 particles step on
    one thread whatever the run has (coupler/run/steppers.py), and the estimate uses that."""
    scene, run, (units, steps, threads) = _inputs("cantilever_2d.yaml")
    dem = run.part("dem")
    assert units == {"dem_only_particle_step": dem.n, "dem_only_step": 1}
    assert steps == round(scene["time"]["end"] / dem.dt)
    assert run.stepper.threads_for(2) == 1 and run.stepper.threads_for(64) == 1


def test_the_expected_steps_are_those_of_a_real_run(tmp_path):
    """The whole dam break at a/dx = 20 (0.175 s): the estimate's step count, time.end over the
    CFL step at the expected speed, against the steps the adaptive run takes (within 10%: the
    front is slower than 2 sqrt(g H) at first, so the run takes fewer)."""
    from coupler.studies.accuracy import DamBreak
    sets = DamBreak().resolution(20) + ["time.end=0.175", "output.snapshots=[]", "output.every=0.175",
                                        "output.checkpoint_every=0.175"]
    _, _, (_, expected, _) = _inputs("dam_break_2d.yaml", sets)
    run = run_scene(case("dam_break_2d.yaml"), tmp_path, sets)
    actual = run.solver.step_count
    assert 0.9 * expected <= actual <= 1.02 * expected, (actual, expected)


def test_the_fit_recovers_known_stage_costs():
    """Rows made from y = 30 ns x N k + 250 us (relative noise 0 and 1%): the non-negative
    relative least squares returns both coefficients (exactly, then to 2%)."""
    rng = np.random.default_rng(3)
    x = [1e4, 3e4, 1e5, 4e5, 1.5e6]
    for noise, tol in ((0.0, 1e-9), (0.01, 0.02)):
        rows = [(3e-8 * n + 2.5e-4 * (1.0 + noise * rng.standard_normal()), {"sph_fluid_neighbour_2d": n, "sph_step": 1})
                for n in x]
        c = stage_costs.fit(rows)
        assert c["sph_fluid_neighbour_2d"] == pytest.approx(3e-8, rel=tol)
        assert c["sph_step"] == pytest.approx(2.5e-4, rel=max(tol, 10 * noise))


def test_the_coupling_costs_what_a_coupled_step_adds_beyond_its_sph():
    """Synthetic runs with known costs: fluid-only runs (pairs x 25 ns + 130 us per step, the
    boundary 100 ns each) and coupled runs that add free solids x 1 us, structure particles x 0.1 us
    and 60 us per step, of which the coupling's stage timers hold only 60% (the coupled loop's own
    work is timed by none).  fit_costs recovers every cost from measured_groups' samples."""
    cost = {"sph_fluid_neighbour_2d": 25e-9, "sph_step": 130e-6, "sph_boundary_2d": 100e-9,
            "coupling_free_solid": 1e-6, "coupling_structure_solid": 0.1e-6, "coupling_step": 60e-6,
            "dem_particle_substep": 150e-9, "dem_substep": 15e-6}
    samples = {}
    runs = [(2e4, 900, 0, 0), (8e4, 1800, 0, 0), (3e5, 4000, 0, 0),
            (5e4, 1300, 0, 450), (6e4, 1400, 300, 0), (4e4, 1100, 150, 120)]
    for pairs, wall_n, free, structure in runs:
        steps, n_sub, n_dem = 100, 3.0, free + structure
        units = {"sph_fluid_neighbour_2d": pairs, "sph_boundary_2d": wall_n, "sph_step": 1}
        sph = pairs * cost["sph_fluid_neighbour_2d"] + cost["sph_step"]
        bnd = wall_n * cost["sph_boundary_2d"]
        stages = {"sph:boundary": steps * bnd, "sph:momentum": steps * sph}
        wall = sph + bnd
        if n_dem:
            cpl = free * cost["coupling_free_solid"] + structure * cost["coupling_structure_solid"] + cost["coupling_step"]
            dem = n_sub * (n_dem * cost["dem_particle_substep"] + cost["dem_substep"])
            units |= {"coupling_free_solid": free, "coupling_structure_solid": structure, "coupling_step": 1,
                      "dem_particle_substep": n_dem * n_sub, "dem_substep": n_sub}
            stages |= {"coupling:dem": steps * dem, "coupling:locate": steps * 0.6 * cpl}
            wall += cpl + dem
        else:                                   # a fluid-only run names its stages without 'sph:'
            stages = {k.split(":")[1]: v for k, v in stages.items()}
        sm = {"steps": steps, "wall_seconds": steps * wall, "stage_seconds": stages, "fluid_pairs": steps * pairs,
              "dem_sub_steps": steps * n_sub}
        for g, sample in stage_costs.measured_groups(sm, units).items():
            samples.setdefault(g, []).append(sample)
    fitted = stage_costs.fit_costs(samples)
    for unit, value in cost.items():
        assert fitted[unit] == pytest.approx(value, rel=1e-6), unit


def test_the_differenced_run_removes_the_start():
    """Two runs of N and 2N steps with the same one-off start: their difference is N steps at the
    steady rate, and the start is the short run's excess."""
    short = {"steps": 100, "wall_seconds": 0.6 + 100 * 0.01, "dem_sub_steps": 500,
             "stage_seconds": {"coupling:dem": 0.1 + 100 * 0.002, "sph:momentum": 0.5 + 100 * 0.008}}
    long = {"steps": 200, "wall_seconds": 0.6 + 200 * 0.01, "dem_sub_steps": 1000,
            "stage_seconds": {"coupling:dem": 0.1 + 200 * 0.002, "sph:momentum": 0.5 + 200 * 0.008}}
    d = stage_costs.difference(long, short)
    assert d["steps"] == 100 and d["dem_sub_steps"] == 500
    assert d["wall_seconds"] == pytest.approx(1.0) and d["stage_seconds"]["coupling:dem"] == pytest.approx(0.2)


def test_this_machines_table_wins_and_a_bad_one_is_ignored(tmp_path, monkeypatch):
    """$XDG_CACHE_HOME/sphdem/stage_costs.json, when it is a table, is used and named; a file that
    is not a table falls back to the shipped table, which names its machine."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = run_cost.machine_file()
    os.makedirs(os.path.dirname(path))
    own = {"machine": "here", "measured": "2026-12-21", "start_seconds": {"1": 0.5},
           "seconds_per_unit": {"1": {u: 1e-9 for u in run_cost.UNITS}}}
    with open(path, "w") as fh:
        json.dump(own, fh)
    table, source = run_cost.load_table()
    assert "this machine" in source and table["seconds_per_unit"][1]["sph_step"] == 1e-9
    assert run_cost.estimate({"sph_step": 1, "dem_substep": 4}, 1000, 8, table) == \
        pytest.approx({"SPH": 1e-6, "DEM": 4e-6, "start": 0.5})
    with open(path, "w") as fh:
        fh.write("{not json")
    table, source = run_cost.load_table()
    shipped = run_cost.read_table(run_cost.SHIPPED)
    assert table == shipped and shipped["machine"] in source and "bench costs" in source


def test_the_shipped_table_estimates_every_case():
    """Every unit has a cost at 1 and 2 threads, and every case of cases/ gets a finite positive
    estimate from the shipped table."""
    table = run_cost.read_table(run_cost.SHIPPED)
    assert sorted(table["seconds_per_unit"]) == [1, 2]
    for name in sorted(os.listdir(os.path.dirname(case("x")))):
        if not name.endswith(".yaml"):
            continue
        _, _, (units, steps, threads) = _inputs(name)
        total = sum(run_cost.estimate(units, steps, threads, table).values())
        assert math.isfinite(total) and total > 0.0, name


def test_the_machine_table_is_the_median_of_its_calibrations(tmp_path):
    """Calibrations of one machine accumulate (the last HISTORY), and each unit's cost is their
    median; a table of another machine, or an older table without a history, starts it afresh or
    counts as one calibration."""
    def cal(scale, when):
        return {"measured": when, "seconds_per_unit": {"1": {u: scale * 1e-8 for u in run_cost.UNITS}},
                "start_seconds": {"1": scale * 0.1}}
    path = tmp_path / "stage_costs.json"
    history = [cal(1.0, "a"), cal(3.0, "b"), cal(2.0, "c")]
    path.write_text(json.dumps({"machine": "m", "calibrations": history} | stage_costs.combine(history)))
    got = stage_costs.earlier_calibrations(str(path), "m")
    assert [h["measured"] for h in got] == ["a", "b", "c"]
    assert stage_costs.earlier_calibrations(str(path), "another") == []
    table = stage_costs.combine(got + [cal(10.0, "d")])
    assert table["seconds_per_unit"]["1"]["sph_step"] == pytest.approx(2.5e-8)    # median of 1, 2, 3, 10
    assert table["start_seconds"]["1"] == pytest.approx(0.25)
    path.write_text(json.dumps({"machine": "m", "measured": "old"} | stage_costs.combine([cal(4.0, "old")])))
    assert [h["measured"] for h in stage_costs.earlier_calibrations(str(path), "m")] == ["old"]
