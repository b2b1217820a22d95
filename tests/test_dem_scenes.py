"""Pure DEM scenes through `sphdem run` (coupler/run: the loop with a DEM part): the paper's dry collapse, the
bonded tension block and the impact as cases, their output (frames with bonds as line cells,
series, break log, snapshots), bit-for-bit resume, clear errors and a diagnosed failure."""
import json
import math
import os

import h5py
import numpy as np
import pytest

from conftest import CASES
from coupler.cli import main, make_run
from coupler.reports.dem import read_series
from coupler.scene.load import load_scene
from coupler.scene.schema import SceneError
from sph.stability import InstabilityError


def run_case(name, out, overrides=()):
    scene = load_scene(os.path.join(CASES, name), list(overrides) + ["output.progress=false"])
    run = make_run(scene, str(out), quiet=True)
    return run, run.execute()


def test_dem_scene_does_no_sph_work(tmp_path, monkeypatch):
    """A DEM-only scene never builds the fluid solver."""
    import sph.solver

    def refuse(*a, **k):
        raise AssertionError("the SPH solver was built for a DEM-only scene")
    # the run module first: imported here for the first time (a worker that starts with this
    # test), it must bind the real class, or the patch would record `refuse` as the value to restore
    monkeypatch.setattr("coupler.run.fluid_part.FluidSolver", refuse)
    monkeypatch.setattr(sph.solver, "FluidSolver", refuse)
    run, summary = run_case("impact_2d.yaml", tmp_path, ["time.end=0.0005"])
    assert summary["status"] == "completed" and summary["steps"] > 0


def test_dry_collapse_runs_to_half_a_second_and_the_front_advances(tmp_path):
    """PAPER.md §7 dry dam break (33 aluminium discs, 6-5-6-5-6-5): runs to 0.5 s; the stack
    collapses (centre of mass falls, the front moves out by many diameters) and, once the plate
    has cleared the stack (0.053 s; before, it holds the front), the front never retreats by more
    than 0.1% of a radius; after the plate has cleared the stack (t > 0.08 s)
    the total mechanical energy only decreases (damping and friction dissipate).  Snapshots at
    0, 0.1, 0.3, 0.5 s and the centre-of-mass CSV are written."""
    run, summary = run_case("dry_collapse_2d.yaml", tmp_path)
    assert summary["status"] == "completed" and summary["time"] == pytest.approx(0.5, abs=1e-12)
    rep = summary["report"]
    r = 0.005
    assert rep["monotonic_from_s"] == 0.06 and rep["front_monotonic"] and rep["largest_front_retreat_m"] <= 1e-3 * r
    assert rep["runout_m"] > 10 * r
    assert rep["com_drop_m"] > 0.2 * 0.0263
    for t in ("0.000", "0.100", "0.300", "0.500"):
        assert os.path.getsize(tmp_path / "snapshots" / f"snapshot_{t}s.png") > 10_000
    com = np.loadtxt(tmp_path / "centre_of_mass.csv", delimiter=",", comments="#", skiprows=2)
    assert com[0, 0] == 0.0 and com[-1, 0] == pytest.approx(0.5)
    s = read_series(tmp_path)
    mass = 33 * 2700 * math.pi * r**2
    energy = s["kinetic_energy_J"] + mass * 9.81 * s["com_y_m"]
    late = s["time_s"] > 0.08
    rise = np.diff(energy[late])
    assert rise.max() <= 1e-6 * energy[0], f"energy rose by {rise.max():.3g} J"
    assert energy[-1] < energy[late][0]


@pytest.mark.parametrize("name, sets", [("dry_collapse_2d.yaml", []),
                                        ("cantilever_2d.yaml", ["dem_loads[0].start=0.0002", "dem_loads[0].ramp=0.0005"])])
