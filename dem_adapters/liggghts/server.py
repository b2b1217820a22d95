"""The LIGGGHTS engine process.  LIGGGHTS calls exit() on any input or run error, so it never runs
inside the sphdem process: the adapter (dem_adapters/liggghts/adapter.py) starts this module as
a child (`python -m dem_adapters.liggghts.server FD`), sends requests over the socket FD and reads
LIGGGHTS' screen output (every command echoed, then its messages) from the child's stdout.

Requests (tuples) and replies: ("start", section, workdir, dt, t, restart bytes | None) -> state;
("advance", h, n_sub, t, force, torque, beta, u_fluid) -> (impulse, state); ("checkpoint",) ->
restart bytes; ("stop",).  Arrays cross in particle-id order with 3 columns (z = 0 in 2D).

One coupling step is one request: the sub-steps run here, each as the fluid kick (the drag
implicitly, v <- (v + h (F + β u)/m) / (1 + h β/m), the torque T h / I), then one LIGGGHTS step
(`run 1`) for contacts, walls and gravity; the impulse is h (F + β (u - v)) summed over them.
"""
import math
import os
import sys
from multiprocessing.connection import Connection

import numpy as np

from dem_adapters.liggghts import script
from dem_adapters.liggghts.library import Liggghts

SPHERE_INERTIA = 0.4          # LIGGGHTS' nve/sphere: I = 0.4 m r² (also in a 2D box)


