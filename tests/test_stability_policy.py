"""The tension floor (sph.tension), the violation policy (stability.on_violation) and the output
folder guard.  Physics asserted: the floor holds p >= -limit B exactly and changes nothing above
it; excluded particles take exactly their mass and momentum out of the fluid (fluid + excluded
mass = the start mass), every one logged once; the cap stops the run with a diagnosis."""
import csv
import json
import os

import numpy as np
import pytest

from coupler.cli import prepare_out
from coupler.run import make_run as Run
from coupler.scene.load import load_scene
from coupler.scene.schema import SceneError
from sph import pair_loops, terms
from sph.output import read_frame
from sph.stability import InstabilityError
from tests.conftest import case


def test_tension_floor_holds_pressure_at_minus_limit_b():
    rho0, b, gamma, limit = 1000.0, 5.0e4, 7.0, 0.01
    floor = terms.tension_floor("clip", rho0, b, gamma, 0.0, limit)
    assert floor == pytest.approx(rho0 * (1 - limit) ** (1 / gamma), rel=1e-15)
    assert terms.tension_floor("keep", rho0, b, gamma, 0.0, limit) == 0.0
    # with a background pressure the floor is where the total pressure is -limit B
    fb = terms.tension_floor("clip", rho0, b, gamma, 0.2 * b, limit)
    assert terms.tait_pressure(fb, rho0, b, gamma) + 0.2 * b == pytest.approx(-limit * b, rel=1e-9)
    rhat = np.array([900.0, 0.5 * 900.0, 1010.0, 999.0])
    eps = np.array([1.0, 0.5, 1.0, 1.0])
    n = rhat.size
    p, rho, pr, vol = (np.zeros(n) for _ in range(4))
    pair_loops.particle_state(rhat, np.zeros(n), 0.0, eps, np.ones(n), rho0, b, gamma, p, rho, pr, vol, 0.0, floor)
    assert np.allclose(p[:2], -limit * b, rtol=1e-9)                 # tension clipped, also inside a bed (ε = 0.5)
    assert rhat[1] == pytest.approx(0.5 * floor)                       # ρ̂ = ε ρ_floor
    assert p[2] == pytest.approx(terms.tait_pressure(1010.0, rho0, b, gamma))   # compression untouched
    assert p[3] == pytest.approx(terms.tait_pressure(999.0, rho0, b, gamma))    # tension above the limit kept


def _narrow_band_run(tmp_path, extra=()):
    """The dam break with a density band whose low edge (0.9995) lies above the tension floor
    (0.9986 rho0), so free-surface particles leave the band within the first steps."""
    scene = load_scene(case("dam_break_2d.yaml"), ["time.end=0.03", "output.every=0.01", "output.progress=false",
                                                   "stability.density_band=[0.9995, 1.2]", *extra])
    return Run(scene, str(tmp_path), quiet=True)


def test_excluded_particles_leave_with_their_mass_and_are_logged(tmp_path):
    run = _narrow_band_run(tmp_path, ["stability.exclude_cap=0.5"])
    m0 = run.solver.fluid.m.sum()
    n0 = run.solver.fluid.n
    summary = run.execute()
    ex = summary["excluded"]
    assert ex["particles"] > 0
    f = run.solver.fluid
    assert f.n == n0 - ex["particles"]
    assert f.m.sum() + ex["mass"] == pytest.approx(m0, rel=1e-12)
    assert ex["mass_start"] == pytest.approx(m0, rel=1e-12)
    with open(os.path.join(tmp_path, "excluded.csv")) as fh:
        rows = list(csv.DictReader(ln for ln in fh if not ln.startswith("#")))
    assert len(rows) == ex["particles"]
    ids = [int(r["id"]) for r in rows]
    assert len(set(ids)) == len(ids) and not set(ids) & set(f.id.tolist())
    assert sum(float(r["mass_kg"]) for r in rows) == pytest.approx(ex["mass"], rel=1e-5)
    dens = [r for r in rows if r["reason"] == "density outside the allowed band"]
    assert dens and all(float(r["rho_over_rho0"]) <= 0.9995 for r in dens)   # 6 digits in the csv
    # each frame holds the particles of its time; the XDMF sidecar names each frame's count
    xdmf = open(os.path.join(tmp_path, "dam_break_2d.xdmf")).read()
    for t, rel in run.frames:
        n = read_frame(os.path.join(tmp_path, rel))["fluid"]["x"].shape[0]
        assert f'NumberOfElements="{n}"' in xdmf
    assert read_frame(os.path.join(tmp_path, run.frames[-1][1]))["fluid"]["x"].shape[0] == f.n


