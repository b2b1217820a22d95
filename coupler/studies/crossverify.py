"""`sphdem crossverify`: the reference DEM against the other installed engines on a fixed set of scenes.

Every scene runs on each engine asked for (default: every installed one) with the same parameters,
and each measured quantity becomes one row: the analytic value where there is one, the reference
DEM's value, each engine's value, its relative difference to the reference, the tolerance and
pass / FAIL.  An engine that cannot run a scene (no bonds, not installed) gets "n/a" with the
reason, never a silent pass.  Overlay plots of each scene's history on every engine go to
`<out>/<scene>.png`; the table to stdout, `<out>/crossverify.md` and `<out>/crossverify.json`.

The scenes (tolerances from issue 14: 1% for two-body contacts, 3% for the collapse and the beam,
5% for the failure load; docs/engines.md lists the known modelling differences behind a FAIL):
- normal impact: two spheres head-on at 0.4 m/s, β_n = 0.3 (restitution, contact duration);
  analytic for the linear spring-dashpot: e = exp(-π β / √(1 - β²)), t_c = π / (ω0 √(1 - β²));
- normal impact, no pull: the same with `dem.attractive_normal_force: false` (the normal force
  clipped at zero, as YADE's law always is); analytic: Schwager & Pöschel (2007), the contact ends
  where the force reaches zero, before the overlap does (clipped_impact_expected);
- oblique impact with friction: the same spheres off-centre by 0.4 R, μ = 0.3, no dashpot (spin
  and tangential velocity after the contact);
- sliding disc: a disc set sliding on the floor rolls at v0 / (1 + I / (m r²)) = 2/3 v0;
- dry collapse: cases/dry_collapse_2d.yaml to 0.3 s at one fixed step on every engine (the
  centre of mass).  The flow is chaotic: one run per engine is one draw, so each engine runs
  `members` members (default MEMBERS), member k's particles jittered by 1e-6 of their radius with
  seed k (member 0 as the scene is), and the row compares the members' means (their range
  alongside);
- bonded beam: cases/cantilever_2d.yaml, the static tip deflection (Euler-Bernoulli alongside);
- bonded block failure: cases/tension_block_2d.yaml, the peak tensile stress (the lattice's
  predicted failure stress alongside);
- coupled sedimentation: cases/sedimentation_2d.yaml to 0.4 s, the median settling velocity over
  0.15-0.4 s (the drag law's terminal velocity alongside).
"""
import json
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from coupler.reports.contact_law import clipped_restitution

from coupler.reports.dem import read_series
from dem_adapters import registry

CASES = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "cases")
TOL_CONTACT, TOL_COLLAPSE, TOL_BEAM, TOL_FAILURE = 0.01, 0.03, 0.03, 0.05
MEMBERS = 4                     # members per engine of a chaotic scene (the dry collapse)
R, RHO, KN, KS = 0.005, 2500.0, 1e6, 0.8e6     # the two-body scenes' spheres [m, kg/m³, N/m, N/m]


# (scene, engine) -> the modelling difference that explains the engine's departure from the
# reference there (docs/engines.md); printed under the table when the row fails
KNOWN = {}

# (scene, engine) -> why the engine cannot run the scene's model at all (its rows are n/a, with
# this reason; a like-for-like scene stands beside it)
CANNOT = {
    ("normal_impact", "yade"): "YADE's viscoelastic law always clips the normal force at zero (the dashpot's pull at "
                               "the end of a contact is dropped): compared in normal_impact_no_pull",
}


@dataclass
class Row:
    scene: str
    quantity: str
    unit: str
    tolerance: float
    expected: float = None                      # analytic value, where there is one
    values: dict = field(default_factory=dict)  # engine -> value | None (the members' mean)
    why_not: dict = field(default_factory=dict)  # engine -> reason it has no value
    members: dict = field(default_factory=dict)  # engine -> each member's value (chaotic scenes)
    failed: set = field(default_factory=set)     # engines whose run of the scene failed

    def difference(self, engine):
        ref, val = self.values.get("reference"), self.values.get(engine)
        if ref is None or val is None:
            return None
        return abs(val - ref) / abs(ref) if ref != 0 else abs(val)

    def passed(self, engine):
        """True / False against the tolerance; None where the engine cannot run the scene (n/a).
        A run that failed, the engine's or the reference's, is False: never a silent pass."""
        if engine in self.failed or "reference" in self.failed:
            return False
        d = self.difference(engine)
        return None if d is None else d <= self.tolerance


