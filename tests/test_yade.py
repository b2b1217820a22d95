"""YADE behind the adapter contract (dem_adapters/yade): the reference DEM's contact physics to
round-off where the two models are the same, the known differences where they are not
(docs/engines.md), the disc's inertia in 2D, walls that move on time, restarts that carry the
contact history, and the coupled SPH run.  CI installs YADE (scripts/setup.sh); without it these
are skipped with the install hint."""
import glob
import math
import os

import numpy as np
import pytest

from coupler.reports.coupled import read_series as read_coupling_series
from coupler.run import make_run
from coupler.scene.load import load_scene
from coupler.scene.schema import SceneError
from sph.output import read_frame
from dem_adapters import registry
from tests.engine_checks import R, bonded_pair, history, restart_in_contact, resting_on_a_wall, settle, two_spheres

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
    YADE's ViscEl law clips it at zero: there YADE's force is 0 and its spheres leave faster.
    With the reference's force clipped too (attractive_normal_force False) the two are the same
    to 1e-8 of the peak at every step."""
    sec = two_spheres([[0.2, 0, 0], [-0.2, 0, 0]], 0.3, 0.0)
    fr, _ = history("reference", sec, 1e-6, 300)
    fy, _ = history("yade", sec, 1e-6, 300)
    push = fr[:, 0] < 0.0                                      # on sphere 0, from its partner at +x
    pull = fr[:, 0] > 0.0
    assert push.sum() > 50 and pull.sum() > 3
    first_pull = int(np.argmax(pull))
    assert np.abs(fy[:first_pull] - fr[:first_pull]).max() <= 1e-8 * np.abs(fr).max()
    assert np.all(fy[pull, 0] <= 0.0)                          # YADE never pulls
    clipped = two_spheres([[0.2, 0, 0], [-0.2, 0, 0]], 0.3, 0.0, attractive=False)
    fc, _ = history("reference", clipped, 1e-6, 300)
    fyc, _ = history("yade", clipped, 1e-6, 300)
    assert np.abs(fyc - fc).max() <= 1e-8 * np.abs(fc).max()
    assert np.abs(fc - fy).max() <= 1e-8 * np.abs(fc).max()   # YADE's law whatever the key says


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


def test_a_free_particle_meets_a_bonded_structure_as_on_the_reference():
    """impact_2d (a striker disc at 1 m/s against a bonded block, no gravity) on both engines at
    one step: the striker's contact force equals the reference's to 2% of its peak until the
    first bond breaks (measured 0.67%: the lattices differ a little, model.py), that break comes
    at the same step (measured 478 on both), and YADE keeps the total momentum to round-off (the
    striker-block contact is YADE's FrictPhys fallback, model.structure_contact)."""
    from coupler.scene.dem import build_dem_section
    sec = build_dem_section(load_scene(os.path.join(CASES, "impact_2d.yaml")))
    dts = []
    for engine in ("reference", "yade"):
        a = registry.create(engine)
        a.initialize(sec)
        dts.append(a.critical_dt())
        a.finalize()
    h = 0.5 * min(dts)
    out = {}
    for engine in ("reference", "yade"):
        a = registry.create(engine)
        a.initialize(sec)
        st = a.state()
        striker = int(np.argmax(st.radius))
        p0 = (st.mass[:, None] * st.v).sum(axis=0)
        forces, first = [], None
        try:
            for k in range(600):
                a.advance(h, 1)
                st = a.state()
                forces.append(st.force[striker].copy())
                if st.breaks and first is None:
                    first = k
        finally:
            a.finalize()
        out[engine] = (np.array(forces), first, p0, (st.mass[:, None] * st.v).sum(axis=0))
    (fr, br, _, _), (fy, by, p0, p1) = out["reference"], out["yade"]
    assert br is not None and by is not None and abs(br - by) <= 1, (br, by)
    n = min(br, by)
    assert (np.abs(fr[:n, 0]) > 0).sum() > 30                     # in contact before the first break
    assert np.abs(fy[:n] - fr[:n]).max() <= 0.02 * np.abs(fr[:n]).max()
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-12 * np.abs(p0).max())


