"""`mpiexec -n N sphdem run`: the fluid decomposed into slabs across ranks (sph/distributed.py),
the DEM of a coupled scene replicated on every rank (coupler/coupling/distributed.py), gives
the serial run's numbers to the bit — frames (fluid, walls, structure, DEM), surge front,
bond breaks, summary, exclusions and the diagnosis of a failed run — on 2, 3 and 4 ranks
(oversubscribed beyond the 2 cores), with a periodic axis cut across ranks, and from a
checkpoint written on 2 ranks resumed on 1 and 4.  The momentum exchange balances at every step
(its fluid side is summed over the ranks: equal to round-off).  The slab cuts are unit-tested
apart.  Every mpiexec run here has a time-out: a hang fails."""
import glob
import json
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

from sph.decomposition import Slabs
from conftest import ROOT, case

MPIEXEC = shutil.which("mpiexec")
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMP_WAIT_POLICY="PASSIVE")
needs_mpi = pytest.mark.skipif(MPIEXEC is None, reason="mpiexec not installed (make setup installs openmpi-bin)")

# the dam break at a/dx = 20 to 0.012 s: 800 fluid particles, about 270 steps, 5 re-sorts and
# rebalances; a checkpoint at 0.006 s
DAM = ["sph.dx=0.0028575", "time.end=0.012", "output.every=0.004", "output.checkpoint_every=0.006",
       "output.progress=false"]


def sphdem(args, ranks=1, timeout=240):
    """`sphdem --threads 1 ARGS` in a process of its own, or on `ranks` MPI ranks."""
    cmd = [sys.executable, "-m", "coupler.cli", "--threads", "1"] + list(args)
    if ranks > 1:
        cmd = [MPIEXEC, "-n", str(ranks), "--oversubscribe"] + cmd
    return subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=timeout)


def run_case(out, scene="dam_break_2d.yaml", sets=DAM, ranks=1):
    args = ["run", case(scene), "--out", str(out)] + [a for s in sets for a in ("--set", s)]
    return sphdem(args, ranks)


def frames(out):
    return sorted(glob.glob(os.path.join(out, "frames", "*.h5")))


def assert_same_frames(a, b, groups=("fluid", "boundary")):
    fa, fb = frames(a), frames(b)
    assert [os.path.basename(p) for p in fa] == [os.path.basename(p) for p in fb]
    assert fa
    for pa, pb in zip(fa, fb):
        with h5py.File(pa) as x, h5py.File(pb) as y:
            assert (x.attrs["time"], x.attrs["step"]) == (y.attrs["time"], y.attrs["step"])
            for group in groups:
                assert sorted(x[group]) == sorted(y[group])
                for name in x[group]:
                    u, v = x[group][name][()], y[group][name][()]
                    assert u.shape == v.shape and np.array_equal(u, v), (os.path.basename(pa), group, name)


def summary(out):
    with open(os.path.join(out, "summary.json")) as fh:
        return json.load(fh)


SAME = ("status", "time", "steps", "particles", "fluid_pairs", "fluid_extremes", "excluded", "frames")


def test_slabs_balance_by_particle_count_and_keep_a_layer_per_rank():
    s = Slabs(100, 4, 4, periodic=False)
    counts = np.zeros(100)
    counts[10:30] = 50.0                   # 1000 particles in 20 layers, the rest empty
    s.balance(counts)
    per_rank = [counts[a:b].sum() for a, b in zip(s.cuts[:-1], s.cuts[1:])]
    assert per_rank == [250.0] * 4
    assert np.all(np.diff(s.cuts) >= 1) and s.cuts[0] == 0 and s.cuts[-1] == 100
    few = np.zeros(100)
    few[0] = 1000.0                        # all in one layer: every rank still holds a layer
    s.balance(few)
    assert np.all(np.diff(s.cuts) >= 1)
    with pytest.raises(ValueError, match="only 3 cell layers"):
        Slabs(3, 4, 4, periodic=False)


