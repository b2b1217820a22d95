"""Dam break (Martin & Moyce 1952, n² = 2): the surge front at the default resolution."""
import json
import os

import pytest

from conftest import case, run_scene



def test_front_within_15_percent_of_martin_moyce(tmp_path):
    # T* = 3.2 is t = 0.173 s for a = 2.25 in
    run = run_scene(case("dam_break_2d.yaml"), tmp_path, ["time.end=0.175"])
    rep = json.load(open(os.path.join(tmp_path, "front_errors.json")))
    pts = rep["points"]
    assert len(pts) >= 10, "every n²=2 data point with 1 <= T* <= 3 must be compared"
    worst = max(pts, key=lambda r: abs(r["rel_error"]))
    assert abs(worst["rel_error"]) < 0.15, f"worst point {worst}"
    assert os.path.isfile(os.path.join(tmp_path, "front.png"))
    # the fluid stayed in the tank (inside the walls' inner box)
    x = run.solver.fluid.x
    assert x[:, 0].min() > 0 and x[:, 0].max() < 0.4572 and x[:, 1].min() > 0


@pytest.mark.validate
@pytest.mark.parametrize("cells_per_a", [20, 40, 80])
def test_front_convergence(tmp_path, cells_per_a):
    a = 0.05715
    run_scene(case("dam_break_2d.yaml"), tmp_path, [f"sph.dx={a / cells_per_a}", "time.end=0.175"])
    rep = json.load(open(os.path.join(tmp_path, "front_errors.json")))
    print(f"a/dx = {cells_per_a}: max |err| {rep['max_abs_rel_error']:.3f}, mean {rep['mean_signed_rel_error']:+.3f}, "
          f"K&O max {rep['max_abs_rel_error_koshizuka_oka']}")
    assert rep["max_abs_rel_error"] < 0.15