# ---------------------------------------------------------------------------- small scenes
def two_spheres(v, beta_n, offset, mu=0.3, attractive=True):
    """A DEM section: two equal spheres 0.2% of R apart approaching with velocities v (one block
    each), the second off-centre by `offset` [m] across the line of approach; attractive: the
    section's attractive_normal_force."""
    half = 0.5 * math.sqrt((2.002 * R) ** 2 - offset ** 2)       # centres 2.002 R apart
    x = np.array([[-half, 0.0, 0.0], [half, offset, 0.0]])
    blk = {"radius": R, "density": RHO, "kn": KN, "ks": KS, "mu": mu, "beta_n": beta_n, "beta_s": 0.0}
    return {"dim": 3, "domain": {"min": [-0.05] * 3, "max": [0.05] * 3}, "gravity": None,
            "attractive_normal_force": attractive,
            "particles": [dict(blk, x=x[:1], v=np.array(v[0])), dict(blk, x=x[1:], v=np.array(v[1]))]}


def resting_on_a_wall(dim):
    """(section, mass, m g / k_n, up axis): a damped particle just above a floor (a finite
    segment in 2D, an unbounded plane in 3D) under gravity."""
    r, rho, kn = 0.004, 2000.0, 2e4 if dim == 2 else 2e3
    mass = rho * (math.pi * r * r if dim == 2 else 4.0 / 3.0 * math.pi * r ** 3)
    x = [[0.0, r * 1.001]] if dim == 2 else [[0.0, 0.0, r * 1.001]]
    up = dim - 1
    wall = ({"name": "floor", "centre": np.array([0.0, 0.0]), "axis": np.array([1.0, 0.0]), "half_length": 0.02,
             "axis2": None, "half_length2": 0.0, "friction": 0.5, "motion": {"type": "fixed"}} if dim == 2 else
            {"name": "floor", "centre": np.zeros(3), "axis": np.array([0.0, 1.0, 0.0]), "half_length": math.inf,
             "axis2": np.array([-1.0, 0.0, 0.0]), "half_length2": math.inf, "friction": 0.5, "motion": {"type": "fixed"}})
    g = [0.0] * dim
    g[up] = -9.81
    sec = {"dim": dim, "domain": {"min": [-0.03] * dim, "max": [0.03] * dim}, "gravity": g,
           "particles": [{"x": np.array(x), "radius": r, "density": rho, "kn": kn, "ks": 0.8 * kn, "mu": 0.5,
                          "beta_n": 0.7, "beta_s": 0.0}], "walls": [wall]}
    return sec, mass, mass * 9.81 / kn, up


def record(engine, section, h, steps, *names):
    """The state arrays `names` (DEMState fields) of every particle, by id, after each of `steps`
    steps of h [s] (one advance() each)."""
    a = registry.create(engine)
    a.initialize(section)
    out = {name: [] for name in names}
    try:
        for _ in range(steps):
            a.advance(h, 1)
            s = a.state()
            order = np.argsort(s.id)
            for name in names:
                out[name].append(getattr(s, name)[order])
    finally:
        a.finalize()
    return [np.array(out[name]) for name in names]


def _steps(engine, section, h, steps):
    """(t, force on particle 0, v, ω) by id after each of `steps` steps of h [s]."""
    f, v, w = record(engine, section, h, steps, "force", "v", "omega")
    return h * np.arange(1, steps + 1), f[:, 0], v, w


def normal_impact(engine, attractive=True):
    """Head-on at 0.4 m/s closing speed, β_n = 0.3, h = 1e-7 s (1/1100 of the contact); the
    duration counts the steps whose contact force is above 1e-9 of its peak (round-off in the
    tangential part leaves ~1e-18 N on the reference once a clipped contact carries nothing)."""
    sec = two_spheres([[0.2, 0, 0], [-0.2, 0, 0]], 0.3, 0.0, attractive=attractive)
    t, f, v, _ = _steps(engine, sec, 1e-7, 1500)
    touching = np.abs(f[:, 0]) > 1e-9 * np.abs(f[:, 0]).max()
    rel_after = v[-1, 1, 0] - v[-1, 0, 0]
    return {"restitution": rel_after / 0.4, "duration_s": touching.sum() * 1e-7}, (t, -f[:, 0], "force on sphere 0 [N]")


def normal_impact_no_pull(engine):
    """normal_impact with the normal force clipped at zero (attractive_normal_force False)."""
    return normal_impact(engine, attractive=False)