def test_a_free_particle_rests_on_a_structure_at_the_reference_pair_stiffness():
    """A disc (k_n = the structure's contact share, so the pair is half of it) resting under
    gravity on the top particle of a bonded block, held in x and spin so it cannot roll off: on
    both engines its overlap is m g / k with k the series of its k_n and the structure's share
    2 · 0.01 A k̄_n, to 1e-6 (measured 4e-11 on both; before the share was computed right, YADE's
    was 0.5% off)."""
    from dem_adapters.bonded_lattice import CONTACT_SHARE
    from dem_adapters.yade import model
    r = 0.001
    blk = {"name": "wall", "min": [0.0, 0.0], "max": [0.02, 0.01], "radius": r, "density": 2000.0,
           "youngs_modulus": 1e7, "poisson": 0.2, "tensile_strength": 1e9, "shear_strength": 1e9, "friction": 0.5,
           "beta_n": 0.0, "beta_s": 0.0, "unbonded_contact": "material", "key": "dem_structures[0]"}
    share = 2.0 * CONTACT_SHARE * model.bond_stiffness(2, blk)[0]
    k = 0.5 * share                                            # the disc's k_n = share, in series
    floor = {"name": "floor", "centre": np.array([0.01, 0.0]), "axis": np.array([1.0, 0.0]),     # touching
             "half_length": 0.05, "axis2": None, "half_length2": 0.0, "friction": 0.5, "motion": {"type": "fixed"}}
    m = 2500.0 * math.pi * r * r
    overlap = {}
    for engine in ("reference", "yade"):
        sec = {"dim": 2, "domain": {"min": [-0.01, -0.01], "max": [0.03, 0.03]}, "gravity": [0.0, -9.81],
               "local_damping": 0.7, "bonded_blocks": [blk], "walls": [floor], "constraints": [], "loads": [],
               "particles": []}
        a = registry.create(engine)
        a.initialize(sec)
        top = a.state().x
        a.finalize()
        top = top[np.argmax(top[:, 1] - 1e-3 * np.abs(top[:, 0] - 0.01))]
        sec["particles"] = [{"name": "disc", "x": np.array([[top[0], top[1] + 2.01 * r]]), "radius": r,
                             "density": 2500.0, "kn": share, "ks": 0.8 * share, "mu": 0.5, "beta_n": 0.3,
                             "beta_s": 0.0, "v": None, "fixed": np.array([1 | 8], dtype=np.int8)}]
        a = registry.create(engine)
        a.initialize(sec)
        try:
            h = 0.2 * a.critical_dt()
            a.advance_steps(h, int(0.05 / h))
            st = a.state()
        finally:
            a.finalize()
        assert np.abs(st.v).max() < 1e-4, engine                          # at rest
        disc = int(np.argmin(st.kind))
        others = np.delete(np.arange(st.id.size), disc)
        overlap[engine] = 2 * r - np.linalg.norm(st.x[others] - st.x[disc], axis=1).min()
    for engine, d in overlap.items():
        assert d == pytest.approx(m * 9.81 / k, rel=1e-6), (engine, d, m * 9.81 / k)


def test_free_particles_beside_structures_of_different_stiffness_are_refused_naming_the_key(tmp_path):
    """One free block cannot meet two structures of different stiffness at the reference's
    stiffness with one YADE material: the scene stops at set-up with the key and the way out."""
    scene = load_scene(os.path.join(CASES, "impact_2d.yaml"), [
        "dem.engine=yade", "dem_structures=[" + ", ".join(
            f"{{name: b{k}, min: [{x0}, 0.0], max: [{x0 + 0.01}, 0.01], radius: 0.001, density: 1000.0, "
            f"youngs_modulus: {e}, poisson: 0.2, tensile_strength: 1.0e3, shear_strength: 1.0e3}}"
            for k, (x0, e) in enumerate(((0.0, 1.0e7), (0.03, 2.0e7)))) + "]"])
    with pytest.raises(SceneError, match=r"scene key 'dem_particles\[0\]': free particles beside bonded structures of "
                                         r"different stiffness"):
        make_run(scene, str(tmp_path))


