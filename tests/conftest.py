import os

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


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


# Module fixtures that run whole cases: under pytest-xdist (`make test` runs two workers,
# --dist loadgroup) every test that uses one goes to the same worker, so the case runs once.
SHARED_RUNS = ("fpsi_runs", "fpsi_ensembles", "neutral_pressure_gradient")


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
    items[:] = grouped + rest