def _impact_oscillator():
    """(ω0, γ) of the head-on pair [1/s]: m_eff = m/2, the two springs in series k = k_n/2, and
    the pair's dashpot 2 β √(m_eff k), so γ = β ω0 (β = 0.3)."""
    m = RHO * 4.0 / 3.0 * math.pi * R ** 3
    w0 = math.sqrt(0.5 * KN / (0.5 * m))
    return w0, 0.3 * w0


def normal_impact_expected():
    """The linear spring-dashpot: e = exp(-πβ/√(1-β²)), t_c = π / ω, ω = ω0 √(1-β²)."""
    w0, gamma = _impact_oscillator()
    w = math.sqrt(w0 * w0 - gamma * gamma)
    return {"restitution": math.exp(-math.pi * gamma / w), "duration_s": math.pi / w}


def clipped_impact_expected():
    """normal_impact_no_pull's restitution and contact time (clipped_restitution)."""
    w0, gamma = _impact_oscillator()
    e, w0_tc = clipped_restitution(gamma / w0)
    return {"restitution": e, "duration_s": w0_tc / w0}


def oblique_impact(engine):
    """Off-centre by 0.4 R with μ = 0.3 (sticking, then sliding), no dashpot, h = 1e-7 s."""
    t, _, v, w = _steps(engine, two_spheres([[0.2, 0.1, 0], [-0.2, -0.1, 0]], 0.0, 0.4 * R), 1e-7, 1500)
    return ({"spin_after_rad_s": w[-1, 0, 2], "tangential_velocity_after_m_s": v[-1, 0, 1]},
            (t, w[:, 0, 2], "spin of sphere 0 [rad/s]"))


def sliding_disc(engine):
    """A disc at its static overlap on the floor, set sliding at 0.1 m/s without spin (μ = 0.3,
    β_s = 0.5), 0.05 s at 0.2 of the engine's critical step."""
    sec, mass, delta, up = resting_on_a_wall(2)
    blk = sec["particles"][0]
    v0 = 0.1
    blk.update(x=np.array([[0.0, blk["radius"] - delta]]), v=np.array([v0, 0.0]), mu=0.3, beta_s=0.5)
    sec["walls"][0]["half_length"] = 0.5
    sec["domain"] = {"min": [-0.5, -0.1], "max": [0.5, 0.1]}
    a = registry.create(engine)
    a.initialize(sec)
    ts, vs = [], []
    try:
        h = 0.2 * a.critical_dt()
        chunk = max(1, int(0.001 / h))
        t = 0.0
        while t < 0.05:
            a.advance_steps(h, chunk)
            t += chunk * h
            ts.append(t)
            vs.append(a.state().v[0, 0])
    finally:
        a.finalize()
    return {"rolling_speed_over_v0": vs[-1] / v0}, (np.array(ts), np.array(vs) / v0, "v / v0")


# ---------------------------------------------------------------------------- cases
def _case(engine, name, out, overrides):
    from coupler.run import make_run
    from coupler.scene.load import load_scene
    scene = load_scene(os.path.join(CASES, name), [f"dem.engine={engine}", "output.progress=false",
                                                   "output.snapshots=[]"] + list(overrides))
    summary = make_run(scene, out, quiet=True).execute()
    if summary["status"] != "completed":
        raise RuntimeError(f"{name} on {engine}: {summary['status']}")
    return summary


def dry_collapse(engine, out, members=MEMBERS):
    """dry_collapse_2d to 0.3 s at dem.dt = 3.5e-7 s on every engine (the auto steps differ), as
    `members` members (member k > 0: perturbation.dem_jitter 1e-6, seed k); each quantity is the
    list of the members' values, the history member 0's."""
    values = {"com_x_at_0.3s_m": [], "com_y_at_0.3s_m": []}
    for k in range(members):
        d = os.path.join(out, f"member_{k}")
        jitter = ["perturbation.dem_jitter=1e-6", f"perturbation.seed={k}"] if k else []
        _case(engine, "dry_collapse_2d.yaml", d, ["time.end=0.3", "dem.dt=3.5e-7", "output.every=0.1",
                                                 "output.checkpoint_every=1.0"] + jitter)
        s = read_series(d)
        values["com_x_at_0.3s_m"].append(float(s["com_x_m"][-1]))
        values["com_y_at_0.3s_m"].append(float(s["com_y_m"][-1]))
        if k == 0:
            history = (s["time_s"], s["com_x_m"], "centre of mass x [m] (member 0)")
    return values, history