def test_the_fpsi_case_runs_on_yade_as_on_the_reference(tmp_path):
    """fpsi_failure_2d (the flood against a bonded wall with free beads, DEM walls from the tank)
    to 2 ms on both engines: the same SPH step count, the fluid's impulse on the structure to 1%
    and the exchange balanced to round-off on YADE.  In 2 ms the wall hardly moves, so this checks
    the coupled path (YADE's structure and beads placed in the SPH sums where the reference's are,
    the forces handed back), not the wall's response: that is the striker and landing tests above
    and the bonded-block tests (measured: 14 µs per particle-step on YADE against ~1 µs on the
    reference, docs/engines.md)."""
    sets = ["time.end=0.002", "output.snapshots=[]", "output.every=0.001", "output.progress=false"]
    series = {}
    for engine in ("reference", "yade"):
        out = tmp_path / engine
        scene = load_scene(os.path.join(CASES, "fpsi_failure_2d.yaml"), sets + [f"dem.engine={engine}"])
        sm = make_run(scene, str(out), quiet=True).execute()
        assert sm["status"] == "completed", sm
        assert sm["max_exchange_residual"] < 1e-12
        series[engine] = read_coupling_series(str(out))
    r, y = series["reference"], series["yade"]
    assert r["time_s"].size == y["time_s"].size
    assert abs(r["structure_impulse_x_Ns"][-1]) > 0
    assert y["structure_impulse_x_Ns"][-1] == pytest.approx(r["structure_impulse_x_Ns"][-1], rel=0.01)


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


def test_a_bonded_structure_lands_on_a_dem_wall_as_on_the_reference():
    """impact_2d's block under gravity on a floor wall 0.1 mm below it, with local damping 0.7,
    0.03 s: it lands and comes to rest on both engines.  Its centre of mass then sits below where
    a rigid block would touch by its weight over the lattice's and the floor's stiffness in
    compression; YADE's are up to 1% softer (a bonded pair A k̄ against the reference's A k̄ plus
    the 1% contact share; against a wall 2 A k̄_n per particle against 2 K, model.py), so its sink
    is at least the reference's and within 1% of it (measured 1.2201e-7 against 1.2150e-7 m)."""
    from coupler.scene.dem import build_dem_section
    sets = ["gravity=[0.0, -9.81]", "dem_particles=[]", "dem.local_damping=0.7",
            "dem_walls=[{name: floor, type: segment, start: [-0.01, -0.0001], end: [0.03, -0.0001]}]"]
    sec = build_dem_section(load_scene(os.path.join(CASES, "impact_2d.yaml"), sets))
    sink = {}
    for engine in ("reference", "yade"):
        a = registry.create(engine)
        a.initialize(sec)
        try:
            h = 0.5 * a.critical_dt()
            st = a.state()
            touching = (st.mass * st.x[:, 1]).sum() / st.mass.sum() - 1e-4    # rigid, on the floor
            a.advance_steps(h, int(0.03 / h))
            st = a.state()
        finally:
            a.finalize()
        assert np.abs(st.v).max() < 1e-3, engine                           # at rest
        sink[engine] = touching - (st.mass * st.x[:, 1]).sum() / st.mass.sum()
    assert sink["reference"] > 0.0
    assert sink["reference"] <= sink["yade"] <= 1.01 * sink["reference"], sink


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


def _pull(engine, section, h, chunks, per_chunk=10):
    """Force on the held disc 0 after each chunk of steps of h, and the breaks."""
    a = registry.create(engine)
    a.initialize(section)
    force, breaks = [], []
    try:
        for _ in range(chunks):
            a.advance_steps(h, per_chunk)
            s = a.state()
            force.append(s.force[np.argsort(s.id)][0].copy())
            breaks += s.breaks
            if breaks:
                break
    finally:
        a.finalize()
    return np.array(force), breaks


