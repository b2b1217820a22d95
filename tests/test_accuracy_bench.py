"""Run time against error (`sphdem bench accuracy`, coupler/studies/accuracy.py): Richardson
extrapolation and the Pareto front on series with known answers, and the sweep's table from real
runs of the dam break."""
import csv
import json
import math
import os

import numpy as np
import pytest

from coupler.cli import main
from coupler.studies import accuracy, peer_pysph


def test_richardson_recovers_the_order_and_the_limit_of_a_power_law():
    """Z_h = Z_∞ + C h^p on three spacings halved each time: p and Z_∞ come back to round-off,
    for p = 1, 2 and a series whose error changes sign along T*."""
    T = np.linspace(1.0, 3.0, 41)
    limit = 1.0 + T + 0.1 * T**2
    for p in (1.0, 2.0):
        c = 0.3 * np.sin(2.0 * T)
        levels = [limit + c * h**p for h in (0.4, 0.2, 0.1)]
        order, ref, converging = accuracy.richardson(*levels)
        assert converging and order == pytest.approx(p, rel=1e-12)
        np.testing.assert_allclose(ref, limit, rtol=1e-12, atol=1e-12)


def test_richardson_on_converged_and_on_empty_series():
    """Identical medium and fine series are converged (p = inf, the fine series); series with no
    common point give p = NaN and are not converging."""
    T = np.linspace(1.0, 3.0, 11)
    order, ref, converging = accuracy.richardson(T + 0.1, T, T)
    assert converging and order == math.inf
    np.testing.assert_array_equal(ref, T)
    nan = np.full(11, np.nan)
    order, ref, converging = accuracy.richardson(nan, nan, nan)
    assert not converging and math.isnan(order)


def test_richardson_does_not_extrapolate_where_the_levels_oscillate():
    """A power law (p = 2) except at three points where the medium level overshoots (the two-phase
    front's early T* did): the reference there is the fine value, elsewhere the limit; three
    levels that oscillate everywhere do not converge."""
    T = np.linspace(1.0, 3.0, 41)
    limit = 1.0 + T
    levels = [limit + 0.2 * h**2 for h in (1.0, 0.5, 0.25)]
    levels[1] = levels[1].copy()
    levels[1][:3] = limit[:3] - 0.01                         # below the fine level: oscillating
    assert accuracy.oscillating(*levels).sum() == 3
    order, ref, converging = accuracy.richardson(*levels)
    assert converging
    np.testing.assert_array_equal(ref[:3], levels[2][:3])
    assert np.all(np.abs(ref[3:] - limit[3:]) < np.abs(levels[2][3:] - limit[3:]))
    osc = [T + 0.1, T - 0.05, T + 0.02]
    order, ref, converging = accuracy.richardson(*osc)
    assert order > 0.5 and not converging
    np.testing.assert_array_equal(ref, osc[-1])


def test_richardson_says_when_the_levels_do_not_converge():
    """Differences that do not shrink by more than √2 per halving: no extrapolation, the finest
    series is the reference and the order says why."""
    T = np.linspace(1.0, 3.0, 11)
    levels = [T + 0.1, T + 0.2, T + 0.35]          # growing differences
    order, ref, converging = accuracy.richardson(*levels)
    assert not converging and order < 0.5
    np.testing.assert_array_equal(ref, levels[-1])


def test_the_pareto_front_keeps_the_runs_no_other_run_beats_on_both():
    rows = [{"wall_s": 1.0, "err_converged": 0.3}, {"wall_s": 2.0, "err_converged": 0.1},
            {"wall_s": 3.0, "err_converged": 0.2}, {"wall_s": 0.5, "err_converged": 0.5},
            {"wall_s": 2.0, "err_converged": 0.1}, {"wall_s": 4.0, "err_converged": 0.05}]
    assert accuracy.pareto(rows) == [3, 0, 1, 4, 5]      # 2 is beaten by 1 (cheaper and better)
    # two runs at one cost whose errors differ by round-off are both on the front
    tie = [{"steps": 10, "err": 0.3}, {"steps": 20, "err": 0.1}, {"steps": 20, "err": 0.1 * (1 - 1e-13)}]
    assert accuracy.pareto(tie, cost="steps", error="err") == [0, 1, 2]