def test_a_batch_of_dem_steps_equals_single_steps_to_the_bit(name, sets):
    """The reference engine runs a DEM-only batch (advance_steps) in its compiled step loop: 4000
    steps end in the same state, to the last bit, as 4000 calls of advance(h, 1) — the dry
    collapse (the stack under gravity as the plate starts to lift, a re-sort every 100 steps) and
    the cantilever
    with its tip load starting and ramping inside the batch (placed per step until it is
    constant).  A step above the critical one is refused before it begins."""
    from coupler.scene.dem import build_dem_section
    from dem_adapters import registry
    from dem_adapters.base import DEMInputError
    sec = build_dem_section(load_scene(os.path.join(CASES, name), sets))
    states = []
    for batch in (True, False):
        a = registry.create("reference")
        a.initialize(sec)
        h = 0.5 * a.critical_dt()
        if batch:
            assert 4000 * h > 0.0007            # past the end of the load's ramp
            a.advance_steps(h, 4000)
            assert a.steps_done == 4000
        else:
            for _ in range(4000):
                a.advance(h, 1)
        states.append(a.checkpoint())
        if batch:
            with pytest.raises(DEMInputError):
                a.advance_steps(3.0 * a.critical_dt(), 10)
            assert a.steps_done == 0
    assert states[0]["step_count"] == states[1]["step_count"] == 4000
    for key, val in states[0].items():
        np.testing.assert_array_equal(val, states[1][key], err_msg=key)
    if sets:
        assert np.abs(states[0]["f_applied"]).sum() > 0.0


def test_tension_block_case(tmp_path):
    """The grip-loaded block has the input modulus within 3% and fails in tension only; the
    first bonds break next to the moving grip (a stress concentration: the peak load is below
    the uniform-strain lattice prediction, docs/validation.md), and every break is logged once."""
    run, summary = run_case("tension_block_2d.yaml", tmp_path)
    rep = summary["report"]
    assert rep["E_ratio"] == pytest.approx(1.0, abs=0.03)
    assert rep["breaks_tension"] > 0 and rep["breaks_shear"] == 0
    assert summary["bond_breaks"] == {"tension": rep["breaks_tension"], "shear": 0}
    rows = np.genfromtxt(tmp_path / "breaks.csv", delimiter=",", comments="#", skip_header=2, dtype=None,
                         encoding=None)
    assert len(rows) == rep["breaks_tension"]
    assert len({(a, b) for _, a, b, *_ in rows}) == len(rows)
    assert all(sig >= 1.0e5 for *_, sig, _ in rows)
    x0 = h5py.File(tmp_path / "frames" / "frame_00000.h5", "r")["dem/x"][()]
    first = rows[0]
    assert x0[first[1], 0] > 0.07 and x0[first[2], 0] > 0.07


def test_impact_case_output_and_momentum(tmp_path):
    """The impact case: momentum (no gravity, walls or supports) constant to round-off in every
    series row; breaks in both modes; frames hold the particles sorted by id and the intact
    bonds as line cells (initial bonds minus the breaks so far), listed in the XDMF."""
    run, summary = run_case("impact_2d.yaml", tmp_path)
    s = read_series(tmp_path)
    p = np.stack([s["momentum_x_Ns"], s["momentum_y_Ns"]], axis=1)
    scale = 2 * 1000.0 * math.pi * 0.002**2 * 1.0
    assert np.abs(p - p[0]).max() <= 1e-12 * scale
    assert summary["bond_breaks"]["tension"] > 0 and summary["bond_breaks"]["shear"] > 0
    n_breaks = sum(summary["bond_breaks"].values())
    frames = sorted(os.listdir(tmp_path / "frames"))
    with h5py.File(tmp_path / "frames" / frames[0], "r") as f0, h5py.File(tmp_path / "frames" / frames[-1], "r") as f1:
        assert np.array_equal(f0["dem/id"][()], np.arange(f0["dem/id"].shape[0]))
        b0, b1 = f0["bonds/pairs"].shape[0], f1["bonds/pairs"].shape[0]
        assert b0 - b1 == n_breaks
        assert set(np.unique(f1["dem/kind"][()])) == {2, 3}
        v1 = f1["dem/velocity"][()]
        striker = np.flatnonzero(f1["dem/kind"][()] == 2)
        assert striker.tolist() == [0]                    # free particles come first
        assert v1[0, 0] < 0.0                             # rebounded
    xdmf = (tmp_path / "impact_2d.xdmf").read_text()
    assert 'TopologyType="Polyline"' in xdmf and "/bonds/pairs" in xdmf


