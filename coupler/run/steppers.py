"""How a run's clock advances (coupler/run/loop.py calls `advance(loop)` once per loop step).

- SPHStepper: one SPH step of the adaptive (or fixed) dt; in a coupled run the coupling step
  (the DEM sub-cycled inside it) comes first.  Output events are due within 1e-12 s.
- DEMStepper (no fluid): a batch of DEM steps of the fixed dem dt, up to the next output event
  or CHECK_EVERY steps, whichever comes first; t = step x dt exactly.  Small scenes run on fewer
  threads (a parallel region over a few hundred particles costs more than it saves; results do
  not depend on the thread count).
"""
import contextlib
import math

from coupler.run.dem_part import SERIES_EVERY_STEPS
from dem_adapters.base import DEMInputError, EngineError

CHECK_EVERY = 1000           # DEM steps between stability checks in a DEM-only run
PARTICLES_PER_THREAD = 2000  # fewer particles per thread than this: fewer threads


class SPHStepper:
    tolerance = 1e-12

    def __init__(self, fluid, coupling=None, dem=None):
        self.fluid, self.coupling, self.dem = fluid, coupling, dem
        self.last_dt, self.last_binding = 0.0, ""

    def end_tolerance(self, end):
        return 1e-12 * max(end, 1.0)

    def advance(self, loop):
        s = self.fluid.solver
        dt, self.last_binding, _ = s.next_dt()
        dt = min(dt, loop.scene["time"]["end"] - s.t)
        self.last_dt = dt
        if self.coupling is not None:
            self.coupling.advance(dt)
        s.step(dt)
        loop.t, loop.step = s.t, s.step_count
        return s.n_fluid + s.walls.n + (self.dem.n if self.dem is not None else 0)

    def progress_ready(self, steps):
        return steps >= 10

    def threads(self):
        return contextlib.nullcontext()

    def threads_for(self, threads):
        """The threads the stepping computes on when the run has `threads`."""
        return threads

    def stage_summary(self, loop):
        """Seconds per stage: the solver's, and in a coupled run the coupling's and its share."""
        s = self.fluid.solver
        if self.coupling is None:
            pairs = s.pair_total()
            return {"pair_interactions_per_second": pairs / loop.wall_seconds if loop.wall_seconds > 0 else None,
                    "stage_seconds": dict(sorted(s.timers.total.items(), key=lambda kv: -kv[1]))}
        sph, cpl = dict(s.timers.total), dict(self.coupling.step_.timers.total)
        total = sum(sph.values()) + sum(cpl.values())
        stages = {**{f"sph:{k}": v for k, v in sph.items()}, **{f"coupling:{k}": v for k, v in cpl.items()}}
        return {"stage_seconds": dict(sorted(stages.items(), key=lambda kv: -kv[1])),
                "coupling_share": sum(cpl.values()) / total if total > 0 else None}

    def summary_text(self, sm):
        if self.coupling is not None or not sm["ns_per_particle_step"]:
            return ""
        total = sum(sm["stage_seconds"].values()) or 1.0
        return "; stages: " + ", ".join(f"{k} {100 * v / total:.0f}%" for k, v in sm["stage_seconds"].items())


class DEMStepper:
    last_binding = "fixed"

    def __init__(self, dem):
        self.dem = dem

    @property
    def tolerance(self):
        return 1e-9 * self.dem.dt

    @property
    def last_dt(self):
        return self.dem.dt

    def end_tolerance(self, end):
        return 1e-9 * self.dem.dt

    def _steps_to(self, loop, t_event):
        return max(1, int(math.ceil((t_event - loop.t) / self.dem.dt - 1e-6)))

    def advance(self, loop):
        d = self.dem
        horizon = [self._steps_to(loop, loop.scene["time"]["end"]), CHECK_EVERY, self._steps_to(loop, loop.next_frame),
                   self._steps_to(loop, loop.next_ckpt)]
        horizon.append(self._steps_to(loop, d.next_series) if d.series_every > 0
                       else SERIES_EVERY_STEPS - loop.step % SERIES_EVERY_STEPS)
        if d.snap_done < len(d.snapshots):
            horizon.append(self._steps_to(loop, d.snapshots[d.snap_done]))
        n = min(horizon)
        try:
            d.adapter.advance_steps(d.dt, n)
        except EngineError:
            raise
        except (DEMInputError, RuntimeError) as exc:   # the critical step fell below dt; an engine limit
            loop.step += getattr(d.adapter, "steps_done", 0)
            loop.t = loop.step * d.dt
            d.engine_failed(exc, f"dt = {d.dt:.4g} s",
                            lambda now: f"dt <= critical step; use dem.dt_factor <= {0.9 * now / d.dt_critical:.2g} "
                            "(of the start's critical step) or a smaller dem.dt")
        loop.step += n
        loop.t = loop.step * d.dt
        return n * d.n

    def progress_ready(self, steps):
        return True

    def threads_for(self, threads):
        return max(1, min(threads, self.dem.n // PARTICLES_PER_THREAD))

    @contextlib.contextmanager
    def threads(self):
        import numba
        threads = numba.get_num_threads()
        numba.set_num_threads(self.threads_for(threads))
        try:
            yield
        finally:
            numba.set_num_threads(threads)

    def stage_summary(self, loop):
        return {}

    def summary_text(self, sm):
        return ""