def bonded_beam(engine, out):
    """cantilever_2d at dem.dt = 7.5e-6 s on every engine (below each one's auto step)."""
    sm = _case(engine, "cantilever_2d.yaml", out, ["dem.dt=7.5e-6", "output.checkpoint_every=10.0"])
    s = read_series(out)
    col = [k for k in s if k.startswith("displacement_") and k.endswith("_y_m")]
    return ({"tip_deflection_m": sm["report"]["tip_deflection_m"]},
            (s["time_s"], s[col[-1]] if col else s["com_y_m"], "tip displacement y [m]"), sm["report"])


def bonded_failure(engine, out):
    """tension_block_2d at dem.dt = 2.5e-6 s on every engine (below each one's auto step)."""
    sm = _case(engine, "tension_block_2d.yaml", out, ["dem.dt=2.5e-6", "output.checkpoint_every=10.0"])
    s = read_series(out)
    return ({"peak_stress_Pa": sm["report"]["peak_stress_Pa"]},
            (s["time_s"], s["intact_bonds"], "intact bonds"), sm["report"])


def coupled_sedimentation(engine, out):
    sm = _case(engine, "sedimentation_2d.yaml", out, ["time.end=0.4", "output.every=1.0", "output.checkpoint_every=1.0"])
    s = read_series(out)
    mass = 1250.0 * math.pi * 0.00125 ** 2          # the case's disc: ρ_p 1250 kg/m³, r 1.25 mm
    v = s["momentum_y_Ns"] / mass
    late = (s["time_s"] >= 0.15) & (s["time_s"] <= 0.4)
    return ({"settling_velocity_m_s": float(np.median(v[late]))}, (s["time_s"], v, "settling velocity [m/s]"),
            sm.get("report"))


# scene name -> (function, needs an output folder, quantities with (unit, tolerance), needs bonds)
SCENES = {
    "normal_impact": (normal_impact, False, {"restitution": ("-", TOL_CONTACT), "duration_s": ("s", TOL_CONTACT)},
                      False),
    "normal_impact_no_pull": (normal_impact_no_pull, False, {"restitution": ("-", TOL_CONTACT),
                                                             "duration_s": ("s", TOL_CONTACT)}, False),
    "oblique_impact": (oblique_impact, False, {"spin_after_rad_s": ("rad/s", TOL_CONTACT),
                                               "tangential_velocity_after_m_s": ("m/s", TOL_CONTACT)}, False),
    "sliding_disc": (sliding_disc, False, {"rolling_speed_over_v0": ("-", TOL_CONTACT)}, False),
    "dry_collapse": (dry_collapse, True, {"com_x_at_0.3s_m": ("m", TOL_COLLAPSE),
                                          "com_y_at_0.3s_m": ("m", TOL_COLLAPSE)}, False),
    "bonded_beam": (bonded_beam, True, {"tip_deflection_m": ("m", TOL_BEAM)}, True),
    "bonded_failure": (bonded_failure, True, {"peak_stress_Pa": ("Pa", TOL_FAILURE)}, True),
    "coupled_sedimentation": (coupled_sedimentation, True, {"settling_velocity_m_s": ("m/s", TOL_CONTACT)}, False),
}


def expected_values(scene, report):
    """Analytic values of a scene's quantities ({quantity: value}), where there are some."""
    if scene == "normal_impact":
        return normal_impact_expected()
    if scene == "normal_impact_no_pull":
        return clipped_impact_expected()
    if scene == "sliding_disc":
        return {"rolling_speed_over_v0": 2.0 / 3.0}
    if scene == "bonded_beam" and report:
        return {"tip_deflection_m": report.get("euler_bernoulli_m")}
    if scene == "bonded_failure" and report:
        return {"peak_stress_Pa": report.get("predicted_failure_stress_Pa")}
    if scene == "coupled_sedimentation" and report:
        pred = report.get("predicted_m_s")
        return {"settling_velocity_m_s": -abs(pred) if pred is not None and math.isfinite(pred) else None}
    return {}


def installed_engines():
    return [n for n in registry.names() if n != "fake" and registry.get(n).unavailable() is None]


# scenes run as several members per engine (their function takes `members`)
CHAOTIC = ("dry_collapse",)


