"""`sphdem stress`: adversarial scenes that must end bounded or with a diagnosis.

Each scene is a case from cases/ pushed past its design point by `--set` overrides.  It runs as
its own `sphdem run` process, and its ending is classified:

- **bounded**: the run completed and its last frame passes the checks: every array finite, every
  fluid particle inside its tank, every DEM centre inside the domain;
- **diagnosed**: the run stopped itself with failure.json (the reason, the particles, the limit)
  and kept its last good frame, or a scene meant to be refused was refused at load with a
  message naming a key (any other refusal means the stress scene itself is broken: FAILED);
- **FAILED**: anything else: a crash or traceback, a silent NaN, a particle through a wall, an
  energy that grew.

The long scenes (a sloshing tank, fluid at rest) also report what they measure: the mechanical
energy's drift and the particle disorder of the sloshing tank, the spurious speed of the fluid at
rest.  `--full` runs them for 10^6 and 10^5 steps (the default is 10^4 each, for a quick look).
The table goes to stdout, `<out>/stress.json` and `<out>/stress.md`.
"""
import glob
import json
import math
import os
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from coupler.scene.load import load_scene

CASES = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "cases")

SLOSH_DT = 4.0e-5          # [s] fixed step of the sloshing tank (CFL limit 5.3e-5 s at 1.4 m/s)
REST_DT = 5.0e-5           # [s] fixed step of the tank at rest (CFL limit 5.8e-5 s)


@dataclass
class Stress:
    name: str
    case: str
    what: str
    sets: list = field(default_factory=list)
    measure: str = ""          # "slosh" | "rest" | ""
    steps: tuple = ()          # (default, full) step counts of a fixed-dt scene
    dt: float = 0.0
    refusal_expected: bool = False   # a refusal at load is the right ending (else a stress scene that
                                     # no longer loads is FAILED, not "diagnosed")


def scenes():
    """The adversarial scenes (PAPER.md cases pushed past their design point)."""
    return [
        Stress("impact_10x", "impact_2d.yaml", "striker at 10 m/s, 10x the case's speed",
               ["dem_particles[0].velocity=[10.0, 0.0]", "time.end=0.004"]),
        Stress("stiff_contacts_fixed_dt", "impact_2d.yaml",
               "structure 100x stiffer (E = 1 GPa) at the case's fixed dt of 2.55e-6 s",
               ["dem_structures[0].youngs_modulus=1.0e9", "dem.dt=2.55e-6"], refusal_expected=True),
        Stress("dense_solids_violent_flow", "two_phase_dam_break_2d.yaml",
               "solids packed over the whole column bottom (0.0495 x 0.04 m), gate lifted at 10x speed",
               ["dem_particles[0].max=[0.0495, 0.04]", "walls[1].motion.velocity=[0.0, 6.8]", "time.end=0.1"]),
        Stress("gate_one_particle_thick", "gate_failure_2d.yaml",
               "the bonded gate one particle thick (a zigzag chain, width 3 R)",
               ["dem_structures[0].max=[0.1515, 0.04]", "time.end=0.15"]),
        Stress("solid_below_0.1dx", "sedimentation_2d.yaml", "a solid of diameter 0.067 dx (r = 0.05 mm)",
               ["dem_particles[0].radius=5.0e-5", "time.end=0.2"]),
        Stress("solid_above_3dx", "sedimentation_2d.yaml", "a solid of diameter 3.3 dx (r = 2.5 mm)",
               ["dem_particles[0].radius=0.0025", "time.end=0.2"]),
        Stress("bonds_at_strength", "tension_block_2d.yaml",
               "a block pulled through the strength of its bonds (first break at sigma_c)", []),
        Stress("sloshing", "static_tank_2d.yaml", "a water block (0.1 x 0.05 m) sloshing in a 0.2 m tank",
               ["sph.dx=0.0025", "fluid_blocks[0].max=[0.1, 0.05]", "walls[0].max=[0.2, 0.3]",
                "domain.max=[0.216, 0.32]", "fluid.max_velocity=1.4", "output.snapshots=[]"],
               measure="slosh", steps=(10_000, 1_000_000), dt=SLOSH_DT),
        Stress("fluid_at_rest", "static_tank_2d.yaml", "the static tank (0.2 x 0.2 m, dx 5 mm) left at rest",
               ["output.snapshots=[]"], measure="rest", steps=(10_000, 100_000), dt=REST_DT),
    ]


def fixed_step_sets(st, full):
    """--set overrides of a fixed-dt scene: its dt, its end after the step count, ~20 frames."""
    if not st.steps:
        return []
    n = st.steps[1] if full else st.steps[0]
    end = n * st.dt
    return [f"time.dt={st.dt!r}", f"time.end={end!r}", f"output.every={end / 20!r}",
            f"output.checkpoint_every={end / 4!r}"]