class Engine:
    def __init__(self):
        self.lmp = None
        self.h = None
        self.moving = {}            # mesh fix id -> True while its move/mesh fix is on

    # --------------------------------------------------------------- set-up
    def start(self, section, workdir, dt, t, restart, forces=None):
        self.section, self.workdir, self.t = section, workdir, float(t)
        self.n = sum(np.asarray(b["x"]).shape[0] for b in section["particles"])
        data, ids, radius, mass, v = script.data_file(section)
        data_path = os.path.join(workdir, "particles.data")
        with open(data_path, "w") as fh:
            fh.write(data)
        stl = {}
        for k in script.mesh_walls(section):
            stl[k] = os.path.join(workdir, f"wall{k}.stl")
            with open(stl[k], "w") as fh:
                fh.write(script.wall_stl(section["walls"][k], section))
        restart_path = None
        if restart is not None:
            restart_path = os.path.join(workdir, "restore.restart")
            with open(restart_path, "wb") as fh:
                fh.write(restart)
        if self.lmp is not None:
            self.lmp.command("clear")
        else:
            self.lmp = Liggghts(["-echo", "screen", "-log", "none"])
        for c in script.commands(section, data_path, stl, dt, t, restart_path):
            self.lmp.command(c)
        self.h = dt
        if restart is None:
            rows = self.lmp.array("id") - 1              # LIGGGHTS tag = our id + 1
            self.lmp.array("rmass")[:] = mass[rows]      # our masses (2D: discs of unit thickness)
            self.lmp.array("v")[:] = v[rows]
        self.moving = {}
        self._motion_events(self.t)
        self.lmp.command("run 0")
        if forces is not None:
            # velocity Verlet's first half kick uses the forces of the step before; `run 0`
            # recomputed them with the full-step velocity, so put back the checkpointed ones
            r = self.rows()
            self.lmp.array("f")[r] = forces[0]
            self.lmp.array("torque")[r] = forces[1]
        return self.state()

    def _motion_events(self, t):
        """Switch the walls' move/mesh fixes on inside [start, stop) and off outside; True if a fix
        changed (the next run must then set up again)."""
        changed = False
        for name, u, start, stop in script.motions(self.section):
            on = start <= t + 1e-15 < stop
            if on and not self.moving.get(name):
                self.lmp.command(f"fix move_{name} all move/mesh mesh {name} linear {float(u[0])!r} {float(u[1])!r} {float(u[2])!r}")
                self.moving[name] = changed = True
            elif not on and self.moving.get(name):
                self.lmp.command(f"unfix move_{name}")
                self.moving[name], changed = False, True
        return changed

    # --------------------------------------------------------------- exchange
    def rows(self):
        """Row of each particle id now (LIGGGHTS reorders its atoms)."""
        tag = self.lmp.array("id")
        if tag.size != self.n:
            raise RuntimeError(f"LIGGGHTS holds {tag.size} of {self.n} particles: "
                               f"{self.n - tag.size} left the DEM domain (scene key 'domain')")
        row = np.empty(self.n, dtype=np.int64)
        row[tag - 1] = np.arange(tag.size)
        return row

    def state(self):
        r = self.rows()
        L = self.lmp
        return {"x": L.array("x")[r].copy(), "v": L.array("v")[r].copy(), "omega": L.array("omega")[r].copy(),
                "radius": L.array("radius")[r].copy(), "mass": L.array("rmass")[r].copy(), "force": L.array("f")[r].copy(), "t": self.t}

    def advance(self, h, n_sub, t, force, torque, beta, u):
        L = self.lmp
        setup = False
        if h != self.h:
            L.command(f"timestep {float(h)!r}")
            self.h, setup = h, True
        # one set of views and rows for the request: atoms keep their rows while none is lost
        # (atom sorting is off, one process), which the count check below catches
        r = self.rows()
        v, w = L.array("v"), L.array("omega")
        m = L.array("rmass")[r]
        relax = (1.0 / (1.0 + h * beta / m))[:, None]
        kick = h * (force + beta[:, None] * u) / m[:, None]
        spin = None
        if torque is not None:
            rad = L.array("radius")[r]
            spin = h * torque / (SPHERE_INERTIA * m * rad * rad)[:, None]
        v_sum = np.zeros((self.n, 3))
        for k in range(n_sub):
            if self._motion_events(t + k * h):
                setup = True
            vn = (v[r] + kick) * relax
            v[r] = vn
            v_sum += vn
            if spin is not None:
                w[r] += spin
            L.command("run 1" if setup else "run 1 pre no post no")
            setup = False
            if L.nlocal() != self.n:
                self.rows()                      # raises: particles left the domain
        self.t = t + n_sub * h
        # what the fluid gave: h Σ_k (F + β (u - v_k)) with v_k the velocity after each kick
        impulse = (n_sub * h) * (force + beta[:, None] * u) - h * beta[:, None] * v_sum
        return impulse, self.state()

    def run_steps(self, h, n, t):
        """n steps of h with no fluid: LIGGGHTS runs them natively, in chunks that end where a
        wall starts or stops moving."""
        L = self.lmp
        setup = False
        if h != self.h:
            L.command(f"timestep {float(h)!r}")
            self.h, setup = h, True
        events = sorted({int(math.ceil((e - t) / h - 1e-9)) for _, _, start, stop in script.motions(self.section)
                         for e in (start, stop) if t < e < t + n * h})
        done = 0
        for stop in events + [n]:
            if stop <= done:
                continue
            setup |= self._motion_events(t + done * h)
            L.command(f"run {stop - done}" + ("" if setup else " pre no post no"))
            setup = False
            done = stop
            if L.nlocal() != self.n:
                self.t = t + done * h
                self.rows()
        self.t = t + n * h
        return self.state()

    def checkpoint(self):
        """(restart file bytes, forces (N, 3) and torques (N, 3) by id of the last step)."""
        path = os.path.join(self.workdir, "checkpoint.restart")
        self.lmp.command(f"write_restart {path}")
        r = self.rows()
        with open(path, "rb") as fh:
            return fh.read(), self.lmp.array("f")[r].copy(), self.lmp.array("torque")[r].copy()


def serve(conn):
    eng = Engine()
    while True:
        req = conn.recv()
        op = req[0]
        if op == "stop":
            if eng.lmp is not None:
                eng.lmp.close()
            conn.send(("ok", None))
            return
        try:
            if op == "start":
                out = eng.start(*req[1:])
            elif op == "advance":
                out = eng.advance(*req[1:])
            elif op == "run_steps":
                out = eng.run_steps(*req[1:])
            elif op == "state":
                out = eng.state()
            elif op == "checkpoint":
                out = eng.checkpoint()
            elif op == "command":
                eng.lmp.command(req[1])
                out = None
            else:
                raise ValueError(f"unknown request {op!r}")
        except Exception as exc:           # ours (not LIGGGHTS', which exits): report, keep serving
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
            continue
        conn.send(("ok", out))


if __name__ == "__main__":
    sys.stdout.flush()
    serve(Connection(int(sys.argv[1])))
