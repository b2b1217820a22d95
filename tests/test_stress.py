"""`sphdem stress`: adversarial scenes end bounded or with a diagnosis.  Two of them run here
(the rest, and the long ones, in `sphdem stress` / make validate); the frame checker that decides
"bounded" is tested on frames with a NaN and a particle through a wall."""
import os

import numpy as np

from coupler.studies import stress
from coupler.cli import main
from coupler.scene.load import load_scene
from sph.output import read_frame
from tests.conftest import case


def test_fast_striker_and_stiff_contacts_are_diagnosed(tmp_path):
    """A striker at 10x the impact case's speed is stopped when it passes into the block (the
    overlap limit names both particles, the last good frame is kept); a structure 100x stiffer
    than the case's fixed dt allows is refused at load, naming dem.dt and the critical step."""
    rows = {r["scene"]: r for r in stress.run_all(str(tmp_path), only=["impact_10x", "stiff_contacts_fixed_dt"],
                                                   quiet=True)}
    impact, stiff = rows["impact_10x"], rows["stiff_contacts_fixed_dt"]
    assert impact["outcome"] == "diagnosed" and impact["exit"] == 3, impact
    assert "overlap" in impact["detected"] and "last good frame kept" in impact["detected"]
    assert stiff["outcome"] == "diagnosed" and stiff["exit"] == 2, stiff
    assert "'dem.dt'" in stiff["detected"] and "critical step" in stiff["detected"]
    assert "2 of 2 bounded or diagnosed" in open(tmp_path / "stress.md").read()


def test_frame_checker_finds_nan_and_fluid_through_a_wall(tmp_path):
    """check_frame passes a sound frame and names a NaN and a fluid particle below the floor."""
    import h5py
    out = tmp_path / "r"
    assert main(["run", case("static_tank_2d.yaml"), "--out", str(out), "--quiet", "--set", "time.end=0.001"]) == 0
    scene = load_scene(case("static_tank_2d.yaml"))
    frame = str(out / "frames" / sorted(os.listdir(out / "frames"))[-1])
    assert stress.check_frame(scene, frame) == []
    with h5py.File(frame, "r+") as f:
        x = f["fluid/x"][()]
        x[3, 1] = -0.002                         # below the tank floor at y = 0
        f["fluid/x"][...] = x
        rho = f["fluid/density"][()]
        rho[5] = np.nan
        f["fluid/density"][...] = rho
    problems = stress.check_frame(scene, frame)
    assert "non-finite fluid/density" in problems
    assert any("fluid through the tank wall at y = 0" in p for p in problems)
    assert read_frame(frame)["fluid"]["x"].shape[0] > 0


def test_unknown_stress_scene_is_a_clear_error(tmp_path, capsys):
    assert main(["stress", "--only", "nope", "--out", str(tmp_path / "s")]) == 2
    assert "--only" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()                  # refused before anything is written
