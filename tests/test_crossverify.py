"""`sphdem crossverify` (coupler/studies/crossverify.py): the two-body scenes against their analytic
values on the reference DEM, each installed engine against the reference within the tolerance or
with its documented modelling difference, and the command's table, plots and bad input.  The
whole set (collapse, bonded beam and block, coupled sedimentation) runs under `make validate`."""
import json
import os
import subprocess
import sys

import pytest

from coupler.studies import crossverify as cv
from dem_adapters import registry

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONTACT_SCENES = ["normal_impact", "normal_impact_no_pull", "oblique_impact", "sliding_disc"]


@pytest.fixture(scope="module")
def contact_rows(tmp_path_factory):
    engines = ["reference"] + [e for e in cv.installed_engines() if e != "reference"]
    rows, histories, _ = cv.run(engines, str(tmp_path_factory.mktemp("crossverify")), CONTACT_SCENES, quiet=True)
    return engines, {(r.scene, r.quantity): r for r in rows}, histories


def test_reference_contacts_equal_the_linear_spring_dashpot_solution(contact_rows):
    """Head-on, β_n = 0.3: restitution exp(-πβ/√(1-β²)) = 0.3723 to 0.1% and the contact lasts
    π/(ω0 √(1-β²)) to one step of 1e-7 s (0.1%); with the force clipped at zero, Schwager &
    Pöschel's 0.4510 to 0.1% (measured 0.45122) and their t_c to two steps (the count starts a
    step in; measured 9.59e-5 against 9.604e-5 s); a disc set sliding rolls at 2/3 of v0 to 1%
    (measured 0.9959: the floor's tangential spring still holds a little of the speed)."""
    _, rows, _ = contact_rows
    for q in ("restitution", "duration_s"):
        r = rows[("normal_impact", q)]
        assert r.values["reference"] == pytest.approx(r.expected, rel=1e-3), q
    r = rows[("normal_impact_no_pull", "restitution")]
    assert r.values["reference"] == pytest.approx(r.expected, rel=1e-3)
    r = rows[("normal_impact_no_pull", "duration_s")]
    assert abs(r.values["reference"] - r.expected) <= 2e-7
    r = rows[("sliding_disc", "rolling_speed_over_v0")]
    assert r.values["reference"] == pytest.approx(2.0 / 3.0, rel=0.01)


def test_every_engine_within_tolerance_or_with_its_documented_difference(contact_rows):
    """Each installed engine's two-body rows pass their 1% or fail only where crossverify.KNOWN
    names the modelling difference; a model an engine cannot run (crossverify.CANNOT: YADE's
    normal force is always clipped at zero) is n/a with its reason, and the like-for-like scene
    beside it (normal_impact_no_pull, every engine with the force clipped) passes."""
    engines, rows, _ = contact_rows
    others = [e for e in engines if e != "reference"]
    if not others:
        pytest.skip("no engine other than the reference is installed")
    for (scene, q), r in rows.items():
        for e in others:
            if (scene, e) in cv.CANNOT:
                assert r.values[e] is None and r.why_not[e] == cv.CANNOT[(scene, e)]
                continue
            if (scene, e) in cv.KNOWN:
                continue
            assert r.passed(e), (scene, q, e, r.values)
    for e in others:
        assert rows[("normal_impact_no_pull", "restitution")].passed(e), e