def test_resume_is_bit_for_bit(tmp_path):
    """Resume a copy of the finished impact run from its mid-run checkpoint (t = 0.005 s: contact
    shear springs, bonds and breaks in flight) with `sphdem resume`: the CSV rows written after
    the checkpoint are cut and redone, and the final frame, dem_series.csv and breaks.csv equal
    the uninterrupted run's exactly."""
    import shutil
    full, copy = tmp_path / "full", tmp_path / "copy"
    run_case("impact_2d.yaml", full)
    shutil.copytree(full, copy)
    mid = sorted((copy / "checkpoints").glob("checkpoint_*.h5"))[1]
    with h5py.File(mid, "r") as f:
        assert 0.0 < json.loads(f.attrs["scalars"])["t"] < 0.01
    assert main(["resume", str(mid), "--quiet"]) == 0
    last = sorted(os.listdir(full / "frames"))[-1]
    with h5py.File(full / "frames" / last, "r") as a, h5py.File(copy / "frames" / last, "r") as b:
        for key in ("dem/x", "dem/velocity", "dem/angular_velocity", "dem/force", "bonds/pairs", "bonds/sigma"):
            assert np.array_equal(a[key][()], b[key][()]), key
    for name in ("breaks.csv", "dem_series.csv"):
        assert (full / name).read_text() == (copy / name).read_text(), name


@pytest.mark.parametrize("overrides, must_contain", [
    (["dem_particles[0].radius=0"], ["dem_particles[0].radius", "> 0"]),
    (["dem.dt=1.0e-3"], ["dem.dt", "critical step"]),
    (["dem_walls[0].type=plane"], ["dem_walls[0].type", "3D"]),
    (["dem_particles[0].positions=[[0.01, 0.01], [0.012, 0.01]]", "dem_particles[0].arrangement=list"],
     ["overlap", "particles 0 and 1"]),
    (["dem_particles[0].kn=auto"], ["dem_particles[0].kn", "youngs_modulus"]),
    (["dem_particles[0].damping_normal=1.5"], ["dem_particles[0].damping_normal", "beta < 1"]),
    (["dem_walls[0].motion={type: linear}"], ["dem_walls[0].motion.velocity", "required"]),
    (["dem_constraints=[{min: [0, 0], max: [0.1, 0.006], fix: [y], velocity: [0.1, 0.0]}]"],
     ["dem_constraints[0].velocity", "axis x", "not held"]),
    (["dem_loads=[{min: [0, 0], max: [0.1, 0.1], force: [0, -1], start: 0.5}]"], ["dem_loads[0].start", "never"]),
])
def test_bad_dem_scene_is_a_clear_error(tmp_path, overrides, must_contain):
    base = tmp_path / "s.yaml"
    base.write_text("name: s\ndim: 2\ndomain: {min: [0, 0], max: [0.1, 0.1]}\ntime: {end: 0.01}\n"
                    "dem_particles: [{name: p, arrangement: hex, min: [0, 0], max: [0.02, 0.02], radius: 0.005, "
                    "density: 2700, kn: 1.0e6}]\ndem_walls: [{name: floor, type: segment, start: [0, 0], "
                    "end: [0.1, 0]}]\n")
    with pytest.raises(SceneError) as exc:
        make_run(load_scene(str(base), overrides), str(tmp_path / "out"), quiet=True)
    msg = str(exc.value)
    for text in must_contain:
        assert text in msg, f"{text!r} not in: {msg}"
    assert len(msg) < 600


def test_structure_poisson_beyond_the_lattice_names_the_key(tmp_path):
    with pytest.raises(SceneError, match=r"dem_structures\[0\]\.poisson.*1/3"):
        make_run(load_scene(os.path.join(CASES, "impact_2d.yaml"), ["dem_structures[0].poisson=0.45"]),
                 str(tmp_path), quiet=True)


def test_dem_jitter_moves_each_free_particle_within_its_bound_and_only_them():
    """perturbation.dem_jitter: each free DEM particle moves by at most dem_jitter x its radius per
    axis, every one moves, a different seed moves them differently, the fluid is not moved by it;
    0 (the default) moves nothing.  Structures are built by the engine from their box: untouched."""
    from coupler.scene.dem import build_dem_section
    from coupler.scene.load import build_fluid_problem
    path = os.path.join(CASES, "fpsi_failure_2d.yaml")
    base = build_dem_section(load_scene(path))
    sets = ["perturbation.dem_jitter=1e-6"]
    a = build_dem_section(load_scene(path, sets + ["perturbation.seed=1"]))
    b = build_dem_section(load_scene(path, sets + ["perturbation.seed=2"]))
    assert base["particles"], "the case has free beads"
    for p0, pa, pb in zip(base["particles"], a["particles"], b["particles"]):
        da, db = pa["x"] - p0["x"], pb["x"] - p0["x"]
        assert np.abs(da).max() <= 1e-6 * p0["radius"] and np.all(np.abs(da) > 0)
        assert not np.array_equal(da, db)
    assert a["bonded_blocks"] == base["bonded_blocks"]
    again = build_dem_section(load_scene(path))
    for p0, p1 in zip(base["particles"], again["particles"]):
        np.testing.assert_array_equal(p0["x"], p1["x"])
    np.testing.assert_array_equal(build_fluid_problem(load_scene(path))[1], build_fluid_problem(load_scene(path, sets))[1])


