"""Normal impact of two discs (cases/restitution_2d.yaml, report.type restitution): the report's
restitution and contact time, read from the free flight before and after the contact, against the
damped oscillator's closed forms (PAPER.md eqs. 9, 15), and how the reference DEM's error falls
with the steps per contact.

The integrator is velocity Verlet with the forces at the new positions and the half-step
velocities (dem_adapters/reference/engine.py), as LIGGGHTS' nve/sphere: the dashpot sees a velocity
half a step old, so a damped contact's restitution is first order in dt (measured 15.5 / 5.8 / 3.0 /
1.5 / 0.8 / 0.4% at 10 / 20 / 40 / 80 / 160 / 320 steps per contact, β = 0.3), while an undamped
contact's time is second order."""
import json
import math
import os
import re

import pytest

from conftest import case

BETA = 0.3
OMEGA0 = math.sqrt(5.0e5 / (2500.0 * math.pi * 1.0e-4 / 2.0))     # k = K^n/2, m_eff = m/2
T_C = math.pi / (OMEGA0 * math.sqrt(1.0 - BETA**2))


def impact(out_dir, steps_per_contact, extra=()):
    from coupler.cli import make_run
    from coupler.scene.load import load_scene
    scene = load_scene(case("restitution_2d.yaml"),
                       [f"dem.dt={T_C / steps_per_contact!r}", "output.progress=false", *extra])
    make_run(scene, str(out_dir), quiet=True).execute()
    with open(os.path.join(out_dir, "restitution.json")) as fh:
        return json.load(fh)


def test_the_report_reads_the_closed_forms_and_first_order_convergence(tmp_path):
    """The report's closed forms are the oscillator's; the error halves with dt (order 1 ± 0.15
    over 80 -> 160 steps per contact), and the Richardson extrapolation of e and t_c from those two
    runs (order 1) meets the closed forms to 0.1%: the only error left is the step."""
    a = impact(tmp_path / "n80", 80)
    b = impact(tmp_path / "n160", 160)
    assert a["restitution_exact"] == pytest.approx(math.exp(-math.pi * BETA / math.sqrt(1 - BETA**2)), rel=1e-12)
    assert a["contact_time_exact_s"] == pytest.approx(T_C, rel=1e-12)
    assert a["after_contact"] and b["after_contact"]
    assert a["closing_speed_m_s"] == pytest.approx(1.0, rel=1e-12)       # ±0.5 m/s, free flight
    err_a, err_b = abs(a["ratio"] - 1.0), abs(b["ratio"] - 1.0)
    assert 0.85 < math.log2(err_a / err_b) < 1.15, (err_a, err_b)
    for key, exact in (("restitution", "restitution_exact"), ("contact_time_s", "contact_time_exact_s")):
        extrapolated = 2.0 * b[key] - a[key]
        assert extrapolated == pytest.approx(b[exact], rel=1e-3), key


def test_an_undamped_contact_is_elastic_and_second_order(tmp_path):
    """β = 0: the contact time π/ω0 is second order (0.42% at 10 steps per contact, 0.025% at 40:
    the error falls > 8x per 4x steps), and e = 1 to 1.5% at 10 steps and to 0.05% at 40.  e's error
    depends on where in a step the contact starts and ends (measured 0.990-1.011 over 9-11 steps,
    within 2.3e-4 over 38-42), so the bounds hold for any phase, not one."""
    undamped = ["dem_particles[0].damping_normal=0.0", "dem_particles[1].damping_normal=0.0"]
    per_undamped = 1.0 / math.sqrt(1 - BETA**2)            # impact() counts steps per damped t_c
    coarse = impact(tmp_path / "n10", 10 * per_undamped, undamped)
    fine = impact(tmp_path / "n40", 40 * per_undamped, undamped)
    assert coarse["contact_time_exact_s"] == pytest.approx(math.pi / OMEGA0, rel=1e-12)
    assert coarse["restitution"] == pytest.approx(1.0, abs=0.015)
    assert fine["restitution"] == pytest.approx(1.0, abs=5e-4)
    assert coarse["contact_time_ratio"] == pytest.approx(1.0, abs=5e-3)
    assert fine["contact_time_ratio"] == pytest.approx(1.0, abs=5e-4)
    assert abs(coarse["contact_time_ratio"] - 1) / abs(fine["contact_time_ratio"] - 1) > 8.0


def test_the_clipped_law_restitutes_as_schwager_poeschel(tmp_path):
    """dem.attractive_normal_force false: e against Schwager & Pöschel's clipped oscillator and the
    overlap's duration (force-free after the force vanishes) against its closed form, each to 1% at
    160 steps per contact; livelier than the linear law's e."""
    from coupler.reports.contact_law import clipped_restitution
    rep = impact(tmp_path / "clip", 160, ["dem.attractive_normal_force=false"])
    assert rep["restitution_exact"] == pytest.approx(clipped_restitution(BETA)[0], rel=1e-12)
    assert rep["restitution_exact"] > math.exp(-math.pi * BETA / math.sqrt(1 - BETA**2))
    assert rep["ratio"] == pytest.approx(1.0, abs=0.01)
    assert rep["contact_time_ratio"] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("sets, key", [
    (["dem_particles[1].positions=[[0.015, 0.0], [0.04, 0.0]]"], "dem_particles"),
    (["dem_particles[1].damping_normal=0.1"], "dem_particles[1].damping_normal"),
    (["gravity=[0.0, -9.81]"], "report.type"),
    (["gravity="], "report.type"),                 # unset: the default (0, -9.81); the fuzzer found it
])
def test_a_scene_the_report_cannot_read_is_refused_at_load(sets, key):
    """report.type restitution needs two single free particles with one damping ratio and no
    gravity; anything else is refused when the scene loads (not after the run), naming the key."""
    from coupler.scene.load import load_scene
    from coupler.scene.schema import SceneError
    with pytest.raises(SceneError, match=re.escape(f"scene key '{key}'")):
        load_scene(case("restitution_2d.yaml"), sets)