def test_the_command_prints_the_table_writes_plots_and_refuses_bad_engines(tmp_path):
    """The CLI on one scene and the reference alone: exit 0, a row per quantity, the JSON and the
    PNG; an unknown engine in --backends is exit 2 naming the option and the allowed ones."""
    cmd = [sys.executable, "-m", "coupler.cli", "crossverify", "--backends", "reference", "--only",
           "oblique_impact", "--out", str(tmp_path)]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "| oblique_impact | spin_after_rad_s [rad/s] |" in p.stdout
    data = json.load(open(tmp_path / "crossverify.json"))
    assert [r["quantity"] for r in data["rows"]] == ["spin_after_rad_s", "tangential_velocity_after_m_s"]
    assert (tmp_path / "oblique_impact.png").stat().st_size > 1000
    bad = subprocess.run([sys.executable, "-m", "coupler.cli", "crossverify", "--backends", "reference,nope"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert "--backends: unknown engine 'nope'" in bad.stderr and "reference" in bad.stderr


def test_an_engine_without_bonds_gets_na_with_the_reason_not_a_pass():
    """A bonded scene on an engine without bonds: the row has no value and says why."""
    others = [e for e in cv.installed_engines() if e != "reference" and not registry.get(e).capabilities.supports_bonds]
    if not others:
        pytest.skip("every installed engine has bonds")
    row = cv.Row("bonded_beam", "tip_deflection_m", "m", cv.TOL_BEAM, values={"reference": 1.0, others[0]: None},
                 why_not={others[0]: "no bonds"})
    assert row.passed(others[0]) is None
    assert "n/a" in cv.markdown([row], ["reference", others[0]])


def test_a_chaotic_row_compares_the_members_means_and_shows_their_range():
    """Members' values: the row's value is their mean, the difference is between means, and the
    table cell gives the count and the range."""
    row = cv.Row("dry_collapse", "com_x_at_0.3s_m", "m", cv.TOL_COLLAPSE,
                 values={"reference": 1.0, "other": 1.02}, members={"reference": [0.99, 1.01], "other": [1.0, 1.04]})
    assert row.difference("other") == pytest.approx(0.02) and row.passed("other")
    table = cv.markdown([row], ["reference", "other"])
    assert "1 (mean of 2: 0.99..1.01)" in table and "1.02 (mean of 2: 1..1.04)" in table


def test_a_failed_run_is_a_fail_not_an_na(tmp_path):
    """An engine's run that raised, or the reference's, fails the comparison (the command's exit
    is then 1): a crash must not pass as 'cannot run'; the JSON says which failed."""
    row = cv.Row("dry_collapse", "com_x_at_0.3s_m", "m", cv.TOL_COLLAPSE, values={"reference": 1.0, "other": None},
                 why_not={"other": "failed: boom"}, failed={"other"})
    assert row.passed("other") is False and "other FAIL" in cv.markdown([row], ["reference", "other"])
    cv.write([row], ["reference", "other"], {}, str(tmp_path))
    data = json.load(open(tmp_path / "crossverify.json"))
    assert data["rows"][0]["failed"] == ["other"] and data["rows"][0]["passed"] == {"other": False}
    row = cv.Row("dry_collapse", "com_x_at_0.3s_m", "m", cv.TOL_COLLAPSE, values={"reference": None, "other": 1.0},
                 why_not={"reference": "failed: boom"}, failed={"reference"})
    assert row.passed("other") is False


def test_crossverify_members_below_one_is_refused_naming_the_option():
    bad = subprocess.run([sys.executable, "-m", "coupler.cli", "crossverify", "--members", "0"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert "--members: got 0" in bad.stderr and "dry_collapse" in bad.stderr


@pytest.mark.validate
def test_the_whole_set_on_every_installed_engine(tmp_path):
    """Every scene on every installed engine: the reference meets the analytic values where its
    model has them exactly (the beam's Euler-Bernoulli deflection to 3%, measured 0.975; the drag
    law's terminal velocity to 1%, measured 1.0026), and every engine that runs a scene is within
    its tolerance or fails where crossverify.KNOWN says why; the dry collapse's rows compare the
    means of 4 members per engine (measured 2026-12-21: centre of mass x 1.34% LIGGGHTS, 0.32%
    YADE; y 1.75%, 1.39%).  Not asserted: the block's peak stress against the uniform-strain
    prediction (0.867 of it: the grip concentrates the stress, docs/validation.md)."""
    engines = ["reference"] + [e for e in cv.installed_engines() if e != "reference"]
    rows, _, _ = cv.run(engines, str(tmp_path), quiet=True)
    print(cv.markdown(rows, engines))
    exact = {"bonded_beam": 0.03, "coupled_sedimentation": 0.01}
    for r in rows:
        assert r.values["reference"] is not None, (r.scene, r.why_not)
        if r.scene in exact:
            assert r.values["reference"] == pytest.approx(r.expected, rel=exact[r.scene]), (r.scene, r.quantity)
        if r.scene == "dry_collapse":
            assert all(len(m) == cv.MEMBERS for m in r.members.values()), r.members
        for e in engines[1:]:
            if r.values.get(e) is not None and (r.scene, e) not in cv.KNOWN:
                assert r.passed(e), (r.scene, r.quantity, e, r.values)
