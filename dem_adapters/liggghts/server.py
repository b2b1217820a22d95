"""The LIGGGHTS engine process.  LIGGGHTS calls exit() on any input or run error, so it never runs
inside the sphdem process: the adapter (dem_adapters/liggghts/adapter.py) starts this module as
a child (`python -m dem_adapters.liggghts.server FD`), sends requests over the socket FD and reads
LIGGGHTS' screen output (every command echoed, then its messages) from the child's stdout.

With `dem.liggghts_ranks: N > 1` the child is `mpiexec -n N python -m
dem_adapters.liggghts.server --connect SOCKET`: an MPI world of its own, LIGGGHTS opened on a
duplicate of it (`lammps_open`) with its own domain decomposition.  Rank 0 talks to the adapter
and broadcasts each request; every rank runs the commands and works on the atoms it owns (found
by tag each sub-step, since atoms migrate between ranks); per-id results (state, impulse) are
summed or gathered on rank 0.

Requests (tuples) and replies: ("start", section, workdir, dt, t, restart bytes | None) -> state;
("advance", h, n_sub, t, force, torque, beta, u_fluid) -> (impulse, state); ("checkpoint",) ->
restart bytes; ("stop",).  Arrays cross in particle-id order with 3 columns (z = 0 in 2D).

One coupling step is one request: the sub-steps run here, each as the fluid kick (the drag
implicitly, v <- (v + h (F + β u)/m) / (1 + h β/m), the torque T h / I), then one LIGGGHTS step
(`run 1`) for contacts, walls and gravity; the impulse is h (F + β (u - v)) summed over them.
"""
import math
import os
import socket
import sys
import time
from multiprocessing.connection import Connection

import numpy as np

from dem_adapters.liggghts import script
from dem_adapters.liggghts.library import Liggghts

SPHERE_INERTIA = 0.4          # LIGGGHTS' nve/sphere: I = 0.4 m r² (also in a 2D box)


class Engine:
    def __init__(self, comm=None):
        self.comm = comm            # mpi4py communicator of the engine's ranks, None: one process
        self.rank = comm.Get_rank() if comm is not None else 0
        self.lmp = None
        self.h = None
        self.moving = {}            # mesh fix id -> True while its move/mesh fix is on

    # --------------------------------------------------------------- ranks
    def _sum(self, value):
        """value summed over the engine's ranks (every rank gets it)."""
        return value if self.comm is None else self.comm.allreduce(value)

    def _to_root(self, full):
        """A per-id array that each rank filled for its own atoms (zeros elsewhere), summed on
        rank 0 (None on the others)."""
        if self.comm is None:
            return full
        from mpi4py import MPI
        out = np.zeros_like(full) if self.rank == 0 else None
        self.comm.Reduce(full, out, op=MPI.SUM, root=0)
        return out

    def _by_id(self, names):
        """{name: array by id} of per-atom arrays, on rank 0 (None on the others)."""
        idx = self.local_ids()
        cols = {k: self.lmp.array(k) for k in names}
        if self.comm is None:
            out = {}
            for k, a in cols.items():
                full = np.empty((self.n,) + a.shape[1:], dtype=a.dtype)
                full[idx] = a
                out[k] = full
            return out
        parts = self.comm.gather((idx, {k: a.copy() for k, a in cols.items()}), root=0)
        if self.rank != 0:
            return None
        out = {k: np.empty((self.n,) + a.shape[1:], dtype=a.dtype) for k, a in cols.items()}
        for i, arrays in parts:
            for k, a in arrays.items():
                out[k][i] = a
        return out

    # --------------------------------------------------------------- set-up
    def start(self, section, workdir, dt, t, restart, forces=None):
        self.section, self.workdir, self.t = section, workdir, float(t)
        self.n = sum(np.asarray(b["x"]).shape[0] for b in section["particles"])
        data, ids, radius, mass, v = script.data_file(section)
        data_path = os.path.join(workdir, "particles.data")
        stl = {k: os.path.join(workdir, f"wall{k}.stl") for k in script.mesh_walls(section)}
        restart_path = os.path.join(workdir, "restore.restart") if restart is not None else None
        failed = None
        if self.rank == 0:                               # one writer; the ranks share the folder
            try:
                with open(data_path, "w") as fh:
                    fh.write(data)
                for k, path in stl.items():
                    with open(path, "w") as fh:
                        fh.write(script.wall_stl(section["walls"][k], section))
                if restart is not None:
                    with open(restart_path, "wb") as fh:
                        fh.write(restart)
            except Exception as exc:                     # every rank must learn of it, not wait
                failed = f"{type(exc).__name__}: {exc}"
        if self.comm is not None:
            failed = self.comm.bcast(failed, root=0)
        if failed is not None:
            raise RuntimeError(f"writing the engine's input files: {failed}")
        if self.lmp is not None:
            self.lmp.command("clear")
        else:
            self.lmp = Liggghts(["-echo", "screen", "-log", "none"], comm=self.comm)
        for c in script.commands(section, data_path, stl, dt, t, restart_path):
            self.lmp.command(c)
        self.h = dt
        if restart is None:
            idx = self.local_ids()                       # LIGGGHTS tag = our id + 1
            self.lmp.array("rmass")[:] = mass[idx]       # our masses (2D: discs of unit thickness)
            self.lmp.array("v")[:] = v[idx]
        self.moving = {}
        self._motion_events(self.t)
        self.lmp.command("run 0")
        if forces is not None:
            # velocity Verlet's first half kick uses the forces of the step before; `run 0`
            # recomputed them with the full-step velocity, so put back the checkpointed ones
            self.count_atoms()
            idx = self.local_ids()
            self.lmp.array("f")[:] = forces[0][idx]
            self.lmp.array("torque")[:] = forces[1][idx]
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
    def local_ids(self):
        """Our id of each atom this rank owns, in LIGGGHTS' row order (tag = id + 1; LIGGGHTS
        reorders its atoms and, on several ranks, migrates them)."""
        return self.lmp.array("id") - 1

    def count_atoms(self):
        """Raise if LIGGGHTS lost atoms (on every rank alike: the count is summed over them)."""
        have = self._sum(self.lmp.nlocal())
        if have != self.n:
            raise RuntimeError(f"LIGGGHTS holds {have} of {self.n} particles: "
                               f"{self.n - have} left the DEM domain (scene key 'domain')")

    def state(self):
        self.count_atoms()
        a = self._by_id(("x", "v", "omega", "radius", "rmass", "f"))
        per_rank = [self.lmp.nlocal()] if self.comm is None else self.comm.gather(self.lmp.nlocal(), root=0)
        if a is None:
            return None
        return {"x": a["x"], "v": a["v"], "omega": a["omega"], "radius": a["radius"], "mass": a["rmass"],
                "force": a["f"], "t": self.t, "atoms_per_rank": per_rank}

    def advance(self, h, n_sub, t, force, torque, beta, u):
        L = self.lmp
        setup = False
        if h != self.h:
            L.command(f"timestep {float(h)!r}")
            self.h, setup = h, True
        self.count_atoms()
        # per id, for the rows each rank owns at each sub-step (atoms migrate between ranks)
        m_id = np.zeros(self.n)
        m_id[self.local_ids()] = L.array("rmass")
        m_id = self._sum(m_id)
        relax = (1.0 / (1.0 + h * beta / m_id))[:, None]
        kick = h * (force + beta[:, None] * u) / m_id[:, None]
        spin = None
        if torque is not None:
            rad = np.zeros(self.n)
            rad[self.local_ids()] = L.array("radius")
            rad = self._sum(rad)
            spin = h * torque / (SPHERE_INERTIA * m_id * rad * rad)[:, None]
        v_sum = np.zeros((self.n, 3))
        for k in range(n_sub):
            if self._motion_events(t + k * h):
                setup = True
            idx = self.local_ids()
            v = L.array("v")
            vn = (v + kick[idx]) * relax[idx]
            v[:] = vn
            v_sum[idx] += vn
            if spin is not None:
                L.array("omega")[:] += spin[idx]
            L.command("run 1" if setup else "run 1 pre no post no")
            setup = False
            self.count_atoms()                   # raises: particles left the domain
        self.t = t + n_sub * h
        v_sum = self._to_root(v_sum)
        st = self.state()
        if self.rank != 0:
            return None
        # what the fluid gave: h Σ_k (F + β (u - v_k)) with v_k the velocity after each kick
        impulse = (n_sub * h) * (force + beta[:, None] * u) - h * beta[:, None] * v_sum
        return impulse, st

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
            self.t = t + done * h
            self.count_atoms()
        self.t = t + n * h
        return self.state()

    def checkpoint(self):
        """(restart file bytes, forces (N, 3) and torques (N, 3) by id of the last step)."""
        path = os.path.join(self.workdir, "checkpoint.restart")
        self.lmp.command(f"write_restart {path}")
        self.count_atoms()
        a = self._by_id(("f", "torque"))
        if a is None:
            return None
        with open(path, "rb") as fh:
            return fh.read(), a["f"], a["torque"]