def test_the_dam_break_sweep_writes_its_table_from_the_runs(tmp_path, monkeypatch, capsys):
    """`sphdem bench accuracy dam_break_2d --levels 5 10 20` (no knobs, no warm-up): one CSV row
    per run with its particles, steps and wall time as its summary.json says, the front errors
    its own report computed, the error against the extrapolated front and the Pareto marks; the
    PNG, the markdown and the reference series are written.  (A pipeline test: the physics of
    the extrapolation is the power-law test above.)  The front converges at these levels: the
    differences between them shrink by more than √2 per halving (p > 0.5).  The draft preset's
    run (a/dx = 20 at CFL 0.4, coupler/scene/quality.py) is swept too, after the levels."""
    monkeypatch.setattr(accuracy.DamBreak, "knobs", ())
    monkeypatch.setattr(accuracy, "WARM_UP_END", None)       # the suite has compiled the dam break
    monkeypatch.setattr(peer_pysph, "available", lambda: False)   # PySPH's runs: the test below
    assert main(["bench", "accuracy", "dam_break_2d", "--levels", "5", "10", "20", "--out", str(tmp_path)]) == 0
    assert "benchmarks/peers/setup_pysph.sh" in capsys.readouterr().out
    base = tmp_path / "dam_break_2d"
    rows = list(csv.DictReader(open(base / "dam_break_2d.csv")))
    assert [r["run"] for r in rows] == ["a/dx=5", "a/dx=10", "a/dx=20", "a/dx=20 time.cfl=0.4"]
    for r in rows:
        run = base / "runs" / r["run"].replace("/", "").replace(" ", "_").replace("=", "-")
        sm = json.load(open(run / "summary.json"))
        rep = json.load(open(run / "front_errors.json"))
        assert int(r["steps"]) == sm["steps"] and float(r["wall_s"]) == pytest.approx(sm["wall_seconds"], rel=1e-3)
        assert float(r["err_martin_moyce"]) == pytest.approx(rep["max_abs_rel_error"], rel=1e-4)
    front = accuracy.pareto([{"wall_s": float(r["wall_s"]), "err_converged": float(r["err_converged"])} for r in rows])
    assert [int(r["pareto"]) for r in rows] == [int(i in front) for i in range(len(rows))]
    md = (base / "dam_break_2d.md").read_text()
    assert "Observed order" in md and "p = " in md
    order = float(md.split("p = ")[1].split(";")[0].split(" ")[0])
    assert order > 0.5 and math.isfinite(order)
    assert (base / "dam_break_2d.png").stat().st_size > 10000
    ref = np.loadtxt(base / "dam_break_2d_reference.csv", delimiter=",", skiprows=1)
    assert ref.shape == (41, 5) and np.all(np.isfinite(ref[:, 1]))


def test_a_pysph_front_is_measured_from_its_wall_face_in_the_sweeps_norms():
    """peer_pysph.row on a harness result whose front is Martin & Moyce's series itself (a 1 m
    column, its wall face half-way between the wall's inner layer at x = 0 and the first fluid
    column at x = dx): no error against Martin & Moyce at their points, and none against a
    converged reference equal to that series; the column's width and T* come from the face."""
    from coupler.reports.fluid import KO, MM_N2_2, front_errors, read_series
    dx, g = 0.02, 9.81
    face, a = 0.5 * dx, 1.0 + dx              # fluid columns at dx .. 1 + dx: a = (1 + dx + dx / 2) - face
    T, Z = read_series(MM_N2_2[-1])
    T = np.concatenate([[0.0], T])
    Z = np.concatenate([[(a - 0.5 * dx) / a], Z])             # t = 0: the column's last particles
    t = T / math.sqrt(2.0 * g / a)
    res = {"dx": dx, "particles_total": 1000, "steps": 500, "wall_run_s": 2.0, "ns_per_particle_step": 4000.0,
           "pysph_version": "1.0b2",
           "front": {"t": t.tolist(), "x_max": (Z * a + face).tolist(), "wall_face_x": face,
                     "column_width": float(Z[0] * a + face + 0.5 * dx - face)}}
    reference = np.interp(accuracy.T_GRID, T, Z)
    r = peer_pysph.row(res, accuracy.T_GRID, reference, front_errors, [MM_N2_2[-1]], KO)
    assert r["err_martin_moyce"] == pytest.approx(0.0, abs=1e-12)
    assert r["err_converged"] == pytest.approx(0.0, abs=1e-12)
    assert r["a_over_dx"] == pytest.approx(a / dx, rel=1e-12) and r["run"] == "PySPH a/dx=51"
    assert r["err_koshizuka_oka"] > 0.0                      # another experiment


