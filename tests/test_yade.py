"""YADE behind the adapter contract (dem_adapters/yade): the reference DEM's contact physics to
round-off where the two models are the same, the known differences where they are not
(docs/engines.md), the disc's inertia in 2D, walls that move on time, restarts that carry the
contact history, and the coupled SPH run.  CI installs YADE (scripts/setup.sh); without it these
are skipped with the install hint."""
import glob
import math
import os
import re

import numpy as np
import pytest

from coupler.run import make_run
from coupler.scene.load import load_scene
from coupler.scene.schema import SceneError
from sph.output import read_frame
from dem_adapters import registry
from tests.engine_checks import R, history, restart_in_contact, resting_on_a_wall, settle, two_spheres

CASES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "cases")
WHY = registry.get("yade").unavailable()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"YADE not usable: {WHY}")


def test_oblique_contact_with_friction_equals_the_reference_at_every_step():
    """Two spheres meeting off-centre with μ = 0.3 (sticking, then sliding), no dashpot: the
    contact force and both spins agree with the reference engine to 1e-8 of their peaks at every
    one of 300 steps (measured 2e-10 and 6e-10)."""
    sec = two_spheres([[0.2, 0.1, 0], [-0.2, -0.1, 0]], 0.0, 0.4 * R)
    fr, wr = history("reference", sec, 1e-6, 300)
    fy, wy = history("yade", sec, 1e-6, 300)
    touching = np.abs(fr).sum(axis=1) > 0
    assert touching.sum() > 50 and not touching[-1]
    assert np.abs(wr).max() > 1.0                              # friction spun the spheres up
    assert np.abs(fy - fr).max() <= 1e-8 * np.abs(fr).max()
    assert np.abs(wy - wr).max() <= 1e-8 * np.abs(wr).max()


def test_head_on_contact_with_a_dashpot_equals_the_reference_until_yade_clips_the_pull():
    """Head-on with β_n = 0.3: while the reference's normal force k δ + c v_n pushes, YADE's is
    the same to 1e-8 of the peak; near the end the dashpot makes the reference's force pull
    (the reference does not clip it, so its restitution is exp(-πβ/√(1-β²)) exactly), and
    YADE's ViscEl law clips it at zero: there YADE's force is 0 and its spheres leave faster."""
    sec = two_spheres([[0.2, 0, 0], [-0.2, 0, 0]], 0.3, 0.0)
    fr, _ = history("reference", sec, 1e-6, 300)
    fy, _ = history("yade", sec, 1e-6, 300)
    push = fr[:, 0] < 0.0                                      # on sphere 0, from its partner at +x
    pull = fr[:, 0] > 0.0
    assert push.sum() > 50 and pull.sum() > 3
    first_pull = int(np.argmax(pull))
    assert np.abs(fy[:first_pull] - fr[:first_pull]).max() <= 1e-8 * np.abs(fr).max()
    assert np.all(fy[pull, 0] <= 0.0)                          # YADE never pulls


@pytest.mark.parametrize("dim", [2, 3])
def test_particle_rests_on_a_wall_at_the_static_overlap_mg_over_k(dim):
    """A damped particle dropped on the floor (2D: a finite segment, YADE's zero-thickness box;
    3D: an unbounded plane, YADE's Wall) rests at δ = m g / k_n with the reference's mass (2D:
    the disc of unit thickness, ρ π r²)."""
    sec, mass, want, up = resting_on_a_wall(dim)
    s = settle("yade", sec)
    assert s.mass[0] == pytest.approx(mass, rel=1e-12)
    assert s.radius[0] - s.x[0, up] == pytest.approx(want, rel=1e-6)


def _sliding_disc(engine, v0):
    """A disc resting on the floor at its static overlap, set sliding at v0 without spin
    (μ = 0.3, shear damping β_s = 0.5 so that the tangential spring does not ring on after the
    disc rolls: undamped, v swings by ±6% at 0.05 s): its velocity and spin after 0.05 s (it
    rolls after v0 / (3 μ g) = 0.011 s)."""
    sec, mass, delta, up = resting_on_a_wall(2)
    blk = sec["particles"][0]
    blk.update(x=np.array([[0.0, blk["radius"] - delta]]), v=np.array([v0, 0.0]), mu=0.3, beta_s=0.5)
    sec["walls"][0]["half_length"] = 0.5
    sec["domain"] = {"min": [-0.5, -0.1], "max": [0.5, 0.1]}
    s = settle(engine, sec, 0.05)
    return s.v[0], s.omega[0, 0], s.radius[0]


