#!/usr/bin/env python3
"""Run PySPH's own 2D dam break (pysph.examples.dam_break_2d, WCSPH) as a speed peer.

Stdlib only: runs with any python3. PySPH itself runs in <repo>/.venv-pysph
(create it with benchmarks/peers/setup_pysph.sh) in a subprocess.

Examples:
    python3 benchmarks/peers/pysph_dam_break.py --particles 25000 --threads 1 --tf 0.35 --json out.json
    python3 benchmarks/peers/pysph_dam_break.py --dx 0.02 --threads 2 --tf 0.7 --repeat 3

Note: PySPH's example blows up (dt collapse, then segfault) at t~0.38-0.5 s
for dx <= 0.015 (>= ~12k particles); dx >= 0.02 survives t = 0.7.

See benchmarks/peers/README.md for what is run and how the numbers are computed.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
DEFAULT_VENV = REPO / ".venv-pysph"
EXAMPLE_MODULE = "pysph.examples.dam_break_2d"
APP_NAME = "dam_break_2d"  # file name of the patched copy -> PySPH's fname

# --------------------------------------------------------------------------
# Patch of the upstream example
# --------------------------------------------------------------------------
# Upstream dam_break_2d.py (PySPH 1.0b2) builds both particle arrays with the
# module-level h = 1.3*0.03 and m = 0.03**2*1000 whatever --dx says, i.e.
#   fluid = get_particle_array(name='fluid', x=xf, y=yf, h=h, m=m, rho=ro)
#   boundary = get_particle_array(name='boundary', x=xt, y=yt, h=h, m=m,
# The geometry (spacing) does follow --dx, so at other resolutions the mass
# and smoothing length would be wrong.  We rewrite those two calls to use the
# per-run values (self.h = hdx*dx, m = dx**2*rho0, the same formulas as the
# module-level ones), and drop the final post_process() call (it only makes a
# matplotlib plot).  Nothing else changes.
_OLD_HM = "h=h, m=m"
_NEW_HM = "h=self.h, m=self.dx**2 * ro"
_OLD_POST = "    app.post_process(app.info_filename)"
_NEW_POST = "    pass  # post_process() (matplotlib plot) skipped by the sphdem harness"


def patch_example(src: str, origin: str = "?") -> str:
    """Return the patched source of PySPH's dam_break_2d.py (see above)."""
    n_hm = src.count(_OLD_HM)
    if n_hm != 2:
        raise RuntimeError(
            f"expected 2 occurrences of {_OLD_HM!r} in {origin}, found {n_hm}; "
            "the upstream example changed, review patch_example()")
    if src.count(_OLD_POST) != 1:
        raise RuntimeError(f"post_process call not found in {origin}")
    out = src.replace(_OLD_HM, _NEW_HM).replace(_OLD_POST, _NEW_POST)
    header = (
        "# GENERATED at run time by sphdem benchmarks/peers/pysph_dam_break.py\n"
        f"# from {origin}; patched: particle h and m use --dx/--hdx\n"
        "# (not the module-level dx = 0.03); post_process() skipped.\n"
    )
    return header + out


# --------------------------------------------------------------------------
# Helpers that run inside the PySPH venv
# --------------------------------------------------------------------------
_INFO_SNIPPET = r"""
import json, sys, numpy, Cython, compyle, pysph, importlib
m = importlib.import_module(sys.argv[1])
print(json.dumps(dict(file=m.__file__, pysph=pysph.__version__,
    numpy=numpy.__version__, cython=Cython.__version__,
    compyle=getattr(compyle, '__version__', '?'),
    python=sys.version.split()[0])))
"""

# Particle count of the (non-staggered) example geometry as a function of dx:
# mirrors DamBreak2D.create_particles (4 boundary layers, tank 4x4, block 1x2).
_COUNT_SNIPPET = r"""
import json, sys, importlib
from pysph.tools.geometry import get_2d_tank, get_2d_block
m = importlib.import_module(sys.argv[1])
res = {}
for s in sys.argv[2:]:
    dx = float(s)
    xt, yt = get_2d_tank(dx=dx, length=m.container_width,
                         height=m.container_height, base_center=[2, 0],
                         num_layers=4)
    xf, yf = get_2d_block(dx=dx, length=m.fluid_column_width,
                          height=m.fluid_column_height, center=[0.5, 1])
    res[s] = [len(xf), len(xt)]
print(json.dumps(res))
"""