def test_halo_reaches_its_width_on_each_side_and_wraps_on_a_periodic_axis():
    s = Slabs(20, 2, 3, periodic=True)
    s.set_cuts([0, 10, 20])
    assert np.flatnonzero(s.needs[0]).tolist() == [10, 11, 12, 17, 18, 19]
    assert np.flatnonzero(s.needs[1]).tolist() == [0, 1, 2, 7, 8, 9]
    s = Slabs(20, 2, 3, periodic=False)
    s.set_cuts([0, 10, 20])
    assert np.flatnonzero(s.needs[0]).tolist() == [10, 11, 12]


@pytest.fixture(scope="module")
def mpi_runs(tmp_path_factory):
    """The dam break serially (it also fills the compile cache for the ranks) and on 2 and 4
    ranks (3, an odd count: test_violations_are_handled_as_in_the_serial_run); the 2-rank run's
    checkpoint at 0.006 s resumed on 1 and on 4 ranks."""
    root = tmp_path_factory.mktemp("mpi")
    out = {}
    for ranks in (1, 2, 4):
        d = root / f"ranks_{ranks}"
        r = run_case(d, ranks=ranks)
        assert r.returncode == 0, r.stderr[-3000:]
        out[ranks] = (d, r)
    ckpt = sorted(glob.glob(str(root / "ranks_2" / "checkpoints" / "checkpoint_*.h5")))
    mid = ckpt[1:-1]                       # between the start's and the end's: the one at 0.006 s
    assert mid, ckpt
    for ranks in (1, 4):
        d = root / f"resumed_on_{ranks}"
        shutil.copytree(root / "ranks_2", d)
        r = sphdem(["resume", str(d / "checkpoints" / os.path.basename(mid[0])), "--quiet"], ranks)
        assert r.returncode == 0, r.stderr[-3000:]
        out[f"resumed_{ranks}"] = (d, r)
    return out


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 4])
def test_dam_break_on_n_ranks_is_the_serial_run_to_the_bit(mpi_runs, ranks):
    serial, _ = mpi_runs[1]
    d, r = mpi_runs[ranks]
    assert_same_frames(serial, d)
    with open(serial / "front.csv") as a, open(d / "front.csv") as b:
        assert a.read() == b.read()
    s1, sn = summary(serial), summary(d)
    assert s1["steps"] >= 200 and s1["status"] == "completed"
    assert {k: s1[k] for k in SAME} == {k: sn[k] for k in SAME}
    # every particle once in every frame, each with its mass of the start
    masses = []
    for path in frames(d):
        with h5py.File(path) as fr:
            ids = fr["fluid"]["id"][()]
            order = np.argsort(ids)
            assert np.array_equal(ids[order], np.arange(s1["particles"]["fluid"]))
            masses.append(fr["fluid"]["mass"][()][order])
    assert all(np.array_equal(m, masses[0]) for m in masses)
    assert f"MPI: {ranks} ranks" in r.stderr and "rank 1: layers" in r.stderr


@needs_mpi
@pytest.mark.parametrize("ranks", [1, 4])
def test_a_checkpoint_written_on_two_ranks_resumes_on_one_and_on_four(mpi_runs, ranks):
    serial, _ = mpi_runs[1]
    d, _ = mpi_runs[f"resumed_{ranks}"]
    assert_same_frames(serial, d)
    s1, sn = summary(serial), summary(d)
    assert {k: s1[k] for k in SAME if k != "fluid_pairs"} == {k: sn[k] for k in SAME if k != "fluid_pairs"}


@needs_mpi
def test_a_periodic_channel_cut_across_ranks_is_the_serial_run(tmp_path):
    """Poiseuille flow, periodic along x: the halo wraps round the period."""
    sets = ["time.end=0.07", "output.every=0.035", "output.progress=false", "report.type=none"]
    a, b = tmp_path / "serial", tmp_path / "ranks_2"
    for d, ranks in ((a, 1), (b, 2)):
        r = run_case(d, "poiseuille_2d.yaml", sets, ranks)
        assert r.returncode == 0, r.stderr[-3000:]
    assert summary(a)["steps"] >= 200
    assert_same_frames(a, b)


