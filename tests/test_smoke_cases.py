"""Every case in cases/ loads, passes `sphdem check`, and runs one step with a finite state
(fluid: inside the density band)."""
import glob
import os

import numpy as np
import pytest

from conftest import CASES, ROOT
from coupler.cli import main
from coupler.scene.dem import has_dem
from coupler.run import make_run as Run
from coupler.scene.load import load_scene

ALL = sorted(glob.glob(os.path.join(CASES, "*.yaml")))
COUPLED_CASES = [p for p in ALL if has_dem(load_scene(p)) and load_scene(p)["fluid_blocks"]]
DEM_CASES = [p for p in ALL if has_dem(load_scene(p)) and p not in COUPLED_CASES]
FLUID_CASES = [p for p in ALL if p not in DEM_CASES and p not in COUPLED_CASES]


def test_there_are_cases():
    names = {os.path.basename(p) for p in ALL}
    assert {"dam_break_2d.yaml", "dam_break_3d.yaml", "static_tank_2d.yaml", "poiseuille_2d.yaml"} <= names
    assert {"dry_collapse_2d.yaml", "dry_collapse_3d.yaml", "cantilever_2d.yaml", "tension_block_2d.yaml",
            "impact_2d.yaml"} <= names
    assert {"sedimentation_2d.yaml", "sedimentation_3d.yaml", "two_phase_dam_break_2d.yaml", "elastic_gate_2d.yaml",
            "gate_failure_2d.yaml", "fpsi_failure_2d.yaml", "packed_bed_2d.yaml"} <= names


@pytest.mark.parametrize("path", COUPLED_CASES, ids=os.path.basename)
def test_coupled_case_runs_one_step(path, tmp_path):
    """One SPH step with the DEM sub-cycled inside: finite state on both sides, the momentum
    exchange zero to round-off, n_sub >= 1 sub-steps of at most the DEM step."""
    from coupler.run import make_run as CoupledRun
    scene = load_scene(path, ["output.progress=false", "report.type=none", "output.snapshots=[]"])
    run = CoupledRun(scene, str(tmp_path), quiet=True)
    dt, _, _ = run.solver.next_dt()
    run.scene["time"]["end"] = dt          # the run's own (resolved) copy of the scene
    run.execute()
    s, c = run.solver, run.coupling
    assert s.step_count == 1 and c.steps == 1
    assert c.n_sub >= 1 and dt / c.n_sub <= run.part("dem").dt * (1 + 1e-12)
    st = run.adapter.state()
    assert np.all(np.isfinite(st.x)) and np.all(np.isfinite(s.fluid.x)) and np.all(np.isfinite(s.fluid.acc))
    assert c.max_residual < 1e-12
    assert os.path.isfile(tmp_path / f"{scene['name']}.xdmf")


@pytest.mark.parametrize("path", COUPLED_CASES, ids=os.path.basename)
def test_check_prints_what_a_coupled_scene_implies(path, capsys):
    assert main(["check", path]) == 0
    out = capsys.readouterr().out
    for text in ("fluid +", "dt limits", "DEM (engine", "critical step", "n_sub =", "coupling: drag"):
        assert text in out


@pytest.mark.parametrize("path", DEM_CASES, ids=os.path.basename)
def test_dem_case_runs_one_step(path, tmp_path):
    from coupler.run import make_run as DEMRun
    scene = load_scene(path, ["output.progress=false", "report.type=none", "output.snapshots=[]"])
    run = DEMRun(scene, str(tmp_path), quiet=True)
    scene["time"]["end"] = run.part("dem").dt
    assert 0 < run.part("dem").dt <= run.part("dem").dt_critical
    run.execute()
    st = run.adapter.state()
    assert run.step == 1 and np.all(np.isfinite(st.x)) and np.all(np.isfinite(st.v))
    assert os.path.isfile(tmp_path / f"{scene['name']}.xdmf")


@pytest.mark.parametrize("path", FLUID_CASES, ids=os.path.basename)
def test_case_runs_one_step(path, tmp_path):
    scene = load_scene(path, ["output.progress=false", "report.type=none"])
    run = Run(scene, str(tmp_path), quiet=True)
    s = run.solver
    dt, binding, limits = s.next_dt()
    assert binding in limits and dt == limits[binding] > 0
    scene["time"]["end"] = dt
    run.execute()
    assert s.step_count == 1
    assert np.all(np.isfinite(s.fluid.x)) and np.all(np.isfinite(s.fluid.acc))
    band = scene["stability"]["density_band"]
    assert np.all((s.fluid.rhat / 1000.0 > band[0]) & (s.fluid.rhat / 1000.0 < band[1]))
    assert os.path.isfile(tmp_path / f"{scene['name']}.xdmf")


@pytest.mark.parametrize("path", DEM_CASES, ids=os.path.basename)
def test_check_prints_what_a_dem_scene_implies(path, capsys):
    assert main(["check", path]) == 0
    out = capsys.readouterr().out
    for text in ("DEM only", "particles", "bonds", "critical step", "dt =", "steps to", "run time"):
        assert text in out


@pytest.mark.parametrize("path", FLUID_CASES, ids=os.path.basename)
def test_check_prints_what_the_scene_implies(path, capsys):
    assert main(["check", path]) == 0
    out = capsys.readouterr().out
    for text in ("fluid +", "boundary particles", "h =", "c_s =", "dt limits", "binding:", "memory", "run time"):
        assert text in out


def test_scene_reference_is_up_to_date():
    from coupler.scene.schema import reference_markdown
    with open(os.path.join(ROOT, "docs", "scene_reference.md")) as fh:
        assert fh.read().strip() == reference_markdown().strip(), "run `make docs`"


def test_mass_exactly_conserved_in_periodic_flow(tmp_path):
    """Particles wrap across the periodic boundary; none is created or lost, masses are untouched."""
    scene = load_scene(os.path.join(CASES, "poiseuille_2d.yaml"),
                       ["time.end=0.05", "output.progress=false", "fluid_blocks=[{name: c, min: [0.0, 0.0], "
                        "max: [0.00048, 0.001], initial_pressure: zero, velocity: [0.002, 0.0]}]"])
    run = Run(scene, str(tmp_path), quiet=True)
    m0 = dict(zip(run.solver.fluid.id.tolist(), run.solver.fluid.m.tolist()))
    run.execute()
    f = run.solver.fluid
    assert dict(zip(f.id.tolist(), f.m.tolist())) == m0
    assert f.x[:, 0].min() >= 0.0 and f.x[:, 0].max() < 0.00048
