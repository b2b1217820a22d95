"""LIGGGHTS behind the adapter contract (dem_adapters/liggghts): the same contact physics as the
reference DEM to round-off on two-body collisions, the same static overlap on a wall in 2D and
3D, the same terminal velocity under the SPH, a dry collapse inside the reference's own
trajectory spread, restart files that carry the contact history, and LIGGGHTS' own error
messages instead of a dead process.  CI installs LIGGGHTS (scripts/setup.sh); without it these
are skipped with the install hint."""
import json
import math
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from coupler.run import make_run
from coupler.scene.load import load_scene
from coupler.scene.schema import SceneError
from dem_adapters import registry
from dem_adapters.base import EngineError
from tests.engine_checks import KN, KS, R, RHO, history, restart_in_contact, resting_on_a_wall, settle, two_spheres

CASES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "cases")
WHY = registry.get("liggghts").unavailable()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"LIGGGHTS not usable: {WHY}")


@pytest.mark.parametrize("case", ["head-on", "oblique"])
def test_two_sphere_contact_force_history_equals_the_reference(case):
    """Head-on with a normal dashpot (β_n = 0.3) and oblique with friction (μ = 0.3: sticking,
    then sliding; β = 0 there, because LIGGGHTS limits the tangential force by μ|F_n| with the
    dashpot included and the reference by μ k_n δ — docs/engines.md): the force history on the
    same Hooke parameters agrees to 1e-6 of its peak at every step (measured 3e-16 and 1e-11)."""
    v, beta, off = (([[0.2, 0, 0], [-0.2, 0, 0]], 0.3, 0.0) if case == "head-on"
                    else ([[0.2, 0.1, 0], [-0.2, -0.1, 0]], 0.0, 0.4 * R))
    sec = two_spheres(v, beta, off)
    fr, wr = history("reference", sec, 1e-6, 300)
    fl, wl = history("liggghts", sec, 1e-6, 300)
    touching = np.abs(fr).sum(axis=1) > 0
    assert touching.sum() > 50 and not touching[-1]          # the whole contact is in the window
    peak = np.abs(fr).max()
    assert np.abs(fl - fr).max() <= 1e-6 * peak
    if case == "oblique":
        assert np.abs(wr).max() > 1.0                          # friction spun the spheres up
        assert np.abs(wl - wr).max() <= 1e-6 * np.abs(wr).max()


@pytest.mark.parametrize("dim", [2, 3])
def test_particle_rests_on_a_wall_at_the_static_overlap_mg_over_k(dim):
    """A damped particle dropped on the floor (a finite segment in 2D: a LIGGGHTS mesh; an
    unbounded plane in 3D: a primitive wall) comes to rest at δ = m g / k_n, with the reference
    engine's mass (2D: the disc of unit thickness, ρ π r²)."""
    sec, mass, want, up = resting_on_a_wall(dim)
    for engine in ("reference", "liggghts"):
        s = settle(engine, sec)
        assert s.mass[0] == pytest.approx(mass, rel=1e-12)
        assert s.radius[0] - s.x[0, up] == pytest.approx(want, rel=1e-6), engine


def _case(name, tmp, overrides):
    scene = load_scene(os.path.join(CASES, name), list(overrides) + ["output.progress=false", "output.snapshots=[]"])
    run = make_run(scene, str(tmp), quiet=True)
    return run, run.execute()


def _series(path):
    return np.genfromtxt(os.path.join(path, "dem_series.csv"), delimiter=",", names=True, skip_header=1)


DRY_COLLAPSE_STEPS = ("2.5e-7", "2.45e-7", "2.4e-7", "2.35e-7")


