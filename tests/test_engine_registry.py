"""The engine registry (dem_adapters/registry.py) is the one list of DEM engines: the scene schema,
the capability errors and `sphdem check --engines` read it, and a new engine is one module plus
one registry entry — shown with the scripted fake engine, which then runs a coupled scene and
settles a disc at the reference engine's terminal velocity."""
import numpy as np
import pytest

from conftest import case
from coupler.cli import main
from coupler.run import make_run
from coupler.scene.load import load_scene
from coupler.scene.schema import SceneError
from dem_adapters import fake, registry


@pytest.fixture
def fake_engine():
    fake.register()
    yield
    registry.unregister("fake")


def test_the_schema_offers_the_registered_engines(fake_engine):
    with pytest.raises(SceneError, match=r"dem\.engine.*'nosuch'.*allowed: reference, liggghts, yade, fake"):
        load_scene(case("sedimentation_2d.yaml"), ["dem.engine=nosuch"])
    registry.unregister("fake")
    with pytest.raises(SceneError, match=r"dem\.engine.*'fake'.*allowed: reference, liggghts, yade\.$"):
        load_scene(case("sedimentation_2d.yaml"), ["dem.engine=fake"])


def test_a_scene_needing_bonds_names_the_engines_that_have_them(fake_engine, tmp_path):
    scene = load_scene(case("fpsi_failure_2d.yaml"), ["dem.engine=fake"])
    with pytest.raises(SceneError, match=r"engine 'fake' lacks supports_bonds \(available in: reference, yade\)"):
        make_run(scene, str(tmp_path))


def test_an_engine_that_cannot_run_here_says_how_to_install_it(tmp_path):
    registry.register("absent", "dem_adapters.fake:FakeDEM", "an engine whose library is missing",
                      install="apt-get install absent-dem", probe=lambda: "libabsent.so.1 not found")
    try:
        scene = load_scene(case("sedimentation_2d.yaml"), ["dem.engine=absent"])
        with pytest.raises(SceneError, match=r"engine 'absent' is not usable.*libabsent.*apt-get install absent-dem"):
            make_run(scene, str(tmp_path))
        lines = registry.report()
        assert any(line.split()[:2] == ["absent", "missing"] for line in lines)
        assert any(line.split()[:2] == ["reference", "usable"] for line in lines)
    finally:
        registry.unregister("absent")


def test_check_lists_the_engines(capsys):
    assert main(["check", "--engines"]) == 0
    out = capsys.readouterr().out
    assert "reference" in out and "usable" in out and "bonds" in out
    ref = next(line for line in out.splitlines() if line.split()[:1] == ["reference"])
    assert "not: mpi" in ref                  # what an engine lacks is listed too (supports_mpi)


@pytest.mark.parametrize("scene_file, says", [("dam_break_2d.yaml", None),
                                              ("dry_collapse_2d.yaml", "dem.engine 'reference' has supports_mpi: false"),
                                              ("sedimentation_2d.yaml", None),
                                              ("two_phase_dam_break_2d.yaml", "dem.engine 'yade' is not replicated"),
                                              ("static_tank_2d.yaml", None)])
def test_what_several_mpi_ranks_cannot_run_yet_is_refused_naming_why(scene_file, says):
    """Under mpiexec a fluid-only scene is decomposed, a coupled one on the reference DEM too (the
    DEM replicated; tests/test_mpi.py); a DEM-only scene, or a coupled one on another engine, is refused
    before anything is built, naming the ranks, what cannot be distributed and the engine's
    supports_mpi (read from the registry)."""
    from coupler.run import launched_ranks, refuse_distributed
    from coupler.scene.schema import SceneError
    assert launched_ranks({"OMPI_COMM_WORLD_SIZE": "1"}) == (1, None)
    assert launched_ranks({"PMI_SIZE": "4"}) == (4, "PMI_SIZE")
    scene = load_scene(case(scene_file), ["dem.engine=yade"] if scene_file.startswith("two_phase") else [])
    assert refuse_distributed(scene, {"OMPI_COMM_WORLD_SIZE": "1"}) is None
    if says is None:
        assert refuse_distributed(scene, {"OMPI_COMM_WORLD_SIZE": "2"}) is None
        return
    with pytest.raises(SceneError) as err:
        refuse_distributed(scene, {"OMPI_COMM_WORLD_SIZE": "2"})
    assert "started on 2 MPI ranks (OMPI_COMM_WORLD_SIZE=2)" in str(err.value) and says in str(err.value)


def _settling_speed(engine, tmp_path):
    """Mean settling speed of the sedimentation_2d disc over 0.2..0.3 s (the plateau begins at
    0.11 s) on the given engine."""
    scene = load_scene(case("sedimentation_2d.yaml"), [f"dem.engine={engine}", "time.end=0.3", "report.type=none",
                                                       "output.progress=false", "output.snapshots=[]"])
    run = make_run(scene, str(tmp_path / engine), quiet=True)
    assert run.adapter.name == engine
    summary = run.execute()
    assert summary["status"] == "completed" and summary["max_exchange_residual"] < 1e-12
    s = np.genfromtxt(tmp_path / engine / "coupling_series.csv", delimiter=",", names=True, skip_header=1)
    window = (s["time_s"] >= 0.2) & (s["time_s"] <= 0.3)
    return -float(np.mean(s["solid_mean_v_y_m_s"][window]))


def test_a_coupled_scene_runs_on_the_fake_engine_at_the_reference_terminal_velocity(fake_engine, tmp_path):
    """The fake engine (point masses, implicit drag, no contacts) and the reference DEM settle
    the lone disc at the same speed: the coupling does not depend on the engine behind it."""
    v_fake = _settling_speed("fake", tmp_path)
    v_ref = _settling_speed("reference", tmp_path)
    assert 0.03 < v_ref < 0.05
    assert v_fake == pytest.approx(v_ref, rel=1e-3)      # measured: 4e-5 apart


def test_a_key_of_another_engine_is_refused_not_ignored():
    """dem.liggghts_ranks / dem.liggghts_input are LIGGGHTS' own: on the reference engine they
    would do nothing, so the scene is refused naming the key and the engine that reads it."""
    with pytest.raises(SceneError, match=r"dem\.liggghts_ranks.*got 2.*engine 'liggghts' only.*'reference'"):
        load_scene(case("dry_collapse_3d.yaml"), ["dem.liggghts_ranks=2"])
    with pytest.raises(SceneError, match=r"dem\.liggghts_input.*engine 'liggghts' only"):
        load_scene(case("dry_collapse_3d.yaml"), ["dem.liggghts_input=my.in"])
    with pytest.raises(SceneError, match=r"dem\.liggghts_ranks.*engine 'liggghts' only"):
        load_scene(case("dam_break_2d.yaml"), ["dem.liggghts_ranks=2"])               # a fluid-only scene too
    load_scene(case("dry_collapse_3d.yaml"), ["dem.liggghts_ranks=1"])           # the default is fine