def test_exclusion_cap_stops_the_run_with_a_diagnosis(tmp_path):
    run = _narrow_band_run(tmp_path, ["stability.exclude_cap=1e-4"])
    with pytest.raises(InstabilityError, match="above the cap"):
        run.execute()
    diag = json.load(open(os.path.join(tmp_path, "failure.json")))
    assert diag["reason"] == "excluded mass above the cap"
    assert diag["excluded"]["mass"] / diag["excluded"]["mass_start"] > 1e-4
    assert json.load(open(os.path.join(tmp_path, "summary.json")))["status"] == "unstable"


def test_stop_policy_stops_at_the_first_violation(tmp_path):
    run = _narrow_band_run(tmp_path, ["stability.on_violation=stop"])
    with pytest.raises(InstabilityError, match="density outside the allowed band"):
        run.execute()
    assert not os.path.exists(os.path.join(tmp_path, "excluded.csv"))


def _coarse_dam_break(tmp_path, extra):
    """dam_break_2d at a/20 to 0.12 s, printing its summary (front at T* ~ 2.3, |v| ~ 2 sqrt(g H))."""
    scene = load_scene(case("dam_break_2d.yaml"), ["sph.dx=0.0028575", "time.end=0.12", "output.every=0.12",
                                                   "output.checkpoint_every=0.12", "output.progress=false",
                                                   "report.type=none"] + extra)
    return Run(scene, str(tmp_path), quiet=False).execute()


def test_a_flow_faster_than_its_sound_speed_allows_is_warned_about(tmp_path, capsys):
    """Weak compressibility needs |v| <= c_s / 10.  A dam break given c_s = 5 m/s (fluid.max_velocity
    0.5 m/s) runs past sqrt(g H) = 1.06 m/s, above 0.2 c_s: the summary says so and names the key to
    raise; at the default c_s (10 x 2 sqrt(g H)) it stays below 0.2 c_s and says nothing."""
    from coupler.run.records import MACH_WARNING
    sqrt_gh = (9.81 * 0.1143) ** 0.5
    slow = _coarse_dam_break(tmp_path / "slow", ["fluid.max_velocity=0.5"])
    err = capsys.readouterr().err
    mach = slow["fluid_extremes"]["speed_over_c_max"]
    assert mach * 5.0 > sqrt_gh and mach > MACH_WARNING, mach
    warning = [ln for ln in err.splitlines() if ln.startswith("warning: the flow reached")]
    assert len(warning) == 1 and "fluid.max_velocity" in warning[0], err
    assert f"|v| = {mach * 5.0:.3g} m/s" in warning[0]
    default = _coarse_dam_break(tmp_path / "default", [])
    err = capsys.readouterr().err
    assert default["fluid_extremes"]["speed_over_c_max"] < MACH_WARNING
    assert "warning: the flow reached" not in err


def test_output_folder_of_another_scene_needs_overwrite(tmp_path):
    tank = load_scene(case("static_tank_2d.yaml"))
    dam = load_scene(case("dam_break_2d.yaml"))
    with open(tmp_path / "scene.resolved.yaml", "w") as fh:
        fh.write("name: static_tank_2d\n")
    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "frame_00000.h5").write_text("x")
    (tmp_path / "notes.txt").write_text("the user's own file")
    prepare_out(str(tmp_path), tank, overwrite=False)          # the same scene again: allowed
    with pytest.raises(SceneError, match="--overwrite"):
        prepare_out(str(tmp_path), dam, overwrite=False)
    prepare_out(str(tmp_path), dam, overwrite=True)
    assert not (tmp_path / "frames").exists() and not (tmp_path / "scene.resolved.yaml").exists()
    assert (tmp_path / "notes.txt").exists()                   # nothing but run files is removed


