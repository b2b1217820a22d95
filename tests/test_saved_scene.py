"""The scene a run saves (scene.resolved.yaml and every checkpoint) says exactly what ran: every
value the run derived from an 'auto' is written out (coupler/scene/written.py), the saved scene
loads again as it is, and a run built from it has the same derived values."""
import glob
import os

import pytest
import yaml

from conftest import CASES, case
from coupler.run import make_run
from coupler.scene.derived import coupling_h, sound_speed, sph_h
from coupler.scene.load import load_scene, scene_kind
from coupler.scene.schema import resolve
from coupler.scene.written import written_out

# 'auto' kept: time.dt names the adaptive step (a method, not a value); sections a scene's kind
# does not use keep their defaults
KEPT = {"fluid": {"time.dt", "dem.dt"}, "dem": {"time.dt", "fluid.sound_speed", "fluid.max_velocity",
                                                 "sph.pressure_form", "coupling.smoothing_length"},
        "coupled": {"time.dt"}}


def autos(node, path=""):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from autos(v, f"{path}.{k}" if path else k)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from autos(v, f"{path}[{i}]")
    elif node == "auto":
        yield path


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(CASES, "*.yaml"))), ids=os.path.basename)
def test_every_auto_a_case_uses_is_written_out_and_the_saved_scene_loads_again(path):
    scene = load_scene(path)
    kind = scene_kind(scene)
    saved = written_out(scene, dem_dt=1e-6 if kind != "fluid" else None)
    assert set(autos(saved)) <= KEPT[kind]
    again = resolve(yaml.safe_load(yaml.safe_dump(saved, sort_keys=False)))
    assert again == saved
    if scene["fluid_blocks"]:
        assert sound_speed(again) == sound_speed(scene) and coupling_h(again) == coupling_h(scene)
        assert sph_h(again) == sph_h(scene)


@pytest.mark.parametrize("name", ["sedimentation_2d.yaml", "cantilever_2d.yaml"])
def test_a_run_from_its_saved_scene_has_the_same_steps(name, tmp_path):
    """The DEM step and the coupling's h_c of a run rebuilt from the saved scene equal the run's."""
    run = make_run(load_scene(case(name)), str(tmp_path / "a"), quiet=True)
    again = make_run(resolve(yaml.safe_load(run.scene_yaml)), str(tmp_path / "b"), quiet=True)
    assert again.part("dem").dt == run.part("dem").dt
    assert "auto" not in str(run.saved_scene["dem"]["dt"])
    if run.part("coupling") is not None:
        assert again.coupling.h_c == run.coupling.h_c
        assert again.solver.cfg.sound_speed == run.solver.cfg.sound_speed