# The surge front of every output file of a run: the largest fluid x, with the first file's
# innermost left wall layer and leftmost fluid column (the wall face lies half-way between them).
_FRONT_SNIPPET = r"""
import json, sys
from pysph.solver.utils import get_files, load
files = get_files(sys.argv[1], sys.argv[2])
t, x_max = [], []
for f in files:
    d = load(f)
    t.append(float(d['solver_data']['t']))
    x_max.append(float(d['arrays']['fluid'].get('x').max()))
first = load(files[0])['arrays']
xf, xb = first['fluid'].get('x'), first['boundary'].get('x')
x_min, dx = float(xf.min()), float(sys.argv[3])
# the left wall's inner layer: the boundary's largest x left of the first fluid column (the
# floor's particles have every x, so stay half a spacing clear of it)
print(json.dumps(dict(t=t, x_max=x_max, fluid_x_min0=x_min, wall_x0=float(xb[xb < x_min - 0.5 * dx].max()))))
"""


def venv_python(venv: Path) -> Path:
    py = venv / "bin" / "python"
    if not py.exists():
        sys.exit(f"error: {py} not found; run: bash {HERE / 'setup_pysph.sh'}")
    return py


def run_snippet(py: Path, code: str, *args: str) -> dict:
    out = subprocess.run([str(py), "-c", code, *args], check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def choose_dx(py: Path, target: int) -> tuple[float, int, int]:
    """Pick dx (4 significant digits) whose total particle count is closest to target."""
    # Rough estimate: fluid ~ 2/dx^2, boundary ~ 4 layers * 12/dx  (4+4+4 wall length)
    a, b = 2.0, 48.0
    dx0 = (b + (b * b + 4 * a * target) ** 0.5) / (2 * target)
    best = None
    for span in (0.06, 0.25):  # widen once if the estimate was off
        cands = sorted({float(f"{dx0 * (1 + k / 1000.0):.4g}")
                        for k in range(-int(span * 1000), int(span * 1000) + 1, 2)})
        counts = run_snippet(py, _COUNT_SNIPPET, EXAMPLE_MODULE, *map(repr, cands))
        for s, (nf, nb) in counts.items():
            key = (abs(nf + nb - target), -float(s))
            if best is None or key < best[0]:
                best = (key, float(s), nf, nb)
        if best[0][0] <= 0.01 * target:
            break
    _, dx, nf, nb = best
    return dx, nf, nb


# --------------------------------------------------------------------------
# Running PySPH and parsing its log
# --------------------------------------------------------------------------
_RE_N = {k: re.compile(rf"^\s*{k}:\s*(\d+)\s*$", re.M) for k in ("fluid", "boundary", "Total")}
_RE_SETUP = re.compile(r"Setup took: ([0-9.eE+-]+) secs")
_RE_RUN = re.compile(r"Run took: ([0-9.eE+-]+) secs")
_RE_WRITE = re.compile(r"Writing output at time ([0-9.eE+-]+), iteration (\d+), dt = ([0-9.eE+-]+)")


def parse_log(text: str) -> dict:
    d: dict = {}
    for k, rx in _RE_N.items():
        m = rx.search(text)
        d[k] = int(m.group(1)) if m else None
    m = _RE_SETUP.search(text)
    d["setup_s"] = float(m.group(1)) if m else None
    m = _RE_RUN.search(text)
    d["run_s"] = float(m.group(1)) if m else None
    d["outputs"] = [dict(t=float(t), step=int(i), dt=float(dt)) for t, i, dt in _RE_WRITE.findall(text)]
    d["compiled"] = "Compiling code at:" in text
    return d


def run_pysph(py: Path, script: Path, outdir: Path, dx: float, tf: float,
              threads: int, extra: list[str], pfreq: int = 1000000000) -> dict:
    """Run the patched example once; return parsed log + wall + rusage of that child."""
    cmd = [str(py), str(script), "--dx", repr(dx), "--tf", repr(tf),
           "-d", str(outdir), "-q", "--pfreq", str(pfreq), *extra]
    if threads > 1:
        cmd.append("--openmp")
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    if outdir.exists():  # e.g. a reused --keep directory: PySPH would append to the old log
        shutil.rmtree(outdir)
    outdir.mkdir(parents=True)
    with open(outdir / "stdout.txt", "w") as fo, open(outdir / "stderr.txt", "w") as fe:
        cpu0 = proc_stat_cpu()
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=fo, stderr=fe, env=env, cwd=str(outdir))
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        cpu1 = proc_stat_cpu()
        p.returncode = os.waitstatus_to_exitcode(status)
    log_path = outdir / f"{APP_NAME}.log"
    log = log_path.read_text() if log_path.exists() else ""
    d = parse_log(log)
    if p.returncode != 0:
        err = (outdir / "stderr.txt").read_text()[-3000:]
        last = d["outputs"][-1] if d["outputs"] else None
        hint = ""
        if p.returncode == -11 and last and last["t"] > 0:
            hint = (f"\nSegfault after t={last['t']:g} (step {last['step']}, dt={last['dt']:g}): "
                    "PySPH's dam_break_2d blows up (dt collapses, then segfault); at dx<=0.015 this "
                    "happens near t~0.4-0.5 s, at dx=0.03 near 0.93 s (upstream #384). "
                    "Use a smaller --tf (e.g. 0.35) or a coarser dx (>=0.02 survives t=0.7).")
        raise RuntimeError(f"PySPH run failed (rc={p.returncode}): {' '.join(cmd)}\n"
                           f"--- stderr tail ---\n{err}\n--- log tail ---\n{log[-1500:]}{hint}")
    steal = None
    if cpu0 and cpu1:
        tot = sum(cpu1) - sum(cpu0)
        steal = (cpu1[7] - cpu0[7]) / tot if tot > 0 and len(cpu1) > 7 else None
    d.update(cmd=cmd, omp_num_threads=threads, wall_total_s=wall, steal_frac=steal,
             maxrss_kib=ru.ru_maxrss, user_s=ru.ru_utime, sys_s=ru.ru_stime)
    return d


