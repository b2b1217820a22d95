"""Packed bed (cases/packed_bed_2d.yaml): the piezometric pressure drop across a fixed bed of discs
(ε = 0.497) in a doubly periodic channel driven by a body force g_x, against Ergun's equation at
the bed's interior voidage and the measured superficial velocity, within 10%, at two flow rates:

- g_x = 0.625 m/s²: U ≈ 1 mm/s, Re_p = ρ U d/μ ≈ 0.4 (viscous; Ergun's inertial term ~1%);
- g_x = 15 m/s²: U ≈ 2 cm/s, Re_p ≈ 8 (the inertial term ~15% of the drop).

The report (coupler.reports.coupled.packed_bed) averages the last half of the run (frames every
2 ms from 12 to 24 ms).  The flow is steady there to within 5% (checked: spread of the frames' U
and its linear drift over the window; measured ~2.5%, at both rates), and the bed carries the
whole body force: drop = ρ0 g_x L_x (the body-force balance, exact in steady state).  The drift
and a velocity noise that sets in after ~0.04 s come from the background pressure (the case's
header has the measurements), so the runs stop at 0.024 s.  The voidage the coupling sees in the
bed (eq. 18 averaged over the fluid in its interior) must be the bed's own.
Measured: g_x = 0.625: U = 0.981 mm/s, drop / Ergun = 0.992, / balance 1.008;
          g_x = 15:    U = 20.18 mm/s, Re_p 8.1, drop / Ergun = 0.983, / balance 1.008."""
import json
import os

import pytest

from conftest import case


def run_bed(out_dir, gx, extra=()):
    from coupler.cli import make_run
    from coupler.scene.load import load_scene
    scene = load_scene(case("packed_bed_2d.yaml"), [f"gravity=[{gx},0.0]", "output.progress=false", *extra])
    make_run(scene, str(out_dir), quiet=True).execute()
    with open(os.path.join(out_dir, "packed_bed.json")) as fh:
        return json.load(fh)


def check_bed(rep, re_min, re_max):
    print({k: rep[k] for k in ("superficial_velocity_m_s", "particle_reynolds", "ergun_inertial_share", "voidage",
                               "voidage_fluid_interior", "ratio_to_ergun", "ratio_to_balance", "velocity_spread",
                               "velocity_drift", "frames_averaged")})
    # the flow rate asked for (and not a transient): Re_p in range, steady over the averaged frames
    assert re_min < rep["particle_reynolds"] < re_max
    assert rep["frames_averaged"] >= 5
    assert rep["velocity_spread"] < 0.05 and abs(rep["velocity_drift"]) < 0.05
    assert rep["gradient_spread"] < 0.05
    # the voidage of the lattice (d = 0.4 mm at 0.5 mm pitch: 1 - π/6.25) is what the fluid sees inside the bed
    assert rep["voidage"] == pytest.approx(1.0 - 3.141592653589793 * 0.04 / 0.25, rel=1e-12)
    assert rep["voidage_fluid_interior"] == pytest.approx(rep["voidage"], abs=2e-3)
    # steady state: the bed carries the body force; and Ergun within 10%
    assert rep["ratio_to_balance"] == pytest.approx(1.0, abs=0.03)
    assert rep["ratio_to_ergun"] == pytest.approx(1.0, abs=0.10)


def test_viscous_flow_matches_ergun(tmp_path):
    check_bed(run_bed(tmp_path, 0.625), 0.2, 1.0)


def test_inertial_flow_matches_ergun(tmp_path):
    rep = run_bed(tmp_path, 15.0)
    assert rep["ergun_inertial_share"] > 0.1
    check_bed(rep, 5.0, 20.0)