def run(engines, out, scenes=None, quiet=False, members=MEMBERS):
    """Run the scenes on the engines (a chaotic scene as `members` members per engine); returns
    (rows, histories {scene: {engine: (t, y, label)}}, wall seconds {scene: {engine: s}})."""
    os.makedirs(out, exist_ok=True)
    rows, histories, walls = [], {}, {}
    for scene in scenes or list(SCENES):
        fn, needs_out, quantities, needs_bonds = SCENES[scene]
        scene_rows = {q: Row(scene, q, unit, tol) for q, (unit, tol) in quantities.items()}
        histories[scene], walls[scene] = {}, {}
        report = None
        for engine in engines:
            why = registry.get(engine).unavailable()
            if why is None and needs_bonds and not registry.get(engine).capabilities.supports_bonds:
                why = f"the {engine} engine has no bonded structures yet"
            if why is None:
                why = CANNOT.get((scene, engine))
            if why is not None:
                for r in scene_rows.values():
                    r.values[engine], r.why_not[engine] = None, why
                continue
            t0 = time.perf_counter()
            try:
                kw = {"members": members} if scene in CHAOTIC else {}
                res = fn(engine, os.path.join(out, f"{scene}_{engine}"), **kw) if needs_out else fn(engine)
            except Exception as exc:            # a failed run is a FAIL row, not a crash of the table
                for r in scene_rows.values():
                    r.values[engine], r.why_not[engine] = None, f"failed: {exc}"
                    r.failed.add(engine)
                continue
            walls[scene][engine] = time.perf_counter() - t0
            values, hist = res[0], res[1]
            if engine == "reference" and len(res) > 2:
                report = res[2]
            for q, r in scene_rows.items():
                if isinstance(values[q], list):          # members: their mean, each kept
                    r.members[engine] = values[q]
                    r.values[engine] = float(np.mean(values[q]))
                else:
                    r.values[engine] = float(values[q])
            histories[scene][engine] = hist
            if not quiet:
                print(f"  {scene} on {engine}: {walls[scene][engine]:.1f} s", flush=True)
        for q, val in expected_values(scene, report).items():
            if q in scene_rows and val is not None:
                scene_rows[q].expected = float(val)
        rows += list(scene_rows.values())
    return rows, histories, walls


def markdown(rows, engines):
    others = [e for e in engines if e != "reference"]
    head = ["scene", "quantity", "analytic", "reference"] + [f"{e}" for e in others] + \
           [f"{e} vs reference" for e in others] + ["tolerance", "result"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    notes = []
    for r in rows:
        cells = [r.scene, f"{r.quantity} [{r.unit}]", _g(r.expected), _value(r, "reference")]
        cells += [_value(r, e) for e in others]
        verdicts = []
        for e in others:
            d = r.difference(e)
            cells.append("n/a" if d is None else f"{d:.2%}")
            p = r.passed(e)
            verdicts.append(f"{e} " + ("n/a" if p is None else "pass" if p else "FAIL"))
        for e, why in r.why_not.items():
            notes.append(f"- {r.scene} on {e}: {why}")
        for e in others:
            if r.passed(e) is False and (r.scene, e) in KNOWN:
                notes.append(f"- {r.scene} on {e}, known difference: {KNOWN[(r.scene, e)]}")
        cells += [f"{r.tolerance:.0%}", "; ".join(verdicts) or "-"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines + ([""] + sorted(set(notes)) if notes else []))


def _g(x):
    return "-" if x is None else f"{x:.6g}"


def _value(row, engine):
    """A cell: the value, or for members their mean with their count and range."""
    m = row.members.get(engine)
    if not m or len(m) < 2:
        return _g(row.values.get(engine))
    return f"{_g(row.values.get(engine))} (mean of {len(m)}: {min(m):.4g}..{max(m):.4g})"


def plot(histories, out):
    """One PNG per scene: its history on every engine, overlaid."""
    from coupler.reports.dem import _plt
    plt = _plt()
    paths = []
    for scene, by_engine in histories.items():
        if not by_engine:
            continue
        fig, ax = plt.subplots(figsize=(6, 4))
        for k, (engine, (t, y, label)) in enumerate(by_engine.items()):
            ax.plot(t, y, ["-", "--", ":"][k % 3], label=engine)
            ax.set_ylabel(label)
        ax.set_xlabel("time [s]")
        ax.set_title(scene)
        ax.legend()
        path = os.path.join(out, f"{scene}.png")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def write(rows, engines, walls, out):
    table = markdown(rows, engines)
    with open(os.path.join(out, "crossverify.md"), "w") as fh:
        fh.write(table + "\n")
    with open(os.path.join(out, "crossverify.json"), "w") as fh:
        json.dump({"engines": engines, "wall_seconds": walls,
                   "rows": [dict(vars(r), failed=sorted(r.failed),
                                 difference={e: r.difference(e) for e in engines if e != "reference"},
                                 passed={e: r.passed(e) for e in engines if e != "reference"}) for r in rows]},
                  fh, indent=1)
    return table