def test_a_box_without_particles_is_an_error(tmp_path):
    with pytest.raises(SceneError, match=r"dem_constraints\[1\]' \(moving_grip\).*no DEM"):
        make_run(load_scene(os.path.join(CASES, "tension_block_2d.yaml"),
                            ["dem_constraints[1].min=[0.09, 0.0]", "dem_constraints[1].max=[0.1, 0.02]"]),
                 str(tmp_path), quiet=True)


def test_unstable_run_stops_with_a_diagnosis_and_keeps_output(tmp_path):
    """Two soft discs driven into each other at 5 m/s overlap beyond dem.overlap_limit: the run
    stops naming both particles and the limit, writes failure.json and a frame of the failed
    state, and keeps the frames and checkpoint written before."""
    p = tmp_path / "s.yaml"
    p.write_text("name: soft\ndim: 2\ngravity: [0, 0]\ndomain: {min: [0, 0], max: [0.1, 0.1]}\ntime: {end: 0.02}\n"
                 "dem: {overlap_limit: 0.3, dt: 1.0e-4}\n"
                 "dem_particles:\n"
                 "  - {name: a, arrangement: list, positions: [[0.03, 0.05]], radius: 0.005, density: 1000, "
                 "kn: 20.0, velocity: [5.0, 0.0]}\n"
                 "  - {name: b, arrangement: list, positions: [[0.07, 0.05]], radius: 0.005, density: 1000, "
                 "kn: 20.0, velocity: [-5.0, 0.0]}\n"
                 "output: {every: 0.001}\n")
    run = make_run(load_scene(str(p), ["output.progress=false"]), str(tmp_path / "out"), quiet=True)
    with pytest.raises(InstabilityError, match="overlap"):
        run.execute()
    diag = json.loads((tmp_path / "out" / "failure.json").read_text())
    assert sorted(diag["particles"]) == [0, 1] and "overlap_limit" in diag["limit"]
    assert os.path.exists(tmp_path / "out" / diag["failed_state_frame"])
    assert os.path.exists(tmp_path / "out" / "frames" / "frame_00000.h5")
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "unstable"


@pytest.mark.validate
def test_dry_collapse_3d_runs_and_the_front_advances(tmp_path):
    """The 3D counterpart (99 spheres in 3 layers between front and back walls): the same
    checks as in 2D (make validate; ~1.7 M steps)."""
    run, summary = run_case("dry_collapse_3d.yaml", tmp_path)
    assert summary["status"] == "completed"
    rep = summary["report"]
    r = 0.005
    assert rep["front_monotonic"] and rep["runout_m"] > 10 * r and rep["com_drop_m"] > 0.2 * 0.0263
    s = read_series(tmp_path)
    mass = 99 * 2700 * 4.0 / 3.0 * math.pi * r**3
    energy = s["kinetic_energy_J"] + mass * 9.81 * s["com_z_m"]
    late = s["time_s"] > 0.08
    assert np.diff(energy[late]).max() <= 1e-6 * energy[0]
    for t in ("0.000", "0.100", "0.300", "0.500"):
        assert os.path.getsize(tmp_path / "snapshots" / f"snapshot_{t}s.png") > 10_000


