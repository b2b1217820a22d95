"""The time loop: build the step from the scene, run it, write output, stop cleanly.

A fluid-only scene's step is the SPH solver's step (nothing else runs).  Output: frames and the
XDMF sidecar every `output.every`, checkpoints every `output.checkpoint_every` and at the end, the
surge front as CSV, a summary with throughput and time per stage.  An unstable run stops with a
diagnosis (failure.json + a frame of the failed state) and keeps every file already written.
"""
import json
import math
import os
import sys
import time

import yaml

from coupler import VERSION, excluded_line, finish_run, run_meta, write_exclusions
from coupler import interrupt
from coupler import report as reports
from coupler.scene import build_fluid_problem, expected_velocity, initial_dt_limits
from coupler.schema import SceneError
from sph import output
from sph.solver import FluidSolver
from sph.stability import InstabilityError



class Run:
    """One simulation: solver + output schedule.  `Run(scene, out_dir).execute()`."""

    def __init__(self, scene, out_dir, quiet=False):
        self.scene, self.out_dir, self.quiet = scene, out_dir, quiet
        cfg, x, rho, v, walls = build_fluid_problem(scene)
        self.check_fixed_dt(cfg, expected_velocity(scene))
        tic = time.perf_counter()
        self.solver = FluidSolver(cfg, x, rho, v, walls)
        self.setup_seconds = time.perf_counter() - tic
        self.scene_yaml = yaml.safe_dump(scene, sort_keys=False)
        self.meta = run_meta(scene, self.scene_yaml)
        out = scene["output"]
        self.frame_every, self.ckpt_every = out["every"], out["checkpoint_every"]
        self.front_every = out["front_every"]
        self.frames = []           # (time, relative path)
        self.fluid_counts = []     # fluid particles per frame (fewer after exclusions)
        self.next_frame = 0.0
        self.next_ckpt = self.ckpt_every
        self.next_front = 0.0
        self.last_front_t = -math.inf   # time of the last surge-front sample written
        self.wall_seconds = 0.0
        self.particle_steps = 0

    @staticmethod
    def check_fixed_dt(cfg, v_expected=0.0):
        if cfg.fixed_dt <= 0.0:
            return
        lim = initial_dt_limits(cfg, v_expected)
        binding = min(lim, key=lim.get)
        if cfg.fixed_dt > lim[binding]:
            raise SceneError(f"scene key 'time.dt': got {cfg.fixed_dt:g} s; the {binding} limit allows at most "
                             f"{lim[binding]:.4g} s (limits: " + ", ".join(f"{k} {v:.3g} s" for k, v in lim.items())
                             + "); use a smaller dt or 'auto'.")

    # ------------------------------------------------------------------ files
    def _path(self, *parts):
        return os.path.join(self.out_dir, *parts)

    def prepare_dirs(self):
        os.makedirs(self._path("frames"), exist_ok=True)
        os.makedirs(self._path("checkpoints"), exist_ok=True)
        output.write_text_atomic(self._path("scene.resolved.yaml"), self.scene_yaml)

    def write_frame(self, name=None):
        s = self.solver
        rel = os.path.join("frames", name or f"frame_{len(self.frames):05d}.h5")
        output.write_frame(self._path(rel), {"fluid": s.fluid, "boundary": s.walls}, s.t, s.step_count,
                           s.cfg.dim, self.meta)
        if name is None:
            self.frames.append((s.t, rel))
            self.fluid_counts.append(s.fluid.n)
            output.write_xdmf(self._path(f"{self.scene['name']}.xdmf"), self.frames,
                              {"fluid": list(self.fluid_counts), "boundary": s.walls.n})
        return rel

    def write_checkpoint(self):
        s = self.solver
        path = self._path("checkpoints", f"checkpoint_{s.step_count:08d}.h5")
        scalars = {"t": s.t, "step": s.step_count, "dt": s.dt, "frames": self.frames, "next_frame": self.next_frame,
                   "next_ckpt": self.next_ckpt, "next_front": self.next_front,
                   "csv_bytes": output.file_sizes(self._csv_paths()), "extremes": s.extremes,
                   "excluded": s.excluded, "fluid_counts": self.fluid_counts}
        output.write_checkpoint(path, s.state_arrays(), scalars, self.scene_yaml, {"sphdem_version": VERSION})
        output.write_text_atomic(self._path("checkpoints", "latest"), os.path.basename(path) + "\n")
        return path

    def restore(self, ckpt_path):
        arrays, sc, _ = output.read_checkpoint(ckpt_path)
        self.solver.restore_arrays(arrays, sc["t"], sc["step"], sc["dt"])
        self.frames = [tuple(f) for f in sc["frames"]]
        self.next_frame, self.next_ckpt, self.next_front = sc["next_frame"], sc["next_ckpt"], sc["next_front"]
        self.solver.extremes = dict(sc.get("extremes", self.solver.extremes))
        self.solver.excluded = dict(sc.get("excluded", self.solver.excluded))
        self.fluid_counts = list(sc.get("fluid_counts", [self.solver.fluid.n] * len(self.frames)))
        output.truncate_to(sc["csv_bytes"], self._csv_paths())   # samples after it are redone

    def _csv_paths(self):
        return [self._path("front.csv"), self._path("excluded.csv")]

    def record_front(self):
        s = self.solver
        path = self._path("front.csv")
        new = not os.path.exists(path)
        with open(path, "a") as fh:
            if new:
                fh.write(f"# surge front: largest fluid coordinate along axis {self.scene['output']['front_axis']}\n"
                         "time_s,front_m\n")
            fh.write(f"{s.t:.9g},{s.front(self.scene['output']['front_axis']):.9g}\n")
        self.last_front_t = s.t

    # ------------------------------------------------------------------ the loop
    def execute(self, fresh=True):
        s, end = self.solver, self.scene["time"]["end"]
        self.prepare_dirs()
        if fresh:
            for name in ("front.csv", "excluded.csv", "failure.json"):   # a fresh run starts new files
                if os.path.exists(self._path(name)):
                    os.remove(self._path(name))
            self.print_setup()
            self.write_frame()
            self.record_front()
            self.next_frame = self.frame_every
            self.next_front = self.front_every
            self.write_checkpoint()   # so that a run failing early still leaves a restart point
        last_print = time.perf_counter()
        t_wall0 = time.perf_counter()
        steps0 = s.step_count
        try:
            while s.t < end - 1e-12 * max(end, 1.0):
                if interrupt.pending():
                    self.wall_seconds += time.perf_counter() - t_wall0
                    interrupt.stop(self)
                dt, binding, _ = s.next_dt()
                dt = min(dt, end - s.t)
                s.step(dt)
                self.particle_steps += s.fluid.n + s.walls.n
                s.check()
                write_exclusions(self._path("excluded.csv"), s)
                if (self.front_every == 0.0 and s.step_count % 10 == 0) or \
                        (self.front_every > 0.0 and s.t >= self.next_front - 1e-12):
                    self.record_front()
                    self.next_front += self.front_every
                if s.t >= self.next_frame - 1e-12:
                    self.write_frame()
                    self.next_frame += self.frame_every
                if s.t >= self.next_ckpt - 1e-12:
                    self.next_ckpt += self.ckpt_every
                    self.write_checkpoint()
                now = time.perf_counter()
                if self.scene["output"]["progress"] and not self.quiet and now - last_print > 2.0 \
                        and s.step_count - steps0 >= 10:
                    self.print_progress(now - t_wall0, s.step_count - steps0, dt, binding)
                    last_print = now
        except InstabilityError as exc:
            self.wall_seconds += time.perf_counter() - t_wall0
            write_exclusions(self._path("excluded.csv"), s)
            rel = self.write_frame(name=f"failure_step{s.step_count:08d}.h5")
            diag = dict(exc.diagnosis, failed_state_frame=rel, last_good_frame=self.frames[-1][1] if self.frames else None)
            output.write_text_atomic(self._path("failure.json"), json.dumps(diag, indent=2))
            self.write_summary(status="unstable")
            raise
        self.wall_seconds += time.perf_counter() - t_wall0
        if not self.frames or self.frames[-1][0] < s.t:
            self.write_frame()
        if self.last_front_t < s.t:
            self.record_front()
        self.write_checkpoint()
        return finish_run(self, reports.make_report)

    # ------------------------------------------------------------------ printing
    def print_setup(self):
        if not self.quiet:
            print(describe(self.scene, self.solver), file=sys.stderr)

    def print_progress(self, wall, steps, dt, binding):
        s, end = self.solver, self.scene["time"]["end"]
        rate = steps / wall if wall > 0 else 0.0
        remaining = (end - s.t) / dt / rate if rate > 0 else math.inf
        msg = (f"t = {s.t:.4g}/{end:g} s [{100 * s.t / end:5.1f}%]  step {s.step_count}  {rate:.0f} steps/s  "
               f"dt = {dt:.3g} s ({binding})  ETA {remaining:.0f} s")
        end_char = "\r" if sys.stderr.isatty() else "\n"
        print(msg, file=sys.stderr, end=end_char, flush=True)

    def write_summary(self, status):
        s = self.solver
        stages = dict(sorted(s.timers.total.items(), key=lambda kv: -kv[1]))
        summary = {"status": status, "scene": self.scene["name"], "time": s.t, "steps": s.step_count,
                   "particles": {"fluid": s.fluid.n, "boundary": s.walls.n},
                   "wall_seconds": self.wall_seconds, "setup_seconds": self.setup_seconds,
                   "ns_per_particle_step": 1e9 * self.wall_seconds / self.particle_steps if self.particle_steps else None,
                   "pair_interactions_per_second": s.pair_count / self.wall_seconds if self.wall_seconds > 0 else None,
                   "stage_seconds": stages, "fluid_extremes": s.extremes, "excluded": s.excluded,
                   "frames": len(self.frames),
                   "git_revision": self.meta["git_revision"]}
        output.write_text_atomic(self._path("summary.json"), json.dumps(summary, indent=2))
        return summary

    def print_summary(self, sm):
        total = sum(sm["stage_seconds"].values()) or 1.0
        stages = ", ".join(f"{k} {100 * v / total:.0f}%" for k, v in sm["stage_seconds"].items())
        nsps = sm["ns_per_particle_step"]
        print(f"\ndone: t = {sm['time']:.4g} s in {sm['steps']} steps, wall {sm['wall_seconds']:.1f} s "
              f"(+{sm['setup_seconds']:.1f} s setup/compile); "
              f"{nsps:.0f} ns per particle-step; stages: {stages}" if nsps else "done", file=sys.stderr)
        if excluded_line(sm["excluded"]):
            print(excluded_line(sm["excluded"]), file=sys.stderr)
        if sm.get("report"):
            print(reports.describe(sm["report"]), file=sys.stderr)
        print(f"output: {self.out_dir}", file=sys.stderr)