def proc_stat_cpu():
    """Aggregate jiffies from /proc/stat 'cpu' line (user nice system idle iowait irq softirq steal ...)."""
    try:
        with open("/proc/stat") as f:
            parts = f.readline().split()
        return [int(x) for x in parts[1:9]] if parts and parts[0] == "cpu" else None
    except OSError:
        return None


def cpu_util(r: dict, warm: dict | None) -> float:
    """Average cores busy in the PySPH process; startup (taken from the 1-step warm-up) subtracted."""
    cpu, wall = r["user_s"] + r["sys_s"], r["wall_total_s"]
    if warm is not None and not warm["compiled"] and wall > warm["wall_total_s"]:
        cpu -= warm["user_s"] + warm["sys_s"]
        wall -= warm["wall_total_s"]
    return cpu / wall


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def gcc_version() -> str:
    try:
        return subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    except (OSError, IndexError):
        return "?"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--particles", type=int, help="target total particle count (fluid+boundary); dx chosen to match "
                   "(default 25000 when --dx is not given)")
    g.add_argument("--dx", type=float, help="particle spacing (upstream default 0.03)")
    ap.add_argument("--threads", type=int, default=1, help="1: serial build; >1: --openmp with OMP_NUM_THREADS")
    ap.add_argument("--tf", type=float, default=0.7, help="final time (default 0.7; PySPH blows up near 0.93 at dx=0.03 and at 0.38-0.5 for dx<=0.015)")
    ap.add_argument("--json", type=Path, help="write results JSON here")
    ap.add_argument("--venv", type=Path, default=DEFAULT_VENV, help="PySPH venv (default <repo>/.venv-pysph)")
    ap.add_argument("--no-warmup", action="store_true",
                    help="skip the 1-step warm-up run (compile cache + startup baseline)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="measured runs (default 1); the one with the smallest wall_run_s is reported")
    ap.add_argument("--keep", type=Path, help="keep PySPH output/logs in this directory instead of a temp dir")
    ap.add_argument("--front-every", type=int, default=0, metavar="N",
                    help="write PySPH's particles every N steps in the measured runs and put the surge front "
                         "(largest fluid x per output, and the wall face) in the JSON under 'front' (the dumps "
                         "are inside the timed loop: ~1%% at N = 100)")
    a = ap.parse_args(argv)
    if a.threads < 1:
        ap.error("--threads must be >= 1")
    if a.repeat < 1:
        ap.error("--repeat must be >= 1")
    if a.tf > 0.9:
        print("warning: PySPH 1.0b2 dam_break_2d is known to crash near t=0.93 (upstream #384)", file=sys.stderr)

    py = venv_python(a.venv)
    info = run_snippet(py, _INFO_SNIPPET, EXAMPLE_MODULE)

    target = None
    if a.dx is not None:
        dx = a.dx
    else:
        target = a.particles if a.particles is not None else 25000
        dx, _, _ = choose_dx(py, target)

    try:
        return _run(a, py, info, dx, target)
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


def _run(a, py: Path, info: dict, dx: float, target) -> int:
    work = Path(tempfile.mkdtemp(prefix="pysph_dam_break_")) if a.keep is None else a.keep.resolve()
    work.mkdir(parents=True, exist_ok=True)
    try:
        src = Path(info["file"]).read_text()
        script = work / f"{APP_NAME}.py"
        script.write_text(patch_example(src, origin=info["file"]))

        # Warm-up: same build flags, one step.  Fills PySPH's compile cache
        # (~/.pysph/source) so the measured run does no compilation (and no gcc
        # child inflates its max RSS), and gives the startup baseline for the
        # "total wall minus tiny run" cross-check.  Repeated once if it compiled.
        warm = None
        if not a.no_warmup:
            for i in range(2):
                warm = run_pysph(py, script, work / f"warmup{i}", dx, a.tf, a.threads, ["--max-steps", "1"])
                if not warm["compiled"]:
                    break

        pfreq = a.front_every if a.front_every > 0 else 1000000000
        runs = [run_pysph(py, script, work / f"run{i}", dx, a.tf, a.threads, [], pfreq)
                for i in range(a.repeat)]
        best = min(range(len(runs)), key=lambda i: runs[i]["run_s"] if runs[i]["run_s"] is not None else float("inf"))
        r = runs[best]
        front = run_snippet(py, _FRONT_SNIPPET, str(work / f"run{best}"), APP_NAME, repr(dx)) if a.front_every > 0 else None
    finally:
        if a.keep is None:
            shutil.rmtree(work, ignore_errors=True)

    outs = r["outputs"]
    if not outs or r["run_s"] is None or r["Total"] is None:
        print("error: could not parse PySPH log", file=sys.stderr)
        return 1
    steps = outs[-1]["step"]
    t_final = outs[-1]["t"]
    n = r["Total"]
    ns = r["run_s"] / (n * steps) * 1e9
    h = 1.3 * dx
    c0 = 10.0 * (2 * 9.81 * 2.0) ** 0.5
    dt_cfl_nominal = 0.3 * h / c0  # PySPH adaptive dt ~ cfl*h/(c0+...) with --cfl 0.3
    dt_ratio = (t_final / steps) / dt_cfl_nominal
    res = dict(
        peer="pysph", pysph_version=info["pysph"], example=EXAMPLE_MODULE + " (patched copy, see README)",
        scheme="wcsph", integrator="PECIntegrator (1 force evaluation per step)",
        dx=dx, hdx=1.3, h=h, c0=c0, tf=a.tf, t_final=t_final,
        target_particles=target, particles_fluid=r["fluid"], particles_boundary=r["boundary"],
        particles_total=n, steps=steps,
        dt_mean=t_final / steps,
        dt_first=outs[0]["dt"],
        dt_nominal_0125_h_over_c0=0.125 * h / c0,
        dt_cfl_nominal_03_h_over_c0=dt_cfl_nominal,
        dt_mean_over_cfl_nominal=dt_ratio,
        dt_at_outputs=outs,
        threads=a.threads, openmp=a.threads > 1,
        wall_run_s=r["run_s"], wall_setup_s=r["setup_s"], wall_total_s=r["wall_total_s"],
        ns_per_particle_step=ns,
        peak_rss_mib=r["maxrss_kib"] / 1024.0,
        cpu_user_s=r["user_s"], cpu_sys_s=r["sys_s"],
        compiled_in_measured_run=r["compiled"],
        cpu_steal_frac=r["steal_frac"],
        cpu_utilization=cpu_util(r, warm),
        repeats=[dict(wall_run_s=x["run_s"], wall_total_s=x["wall_total_s"], steps=x["outputs"][-1]["step"],
                      cpu_utilization=cpu_util(x, warm),
                      cpu_steal_frac=x["steal_frac"]) for x in runs],
        omp_env={k: v for k, v in os.environ.items() if k.startswith(("OMP_", "GOMP_"))} | {"OMP_NUM_THREADS": str(a.threads)},
        rusage_children_maxrss_mib_all=resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0,
        command=" ".join(f"OMP_NUM_THREADS={a.threads}".split() + r["cmd"]),
        versions=dict(python_venv=info["python"], numpy=info["numpy"], cython=info["cython"],
                      compyle=info["compyle"], gcc=gcc_version()),
        host=dict(cpu=cpu_model(), nproc=os.cpu_count(), platform=platform.platform()),
        timestamp=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    )
    if front is not None:
        # the wall face half-way between the wall's inner layer and the first fluid column; the
        # column's width from that face to half a spacing beyond its last column
        face = 0.5 * (front["fluid_x_min0"] + front["wall_x0"])
        res["front"] = dict(t=front["t"], x_max=front["x_max"], wall_face_x=face,
                            column_width=front["x_max"][0] + 0.5 * dx - face, every_steps=a.front_every)
    if warm is not None:
        res["warmup"] = dict(wall_total_s=warm["wall_total_s"], setup_s=warm["setup_s"],
                             run_s=warm["run_s"], compiled=warm["compiled"])
        if not warm["compiled"] and not r["compiled"]:
            # Cross-check: (total wall of full run) - (total wall of 1-step run)
            # ~ integration time of steps-1 steps.
            res["wall_total_minus_tiny_s"] = r["wall_total_s"] - warm["wall_total_s"]

    print(f"pysph dam_break_2d wcsph: particles={n} (fluid {r['fluid']} + boundary {r['boundary']}) "
          f"dx={dx:g} threads={a.threads} tf={t_final:g} steps={steps} dt_mean={res['dt_mean']:.3e} "
          f"run={r['run_s']:.2f}s (setup {r['setup_s']:.2f}s, total {r['wall_total_s']:.2f}s) "
          f"ns/particle-step={ns:.1f} peak_rss={res['peak_rss_mib']:.0f}MiB "
          f"cpu_util={res['cpu_utilization']:.2f} steal={100 * (r['steal_frac'] or 0):.1f}%"
          + (f" (best of {a.repeat}: " + ", ".join(f"{x['run_s']:.1f}s" for x in runs) + ")" if a.repeat > 1 else ""))
    if dt_ratio < 0.8:
        print(f"warning: mean dt is {dt_ratio:.2f} x the CFL-nominal 0.3*h/c0; the run was probably "
              "going unstable (PySPH blow-up), the per-step cost is not representative", file=sys.stderr)
    if res["cpu_utilization"] < 0.85 * a.threads:
        print(f"warning: the PySPH process used only {res['cpu_utilization']:.2f} cores on average "
              f"for {a.threads} thread(s): the host did not give it the CPUs (noisy VM); "
              "the timing is not representative: rerun (or use --repeat)", file=sys.stderr)
    if r["steal_frac"] is not None and r["steal_frac"] > 0.05:
        print(f"warning: {100 * r['steal_frac']:.0f}% CPU steal time during the run (noisy host); "
              "timings, especially with --openmp, are unreliable: rerun", file=sys.stderr)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