def test_extremes_pass_locates_the_first_row_of_each_extreme_as_numpy_does():
    """stability.extremes (one serial pass, the run's summary extremes) against numpy's
    min/max/argmin/argmax on ties and random data: the same values and the same first rows."""
    from sph import stability
    rng = np.random.default_rng(7)
    for n, dim in ((1, 2), (50, 2), (1000, 3)):
        rho = 1000.0 + rng.normal(0.0, 5.0, n)
        v = rng.normal(0.0, 1.0, (n, dim))
        if n > 10:                         # ties: the first row must win
            rho[[3, 7]] = rho.max() + 1.0
            rho[[4, 9]] = rho.min() - 1.0
            v[[2, 8]] = 10.0
        ext, at = np.zeros(3), np.zeros(3, dtype=np.int64)
        stability.extremes(rho, v, ext, at)
        speed2 = (v * v).sum(axis=1)
        assert ext.tolist() == [rho.min(), rho.max(), speed2.max()]
        assert at.tolist() == [np.argmin(rho), np.argmax(rho), np.argmax(speed2)]


def test_last_kick_and_check_in_one_pass_equal_the_kick_and_the_checks_apart():
    """stability.kick_and_check (the step's last kick with the check of the state it leaves):
    v + half_dt·a bit for bit, the flag of each planted violation and their count, on 1 and 2
    threads; half_dt = 0 checks without touching v (even where a is not finite)."""
    import numba
    from sph import stability
    rng = np.random.default_rng(11)
    threads_before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            for dim in (2, 3):
                n = 400
                x = 0.2 + 0.6 * rng.random((n, dim))          # inside the unit domain, clear of the box
                v, acc = rng.normal(0.0, 1.0, (n, dim)), rng.normal(0.0, 9.0, (n, dim))
                rhat, eps = 1000.0 + rng.normal(0.0, 5.0, n), 0.5 + 0.5 * rng.random(n)
                rhat *= eps                                     # ρ = ρ̂/ε near ρ0
                want = np.zeros(n, dtype=np.int8)
                x[5, 0] = np.nan
                want[5] = stability.NONFINITE
                rhat[6] = 1.3e3 * eps[6]
                want[6] = stability.DENSITY
                x[7, dim - 1] = 1.5
                want[7] = stability.ESCAPED
                x[8] = 0.05
                want[8] = stability.CROSSED
                box_lo, box_hi = np.zeros((1, dim)), np.full((1, dim), 0.1)
                flags = np.zeros(n, dtype=np.int8)
                v_want = v + 0.5e-3 * acc
                count = stability.kick_and_check(v, acc, 0.5e-3, x, rhat, eps, 1000.0, 0.8, 1.2, np.zeros(dim),
                                                 np.ones(dim), np.zeros(dim), box_lo, box_hi, flags)
                assert np.array_equal(v, v_want)
                assert flags.tolist() == want.tolist() and count == 4
                v_before = v.copy()
                count = stability.kick_and_check(v, acc * np.nan, 0.0, x, rhat, eps, 1000.0, 0.8, 1.2,
                                                 np.zeros(dim), np.ones(dim), np.zeros(dim), box_lo, box_hi, flags)
                assert np.array_equal(v, v_before) and count == 4
    finally:
        numba.set_num_threads(threads_before)


def test_run_extremes_from_the_step_equal_a_pass_after_every_step(tmp_path):
    """The step locates its extremes in the same compiled call as its check
    (stability.kick_check_and_extremes); the run's extremes (min and max ρ/ρ0, max |v|/c_s) equal
    those of the serial pass run from Python after every step, over 150 steps of the dam break."""
    from sph import stability
    scene = load_scene(case("dam_break_2d.yaml"), ["output.progress=false"])
    s = Run(scene, str(tmp_path), quiet=True).solver
    lo, hi, v2 = np.inf, -np.inf, 0.0
    ext, at = np.zeros(3), np.zeros(3, dtype=np.int64)
    for _ in range(150):
        dt, _, _ = s.next_dt()
        s.step(dt)
        stability.extremes(s.fluid.rho, s.fluid.v, ext, at)
        assert np.array_equal(ext, s._ext) and np.array_equal(at, s._ext_at)
        lo, hi, v2 = min(lo, ext[0]), max(hi, ext[1]), max(v2, ext[2])
        s.check(after_step=True)
    ex, rho0 = s.extremes, scene["fluid"]["density"]
    assert ex["rho_min"] == lo / rho0 and ex["rho_max"] == hi / rho0
    assert ex["speed_over_c_max"] == np.sqrt(v2) / s.cfg.sound_speed