def test_bench_accuracy_refuses_what_it_cannot_sweep(capsys):
    assert main(["bench", "accuracy", "impact_2d", "--out", "/tmp/never-written-accuracy"]) == 2
    assert "no sweep for case 'impact_2d'" in capsys.readouterr().err
    assert main(["bench", "accuracy", "dam_break_2d", "--levels", "10", "20", "30", "--out",
                 "/tmp/never-written-accuracy"]) == 2
    assert "twice the one before" in capsys.readouterr().err
    assert main(["bench", "accuracy", "dam_break_2d", "--levels", "0", "0", "0", "--out",
                 "/tmp/never-written-accuracy"]) == 2
    assert "> 0" in capsys.readouterr().err
    assert not os.path.exists("/tmp/never-written-accuracy/dam_break_2d")


def test_the_poiseuille_sweep_converges_to_the_exact_profile(tmp_path, monkeypatch):
    """`sphdem bench accuracy poiseuille_2d --levels 5 10 20` (no knobs): the steady profile's
    largest error against u = F y (L - y) / 2ν falls with every halving of the spacing, and the
    observed order the markdown states is log2 of the last two levels' errors."""
    monkeypatch.setattr(accuracy.Poiseuille, "knobs", ())
    monkeypatch.setattr(accuracy, "WARM_UP_END", None)
    assert main(["bench", "accuracy", "poiseuille_2d", "--levels", "5", "10", "20", "--out", str(tmp_path)]) == 0
    base = tmp_path / "poiseuille_2d"
    rows = list(csv.DictReader(open(base / "poiseuille_2d.csv")))
    assert [r["run"] for r in rows] == ["L/dx=5", "L/dx=10", "L/dx=20"]
    err = [float(r["err_velocity"]) for r in rows]
    assert err[0] > err[1] > err[2]
    md = (base / "poiseuille_2d.md").read_text()
    order = float(md.split("p = ")[1].split(" ")[0])
    assert order == pytest.approx(math.log2(err[1] / err[2]), abs=0.01)


def test_the_cantilever_sweep_at_six_rows_is_the_case_itself():
    """Cantilever.resolution(6) rebuilds cases/cantilever_2d.yaml's beam, clamp and tip boxes (the
    case's 6 rows at R = 1 mm) to 1e-5 m, and every level keeps the beam's depth H_n and length."""
    import yaml

    from dem_adapters.bonded_lattice import block_depth_2d
    with open(os.path.join(os.path.dirname(accuracy.Cantilever.scene), "cantilever_2d.yaml")) as fh:
        sc = yaml.safe_load(fh)
    sets = dict(s.split("=", 1) for s in accuracy.Cantilever().resolution(6))
    assert float(sets["dem_structures[0].radius"]) == pytest.approx(sc["dem_structures"][0]["radius"], rel=1e-12)
    for key, value in (("dem_structures[0].max", sc["dem_structures"][0]["max"]),
                       ("dem_constraints[0].max", [sc["dem_constraints"][0]["max"][0], None]),
                       ("dem_loads[0].min", [sc["dem_loads"][0]["min"][0], None]),
                       ("dem_loads[0].max", [sc["dem_loads"][0]["max"][0], None])):
        got = yaml.safe_load(sets[key])
        for g, want in zip(got, value):
            if want is not None:
                assert g == pytest.approx(want, abs=1e-5), key
    for n in (3, 12):
        s = dict(x.split("=", 1) for x in accuracy.Cantilever().resolution(n))
        r = float(s["dem_structures[0].radius"])
        assert block_depth_2d(n, r, 0.2) == pytest.approx(block_depth_2d(6, 1e-3, 0.2), rel=1e-12)
        assert yaml.safe_load(s["dem_structures[0].max"])[0] == pytest.approx(7 * r + 20 * block_depth_2d(n, r, 0.2))