@needs_mpi
def test_fluid_probes_read_across_ranks_are_the_serial_probes(tmp_path):
    """The static tank's pressure sensors (kernel sums over the fluid near each point, gathered to
    rank 0 in the serial order): the same probes.csv, to the bit."""
    sets = ["time.end=0.02", "output.every=0.01", "output.probe_every=0.002", "output.progress=false",
            "report.type=none"]
    a, b = tmp_path / "serial", tmp_path / "ranks_2"
    for d, ranks in ((a, 1), (b, 2)):
        r = run_case(d, "static_tank_2d.yaml", sets, ranks)
        assert r.returncode == 0, r.stderr[-3000:]
    with open(a / "probes.csv") as x, open(b / "probes.csv") as y:
        rows = x.read()
        assert rows == y.read() and len(rows.splitlines()) >= 10
    assert_same_frames(a, b)


@needs_mpi
@pytest.mark.parametrize("policy", ["exclude", "stop"])
def test_violations_are_handled_as_in_the_serial_run(tmp_path, policy):
    """A density band too narrow for the flow: with exclude, the same particles leave at the same
    steps (excluded.csv) until the cap stops the run; with stop, the same diagnosis."""
    sets = DAM + ["stability.density_band=[0.9985, 1.0015]", f"stability.on_violation={policy}",
                  "stability.exclude_cap=0.02"]
    a, b = tmp_path / "serial", tmp_path / "ranks_3"
    for d, ranks in ((a, 1), (b, 3)):
        r = run_case(d, sets=sets, ranks=ranks)
        assert r.returncode == 3, (r.returncode, r.stderr[-3000:])
    fa, fb = (json.load(open(d / "failure.json")) for d in (a, b))
    for diag in (fa, fb):
        diag.pop("failed_state_frame"), diag.pop("last_good_frame")
    assert fa == fb
    if policy == "exclude":
        assert fa["reason"] == "excluded mass above the cap"
        with open(a / "excluded.csv") as x, open(b / "excluded.csv") as y:
            rows = x.read()
            assert rows == y.read() and len(rows.splitlines()) > 5
    assert {k: summary(a)[k] for k in SAME} == {k: summary(b)[k] for k in SAME}


# the coupled cases: the two-phase dam break (free solids) to 0.01 s, 414 steps; the FPSI case
# with the weaker wall to 0.02 s, 1240 steps, past its first bond breaks, checkpointed at 0.01 s
TWO_PHASE = ["time.end=0.01", "output.every=0.0025", "output.snapshots=[]", "output.progress=false"]
FPSI_WEAK = ["time.end=0.02", "output.every=0.005", "output.checkpoint_every=0.01", "output.snapshots=[]",
             "output.progress=false", "dem_structures[0].tensile_strength=2.0e4", "dem_structures[0].shear_strength=4.0e4"]
COUPLED_SAME = ("status", "time", "steps", "particles", "fluid_extremes", "frames", "bond_breaks", "dem_sub_steps",
                "momentum_to_dem", "fluid_inside_structure_max")