def describe(scene, solver):
    """What a scene implies, before running: counts, h, c_s, dt limits and the binding one, memory, time."""
    cfg = solver.cfg
    lim = initial_dt_limits(cfg, expected_velocity(scene))
    binding = min(lim, key=lim.get)
    n = solver.fluid.n + solver.walls.n
    v_exp = expected_velocity(scene)
    dt = cfg.fixed_dt if cfg.fixed_dt > 0 else lim[binding]
    steps = scene["time"]["end"] / dt
    est_ns = 400.0   # conservative ns per particle-step on 2 cores (see benchmarks/)
    lines = [f"scene '{scene['name']}': {scene['dim']}D, {solver.fluid.n} fluid + {solver.walls.n} boundary particles",
             f"  dx = {cfg.dx:.4g} m, h = {cfg.h:.4g} m (h/dx = {cfg.h / cfg.dx:.3g}), kernel {cfg.kernel}, "
             f"support {2 * cfg.h:.4g} m",
             f"  c_s = {cfg.sound_speed:.4g} m/s" + (f" (= {scene['fluid']['sound_speed_factor']:g} x expected "
                                                     f"|v|max {v_exp:.3g} m/s)" if scene['fluid']['sound_speed'] == 'auto' else ""),
             f"  dt limits (|v| = expected {v_exp:.3g} m/s, |a| = |g|): " + ", ".join(f"{k} {v:.3g} s" for k, v in lim.items()) + f"; binding: {binding}",
             f"  expected dt ~ {dt:.3g} s " + ("(fixed)" if cfg.fixed_dt > 0 else "(adaptive)") +
             f" -> ~{steps:.0f} steps to t = {scene['time']['end']:g} s",
             f"  memory ~ {solver.memory_bytes() / 2**20:.1f} MiB particle data; "
             f"estimated run time ~ {steps * n * est_ns * 1e-9:.0f} s at {est_ns:.0f} ns per particle-step"]
    return "\n".join(lines)
