"""The one time loop of every run: a fluid-only, DEM-only or coupled scene is this loop with other
parts (coupler/run/fluid_part.py, dem_part.py, coupling_part.py; composed by coupler.run.make_run).

The loop owns what every run shares: the clock (t, step), the output schedule (frames + XDMF
every `output.every`, checkpoints every `output.checkpoint_every` and at the end), the progress
line, interrupts (SIGINT/SIGTERM: checkpoint + summary 'interrupted'), the failure handling (an
InstabilityError from any part: failure.json naming the particles and the limit, a frame of the
failed state, the summary 'unstable'; every file already written is kept) and the summary.
Each part owns its state and what follows from it: how it advances, its checks, its frame
sets, its CSV series, its checkpoint arrays and scalars, its timers and its summary entries.

Per step: `stepper.advance()` (one SPH step, the coupling and DEM sub-cycle inside it; or, with no
fluid, a batch of DEM steps up to the next event), then every part's per-step work
(`after_step`), then — when an output event is due or a part asks for a check — the parts'
checks, their series rows, the frame and the checkpoint, in that order (a checkpoint records the
length of every CSV, so it comes last).
"""
import json
import math
import os
import sys
import time

import yaml

from coupler import VERSION
from dem_adapters.base import EngineError
from coupler.run.records import finish_run, run_meta
from coupler.run import interrupt
from coupler.scene import run_cost
from coupler.scene.written import written_out
from sph import output
from sph.stability import InstabilityError


