"""Bad input in coupled scenes: a SceneError naming the key, the value and what is allowed (never a
numba or numpy traceback)."""
import pytest

from coupler.scene.load import load_scene
from coupler.scene.schema import SceneError
from tests.conftest import case


@pytest.mark.parametrize("scene, overrides, match", [
    ("sedimentation_2d.yaml", ["coupling.drag=wen_yu"], r"coupling\.drag.*wen_yu.*ergun_wen_yu, di_felice, none"),
    ("sedimentation_2d.yaml", ["coupling.buoyancy=eq25"], r"coupling\.buoyancy.*pressure_gradient"),
    ("sedimentation_2d.yaml", ["coupling.voidage_min=1.2"], r"coupling\.voidage_min.*1\.2.*0 < voidage_min < 1"),
    ("sedimentation_2d.yaml", ["coupling.smoothing_length=0.001"], r"coupling\.smoothing_length.*0\.001.*SPH h"),
    ("sedimentation_2d.yaml", ["coupling.lubrication_min_gap=0.5"], r"coupling\.lubrication_min_gap.*0\.5"),
    ("packed_bed_2d.yaml", ["coupling.smoothing_length=0.004"], r"coupling\.smoothing_length.*periodic axis"),
    ("packed_bed_2d.yaml", ["dem_constraints=[]"], r"domain\.periodic.*no periodic boundaries"),
    ("fpsi_failure_2d.yaml", ["coupling.structure_inside_radius=5.0"], r"coupling\.structure_inside_radius.*2h"),
    ("sedimentation_2d.yaml", ["dem_particles[0].spacing=0.001", "dem_particles[0].arrangement=hex",
                               "dem_particles[0].min=[0.005,0.03]", "dem_particles[0].max=[0.015,0.05]"],
     r"dem_particles\[0\]\.spacing.*at least the diameter"),
    ("sedimentation_2d.yaml", ["fluid.background_pressure=-5"], r"fluid\.background_pressure.*>= 0"),
])
def test_coupled_scene_errors_name_the_key(scene, overrides, match):
    with pytest.raises(SceneError, match=match):
        load_scene(case(scene), overrides)