def run_one(st, out, full, threads, python=sys.executable):
    """Run one stress scene; returns its row."""
    d = os.path.join(out, st.name)
    os.makedirs(d, exist_ok=True)
    sets = st.sets + fixed_step_sets(st, full) + ["output.progress=false"]
    cmd = [python, "-m", "coupler.cli", "--threads", str(threads), "run", os.path.join(CASES, st.case), "--out", d,
           "--quiet", "--overwrite"]
    for s in sets:
        cmd += ["--set", s]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    row = {"scene": st.name, "what": st.what, "exit": proc.returncode, "wall_s": wall, "sets": sets}
    row.update(classify(st, d, proc, sets))
    return row


def classify(st, d, proc, sets):
    """{outcome, detected, measured} of a finished stress run."""
    err = proc.stderr.strip()
    if "Traceback" in err or proc.returncode not in (0, 2, 3):
        last = err.splitlines()[-1] if err else f"exit {proc.returncode}"
        return {"outcome": "FAILED", "detected": f"crash: {last}", "measured": ""}
    if proc.returncode == 2:
        msg = err.splitlines()[-1] if err else ""
        ok = st.refusal_expected and "scene key" in msg
        return {"outcome": "diagnosed" if ok else "FAILED", "detected": f"refused at load: {msg}", "measured": ""}
    if proc.returncode == 3:
        path = os.path.join(d, "failure.json")
        if not os.path.exists(path):
            return {"outcome": "FAILED", "detected": "exit 3 without failure.json", "measured": ""}
        f = json.load(open(path))
        kept = f.get("last_good_frame")
        kept_ok = bool(kept) and os.path.exists(os.path.join(d, kept))
        who = [p["id"] if isinstance(p, dict) else p for p in f.get("particles", [])[:3]]
        return {"outcome": "diagnosed" if kept_ok else "FAILED",
                "detected": f"stopped at t = {f.get('time', math.nan):.4g} s: {f.get('reason')} (particles {who}, "
                            f"limit {f.get('limit')}); last good frame {'kept' if kept_ok else 'MISSING'}",
                "measured": ""}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")              # the run itself printed the scene's warnings
        scene = load_scene(os.path.join(CASES, st.case), sets)
    frames = sorted(glob.glob(os.path.join(d, "frames", "frame_*.h5")))
    problems = check_frame(scene, frames[-1]) if frames else ["no frame written"]
    measured, more = measure(st, scene, d, frames)
    problems += more
    summary = json.load(open(os.path.join(d, "summary.json")))
    excluded = (summary.get("excluded") or {}).get("particles", 0)
    detected = "; ".join(problems) if problems else "all arrays finite, fluid inside its tank, DEM inside the domain"
    if excluded:
        detected += f"; {excluded} fluid particle(s) excluded (excluded.csv)"
    if not measured:
        measured = report_figures(summary)
    return {"outcome": "FAILED" if problems else "bounded", "detected": detected, "measured": measured}


def report_figures(summary):
    """The scalar figures of a run's report and its bond breaks, as text."""
    from coupler.studies.ensemble import outcome_figures
    figs = outcome_figures(summary.get("report"))
    parts = [f"{k} {v:.4g}" for k, v in sorted(figs.items())][:6]
    if summary.get("bond_breaks"):
        parts.append("breaks " + ", ".join(f"{k} {v}" for k, v in summary["bond_breaks"].items()))
    return "; ".join(parts)


def check_frame(scene, path):
    """What is wrong with a completed run's last frame (empty list: nothing)."""
    from sph.output import read_frame
    fr = read_frame(path)
    out = []
    for name, sets in fr.items():
        if isinstance(sets, dict):
            for k, a in sets.items():
                if np.issubdtype(np.asarray(a).dtype, np.floating) and not np.isfinite(a).all():
                    out.append(f"non-finite {name}/{k}")
    lo, hi = np.asarray(scene["domain"]["min"], float), np.asarray(scene["domain"]["max"], float)
    if "fluid" in fr and fr["fluid"]["x"].size:
        x = fr["fluid"]["x"][:, :scene["dim"]]
        for w in scene["walls"]:
            if w["type"] != "tank":
                continue
            tlo, thi = np.asarray(w["min"], float), np.asarray(w["max"], float)
            for a in range(scene["dim"]):
                if (x[:, a] < tlo[a]).any():
                    out.append(f"fluid through the tank wall at {'xyz'[a]} = {tlo[a]:g}")
                if f"{'xyz'[a]}+" not in w["open"] and (x[:, a] > thi[a]).any():
                    out.append(f"fluid through the tank wall at {'xyz'[a]} = {thi[a]:g}")
    if "dem" in fr and fr["dem"]["x"].size:
        x = fr["dem"]["x"][:, :scene["dim"]]
        if ((x < lo) | (x > hi)).any():
            out.append("a DEM particle outside the domain")
    return out