@pytest.mark.validate
def test_dry_collapse_3d_centre_of_mass_follows_the_reference(tmp_path):
    """dry_collapse_3d (99 spheres, a plate lifted at 1 m/s) to 0.2 s on both engines, each at
    four DEM steps (2.5 ... 2.35e-7 s).  The collapse is chaotic: over six steps 2.5 ... 2.25e-7 s
    the reference's centre of mass spreads by 14% of its x travel and 7% of its z travel (LIGGGHTS:
    6% and 4%), so one pair of runs, or a 3-member mean, cannot resolve 3%.  Held, at every time
    and for x and z: the difference of the ensemble means within 3% of the pile's travel, or
    within 3 standard errors of that difference where the ensembles cannot resolve 3%.
    Measured with six members each: 0.9% (x) and 1.1% (z) of the travel; over all 3-member
    subsets of those runs this criterion fails in 0.75% (z), never in x.
    In `make validate`: eight runs of 800,000 steps, 4-7.5 min on 2 cores, a quarter of the
    default suite's wall time.  A softer copy (E / 10 or / 100, 3-10x cheaper) was measured as a
    stand-in and rejected: its members spread less (5-8% of the travel) while the engines'
    means differ by 2-4%, so 2 or 4 of the 15 four-member subsets failed."""
    com = {}
    for engine in ("reference", "liggghts"):
        for dt in DRY_COLLAPSE_STEPS:
            out = tmp_path / f"{engine}_{dt}"
            _, sm = _case("dry_collapse_3d.yaml", out, [f"dem.engine={engine}", "time.end=0.2", f"dem.dt={dt}",
                                                        "output.series_every=0.002", "output.every=0.1"])
            assert sm["status"] == "completed"
            s = _series(out)
            com[engine, dt] = np.stack([s["com_x_m"], s["com_z_m"]], axis=1)
    n = min(len(v) for v in com.values())
    runs = {e: np.array([com[e, dt][:n] for dt in DRY_COLLAPSE_STEPS]) for e in ("reference", "liggghts")}
    mean = {e: r.mean(axis=0) for e, r in runs.items()}
    travel = np.abs(mean["reference"] - mean["reference"][0]).max(axis=0)
    assert travel[0] > 0.005 and travel[1] > 0.004                   # the pile did collapse
    m = len(DRY_COLLAPSE_STEPS)
    se = np.sqrt(runs["reference"].var(axis=0, ddof=1) / m + runs["liggghts"].var(axis=0, ddof=1) / m)
    diff = np.abs(mean["liggghts"] - mean["reference"])
    assert np.all(diff <= np.maximum(0.03 * travel, 3.0 * se))
    assert np.all(diff <= 0.03 * np.abs(mean["reference"]))            # and the position itself within 3%


def test_coupled_sedimentation_terminal_velocity_equals_the_reference(tmp_path, sedimentation_reference):
    """sedimentation_2d (a disc settling under the SPH fluid) to 0.4 s on LIGGGHTS: the median
    settling velocity over 0.15-0.4 s within 1% of the same run on the reference DEM (the shared
    1 s run, tests/conftest.py; measured 0.042585 vs 0.042562 m/s, 5e-4)."""
    mass = 1250.0 * math.pi * 0.00125 ** 2
    _, sm = _case("sedimentation_2d.yaml", tmp_path, ["dem.engine=liggghts", "time.end=0.4", "output.every=1.0",
                                                      "output.checkpoint_every=1.0"])
    assert sm["status"] == "completed"
    v = {}
    for engine, out in (("reference", sedimentation_reference), ("liggghts", tmp_path)):
        s = _series(out)
        late = (s["time_s"] >= 0.15) & (s["time_s"] <= 0.4)
        v[engine] = np.median(s["momentum_y_Ns"][late]) / mass
    assert v["reference"] < -0.04
    assert v["liggghts"] == pytest.approx(v["reference"], rel=0.01)


def test_restart_file_carries_the_contact_history():
    """Checkpoint two spheres in the middle of an oblique, sticking contact, go on, restore and go
    on again: the same force history to the last bit (the shear spring survives the restart)."""
    first, again = restart_in_contact("liggghts")
    np.testing.assert_array_equal(first, again)


def _bad_command_comes_back(ranks):
    """A wrong LIGGGHTS command on `ranks` ranks: EngineError with LIGGGHTS' ERROR line and the
    command, and this process lives on."""
    sec = two_spheres([[0, 0, 0], [0, 0, 0]], 0.0, 0.0)
    sec["liggghts_ranks"] = ranks
    sec["liggghts_commands"] = ["fix bogus all no_such_fix_style 1 2 3"]
    a = registry.create("liggghts")
    with pytest.raises(EngineError) as err:
        a.initialize(sec)
    a.finalize()
    assert "ERROR" in str(err.value) and "no_such_fix_style" in err.value.diagnosis["command"]


