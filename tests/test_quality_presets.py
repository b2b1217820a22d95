"""`quality: draft | standard | fine` (coupler/scene/quality.py): what a preset sets, its bad
input, and that each preset is what the committed dam-break sweep measured: its run is in the
sweep, its stated error is the measured one and within its bound, and no cheaper measured run is
within that bound (benchmarks/results/accuracy/dam_break_2d/dam_break_2d.csv, written by
`sphdem bench accuracy`).  Whether a preset's own run meets its bound within 20% of the stated
time is benchmarks/presets.py (`make bench`): a timed run is not a unit test."""
import csv
import os

import pytest
import yaml

from conftest import ROOT, case
from coupler.run import make_run
from coupler.scene.load import load_scene
from coupler.scene.quality import PRESETS
from coupler.scene.schema import SceneError, resolve
from coupler.scene.written import written_out

SWEEP = os.path.join(ROOT, "benchmarks", "results", "accuracy", "dam_break_2d", "dam_break_2d.csv")
A = 0.05715


@pytest.mark.parametrize("level", sorted(PRESETS))
def test_a_preset_sets_the_spacing_from_the_column_and_its_cfl(level):
    """dam_break_2d: L is the column's width a (its smaller side); dx = a / n, the preset's CFL;
    the saved scene resolves to the same values (a resumed run rebuilds what ran)."""
    scene = load_scene(case("dam_break_2d.yaml"), [f"quality={level}"])
    p = PRESETS[level]
    assert scene["sph"]["dx"] == pytest.approx(A / p.per_length, rel=1e-12)
    assert scene["time"]["cfl"] == p.cfl
    again = resolve(yaml.safe_load(yaml.safe_dump(written_out(scene))))
    from coupler.scene.load import check_loaded
    check_loaded(again)
    assert again["sph"]["dx"] == scene["sph"]["dx"] and again["time"]["cfl"] == p.cfl


def test_check_prints_what_the_preset_set_and_its_expected_error():
    scene = load_scene(case("dam_break_2d.yaml"), ["quality=standard"])
    run = make_run(scene, os.devnull, quiet=True)
    text = run.describe()
    assert "quality: standard sets sph.dx = 0.001429 m (L/40" in text and "'column'" in text
    p = PRESETS["standard"]
    assert f"within {100 * p.bound:.3g}% of the converged front (measured {100 * p.measured_error:.3g}%" in text
    assert "estimated run time ~" in text
    other = load_scene(case("static_tank_2d.yaml"), ["quality=draft"])
    assert other["sph"]["dx"] == pytest.approx(0.2 / 20)
    # the tank's 3 layers at dx = 0.01 m reach 0.025 m past its box; the case's domain (0.016 m
    # beyond it) grows to hold them, on the closed faces only
    assert other["domain"]["min"] == pytest.approx([-0.03, -0.03]) and other["domain"]["max"] == pytest.approx([0.23, 0.3])
    assert "an indication" in make_run(other, os.devnull, quiet=True).describe()


def test_bad_presets_name_the_key():
    with pytest.raises(SceneError) as exc:
        load_scene(case("dam_break_2d.yaml"), ["quality=ultra"])
    assert "'quality'" in str(exc.value) and "draft, standard, fine" in str(exc.value)
    with pytest.raises(SceneError) as exc:
        load_scene(case("cantilever_2d.yaml"), ["quality=draft"])
    assert "'quality'" in str(exc.value) and "no fluid_blocks" in str(exc.value)


def _sweep():
    with open(SWEEP) as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("level", sorted(PRESETS))
def test_a_preset_is_the_cheapest_measured_run_within_its_bound(level):
    p = PRESETS[level]
    rows = _sweep()
    mine = next((r for r in rows if r["run"] == p.sweep_run), None)
    assert mine is not None, f"{p.sweep_run!r} is not in {SWEEP}: rerun `sphdem bench accuracy dam_break_2d`"
    err = float(mine["err_converged"])
    assert p.measured_error == pytest.approx(err, rel=1e-3)
    assert err <= p.bound
    # the runs a preset could pick: a resolution level alone or with a CFL (presets leave the
    # physics model, α, δ-SPH, kernel and h/dx, to the scene)
    eligible = [r for r in rows if all(k.startswith("time.cfl=") for k in r["run"].split()[1:])]
    cheaper = [r["run"] for r in eligible if float(r["wall_s"]) < float(mine["wall_s"]) and float(r["err_converged"]) <= p.bound]
    assert not cheaper, f"{level}: {cheaper} meet {p.bound} for less time than {p.sweep_run}"