@pytest.fixture(scope="module")
def mpi_coupled(tmp_path_factory):
    """The two-phase dam break serially and on 2 and 4 ranks; the FPSI case serially and on 2
    ranks, and that run resumed from its checkpoint at 0.01 s on 1 and on 4 ranks (so 4 ranks
    run the FPSI case from before its first break, at 0.0178 s, to the end)."""
    root = tmp_path_factory.mktemp("mpi_coupled")
    out = {}
    for name, scene, sets, counts in (("two_phase", "two_phase_dam_break_2d.yaml", TWO_PHASE, (1, 2, 4)),
                                      ("fpsi", "fpsi_failure_2d.yaml", FPSI_WEAK, (1, 2))):
        for ranks in counts:
            d = root / f"{name}_{ranks}"
            r = run_case(d, scene, sets, ranks)
            assert r.returncode == 0, r.stderr[-3000:]
            out[name, ranks] = d
    ckpt = sorted(glob.glob(str(root / "fpsi_2" / "checkpoints" / "checkpoint_*.h5")))[1]
    for ranks in (1, 4):
        d = root / f"fpsi_resumed_on_{ranks}"
        shutil.copytree(root / "fpsi_2", d)
        r = sphdem(["resume", str(d / "checkpoints" / os.path.basename(ckpt)), "--quiet"], ranks)
        assert r.returncode == 0, r.stderr[-3000:]
        out["fpsi_resumed", ranks] = d
    return out


def assert_same_coupled_run(a, b, resumed=False):
    assert_same_frames(a, b, ("fluid", "boundary", "dem"))
    sa, sb = summary(a), summary(b)
    # dem_sub_steps counts the sub-steps of the process that wrote the summary
    same = [k for k in COUPLED_SAME if not (resumed and k == "dem_sub_steps")]
    assert {k: sa[k] for k in same} == {k: sb[k] for k in same}
    # the fluid's side of the exchange, summed over the ranks' particles in another order
    assert np.allclose(sb["momentum_from_fluid"], sa["momentum_from_fluid"], rtol=1e-12, atol=0.0)
    rows = np.genfromtxt(os.path.join(b, "coupling_series.csv"), delimiter=",", names=True, skip_header=1)
    assert rows.size > 3 and np.all(rows["max_exchange_residual"] < 1e-12)   # every step's balance
    assert os.path.exists(os.path.join(a, "breaks.csv")) == os.path.exists(os.path.join(b, "breaks.csv"))
    if os.path.exists(os.path.join(a, "breaks.csv")):
        with open(os.path.join(a, "breaks.csv")) as x, open(os.path.join(b, "breaks.csv")) as y:
            assert x.read() == y.read()


@needs_mpi
@pytest.mark.parametrize("name, ranks", [("two_phase", 2), ("two_phase", 4), ("fpsi", 2)])
def test_coupled_case_on_n_ranks_is_the_serial_run_to_the_bit(mpi_coupled, name, ranks):
    """The same fluid, solids and structure at every frame, the same bonds broken at the same steps."""
    assert_same_coupled_run(mpi_coupled[name, 1], mpi_coupled[name, ranks])
    if name == "fpsi":
        breaks = open(os.path.join(mpi_coupled[name, 1], "breaks.csv")).read().splitlines()
        assert len([b for b in breaks if b and not b.startswith(("#", "time"))]) >= 3, breaks


@needs_mpi
@pytest.mark.parametrize("ranks", [1, 4])
def test_a_coupled_checkpoint_of_two_ranks_resumes_on_one_and_on_four(mpi_coupled, ranks):
    assert_same_coupled_run(mpi_coupled["fpsi", 1], mpi_coupled["fpsi_resumed", ranks], resumed=True)


@needs_mpi
def test_a_rank_that_fails_stops_every_rank_with_its_error_and_keeps_what_was_written(tmp_path):
    env = dict(ENV, SPHDEM_TEST_FAIL_RANK="1")
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "coupler.cli", "--threads", "1", "run", case("dam_break_2d.yaml"),
           "--out", str(tmp_path)] + [a for s in DAM for a in ("--set", s)]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "rank 1 of 2 failed in step" in r.stderr and "this rank fails at its first step" in r.stderr
    # the start's frame and checkpoint were written before the first step, and stay readable
    from sph.output import read_checkpoint, read_frame
    assert read_frame(str(tmp_path / "frames" / "frame_00000.h5"))["fluid"]["x"].shape[0] == 800
    assert read_checkpoint(str(tmp_path / "checkpoints" / "checkpoint_00000000.h5"))[1]["step"] == 0