def test_a_bad_liggghts_command_comes_back_as_its_own_error_message():
    """LIGGGHTS exits its process on an input error; the adapter raises EngineError with
    LIGGGHTS' ERROR line and the command, and this process lives on."""
    _bad_command_comes_back(1)


def test_a_particle_leaving_the_domain_stops_the_run_and_keeps_the_output(tmp_path):
    """A DEM-only run on LIGGGHTS whose particle flies out of the domain stops with the particle
    named (failure.json) and the frames written before it kept."""
    scene = tmp_path / "throw.yaml"
    scene.write_text("name: throw\ndim: 2\ndomain: {min: [-0.05, -0.05], max: [0.05, 0.05]}\ntime: {end: 0.1}\n"
                     "dem: {engine: liggghts, dt: 1.0e-5}\noutput: {every: 0.01, progress: false}\n"
                     "dem_particles:\n  - {name: ball, arrangement: list, positions: [[0.0, 0.0]], radius: 0.002,\n"
                     "     density: 2000.0, youngs_modulus: 1.0e7, poisson: 0.3, friction: 0.3, velocity: [0.0, 2.0]}\n")
    run = make_run(load_scene(str(scene), []), str(tmp_path / "out"), quiet=True)
    with pytest.raises(EngineError, match="left the DEM domain"):
        run.execute()
    diag = json.loads((tmp_path / "out" / "failure.json").read_text())
    assert diag["particles"] == [0] and diag["engine"] == "liggghts"
    assert os.path.exists(tmp_path / "out" / "frames" / "frame_00000.h5")
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "unstable"


def test_a_bonded_scene_on_liggghts_fails_before_step_one_naming_the_engines_with_bonds(tmp_path):
    scene = load_scene(os.path.join(CASES, "impact_2d.yaml"), ["dem.engine=liggghts"])
    with pytest.raises(SceneError, match=r"engine 'liggghts' lacks supports_bonds \(available in: reference, yade\)"):
        make_run(scene, str(tmp_path))


MPI_WHY = None
try:
    from dem_adapters.liggghts.adapter import check_ranks
    check_ranks({"liggghts_ranks": 2}, 2)
except Exception as exc:                       # no mpiexec / mpi4py: the MPI tests skip with the hint
    MPI_WHY = str(exc)
needs_mpi = pytest.mark.skipif(MPI_WHY is not None, reason=f"LIGGGHTS on MPI ranks not usable: {MPI_WHY}")


@needs_mpi
def test_liggghts_on_two_mpi_ranks_gives_the_one_rank_dry_collapse(tmp_path):
    """A scene with dem.liggghts_ranks: 2 runs LIGGGHTS under mpiexec on a world of its own, the
    box cut in two (LIGGGHTS reports the 2 by 1 by 1 grid).  The dry collapse to 0.05 s, the
    plate lifted and the pile moving: centre of mass and front of every series row equal the
    one-rank run to 1e-12.  LIGGGHTS-PUBLIC 3.8 cuts the box uniformly (it has no `balance`), and
    this pile lies in the half of rank 0: the run path is tested here, the exchange with atoms on
    both ranks and changing rank in the next test."""
    series, runs = {}, {}
    for ranks in (1, 2):
        run, sm = _case("dry_collapse_3d.yaml", tmp_path / f"r{ranks}",
                        ["dem.engine=liggghts", f"dem.liggghts_ranks={ranks}", "time.end=0.05",
                         "output.series_every=0.002", "output.every=0.05"])
        assert sm["status"] == "completed"
        series[ranks], runs[ranks] = _series(tmp_path / f"r{ranks}"), run
    assert runs[2].adapter.processor_grid == "2 by 1 by 1 MPI processor grid"
    assert sum(runs[2].adapter.atoms_per_rank) == 99 and len(runs[2].adapter.atoms_per_rank) == 2
    assert runs[1].adapter.processor_grid == "1 by 1 by 1 MPI processor grid"
    moved = series[1]["com_x_m"][-1] - series[1]["com_x_m"][0]
    assert moved > 5e-5                      # the plate is lifting and the pile has begun to move (85 µm)
    for col in ("com_x_m", "com_z_m", "front_x_m"):
        np.testing.assert_allclose(series[2][col], series[1][col], rtol=1e-12, atol=0)


