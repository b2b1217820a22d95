"""The run rebuilt from parts (coupler/run) changed no trajectory: every shipped case, 300 steps,
this tree against the last commit before the change (benchmarks/bitwise.py BASELINE), every array
of the final frame and checkpoint and every CSV series equal to the last bit.  A validation run
(make validate): both trees compile their own caches, ~10 min on 2 cores."""
import os
import subprocess
import sys

import pytest

from conftest import ROOT

pytestmark = pytest.mark.validate


def test_every_case_is_bit_for_bit_the_baseline(tmp_path):
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    import bitwise
    have = subprocess.run(["git", "-C", ROOT, "cat-file", "-e", bitwise.BASELINE + "^{commit}"], capture_output=True)
    if have.returncode != 0:
        pytest.skip(f"the baseline commit {bitwise.BASELINE} is not in this clone's history (shallow clone)")
    assert bitwise.main(["--out", str(tmp_path / "runs"), "--results", str(tmp_path)]) == 0, \
        open(tmp_path / "bitwise.md").read()