class RunLoop:
    """One simulation from its parts: `RunLoop(scene, out_dir, parts, stepper).execute()`.

    parts: ordered list (fluid, DEM, coupling — whichever the scene has); stepper: the object
    whose `advance(loop)` moves every part one step and returns the particle-steps done, and
    whose `tolerance` is the time tolerance of the output events [s] (coupler/run/steppers.py);
    reports: the report registry (coupler/reports: make_report, describe)."""

    def __init__(self, scene, out_dir, parts, stepper, reports, quiet=False, setup_seconds=0.0):
        self.scene, self.out_dir, self.quiet = scene, out_dir, quiet
        self.parts, self.stepper, self.reports = parts, stepper, reports
        self.dim = scene["dim"]
        self.setup_seconds = setup_seconds
        dem = next((p for p in parts if p.name == "dem"), None)
        # the saved scene: what ran, with every 'auto' written out (coupler/scene/written.py)
        self.saved_scene = written_out(scene, dem.dt if dem is not None else None)
        self.scene_yaml = yaml.safe_dump(self.saved_scene, sort_keys=False)
        self.meta = run_meta(scene, self.scene_yaml)
        out = scene["output"]
        self.frame_every, self.ckpt_every = out["every"], out["checkpoint_every"]
        self.frames = []            # (time, relative path)
        self.next_frame, self.next_ckpt = 0.0, self.ckpt_every
        self.t, self.step = 0.0, 0
        self.wall_seconds, self.particle_steps = 0.0, 0
        for p in parts:
            p.attach(self)

    # the parts by role (None when the scene has no such part)
    def part(self, name):
        return next((p for p in self.parts if p.name == name), None)

    @property
    def solver(self):
        return self.part("fluid").solver

    @property
    def adapter(self):
        return self.part("dem").adapter

    @property
    def coupling(self):
        return self.part("coupling").step_

    # ------------------------------------------------------------------ files
    def path(self, *parts):
        return os.path.join(self.out_dir, *parts)

    def csv_paths(self):
        return [self.path(name) for p in self.parts for name in p.csv_files]

    def prepare_dirs(self):
        for d in ("frames", "checkpoints", *(("snapshots",) if self.part("dem") else ())):
            os.makedirs(self.path(d), exist_ok=True)
        output.write_text_atomic(self.path("scene.resolved.yaml"), self.scene_yaml)

    def write_frame(self, name=None):
        """A frame of every part's particle sets (and line cells); listed in the XDMF unless it
        is a named one (the failed state)."""
        sets, lines, counts, line_counts = {}, {}, {}, {}
        for p in self.parts:
            s, ln = p.frame_sets()
            sets.update(s)
            lines.update(ln or {})
        rel = os.path.join("frames", name or f"frame_{len(self.frames):05d}.h5")
        output.write_frame(self.path(rel), sets, self.t, self.step, self.dim, self.meta, lines or None)
        if name is None:
            self.frames.append((self.t, rel))
            for p in self.parts:
                c, lc = p.frame_written(sets, lines)
                counts.update(c)
                line_counts.update(lc)
            output.write_xdmf(self.path(f"{self.scene['name']}.xdmf"), self.frames, counts, line_counts or None)
        return rel

    def write_checkpoint(self):
        path = self.path("checkpoints", f"checkpoint_{self.step:08d}.h5")
        scalars = {"t": self.t, "step": self.step, "frames": self.frames, "next_frame": self.next_frame,
                   "next_ckpt": self.next_ckpt, "csv_bytes": output.file_sizes(self.csv_paths())}
        arrays = {}
        for p in self.parts:
            a, s = p.checkpoint()
            arrays.update(a)
            scalars[p.name] = s
        output.write_checkpoint(path, arrays, scalars, self.scene_yaml, {"sphdem_version": VERSION})
        output.write_text_atomic(self.path("checkpoints", "latest"), os.path.basename(path) + "\n")
        return path

    def restore(self, ckpt_path):
        """Continue from a checkpoint of this scene exactly as the checkpointed run would have."""
        arrays, sc, _ = output.read_checkpoint(ckpt_path)
        for p in self.parts:
            p.restore(arrays, sc[p.name])
        self.t, self.step = sc["t"], sc["step"]
        self.frames = [tuple(f) for f in sc["frames"]]
        self.next_frame, self.next_ckpt = sc["next_frame"], sc["next_ckpt"]
        output.truncate_to(sc["csv_bytes"], self.csv_paths())   # rows after the checkpoint are redone

    # ------------------------------------------------------------------ events
    def frame_due(self):
        return self.t >= self.next_frame - self.stepper.tolerance

    def checkpoint_due(self):
        return self.t >= self.next_ckpt - self.stepper.tolerance

    def output_due(self):
        """Any output event at self.t: a frame, a checkpoint or a part's series row/snapshot."""
        return self.frame_due() or self.checkpoint_due() or any(p.output_due() for p in self.parts)

    def events(self, first=False):
        """Checks and outputs after a step: every part's check when it asks for one or output is
        due; then the series rows, snapshots, the frame and (not at the start) the checkpoint."""
        due = first or self.output_due()
        for p in self.parts:
            p.check(due)
        if not due:
            return
        for p in self.parts:
            p.write_rows(first)
        tol = self.stepper.tolerance
        if self.frame_due():
            if not self.frames or self.frames[-1][0] < self.t - tol:
                self.write_frame()
            while self.next_frame <= self.t + tol:
                self.next_frame += self.frame_every
        if not first and self.checkpoint_due():
            while self.next_ckpt <= self.t + tol:
                self.next_ckpt += self.ckpt_every
            self.write_checkpoint()

    # ------------------------------------------------------------------ the loop
    def step_once(self):
        """The loop's body: advance every part one step, their per-step work, then the checks and
        outputs that are due (benchmarks/coupled_throughput.py times exactly this)."""
        self.particle_steps += self.stepper.advance(self)
        for p in self.parts:
            p.after_step()
        self.events()

    def execute(self, fresh=True):
        """Run to time.end (fresh=False: continue a restored run).  Returns the summary."""
        try:
            with self.stepper.threads():
                return self._execute(fresh)
        finally:
            for p in self.parts:
                p.close()

    def _execute(self, fresh):
        end = self.scene["time"]["end"]
        self.prepare_dirs()
        if fresh:
            for name in [n for p in self.parts for n in p.csv_files] + ["failure.json"]:
                if os.path.exists(self.path(name)):          # a fresh run starts new files
                    os.remove(self.path(name))
            self.print_setup()
            for p in self.parts:
                p.start()
            self.events(first=True)
            self.write_checkpoint()   # so that a run failing early still leaves a restart point
        t_wall0 = time.perf_counter()
        last_print = t_wall0
        step0 = self.step
        try:
            while self.t < end - self.stepper.end_tolerance(end):
                if interrupt.pending():
                    self.wall_seconds += time.perf_counter() - t_wall0
                    interrupt.stop(self)
                self.step_once()
                now = time.perf_counter()
                if self.scene["output"]["progress"] and not self.quiet and now - last_print > 2.0 \
                        and self.stepper.progress_ready(self.step - step0):
                    self.print_progress(now - t_wall0, self.step - step0)
                    last_print = now
        except (InstabilityError, EngineError) as exc:
            self.wall_seconds += time.perf_counter() - t_wall0
            for p in self.parts:
                p.on_failure()
            rel = self.write_frame(name=f"failure_step{self.step:08d}.h5")
            diag = dict(exc.diagnosis, failed_state_frame=rel,
                        last_good_frame=self.frames[-1][1] if self.frames else None)
            output.write_text_atomic(self.path("failure.json"), json.dumps(diag, indent=2, default=str))
            self.write_summary("unstable")
            raise
        self.wall_seconds += time.perf_counter() - t_wall0
        for p in self.parts:
            p.before_finish()
        if not self.frames or self.frames[-1][0] < self.t - 1e-12:
            self.write_frame()
        for p in self.parts:
            p.finish()
        self.write_checkpoint()
        return finish_run(self, self.reports.make_report)

    # ------------------------------------------------------------------ printing
    def describe(self):
        """What the scene implies before running: every part's lines, then the run-time estimate
        from the stage costs (coupler/scene/run_cost.py)."""
        lines = [line for p in self.parts for line in p.describe()]
        lines.append(run_cost.describe(*self.cost_estimate_inputs()))
        return "\n".join(lines)

    def cost_estimate_inputs(self):
        """(cost units per step of all parts, expected steps, the threads the stepping uses)."""
        import numba
        units = {}
        for p in self.parts:
            for unit, count in p.cost_units().items():
                units[unit] = units.get(unit, 0) + count
        steps = next(s for p in self.parts if (s := p.expected_steps()) is not None)
        return units, steps, self.stepper.threads_for(numba.get_num_threads())

    def print_setup(self):
        if not self.quiet:
            print(self.describe(), file=sys.stderr)

    def print_progress(self, wall, steps):
        end = self.scene["time"]["end"]
        rate = steps / wall if wall > 0 else 0.0
        dt = self.stepper.last_dt
        remaining = (end - self.t) / dt / rate if rate > 0 and dt > 0 else math.inf
        extra = "".join(p.progress() for p in self.parts)
        end_char = "\r" if sys.stderr.isatty() else "\n"
        print(f"t = {self.t:.4g}/{end:g} s [{100 * self.t / end:5.1f}%]  step {self.step}  {rate:.0f} steps/s"
              f"{extra}  ETA {remaining:.0f} s", file=sys.stderr, end=end_char, flush=True)

    def write_summary(self, status):
        summary = {"status": status, "scene": self.scene["name"], "time": self.t, "steps": self.step}
        particles = {}
        for p in self.parts:
            particles.update(p.particle_counts())
        summary["particles"] = particles
        import numba
        summary["threads"] = self.stepper.threads_for(numba.get_num_threads())
        summary.update({"wall_seconds": self.wall_seconds, "setup_seconds": self.setup_seconds,
                        "ns_per_particle_step": 1e9 * self.wall_seconds / self.particle_steps
                        if self.particle_steps else None})
        summary.update(self.stepper.stage_summary(self))
        for p in self.parts:
            summary.update(p.summary())
        summary.update({"frames": len(self.frames), "git_revision": self.meta["git_revision"]})
        output.write_text_atomic(self.path("summary.json"), json.dumps(summary, indent=2))
        return summary

    def print_summary(self, sm):
        nsps = sm["ns_per_particle_step"]
        steps = "DEM steps" if self.part("fluid") is None else "steps"
        text = (f"\ndone: t = {sm['time']:.4g} s in {sm['steps']} {steps}, wall {sm['wall_seconds']:.1f} s "
                f"(+{sm['setup_seconds']:.1f} s setup/compile)" + (f"; {nsps:.0f} ns per particle-step" if nsps else "")
                + self.stepper.summary_text(sm) + "".join(p.summary_text(sm) for p in self.parts))
        print(text, file=sys.stderr)
        for p in self.parts:
            for line in p.summary_lines(sm):
                print(line, file=sys.stderr)
        if sm.get("report"):
            print(self.reports.describe(sm["report"]), file=sys.stderr)
        print(f"output: {self.out_dir}", file=sys.stderr)