def test_the_packed_bed_sweep_at_twelve_is_the_case_itself():
    """PackedBed.resolution(12) is cases/packed_bed_2d.yaml's Δx with its coupling length (the
    case's h_c = 'auto' = h = 1.3 Δx), and every level keeps that h_c (the bed seen the same)."""
    from coupler.scene.load import load_scene
    case_scene = load_scene(accuracy.PackedBed.scene)
    h_case = case_scene["sph"]["dx"] * case_scene["sph"]["h_over_dx"]
    for n in (12, 24, 48):
        sc = load_scene(accuracy.PackedBed.scene, accuracy.PackedBed().resolution(n))
        assert sc["sph"]["dx"] * n == pytest.approx(0.012, rel=1e-12)
        assert sc["coupling"]["smoothing_length"] == pytest.approx(h_case, rel=1e-12)
    assert load_scene(accuracy.PackedBed.scene, accuracy.PackedBed().resolution(12))["sph"]["dx"] == case_scene["sph"]["dx"]


def test_the_restitution_sweep_is_first_order_in_the_step(tmp_path, monkeypatch):
    """`sphdem bench accuracy restitution_2d --levels 20 40 80` (no knobs): the restitution's error
    against exp(−πβ/√(1−β²)) halves with the step (observed order 0.8-1.2: the dashpot sees the
    half-step velocity), the front is ranked by the runs' steps (the cost axis of this case), and
    every level's steps are t_end / (t_c / n)."""
    monkeypatch.setattr(accuracy.Restitution, "knobs", ())
    monkeypatch.setattr(accuracy, "WARM_UP_END", None)
    assert main(["bench", "accuracy", "restitution_2d", "--levels", "20", "40", "80", "--out", str(tmp_path)]) == 0
    base = tmp_path / "restitution_2d"
    rows = list(csv.DictReader(open(base / "restitution_2d.csv")))
    err = [float(r["err_restitution"]) for r in rows]
    assert err[0] > err[1] > err[2]
    order = float((base / "restitution_2d.md").read_text().split("p = ")[1].split(" ")[0])
    assert 0.8 < order < 1.2 and order == pytest.approx(math.log2(err[1] / err[2]), abs=0.01)
    t_c = accuracy.Restitution().t_contact
    for r, n in zip(rows, (20, 40, 80)):
        assert int(r["steps"]) == math.ceil(0.02 / (t_c / n) - 1e-9)
    assert [int(r["pareto"]) for r in rows] == [1, 1, 1]       # more steps, less error: all on the front
    # the front is ranked by the steps, the case's cost axis (its wall times are start-up noise)
    assert accuracy.Restitution.cost[0] == "steps"
    as_read = [{"steps": int(r["steps"]), "err": float(r["err_restitution"])} for r in rows]
    assert accuracy.pareto(as_read, cost="steps", error="err") == [i for i, r in enumerate(rows) if r["pareto"] == "1"]