@pytest.mark.validate
def test_cantilever_case_matches_the_beam_tests(tmp_path):
    """cantilever_2d.yaml through `sphdem run` (6 rows, L/H_n = 20, local damping 0.3): static at
    1.5 s and the tip deflection within 5% of Euler–Bernoulli — measured 0.9752, as the
    dynamic-relaxation test of tests/test_dem_cantilever.py — and within 1% of the lattice beam
    theory (0.9974)."""
    run, summary = run_case("cantilever_2d.yaml", tmp_path)
    rep = summary["report"]
    assert rep["rows"] == 6 and rep["length_m"] / rep["depth_m"] == pytest.approx(20.0, rel=1e-3)
    assert rep["last_10pct_spread"] < 1e-4
    assert rep["ratio"] == pytest.approx(1.0, abs=0.05)
    assert rep["ratio_to_lattice"] == pytest.approx(1.0, abs=0.01)


def test_two_structures_keep_their_own_bond_parameters(tmp_path):
    """Two bonded blocks of different stiffness and strength in one scene: each particle keeps
    its own block's bond stiffness and strengths (adding the second block must not overwrite the
    first)."""
    from coupler.scene.dem import build_dem_section
    from dem_adapters.reference.adapter import ReferenceAdapter
    scene = load_scene(os.path.join(CASES, "impact_2d.yaml"), [
        "dem_structures[0].max=[0.01, 0.01]",
        "dem_structures=[{name: a, min: [0.0, 0.0], max: [0.01, 0.01], radius: 0.001, density: 1000, "
        "youngs_modulus: 1.0e7, poisson: 0.2, tensile_strength: 1.0e5, shear_strength: 2.0e5}, "
        "{name: b, min: [0.02, 0.0], max: [0.03, 0.01], radius: 0.001, density: 1000, youngs_modulus: 2.0e7, "
        "poisson: 0.2, tensile_strength: 3.0e3, shear_strength: 4.0e3}]"])
    a = ReferenceAdapter()
    a.initialize(build_dem_section(scene))
    p = a.dem.p
    first = (p.kind == 1) & (p.x[:, 0] < 0.015)
    second = (p.kind == 1) & (p.x[:, 0] > 0.015)
    assert np.all(p.sigma_c[first] == 1.0e5) and np.all(p.tau_c[first] == 2.0e5)
    assert np.all(p.sigma_c[second] == 3.0e3) and np.all(p.tau_c[second] == 4.0e3)
    assert np.allclose(p.bond_kn[second], 2.0 * p.bond_kn[first], rtol=1e-12)


@pytest.mark.validate
def test_cantilever_3d_case(tmp_path):
    """cantilever_3d.yaml (6 x 6 node lines, L/H = 10): static at 0.8 s and within 5% of
    Euler–Bernoulli (measured 0.9896, as tests/test_dem_bonds_3d.py's 0.990); the 3D lattice
    theory, which leaves out the edges, is 1.8% stiffer than the beam."""
    run, summary = run_case("cantilever_3d.yaml", tmp_path)
    rep = summary["report"]
    assert rep["node_lines"] == [6, 6] and rep["last_10pct_spread"] < 1e-4
    assert rep["ratio"] == pytest.approx(1.0, abs=0.05)
    assert rep["ratio_to_lattice"] == pytest.approx(1.0, abs=0.04)


def test_support_reaction_equals_the_weight_it_carries(tmp_path):
    """Statics through the series: a held row of 6 discs carrying a row of 5 resting in its
    hollows, under gravity; once settled (local damping) the support's vertical reaction is the weight of the
    whole pile, Σ m g, to 1e-6, and its horizontal reaction vanishes (symmetry)."""
    p = tmp_path / "s.yaml"
    p.write_text("name: pile\ndim: 2\ndomain: {min: [-0.01, -0.01], max: [0.07, 0.05]}\ntime: {end: 0.3}\n"
                 "dem: {local_damping: 0.7}\n"
                 "dem_particles: [{name: p, arrangement: hex, min: [0, 0], max: [0.06, 0.027], radius: 0.005, "
                 "density: 2700, kn: 1.0e6, friction: 0.5}]\n"
                 "dem_constraints: [{name: base, min: [-0.001, 0.0], max: [0.061, 0.006], fix: [x, y, spin]}]\n"
                 "output: {every: 0.05, series_every: 0.01}\n")
    run, summary = run_case(str(p), tmp_path / "out")
    s = read_series(tmp_path / "out")
    weight = summary["particles"]["dem"] * 2700 * math.pi * 0.005**2 * 9.81
    assert s["reaction_base_y_N"][-1] == pytest.approx(weight, rel=1e-6)
    assert abs(s["reaction_base_x_N"][-1]) < 1e-6 * weight