def test_a_sliding_disc_rolls_at_two_thirds_of_its_speed():
    """Friction brakes the slide and spins the disc up until it rolls: v = v0 / (1 + I/(m r²))
    = 2/3 v0 for a disc (5/7 for a sphere), so YADE's plane-held spheres carry the disc's
    moment of inertia.  Within 1% of 2/3 v0 on both engines (measured 0.9959 of it), rolling
    (ω r = -v) to 1%, and the two engines within 1e-9 of each other (measured 3e-13)."""
    v0 = 0.1
    out = {e: _sliding_disc(e, v0) for e in ("reference", "yade")}
    for engine, (v, w, r) in out.items():
        assert v[0] == pytest.approx(2.0 / 3.0 * v0, rel=0.01), engine
        assert -w * r == pytest.approx(v[0], rel=0.01), engine
    assert out["yade"][0][0] == pytest.approx(out["reference"][0][0], rel=1e-9)
    assert out["yade"][1] == pytest.approx(out["reference"][1], rel=1e-9)


def test_a_floor_that_rises_for_a_while_carries_the_particle_with_it():
    """A 3D sphere resting on a plane floor; the floor rises at 0.05 m/s from t = 0.05 s to
    0.1 s (a linear wall motion with a start and a stop).  At 0.2 s the sphere rests again 2.5 mm
    higher: its height equals the reference engine's to 1e-9 m and r - m g / k_n above the
    floor's new place."""
    sec, mass, delta, up = resting_on_a_wall(3)
    sec["particles"][0]["x"] = np.array([[0.0, 0.0, sec["particles"][0]["radius"] - delta]])
    sec["walls"][0]["motion"] = {"type": "linear", "velocity": [0.0, 0.0, 0.05], "start": 0.05, "stop": 0.1}
    heights = {e: settle(e, sec, 0.2).x[0, up] for e in ("reference", "yade")}
    assert heights["yade"] == pytest.approx(heights["reference"], abs=1e-9)
    assert heights["yade"] == pytest.approx(0.0025 + sec["particles"][0]["radius"] - delta, abs=1e-7)


def test_a_restart_carries_the_contact_history():
    """Checkpoint in the middle of an oblique, sticking contact, go on, restore and go on again:
    the same force history to the last bit (YADE's serialised scene holds the shear spring; the
    forces of the present positions travel beside it)."""
    first, again = restart_in_contact("yade")
    np.testing.assert_array_equal(first, again)


def test_coupled_sedimentation_terminal_velocity_equals_the_reference(tmp_path, sedimentation_reference):
    """sedimentation_2d (a disc settling under the SPH fluid) to 0.4 s on YADE, whose drag is held
    over each coupling step (explicit): the median settling velocity over 0.15-0.4 s within 1% of
    the reference DEM's (the shared 1 s run, tests/conftest.py)."""
    scene = load_scene(os.path.join(CASES, "sedimentation_2d.yaml"),
                       ["dem.engine=yade", "time.end=0.4", "output.every=1.0", "output.checkpoint_every=1.0",
                        "output.snapshots=[]", "output.progress=false"])
    sm = make_run(scene, str(tmp_path), quiet=True).execute()
    assert sm["status"] == "completed"
    mass = 1250.0 * math.pi * 0.00125 ** 2
    v = {}
    for engine, out in (("reference", sedimentation_reference), ("yade", tmp_path)):
        s = np.genfromtxt(os.path.join(out, "dem_series.csv"), delimiter=",", names=True, skip_header=1)
        late = (s["time_s"] >= 0.15) & (s["time_s"] <= 0.4)
        v[engine] = np.median(s["momentum_y_Ns"][late]) / mass
    print("terminal velocity", v)
    assert v["reference"] < -0.04
    assert v["yade"] == pytest.approx(v["reference"], rel=0.01)


def test_a_bonded_scene_on_yade_fails_before_step_one_naming_the_engines_with_bonds(tmp_path):
    scene = load_scene(os.path.join(CASES, "impact_2d.yaml"), ["dem.engine=yade"])
    with pytest.raises(SceneError, match=r"engine 'yade' lacks supports_bonds \(available in: reference\)"):
        make_run(scene, str(tmp_path))


def test_a_collapse_on_yade_repeats_to_the_bit(tmp_path):
    """dry_collapse_2d (33 discs, a plate lifted) to 0.02 s (52,000 steps with the stack's
    contacts and the plate sliding along it), twice: the same positions, velocities, spins and
    contact forces to the last bit.  YADE runs its engines on one thread for this (with two, its force sums change
    order from run to run, and four runs of the whole collapse gave runouts of 0.149-0.167 m).
    Checked: with the engines on two threads this test fails (66 of the 99 position components
    differ after 0.02 s, by up to 2e-19 m)."""
    states = []
    for k in range(2):
        scene = load_scene(os.path.join(CASES, "dry_collapse_2d.yaml"),
                           ["dem.engine=yade", "time.end=0.02", "output.every=0.01", "output.snapshots=[]",
                            "output.progress=false"])
        out = tmp_path / f"run{k}"
        assert make_run(scene, str(out), quiet=True).execute()["status"] == "completed"
        frame = read_frame(sorted(glob.glob(str(out / "frames" / "frame_*.h5")))[-1])
        assert abs(frame["time"] - 0.02) < 1e-9
        states.append(frame["dem"])
    # every disc carries load through its contacts (the stack stands until the plate is ~0.05 m up)
    assert np.all(np.linalg.norm(states[0]["force"], axis=1) > 0.1 * 9.81 * states[0]["mass"])
    for key in ("x", "velocity", "angular_velocity", "force"):
        np.testing.assert_array_equal(states[0][key], states[1][key], err_msg=key)