@needs_mpi
def test_ctrl_c_on_mpiexec_checkpoints_with_every_rank_and_says_how_to_resume(tmp_path):
    """mpiexec passes the interrupt on to the ranks as SIGTERM: rank 0 stops at a step's end and
    checkpoints with the other ranks' help (they ignore the signal), as a serial run does."""
    import signal
    import time
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "coupler.cli", "--threads", "1", "run", case("dam_break_2d.yaml"),
           "--out", str(tmp_path), "--set", "sph.dx=0.0028575", "--set", "output.progress=false"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (tmp_path / "front.csv").exists() or len(open(tmp_path / "front.csv").readlines()) < 20:
            assert time.time() < deadline and proc.poll() is None, "the run did not start stepping"
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    sm = summary(tmp_path)
    assert sm["status"] == "interrupted" and sm["steps"] > 0, sm
    assert "sphdem resume" in err and f"checkpoint_{sm['steps']:08d}.h5" in err, err[-2000:]


@needs_mpi
def test_check_on_ranks_prints_the_decomposition(tmp_path):
    r = sphdem(["check", case("dam_break_2d.yaml"), "--set", "sph.dx=0.0028575"], ranks=2)
    assert r.returncode == 0, r.stderr
    assert "MPI: 2 ranks" in r.stdout and "rank 0: layers 0.." in r.stdout and "rank 1: layers" in r.stdout
    assert "400 fluid particles" in r.stdout         # 800 fluid particles, balanced


@needs_mpi
def test_more_ranks_than_the_fluid_can_use_is_a_clear_error_not_a_hang(tmp_path):
    """A column two particles wide spans 2 cell layers: 4 ranks cannot all get a share."""
    sets = DAM + ["fluid_blocks[0].max=[0.0057, 0.1143]"]
    r = run_case(tmp_path / "out", sets=sets, ranks=4)
    assert r.returncode == 2, r.stderr
    assert "mpiexec -n 4" in r.stderr and "would start empty" in r.stderr and "run on fewer ranks" in r.stderr
    assert not frames(tmp_path / "out")


@needs_mpi
def test_scenes_that_cannot_be_distributed_yet_stop_before_building_anything(tmp_path):
    """Under mpiexec for real (every refusal's message: tests/test_engine_registry.py)."""
    scene_file, says = "dry_collapse_2d.yaml", "dem.engine 'reference' has supports_mpi: false"
    r = run_case(tmp_path / "out", scene_file, ["output.progress=false"], ranks=2)
    assert r.returncode == 2, r.stderr
    assert "started on 2 MPI ranks" in r.stderr and says in r.stderr
    assert not (tmp_path / "out" / "frames").exists()


def test_commands_that_start_runs_of_their_own_are_refused_on_several_ranks():
    """`sphdem ensemble`, `stress`, `bench`, `validate`, `crossverify` start their runs one by one
    (as subprocesses, or in-process one after another): under mpiexec they stop naming why."""
    from coupler.cli import parser, refuse_distributed_command
    from coupler.scene.schema import SceneError
    args = parser().parse_args(["ensemble", case("dam_break_2d.yaml"), "--members", "2"])
    refuse_distributed_command(args, {})
    with pytest.raises(SceneError, match="'sphdem ensemble' was started on 2 MPI ranks"):
        refuse_distributed_command(args, {"OMPI_COMM_WORLD_SIZE": "2"})
    for argv in (["run", case("dam_break_2d.yaml")], ["check", case("dam_break_2d.yaml")]):
        refuse_distributed_command(parser().parse_args(argv), {"OMPI_COMM_WORLD_SIZE": "2"})


@needs_mpi
def test_an_ensemble_under_mpiexec_stops_at_once(tmp_path):
    r = sphdem(["ensemble", case("dam_break_2d.yaml"), "--members", "2", "--out", str(tmp_path)], ranks=2, timeout=60)
    assert r.returncode == 2 and "'sphdem ensemble' was started on 2 MPI ranks" in r.stderr, r.stderr