@pytest.mark.parametrize("direction, mode", [((0.01, 0.0), 1), ((0.0, 0.01), 2)])
def test_a_bonded_pair_pulled_apart_or_sheared_breaks_as_on_the_reference(direction, mode):
    """Two bonded discs, one held still and one moved along the bond (tension, σ_c 1e5 Pa) or
    across it (shear, τ_c 5e4 Pa), at the same step on both engines: YADE's cohesive contact
    (CohFrictMat) carries the reference's bond force at every output, to 1e-9 of its peak in
    tension (measured 6e-12) and 1e-3 in shear (measured 7e-5: the pair turns by up to 0.02 rad,
    and the two engines rotate the shear spring with it differently at second order), breaks
    in the same mode within one step of the reference's break (the bond is scanned after every
    step once it nears its strength), and logs the stresses of the step before it, within two
    steps' load increments below the strength (measured 36 Pa below 1e5 Pa: one step's)."""
    from dem_adapters.base import SHEAR, TENSION
    sec = bonded_pair(direction, sigma_c=1e5, tau_c=5e4)
    h = 1e-6
    fr, br = _pull("reference", sec, h, 2000)
    fy, by = _pull("yade", bonded_pair(direction, sigma_c=1e5, tau_c=5e4), h, 2000)
    assert len(br) == 1 and len(by) == 1, (br, by)
    assert br[0].mode == by[0].mode == (TENSION if mode == 1 else SHEAR)
    assert abs(by[0].time - br[0].time) <= 1.01 * h, (br[0].time, by[0].time)
    n = min(len(fr), len(fy)) - 2                  # both intact
    peak = np.abs(fr[:n]).max()
    assert peak > 50.0                              # σ_c A = 200 N, τ_c A = 100 N
    assert np.abs(fy[:n] - fr[:n]).max() <= (1e-9 if mode == 1 else 1e-3) * peak
    strength = 1e5 if mode == 1 else 5e4
    logged = by[0].sigma if mode == 1 else by[0].tau
    per_step = peak / (n * 10) / 2e-3                # Pa a step on the bond (area 2R x 1 m)
    assert strength * (1 - 1e-9) - 2.0 * per_step <= logged <= strength * (1 + 1e-9), (logged, per_step)


def test_a_bonded_block_in_tension_has_the_reference_modulus_and_failure_load(tmp_path):
    """tension_block_2d cut to 15 x 6 discs (a 27.5 mm gauge), pulled to failure on both engines
    at the same step: YADE's cohesive lattice has the reference's measured modulus and peak
    stress within the cross-verification tolerances, 3% and 5% (measured 0.06% and 0.017%:
    E 1.0105 vs 1.0111 of the input, peak 118,730 vs 118,750 Pa), and both break in tension only
    (21 bonds each), every break logged once."""
    small = ["dem.dt=2.5e-6", "time.end=0.014", "dem_structures[0].max=[0.03, 0.010661]",
             "dem_constraints[1].min=[0.0275, 0.0]", "dem_constraints[1].max=[0.03, 0.02]", "output.every=0.007",
             "output.snapshots=[]", "output.progress=false"]
    rep = {}
    for engine in ("reference", "yade"):
        scene = load_scene(os.path.join(CASES, "tension_block_2d.yaml"), [f"dem.engine={engine}"] + small)
        sm = make_run(scene, str(tmp_path / engine), quiet=True).execute()
        assert sm["status"] == "completed"
        rep[engine] = sm["report"]
        assert sm["bond_breaks"]["tension"] > 0 and sm["bond_breaks"]["shear"] == 0, (engine, sm["bond_breaks"])
        with open(tmp_path / engine / "breaks.csv") as fh:
            rows = [ln.split(",") for ln in fh if not ln.startswith(("#", "time"))]
        assert len(rows) == sm["bond_breaks"]["tension"]
        assert len({(r[1], r[2]) for r in rows}) == len(rows)
    assert rep["yade"]["E_ratio"] == pytest.approx(rep["reference"]["E_ratio"], rel=0.03)
    assert rep["yade"]["peak_stress_Pa"] == pytest.approx(rep["reference"]["peak_stress_Pa"], rel=0.05)