def test_what_yade_does_not_run_yet_is_refused_naming_the_key():
    """A DEM load: refused at initialize with a DEMInputError naming the scene key and the engine
    (no traceback from inside YADE, no run that silently ignores it).  Constraints, held
    particles and local damping run (the tests below)."""
    from dem_adapters.base import DEMInputError
    from tests.engine_checks import refusals
    for section, key in refusals(holds=True):
        a = registry.create("yade")
        with pytest.raises(DEMInputError, match=rf"scene key '{re.escape(key)}'.*yade engine"):
            a.initialize(section)
        a.finalize()


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("lift, how", [(0.0, "constraint"), (0.02, "constraint"), (0.0, "fixed bits")])
def test_a_sphere_on_a_held_sphere_moves_as_on_the_reference(dim, lift, how):
    """dem_constraints on YADE are blocked DOFs: a sphere dropped on one held in every component
    and its spin (standing, or rising at 0.02 m/s; by a dem_constraints box, or by its block's
    `fixed` bits) bounces on it as on the reference engine,
    positions and velocities equal to 1e-9 of R and of the largest speed at every step of 3000;
    the held one keeps its prescribed velocity exactly, and on a standing one the deepest overlap
    is the energy balance's m g (h0 + δ) = k δ² / 2: δ = δs + √(δs² + 2 δs h0), δs = m g / k,
    h0 = 0.002 R the drop."""
    from tests.engine_checks import on_a_held_sphere, trajectory
    sec, static = on_a_held_sphere(dim, lift)
    if how == "fixed bits":
        sec = dict(sec, constraints=[], particles=[dict(sec["particles"][0], fixed=np.array([15], np.int8)),
                                                   sec["particles"][1]])
    h = 2e-6
    xr, vr = trajectory("reference", sec, h, 3000)
    xy, vy = trajectory("yade", sec, h, 3000)
    up = dim - 1
    want = np.zeros(dim)
    want[up] = lift
    assert np.all(vy[:, 0] == want) and np.all(vr[:, 0] == want)
    assert np.abs(xy[:, 0, up] - (np.arange(1, 3001) * h * lift)).max() < 1e-12
    gap = xr[:, 1, up] - xr[:, 0, up] - 2 * R
    assert (gap < 0).sum() > 100                                 # they touch
    if lift == 0.0:
        drop = 0.002 * R
        deepest = static + math.sqrt(static ** 2 + 2.0 * static * drop)
        assert -gap.min() == pytest.approx(deepest, rel=1e-3)
    assert np.abs(xy - xr).max() <= 1e-9 * R
    assert np.abs(vy - vr).max() <= 1e-9 * max(np.abs(vr).max(), 1e-3)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("alpha", [0.0, 0.7])
def test_an_undamped_particle_on_a_wall_with_and_without_local_damping_moves_as_on_the_reference(dim, alpha):
    """A particle without a dashpot (β_n = β_s = 0) dropped on the floor for 0.05 s, with
    dem.local_damping α = 0 (it bounces for ever) or 0.7 (YADE's NewtonIntegrator damping):
    the wall's height equals the reference's to 1e-9 of the static overlap m g / k (α = 0) and
    to 1% (α = 0.7: the two take the damping's sign from velocities half a kick apart; measured
    0 in 2D, 0.15% in 3D).  Before the fix the wall's own dashpot (1e250 N s/m), which YADE
    takes whole against a particle without one, threw the particle out at 1e246 m/s."""
    from tests.engine_checks import resting_on_a_wall
    sec, mass, static, up = resting_on_a_wall(dim)
    sec = dict(sec, local_damping=alpha, particles=[dict(sec["particles"][0], beta_n=0.0, beta_s=0.0)])
    a = registry.create("reference")
    a.initialize(sec)
    h = 0.2 * a.critical_dt()
    a.finalize()
    heights = {}
    for engine in ("reference", "yade"):
        a = registry.create(engine)
        a.initialize(sec)
        z = []
        try:
            for _ in range(int(0.05 / h)):
                a.advance(h, 1)
                z.append(a.state().x[0, up])
        finally:
            a.finalize()
        heights[engine] = np.array(z)
    ref, yd = heights["reference"], heights["yade"]
    r = sec["particles"][0]["radius"]
    assert r - ref.min() > static                                # it lands and presses in
    assert np.abs(yd - ref).max() <= (1e-9 if alpha == 0.0 else 1e-2) * static