def test_the_two_phase_sweep_has_the_case_as_its_middle_level_and_knob():
    """TwoPhaseDamBreak: level a/Δx = 33 with its h_c knob (3 mm) is cases/two_phase_dam_break_2d.yaml
    (Δx, h_c, domain); every level holds h_c = 3.9 mm >= its h, and wall layers of 4 Δx."""
    from coupler.scene.load import load_scene
    sweep = accuracy.TwoPhaseDamBreak()
    case_scene = load_scene(sweep.scene)
    knob = [(k, v) for k, vs in sweep.knobs for v in vs if k == "coupling.smoothing_length"]
    assert knob == [("coupling.smoothing_length", 0.003)]
    sc = load_scene(sweep.scene, sweep.resolution(33) + ["coupling.smoothing_length=0.003"])
    for key in ("dx", "h_over_dx"):
        assert sc["sph"][key] == pytest.approx(case_scene["sph"][key], rel=1e-12)
    assert sc["coupling"]["smoothing_length"] == case_scene["coupling"]["smoothing_length"]
    assert sc["domain"]["min"] == pytest.approx(case_scene["domain"]["min"], rel=1e-12)
    assert sc["domain"]["max"] == pytest.approx(case_scene["domain"]["max"], rel=1e-12)
    for n in sweep.levels:
        lv = load_scene(sweep.scene, sweep.resolution(n))
        assert lv["sph"]["dx"] * n == pytest.approx(sweep.width, rel=1e-12)
        assert lv["coupling"]["smoothing_length"] >= lv["sph"]["dx"] * lv["sph"]["h_over_dx"] * (1 - 1e-12)
    assert [label for label, _, _ in sweep.runs()][:3] == ["a/dx=16.5", "a/dx=33", "a/dx=66"]


def test_the_elastic_gate_sweep_extrapolates_its_peak(tmp_path):
    """ElasticGate: a/Δx = 100 is cases/elastic_gate_2d.yaml (Δx, domain); `finish` extrapolates
    the peak and its time from three levels: synthetic peaks P(h) = P∞ + C h² (h halving) give
    p = 2 and P∞ to round-off, and every row's error is against P∞."""
    from coupler.scene.load import load_scene
    sweep = accuracy.ElasticGate()
    case_scene = load_scene(sweep.scene)
    sc = load_scene(sweep.scene, sweep.resolution(100))
    assert sc["sph"]["dx"] == pytest.approx(case_scene["sph"]["dx"], rel=1e-12)
    assert sc["domain"]["min"] == pytest.approx(case_scene["domain"]["min"], rel=1e-12)
    p_inf, t_inf = 0.0368, 0.118
    rows = [{"run": f"a/dx={n}", "peak_dx_m": p_inf + 0.5 / n**2, "peak_time_s": t_inf - 0.2 / n**2}
            for n in (50, 100, 200)]
    order, converging, lines = sweep.finish(rows, [None] * 3, (50, 100, 200), str(tmp_path))
    assert converging and order == pytest.approx(2.0, abs=1e-9)
    for r, n in zip(rows, (50, 100, 200)):
        assert r["err_converged"] == pytest.approx(0.5 / n**2 / p_inf, rel=1e-6)
        assert r["err_peak_time"] == pytest.approx(0.2 / n**2 / t_inf, rel=1e-6)
    assert f"{1e3 * p_inf:.2f} mm" in lines[0]
    # a peak that oscillates between the levels is not extrapolated: the finest level's is the reference
    rows = [{"run": f"a/dx={n}", "peak_dx_m": v, "peak_time_s": 0.118} for n, v in ((50, 0.039), (100, 0.0365), (200, 0.0370))]
    order, converging, lines = sweep.finish(rows, [None] * 3, (50, 100, 200), str(tmp_path))
    assert not converging and rows[2]["err_converged"] == 0.0 and "not converging" in lines[0]
    # a run whose largest displacement is at its end is named
    rows[0]["peak_time_s"] = sweep.end
    assert "a/dx=50" in sweep.finish(rows, [None] * 3, (50, 100, 200), str(tmp_path))[2][-1]