def mechanical_energy(fr, g):
    """Kinetic + potential energy of the fluid [J per m in 2D], potential from y = 0."""
    f = fr["fluid"]
    m, v, x = f["mass"], f["velocity"], f["x"]
    return float(0.5 * (m * (v * v).sum(axis=1)).sum() - (m * (x[:, :len(g)] @ np.asarray(g))).sum())


def disorder(x, dx):
    """(smallest nearest-neighbour distance / dx, share of particles closer than 0.5 dx to
    another (clumping), coefficient of variation of the nearest-neighbour distances of the
    particles in the bulk, nn < 1.5 dx; a square lattice gives 1, 0, 0)."""
    from scipy.spatial import cKDTree
    d, _ = cKDTree(x).query(x, k=2)
    nn = d[:, 1] / dx
    bulk = nn[nn < 1.5]
    return float(nn.min()), float((nn < 0.5).mean()), float(bulk.std() / bulk.mean()) if bulk.size else math.nan


def rest_energy(fr, scene, g):
    """Potential energy [J/m in 2D] of the run's fluid at rest, flat in its tank (2D: depth
    h = M / (ρ0 W), energy M |g| h / 2 above the floor); None without a tank."""
    tanks = [w for w in scene["walls"] if w["type"] == "tank"]
    if scene["dim"] != 2 or not tanks:
        return None
    width = tanks[0]["max"][0] - tanks[0]["min"][0]
    mass = float(fr["fluid"]["mass"].sum())
    h = mass / (scene["fluid"]["density"] * width)
    return mass * abs(g[-1]) * (tanks[0]["min"][1] + 0.5 * h)


def measure(st, scene, d, frames):
    """(text, problems) of what the long scenes measure."""
    if not st.measure or not frames:
        return "", []
    from coupler.scene.derived import gravity
    from sph.output import read_frame
    g = gravity(scene)
    first, last = read_frame(frames[0]), read_frame(frames[-1])
    dx = scene["sph"]["dx"]
    steps = int(last["step"])
    if st.measure == "slosh":
        energies = [mechanical_energy(read_frame(f), g) for f in frames]
        e_rest = rest_energy(first, scene, g)
        available = energies[0] - e_rest if e_rest is not None else abs(energies[0])
        growth = max(energies[1:]) - energies[0] if len(energies) > 1 else 0.0
        nn_min, clumped, cv = disorder(last["fluid"]["x"][:, :scene["dim"]], dx)
        problems = ([f"mechanical energy grew by {growth:.3g} J/m above its start"]
                    if growth > 1e-3 * abs(available) else [])
        return (f"{steps} steps to t = {last['time']:.3g} s; mechanical energy {energies[0]:.4g} -> "
                f"{energies[-1]:.4g} J/m, {(energies[0] - energies[-1]) / available:.1%} of the sloshing energy "
                f"({available:.3g} J/m above rest) dissipated, largest rise above the start "
                f"{max(growth, 0.0):.2g} J/m; "
                f"nearest neighbour min "
                f"{nn_min:.2f} dx, {clumped:.2%} closer than 0.5 dx, bulk CV {cv:.3f}"), problems
    v = last["fluid"]["velocity"]
    speed = float(np.sqrt((v * v).sum(axis=1)).max())
    ref = math.sqrt(abs(g[-1]) * (scene["fluid_blocks"][0]["max"][1] - scene["fluid_blocks"][0]["min"][1]))
    summary = json.load(open(os.path.join(d, "summary.json")))
    over_run = (summary.get("fluid_extremes") or {}).get("speed_over_c_max")
    return (f"{steps} steps to t = {last['time']:.3g} s; spurious speed at the end {speed:.3g} m/s "
            f"({speed / ref:.2g} sqrt(gH)); largest |v|/c_s over the run {over_run:.3g}"), []


def run_all(out, full=False, threads=1, only=None, quiet=False):
    rows = []
    for st in scenes():
        if only and st.name not in only:
            continue
        row = run_one(st, out, full, threads)
        rows.append(row)
        if not quiet:
            print(format_row(row), file=sys.stderr, flush=True)
    with open(os.path.join(out, "stress.json"), "w") as fh:
        json.dump(rows, fh, indent=2)
    with open(os.path.join(out, "stress.md"), "w") as fh:
        fh.write(markdown(rows) + "\n")
    return rows


def format_row(row):
    text = f"{row['scene']}: {row['outcome']} ({row['wall_s']:.0f} s) — {row['detected']}"
    return text + (f" — {row['measured']}" if row["measured"] else "")


def markdown(rows):
    lines = ["| scene | what | outcome | what was detected | measured | wall time |", "|---|---|---|---|---|---|"]
    for r in rows:
        cells = [r["scene"], r["what"], r["outcome"], r["detected"], r["measured"] or "—", f"{r['wall_s']:.0f} s"]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    bad = sum(r["outcome"] == "FAILED" for r in rows)
    lines.append("")
    lines.append(f"{len(rows) - bad} of {len(rows)} bounded or diagnosed")
    return "\n".join(lines)