def _crossing_rows():
    """16 spheres in two rows of 8 along x (y = ±9 mm) straddling the box's middle x = 0, where
    two ranks split it; the rows move along x in opposite directions (atoms change rank) and
    toward each other in y (they touch before the end)."""
    k = np.arange(8)
    x = np.concatenate([np.stack([-0.0375 + 0.01 * k, np.full(8, 0.009), np.zeros(8)], axis=1),
                        np.stack([-0.0375 + 0.01 * k, np.full(8, -0.009), np.zeros(8)], axis=1)])
    blk = {"radius": R, "density": RHO, "kn": KN, "ks": KS, "mu": 0.3, "beta_n": 0.2, "beta_s": 0.0}
    # the box is longest along x, so that LIGGGHTS cuts it there (2 by 1 by 1)
    return {"dim": 3, "domain": {"min": [-0.06, -0.05, -0.02], "max": [0.06, 0.05, 0.02]}, "gravity": None,
            "particles": [dict(blk, x=x[:8], v=np.array([0.5, -0.5, 0.0])),
                          dict(blk, x=x[8:], v=np.array([-0.5, 0.5, 0.0]))]}


@needs_mpi
def test_fluid_forces_and_impulses_on_two_ranks_follow_atoms_that_change_rank():
    """The coupled exchange on two ranks, exercised where it can go wrong: atoms on both ranks
    from the start, atoms moving from one rank to the other, rows meeting in contact, and the
    fluid's force, torque and implicit drag (β, u) different for every particle.  Every coupling
    step's impulse and the state (x, v, ω) equal the one-rank engine's to 1e-12."""
    from dem_adapters.base import FluidCoupling
    rng = np.random.default_rng(5)
    n = 16
    mass = RHO * 4.0 / 3.0 * math.pi * R ** 3
    couplings = [FluidCoupling(np.arange(n), rng.normal(0.0, mass, (n, 3)), rng.normal(0.0, 1e-7, (n, 3)),
                               rng.uniform(0.5, 2.0, n) * mass, rng.normal(0.0, 0.5, (n, 3))) for _ in range(150)]
    runs = {}
    for ranks in (1, 2):
        sec = _crossing_rows()
        sec["liggghts_ranks"] = ranks
        a = registry.create("liggghts")
        a.initialize(sec)
        rows, counts, touch = [], [list(a.atoms_per_rank)], 0.0
        try:
            for c in couplings:
                a.apply_fluid_coupling(c)
                ids, impulse = a.advance(1e-4, 4)
                st = a.state()
                order = np.argsort(st.id)
                rows.append(np.concatenate([impulse[np.argsort(ids)].ravel(), st.x[order].ravel(),
                                            st.v[order].ravel(), st.omega[order].ravel()]))
                counts.append(list(a.atoms_per_rank))
                touch = max(touch, float(np.abs(st.force).max()))
            assert touch > 1e-3                                   # the rows met (contact forces)
            runs_grid = a.processor_grid
        finally:
            a.finalize()
        runs[ranks] = (np.array(rows), counts)
    counts = runs[2][1]
    assert runs_grid == "2 by 1 by 1 MPI processor grid"
    assert all(c > 0 for c in counts[0]) and len(counts[0]) == 2      # both ranks own atoms from the start
    assert len({tuple(c) for c in counts}) > 1                         # and atoms moved between them
    scale = np.abs(runs[1][0]).max(axis=0) + 1e-300
    assert np.all(np.abs(runs[2][0] - runs[1][0]) <= 1e-12 * scale)