REQUEST_TAG = 17
IDLE_POLL_S = 1e-4       # how often a waiting rank looks for the next request


def _share_request(comm, req):
    """Rank 0's request on every rank.  The other ranks wait by polling with a sleep, not in a
    blocking MPI call: MPI waits by spinning, and between requests (while the SPH part computes
    its step in the sphdem process) a spinning rank would take a core from it."""
    if comm.Get_rank() == 0:
        for r in range(1, comm.Get_size()):
            comm.send(req, dest=r, tag=REQUEST_TAG)
        return req
    while not comm.Iprobe(source=0, tag=REQUEST_TAG):
        time.sleep(IDLE_POLL_S)
    return comm.recv(source=0, tag=REQUEST_TAG)


def serve(conn, comm=None):
    """Answer the adapter's requests until "stop".  On several ranks rank 0 holds the connection
    and broadcasts each request; every rank runs it, rank 0 replies.  An error of ours (not
    LIGGGHTS', which exits) is the same on every rank (the atom count is summed), so all ranks
    skip to the next request together."""
    eng = Engine(comm)
    root = eng.rank == 0
    while True:
        if root:
            try:
                req = conn.recv()
            except (EOFError, OSError):          # the sphdem process is gone: stop every rank
                req = ("stop",)
                conn = None
        else:
            req = None
        if comm is not None:
            req = _share_request(comm, req)
        op = req[0]
        if op == "stop":
            if eng.lmp is not None:
                eng.lmp.close()
            if root and conn is not None:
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
            if root:
                conn.send(("error", f"{type(exc).__name__}: {exc}"))
            continue
        if root:
            conn.send(("ok", out))


def main(argv):
    sys.stdout.flush()
    if argv[1:2] != ["--connect"]:
        serve(Connection(int(argv[1])))
        return
    from mpi4py import MPI
    comm = MPI.COMM_WORLD.Dup()            # the request relay and our own collectives
    conn = None
    if comm.Get_rank() == 0:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.connect(argv[2])
        conn = Connection(sock.detach())
    serve(conn, comm)
    comm.Free()


if __name__ == "__main__":
    main(sys.argv)