def test_reuse_reads_the_runs_again_without_running_them(tmp_path, monkeypatch):
    """`bench accuracy --reuse` takes every run folder that holds a completed run to the case's end:
    nothing is run again (no summary.json rewritten) and the CSV is the same; a folder whose run
    ended elsewhere (a warm-up, another time.end) is not reused."""
    monkeypatch.setattr(accuracy.Restitution, "knobs", ())
    monkeypatch.setattr(accuracy, "WARM_UP_END", None)
    args = ["bench", "accuracy", "restitution_2d", "--levels", "20", "40", "80", "--out", str(tmp_path)]
    assert main(args) == 0
    base = tmp_path / "restitution_2d"
    csv_before = (base / "restitution_2d.csv").read_text()
    summaries = sorted(base.glob("runs/*/summary.json"))
    stamps = [p.stat().st_mtime_ns for p in summaries]
    assert main(args + ["--reuse"]) == 0
    assert [p.stat().st_mtime_ns for p in summaries] == stamps
    assert (base / "restitution_2d.csv").read_text() == csv_before
    sm = json.loads(summaries[0].read_text())
    sm["time"] = 0.5 * sm["time"]
    summaries[0].write_text(json.dumps(sm))
    assert accuracy.reusable(str(summaries[0].parent), accuracy.Restitution()) is None


def _member(d, status="completed", first_break=None, height=0.03, end=0.035):
    """A member folder as `sphdem run` leaves it: summary.json with the report's figures."""
    os.makedirs(d, exist_ok=True)
    report = {"type": "structure_failure", "breaks": 0 if first_break is None else 3,
              "first_break_s": first_break, "first_breaks_height_fraction_mean": height}
    with open(os.path.join(d, "summary.json"), "w") as fh:
        json.dump({"status": status, "scene": "fpsi_failure_2d", "time": end, "report": report,
                   "fluid_extremes": {"rho_min": 0.99, "rho_max": 1.01}}, fh)


def test_an_ensemble_sweep_takes_the_median_over_the_members_that_broke(tmp_path):
    """EnsembleSweep (FPSI, gate failure): a row is the median of the first break over its members
    that completed and broke, its spread (max − min)/median; members without a break are counted,
    not averaged in; the converged value is Richardson of the levels' medians (t(h) = t∞ − C h:
    p = 1 and t∞ to round-off), every row's error against it; `done` holds only when every member
    completed to the sweep's end (what --reuse takes)."""
    sweep = accuracy.FpsiFailureWeak()
    sweep.members = 4
    t_inf = 0.025
    rows = []
    for n in sweep.levels:
        run_dir = tmp_path / f"a{n}"
        base = t_inf - 0.2 / n
        for k, f in enumerate((1.0, 1.001, 0.999, 1.002)):
            _member(str(run_dir / f"member_{k}"), first_break=base * f, end=sweep.end)
        assert sweep.done(str(run_dir))
        row, _ = sweep.measure(str(run_dir))
        assert row["reached"] == 4 and row["median"] == pytest.approx(base * 1.0005, rel=1e-12)
        assert row["spread"] == pytest.approx(0.003 / 1.0005, rel=1e-9)
        row["run"] = f"a/dx={n:g}"
        rows.append(row)
    order, converging, lines = sweep.finish(rows, [None] * 3, sweep.levels, str(tmp_path))
    assert converging and order == pytest.approx(1.0, abs=1e-9)
    for r, n in zip(rows, sweep.levels):
        assert r["err_converged"] == pytest.approx(0.2 / n * 1.0005 / (t_inf * 1.0005), rel=1e-6)
    assert "larger than the spread" in lines[1] and "Every member" in lines[2]
    # a member that did not break is left out of the median and named; one that stopped early
    # makes the folder not reusable
    d = tmp_path / "a66"
    _member(str(d / "member_3"), first_break=None, end=sweep.end)
    row, _ = sweep.measure(str(d))
    assert row["reached"] == 3 and row["median"] == pytest.approx((t_inf - 0.2 / 66) * 1.0)
    rows[2].update(row, run="a/dx=66")
    assert "a/dx=66 (4 of 4 completed, 3 broke)" in sweep.finish(rows, [None] * 3, sweep.levels, str(tmp_path))[2][2]
    _member(str(d / "member_3"), status="stopped", first_break=0.02, end=sweep.end)
    assert not sweep.done(str(d))
    assert sweep.measure(str(d))[0]["completed"] == 3
    # a member the stability policy stopped: no report, its break log and failure.json; it ended
    # (reusable), is not completed, and its first break counts
    _member(str(d / "member_3"), status="unstable", end=0.6 * sweep.end)
    os.remove(d / "member_3" / "summary.json")
    with open(d / "member_3" / "summary.json", "w") as fh:
        json.dump({"status": "unstable", "scene": "fpsi_failure_2d", "time": 0.6 * sweep.end, "report": None}, fh)
    (d / "member_3" / "failure.json").write_text("{}")
    (d / "member_3" / "breaks.csv").write_text("# broken bonds\ntime_s,id_a,id_b,mode,sigma_Pa,tau_Pa\n"
                                               "0.0123,1,2,tension,2e4,0\n0.0125,3,4,tension,2e4,0\n")
    assert sweep.done(str(d))
    row, _ = sweep.measure(str(d))
    assert row["completed"] == 3 and row["reached"] == 4 and row["spread"] > 0.4
    # a finest level where no member broke by the end: no order, no converged value, and said so
    for k in range(4):
        _member(str(d / f"member_{k}"), first_break=None, end=sweep.end)
    row, _ = sweep.measure(str(d))
    assert row["reached"] == 0 and math.isnan(row["median"])
    rows[2].update(row, run="a/dx=66")
    order, converging, lines = sweep.finish(rows, [None] * 3, sweep.levels, str(tmp_path))
    assert math.isnan(order) and not converging
    assert "At a/dx=66 no member broke by the runs' end" in lines[0] and "0 broke" in lines[2]
    assert all(math.isnan(r["err_converged"]) for r in rows)


