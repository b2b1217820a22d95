"""The fluid part of a run: the SPH solver (sph/solver.py) with its checks, its exclusions and,
in a fluid-only run, the surge-front series.

Output: the frame sets 'fluid' and 'boundary'; excluded.csv (particles taken out of the fluid,
stability.on_violation: exclude); front.csv (fluid-only runs: the largest fluid coordinate along
output.front_axis every output.front_every, or every 10 steps); the checkpoint arrays 'fluid/',
'boundary/', 'structure/'.
"""
import math
import os

from coupler.run.records import excluded_line, mach_line, write_exclusions
from coupler.run.part import Part
from coupler.scene import quality
from coupler.scene.derived import expected_velocity, initial_dt_limits
from coupler.scene.run_cost import initial_neighbours
from coupler.scene.schema import SceneError
from sph.solver import FluidSolver


def make_solver(scene, problem, extra_walls=(), comm=None, halo_width=0.0):
    """The scene's SPH solver: serial, or this rank's part of a distributed run (comm: the MPI
    world, sph.decomposition.Comm; every rank builds its run at once, coupler.run.make_run)."""
    cfg, x, rho, v, walls = problem
    walls = list(walls) + list(extra_walls)
    if comm is None:
        return FluidSolver(cfg, x, rho, v, walls)
    from sph.distributed import DistributedSolver
    try:
        return DistributedSolver(cfg, x, rho, v, walls, comm, halo_width=halo_width)
    except ValueError as exc:           # every rank alike: too many ranks for the scene
        raise SceneError(f"mpiexec -n {comm.size}: {exc}.") from None


def check_fixed_dt(cfg, v_expected=0.0):
    """A fixed time.dt above the SPH limits at the expected speed is a scene error naming the limit."""
    if cfg.fixed_dt <= 0.0:
        return
    lim = initial_dt_limits(cfg, v_expected)
    binding = min(lim, key=lim.get)
    if cfg.fixed_dt > lim[binding]:
        raise SceneError(f"scene key 'time.dt': got {cfg.fixed_dt:g} s; the {binding} limit allows at most "
                         f"{lim[binding]:.4g} s (limits: " + ", ".join(f"{k} {v:.3g} s" for k, v in lim.items())
                         + "); use a smaller dt or 'auto'.")


def expected_dt(scene, cfg):
    """The step [s] a run starts with: time.dt, or the binding SPH limit at the expected speed."""
    return cfg.fixed_dt if cfg.fixed_dt > 0 else min(initial_dt_limits(cfg, expected_velocity(scene)).values())


def describe_fluid(scene, solver):
    """What a scene implies for the fluid, before running: counts, h, c_s, dt limits and the
    binding one, memory."""
    cfg = solver.cfg
    v_exp = expected_velocity(scene)
    lim = initial_dt_limits(cfg, v_exp)
    binding = min(lim, key=lim.get)
    dt = expected_dt(scene, cfg)
    steps = scene["time"]["end"] / dt
    return [f"scene '{scene['name']}': {scene['dim']}D, {solver.n_fluid} fluid + {solver.walls.n} boundary particles",
            f"  dx = {cfg.dx:.4g} m, h = {cfg.h:.4g} m (h/dx = {cfg.h / cfg.dx:.3g}), kernel {cfg.kernel}, "
            f"support {2 * cfg.h:.4g} m",
            f"  c_s = {cfg.sound_speed:.4g} m/s" + (f" (= {scene['fluid']['sound_speed_factor']:g} x expected "
                                                    f"|v|max {v_exp:.3g} m/s)" if scene['fluid']['sound_speed'] == 'auto' else ""),
            f"  dt limits (|v| = expected {v_exp:.3g} m/s, |a| = |g|): " + ", ".join(f"{k} {v:.3g} s" for k, v in lim.items())
            + f"; binding: {binding}",
            f"  expected dt ~ {dt:.3g} s " + ("(fixed)" if cfg.fixed_dt > 0 else "(adaptive)") +
            f" -> ~{steps:.0f} steps to t = {scene['time']['end']:g} s",
            f"  memory ~ {solver.memory_bytes() / 2**20:.1f} MiB particle data"] + quality.describe(scene)


