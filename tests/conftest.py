import os
import time

import numpy as np
import pytest

from coupler.run import make_run as Run
from coupler.scene.load import load_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = os.path.join(ROOT, "cases")


def case(name):
    return os.path.join(CASES, name)


def run_scene(path, out_dir, overrides=()):
    """Run a scene (quietly) into out_dir; returns the finished Run (its solver holds the state)."""
    scene = load_scene(path, list(overrides) + ["output.progress=false"])
    run = Run(scene, str(out_dir), quiet=True)
    run.execute()
    return run


def pytest_configure(config):
    """Under pytest-xdist (`make test`: two workers on two cores) each worker computes on one numba
    thread: two workers of two threads each oversubscribe the cores (measured warm, one run each:
    6 min 39 s and 57 s of system time against 7 min 32 s and 124 s).  Tests of the thread count
    set it themselves (numba.set_num_threads up to NUMBA_NUM_THREADS, which stays the core count);
    sphdem processes a test starts choose theirs with --threads."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        import numba
        numba.set_num_threads(1)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def sedimentation_reference(tmp_path_factory):
    """sedimentation_2d on the reference DEM, the whole 1 s (one run for the tests that read it:
    the settling disc down to the floor, and LIGGGHTS' terminal velocity against it).  Returns
    the run folder."""
    out = tmp_path_factory.mktemp("sedimentation_reference")
    scene = load_scene(case("sedimentation_2d.yaml"), ["output.snapshots=[]", "output.every=1.0",
                                                       "output.checkpoint_every=1.0", "output.progress=false"])
    summary = Run(scene, str(out), quiet=True).execute()
    assert summary["status"] == "completed", summary
    return out


# Fixtures that run whole cases: under pytest-xdist (`make test` runs two workers, --dist
# loadgroup) every test that uses one goes to the same worker, so the case runs once.
SHARED_RUNS = ("fpsi_ensembles", "neutral_pressure_gradient", "sedimentation_reference", "static_tank_run", "mpi_runs",
               "mpi_coupled")

# The longest single tests (measured cold, 2 workers), scheduled right after the shared runs so
# that neither worker is left with one of them at the end while the other idles.
LONG_TESTS = ("test_dry_collapse_runs_to_half_a_second", "test_cantilever_within_5_percent",
              "test_drivers_equal_plain_python", "test_hydrostatic_pressure_after_settling",
              "test_hydrostatic_force_on_an_external_wall", "test_liggghts_on_two_mpi_ranks")


def pytest_collection_modifyitems(config, items):
    """Group the tests of each shared case fixture and schedule them first: they are the longest
    (measured cold: 103, 77 and 52 s of set-up), so the workers finish together instead of one
    waiting on them at the end."""
    grouped = []
    for item in items:
        for name in SHARED_RUNS:
            if name in getattr(item, "fixturenames", ()):
                item.add_marker(pytest.mark.xdist_group(name))
                grouped.append(item)
                break
    rest = [item for item in items if item not in grouped]
    long = [item for item in rest if item.name.startswith(LONG_TESTS)]
    items[:] = grouped + long + [item for item in rest if item not in long]


# SPHDEM_TEST_TIMELINE=FILE: one line per test (worker, start, end [s since the epoch], node id),
# to see how the two workers' time is spent and whether one idles at the end (docs/validation.md,
# cold start); off by default.  The workers record their own tests; the xdist controller, which
# sees the same reports, does not.
_TIMELINE = os.environ.get("SPHDEM_TEST_TIMELINE")
_STARTS = {}
_CONTROLLER = [False]


def _records_timeline():
    return bool(_TIMELINE) and (os.environ.get("PYTEST_XDIST_WORKER") is not None or not _CONTROLLER[0])


def pytest_sessionstart(session):
    _CONTROLLER[0] = bool(getattr(session.config.option, "numprocesses", None)) and \
        os.environ.get("PYTEST_XDIST_WORKER") is None


def pytest_runtest_logstart(nodeid, location):
    if _records_timeline():
        _STARTS[nodeid] = time.time()


def pytest_runtest_logfinish(nodeid, location):
    if _records_timeline() and nodeid in _STARTS:
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        with open(_TIMELINE, "a") as fh:
            fh.write(f"{worker}\t{_STARTS.pop(nodeid):.2f}\t{time.time():.2f}\t{nodeid}\n")