def test_the_fpsi_and_gate_failure_sweeps_have_their_cases_as_the_middle_level():
    """FpsiFailure(Weak) at a/Δx = 33 with the h_c knob is cases/fpsi_failure_2d.yaml (the weak one
    with the demo's strengths); GateFailure at 33 is cases/gate_failure_2d.yaml; every level holds
    h_c >= h and the runs end past the case's first break."""
    from coupler.scene.load import load_scene
    for cls, first in ((accuracy.FpsiFailure, 0.041), (accuracy.FpsiFailureWeak, 0.0178), (accuracy.GateFailure, 0.1416)):
        sweep = cls()
        case_scene = load_scene(sweep.scene)
        hc = ["coupling.smoothing_length=0.003"] if cls is not accuracy.GateFailure else []
        sc = load_scene(sweep.scene, list(sweep.overrides) + sweep.resolution(33) + hc)
        assert sc["sph"]["dx"] == pytest.approx(case_scene["sph"]["dx"], rel=1e-12)
        assert sc["coupling"]["smoothing_length"] == case_scene["coupling"]["smoothing_length"]
        assert sc["domain"]["min"] == pytest.approx(case_scene["domain"]["min"], rel=1e-12)
        assert sc["domain"]["max"] == pytest.approx(case_scene["domain"]["max"], rel=1e-12)
        assert sweep.end > 1.5 * first
        for n in sweep.levels:
            lv = load_scene(sweep.scene, list(sweep.overrides) + sweep.resolution(n))
            assert lv["sph"]["dx"] * n == pytest.approx(sweep.width, rel=1e-12)
            if lv["coupling"]["smoothing_length"] != "auto":
                assert lv["coupling"]["smoothing_length"] >= lv["sph"]["dx"] * lv["sph"]["h_over_dx"] * (1 - 1e-12)
    weak = load_scene(accuracy.FpsiFailureWeak.scene, list(accuracy.FpsiFailureWeak.overrides))
    assert weak["dem_structures"][0]["tensile_strength"] == 2.0e4 and weak["dem_structures"][0]["shear_strength"] == 4.0e4
