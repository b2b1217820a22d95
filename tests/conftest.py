import os

import numpy as np
import pytest

from coupler.driver import Run
from coupler.scene import load_scene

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