class FluidPart(Part):
    """The SPH solver in a run.  front_series: write front.csv (fluid-only runs; a coupled run has
    the front in coupling_series.csv)."""

    name = "fluid"

    def __init__(self, scene, problem, extra_walls=(), front_series=True, comm=None, halo_width=0.0):
        check_fixed_dt(problem[0], expected_velocity(scene))
        self.scene = scene
        self.solver = make_solver(scene, problem, extra_walls, comm, halo_width)
        self.distributed = comm is not None
        self.front_series = front_series
        out = scene["output"]
        self.front_every, self.front_axis = out["front_every"], out["front_axis"]
        self.next_front = 0.0
        self.last_front_t = -math.inf   # time of the last surge-front sample written
        self.fluid_counts = []          # fluid particles per frame (fewer after exclusions)
        self.csv_files = ("front.csv", "excluded.csv") if front_series else ("excluded.csv",)

    # ------------------------------------------------------------------ per step
    def start(self):
        if self.front_series:
            self.record_front()
            self.next_front = self.front_every

    def after_step(self):
        s = self.solver
        s.check(after_step=True)
        write_exclusions(self.loop.path("excluded.csv"), s)
        if self.front_series and ((self.front_every == 0.0 and s.step_count % 10 == 0) or
                                  (self.front_every > 0.0 and s.t >= self.next_front - 1e-12)):
            self.record_front()
            self.next_front += self.front_every

    def record_front(self):
        s = self.solver
        path = self.loop.path("front.csv")
        new = not os.path.exists(path)
        with open(path, "a") as fh:
            if new:
                fh.write(f"# surge front: largest fluid coordinate along axis {self.front_axis}\n"
                         "time_s,front_m\n")
            fh.write(f"{s.t:.9g},{s.front(self.front_axis):.9g}\n")
        self.last_front_t = s.t

    def finish(self):
        if self.front_series and self.last_front_t < self.solver.t:
            self.record_front()

    def on_failure(self):
        write_exclusions(self.loop.path("excluded.csv"), self.solver)

    # ------------------------------------------------------------------ output
    def frame_sets(self):
        sets = self.solver.frame_sets()
        return {"fluid": sets["fluid"], "boundary": sets["boundary"]}, None

    def frame_written(self, sets, lines):
        self.fluid_counts.append(self.solver.n_fluid)
        return {"fluid": list(self.fluid_counts), "boundary": self.solver.walls.n}, {}

    def checkpoint(self):
        s = self.solver
        return s.state_arrays(), {"t": s.t, "step": s.step_count, "dt": s.dt, "extremes": s.extremes,
                                  "excluded": s.excluded, "fluid_counts": self.fluid_counts,
                                  "next_front": self.next_front, "last_front_t": self.last_front_t}

    def restore(self, arrays, sc):
        s = self.solver
        s.restore_arrays({k: v for k, v in arrays.items() if k.startswith(("fluid/", "boundary/", "structure/"))},
                         sc["t"], sc["step"], sc["dt"])
        s.extremes, s.excluded = dict(sc["extremes"]), dict(sc["excluded"])
        self.fluid_counts = list(sc["fluid_counts"])
        self.next_front, self.last_front_t = sc["next_front"], sc["last_front_t"]

    # ------------------------------------------------------------------ printing and summary
    def describe(self):
        lines = describe_fluid(self.scene, self.solver)
        return lines + (self.solver.describe_decomposition() if self.distributed else [])

    def close(self):
        if self.distributed:
            self.solver.release()

    def progress(self):
        st = self.loop.stepper
        return f"  dt = {st.last_dt:.3g} s ({st.last_binding})"

    def particle_counts(self):
        return {"fluid": self.solver.n_fluid, "boundary": self.solver.walls.n}

    def cost_units(self):
        s = self.solver
        cfg = s.cfg
        sets = s.frame_sets()
        pairs = initial_neighbours(sets["fluid"].x, s.walls.x, 2.0 * cfg.h, s.grid.period)
        return {f"sph_fluid_neighbour_{cfg.dim}d": pairs, f"sph_boundary_{cfg.dim}d": s.walls.n, "sph_step": 1}

    def expected_steps(self):
        return math.ceil(self.scene["time"]["end"] / expected_dt(self.scene, self.solver.cfg) - 1e-9)

    def summary(self):
        return {"fluid_extremes": self.solver.extremes, "excluded": self.solver.excluded,
                "fluid_pairs": self.solver.pair_total()}

    def summary_lines(self, sm):
        lines = [excluded_line(sm["excluded"]), mach_line(sm["fluid_extremes"], self.solver.cfg.sound_speed)]
        return [line for line in lines if line]