@needs_mpi
def test_a_restart_written_on_two_ranks_continues_on_one_and_on_two_as_the_run_did():
    """A checkpoint (LIGGGHTS' restart file and the last forces) taken on two ranks in the middle
    of an oblique, sticking contact; the run goes on; then the checkpoint is restored on two
    ranks and, in a fresh engine, on one: both continue with the same force history."""
    def fresh(ranks):
        sec = two_spheres([[0.2, 0.1, 0], [-0.2, -0.1, 0]], 0.3, 0.4 * R)
        sec["liggghts_ranks"] = ranks
        a = registry.create("liggghts")
        a.initialize(sec)
        return a

    def go_on(a):
        out = []
        for _ in range(40):
            a.advance(1e-6, 1)
            out.append(a.state().force.copy())
        return np.array(out)

    a = fresh(2)
    try:
        for _ in range(80):
            a.advance(1e-6, 1)
        assert np.abs(a.state().force).max() > 0
        saved = a.checkpoint()
        first = go_on(a)
        a.restore(saved)
        again = go_on(a)
    finally:
        a.finalize()
    b = fresh(1)
    try:
        b.restore(saved)
        on_one = go_on(b)
    finally:
        b.finalize()
    np.testing.assert_array_equal(again, first)
    np.testing.assert_allclose(on_one, first, rtol=1e-12, atol=1e-12 * np.abs(first).max())


@needs_mpi
def test_an_error_on_mpi_ranks_comes_back_with_its_message_and_bad_rank_counts_are_refused():
    """A LIGGGHTS input error on two ranks ends the engine's MPI job; the adapter raises EngineError
    with the ERROR line and the command, as on one rank.  More ranks than particles, or than the
    machine can carry, is refused before anything starts, naming dem.liggghts_ranks."""
    _bad_command_comes_back(2)
    from dem_adapters.base import DEMInputError
    for ranks, says in ((3, "at most one rank per particle"), (10 ** 4, "ranks per core")):
        sec = two_spheres([[0, 0, 0], [0, 0, 0]], 0.0, 0.0)
        sec["liggghts_ranks"] = ranks
        with pytest.raises(DEMInputError, match=rf"dem\.liggghts_ranks.*{ranks}.*{says}"):
            registry.create("liggghts").initialize(sec)


def test_an_engine_left_running_at_exit_leaves_no_folder_behind(tmp_path):
    """A script that starts the engine and exits without finalize() (an exception, a forgotten
    call): the engine's private folder under the temp dir is gone afterwards, and so is the
    engine process."""
    code = ("import json, numpy as np\n"
            "from dem_adapters import registry\n"
            "a = registry.create('liggghts')\n"
            "a.initialize({'dim': 3, 'domain': {'min': [-0.05]*3, 'max': [0.05]*3}, 'gravity': None,\n"
            "  'particles': [{'x': np.zeros((1, 3)), 'radius': 0.005, 'density': 2500.0, 'kn': 1e6,\n"
            "                 'ks': 8e5, 'mu': 0.3}]})\n"
            "print(json.dumps([a.workdir, a.proc.pid]))\n")
    root = os.path.dirname(CASES)
    env = dict(os.environ, TMPDIR=str(tmp_path), PYTHONPATH=root)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    folder, pid = json.loads(out.stdout.strip().splitlines()[-1])
    assert folder.startswith(str(tmp_path)) and not os.path.exists(folder)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("sphdem")] == []
    for _ in range(100):                                    # the engine sees its socket close and stops
        if not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z":
            break
        time.sleep(0.1)
    else:
        raise AssertionError(f"engine process {pid} still running after its parent exited")


def test_what_liggghts_does_not_run_is_refused_naming_the_key():
    """A DEM constraint, a DEM load, a held particle: each refused before LIGGGHTS starts, with a
    DEMInputError naming the scene key and the engine."""
    from dem_adapters.base import DEMInputError
    from tests.engine_checks import refusals
    for section, key in refusals():
        a = registry.create("liggghts")
        with pytest.raises(DEMInputError, match=rf"scene key '{re.escape(key)}'.*liggghts engine"):
            a.initialize(section)
        a.finalize()
