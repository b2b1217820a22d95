"""LIGGGHTS 3.8 behind the adapter contract (dem_adapters/base.py).

The engine runs in its own process (dem_adapters/liggghts/server.py) because LIGGGHTS exits the
process on an error: here a failed command or run raises EngineError with LIGGGHTS' own message
(its ERROR line) and the command it was running, and the run keeps everything it has written.
One request per coupling step carries the fluid forces (id order) and brings back the impulse and
the new state, so the cost of the process boundary is one round trip per SPH step
(benchmarks/liggghts_exchange.py measures it).

What the scene maps to in LIGGGHTS is in dem_adapters/liggghts/script.py, with the known
differences from the reference engine.  A user's own LIGGGHTS commands for the DEM part can be
given as a LIGGGHTS input file, `dem: {engine: liggghts, liggghts_input: my.in}` (run after
ours, before step 1).
"""
import collections
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import weakref
from multiprocessing.connection import Connection

import numpy as np

from dem_adapters.base import FREE, Capabilities, DEMAdapter, DEMState, EngineError
from dem_adapters.blocks import close_packed_dt
from dem_adapters.liggghts import script
from dem_adapters.liggghts.server import SPHERE_INERTIA

SCREEN_LINES = 400       # LIGGGHTS screen lines kept for an error report
CONNECT_SECONDS = 120    # how long the MPI-launched engine may take to connect
MAX_RANKS_PER_CORE = 4   # dem.liggghts_ranks beyond this many per core is refused (unusably slow)


def available():
    """None if LIGGGHTS' library is installed, else why not (the registry's probe)."""
    from dem_adapters.liggghts.library import LIBRARY, find_library
    return None if find_library() else f"{LIBRARY} not found"


def mpi_launcher():
    """Path of mpiexec, or DEMInputError saying how to install it."""
    from dem_adapters.base import DEMInputError
    hint = "(Debian: apt-get install openmpi-bin python3-mpi4py; make setup does it as root)"
    path = shutil.which("mpiexec")
    if path is None:
        raise DEMInputError(f"scene key 'dem.liggghts_ranks': more than 1 rank needs OpenMPI's mpiexec and mpi4py "
                            f"{hint}; allowed without them: 1")
    try:
        version = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.TimeoutExpired):
        version = ""
    if "Open MPI" not in version and "OpenRTE" not in version:
        first = version.strip().splitlines()[0] if version.strip() else "no version"
        raise DEMInputError(f"scene key 'dem.liggghts_ranks': {path} is not OpenMPI's mpiexec ({first}); the engine "
                            f"job uses OpenMPI's options {hint}; allowed without it: 1")
    return path


def check_ranks(section, n_particles):
    """dem.liggghts_ranks against the machine and the scene: a clear error, not a hang."""
    from dem_adapters.base import DEMInputError
    ranks = int(section.get("liggghts_ranks", 1) or 1)
    cores = os.cpu_count() or 1
    if ranks < 1 or ranks > MAX_RANKS_PER_CORE * cores:
        raise DEMInputError(f"scene key 'dem.liggghts_ranks': got {ranks}; allowed: 1 .. {MAX_RANKS_PER_CORE * cores} "
                            f"on this machine ({cores} cores, at most {MAX_RANKS_PER_CORE} ranks per core)")
    if ranks > 1 and ranks > n_particles:
        raise DEMInputError(f"scene key 'dem.liggghts_ranks': got {ranks} for {n_particles} DEM particle(s); allowed: "
                            f"at most one rank per particle")
    if ranks > 1:
        mpi_launcher()
        import importlib.util
        if importlib.util.find_spec("mpi4py") is None:
            raise DEMInputError("scene key 'dem.liggghts_ranks': more than 1 rank needs mpi4py in this Python "
                                "(Debian: apt-get install python3-mpi4py, seen by the venv); allowed without it: 1")
    return ranks


def user_commands(section):
    """The commands of the scene's own LIGGGHTS input (dem.liggghts_input; comments and blank lines
    dropped, '&' continuations joined) and of section['liggghts_commands'] (tests, scripts)."""
    out = []
    path = section.get("liggghts_input")
    if path:
        try:
            text = open(path).read()
        except OSError as exc:
            from dem_adapters.base import DEMInputError
            raise DEMInputError(f"scene key 'dem.liggghts_input': cannot read {path!r} ({exc.strerror}); "
                                "allowed: a readable LIGGGHTS input file") from None
        text = text.replace("&\n", " ")
        out += [ln.split("#")[0].strip() for ln in text.splitlines() if ln.split("#")[0].strip()]
    return out + list(section.get("liggghts_commands", []))


class LiggghtsAdapter(DEMAdapter):
    name = "liggghts"
    capabilities = Capabilities(supports_2d_discs=True, supports_3d_spheres=True, supports_moving_walls=True,
                                supports_implicit_drag=True, supports_checkpoint=True)
    # supports_2d_discs: a 2D scene runs as spheres in a dimension-2 box with the discs' masses
    # (inertia 0.4 m r², not 0.5 m r²: docs/engines.md)

    def __init__(self):
        self.proc = None
        self.conn = None
        self.screen = collections.deque(maxlen=SCREEN_LINES)
        self._state = None
        self.coupling = None
        self.t = 0.0
        self.h = None
        self.last_command = ""
        self.processor_grid = None   # LIGGGHTS' decomposition, as it reports it
        self.atoms_per_rank = []     # atoms each LIGGGHTS rank owned at the last state
        self.ranks = 1

    # ------------------------------------------------------------------ the engine process
    def _spawn(self, ranks=1):
        """Start the engine process: one child over a socket pair, or (ranks > 1) `mpiexec -n
        ranks` whose rank 0 connects to a Unix socket in the engine's private folder (mpiexec
        does not pass inherited descriptors on to its ranks)."""
        self.workdir = tempfile.mkdtemp(prefix="sphdem-liggghts-")
        # the folder goes with the adapter: at finalize(), when it is collected, or at exit
        self._remove_workdir = weakref.finalize(self, shutil.rmtree, self.workdir, ignore_errors=True)
        env = dict(os.environ)
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
        server = [sys.executable, "-m", "dem_adapters.liggghts.server"]
        if ranks == 1:
            parent, child = socket.socketpair()
            self.proc = subprocess.Popen(server + [str(child.fileno())], pass_fds=(child.fileno(),),
                                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, env=env, cwd=self.workdir)
            child.close()
            self.conn = Connection(parent.detach())
            self._start_reader()
            return
        for var in [v for v in env if v.startswith(("OMPI_", "PMIX_", "PMI_"))]:
            del env[var]                       # a launcher's own variables would confuse a nested mpiexec
        if os.geteuid() == 0:                  # OpenMPI refuses root without both
            env["OMPI_ALLOW_RUN_AS_ROOT"] = os.environ.get("OMPI_ALLOW_RUN_AS_ROOT", "1")
            env["OMPI_ALLOW_RUN_AS_ROOT_CONFIRM"] = os.environ.get("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        path = os.path.join(self.workdir, "engine.sock")
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        listener.bind(path)
        listener.listen(1)
        listener.settimeout(1.0)
        # unbound ranks that yield when idle: they share the cores with the sphdem process
        launch = [mpi_launcher(), "-n", str(ranks), "--bind-to", "none", "--mca", "mpi_yield_when_idle", "1"]
        if ranks > (os.cpu_count() or 1):
            launch.append("--oversubscribe")
        # a session of its own, so that the whole job (mpiexec and its ranks) can be signalled
        self.proc = subprocess.Popen(launch + server + ["--connect", path], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env, cwd=self.workdir,
                                     start_new_session=True)
        self._start_reader()
        try:
            for _ in range(CONNECT_SECONDS):
                try:
                    sock, _ = listener.accept()
                    break
                except socket.timeout:
                    if self.proc.poll() is not None:
                        raise self._died() from None
            else:
                self._end_job()
                raise EngineError(f"liggghts engine: its {ranks} MPI ranks did not connect within {CONNECT_SECONDS} s "
                                  f"(command: {' '.join(launch)}); last output: "
                                  + " | ".join(ln for ln in list(self.screen)[-5:] if ln.strip()),
                                  {"reason": "DEM engine failed", "engine": "liggghts", "time": self.t,
                                   "message": "MPI ranks did not connect", "particles": []})
        finally:
            listener.close()
        sock.settimeout(None)
        self.conn = Connection(sock.detach())

    def _end_job(self):
        """Stop the engine process; an MPI job by its session (mpiexec passes SIGTERM on to its
        ranks; a SIGKILL to mpiexec alone would leave them running)."""
        if self.proc is None or self.proc.poll() is not None:
            return
        import signal
        if self.ranks > 1:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=10)
                return
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        else:
            self.proc.kill()
        self.proc.wait(timeout=10)

    def _start_reader(self):
        self._reader = threading.Thread(target=self._read_screen, daemon=True)
        self._reader.start()

    def _read_screen(self):
        for line in iter(self.proc.stdout.readline, b""):
            text = line.decode(errors="replace").rstrip("\n")
            self.screen.append(text)
            if "MPI processor grid" in text:          # e.g. "2 by 1 by 1 MPI processor grid"
                self.processor_grid = text.strip()

    def _call(self, *req, what=""):
        self.last_command = what or req[0]
        try:
            self.conn.send(req)
            status, out = self.conn.recv()
        except (EOFError, OSError, BrokenPipeError):
            raise self._died() from None
        if status == "error":
            raise EngineError(f"liggghts engine: {out} (while {self.last_command})",
                              {"reason": "DEM engine failed", "engine": "liggghts", "message": out,
                               "command": self.last_command, "time": self.t, "particles": []})
        return out

    def _died(self):
        """EngineError from the dead engine process: LIGGGHTS' ERROR line and its last command."""
        code = self.proc.wait(timeout=30)
        self._reader.join(timeout=5)
        lines = list(self.screen)
        errors = [i for i, ln in enumerate(lines) if ln.lstrip().startswith("ERROR")]
        if errors:
            k = errors[0]
            message = lines[k].strip()
            prior = [ln for ln in lines[:k] if ln.strip() and not ln.startswith(("WARNING", "  "))]
            command = prior[-1].strip() if prior else self.last_command
        else:
            message = f"the engine process ended with exit code {code} without an ERROR line"
            command = self.last_command
            tail = [ln for ln in lines[-5:] if ln.strip()]
            if tail:
                message += "; last output: " + " | ".join(tail)
        self.conn = None
        return EngineError(f"liggghts engine failed at t = {self.t:.6g} s: {message} (command: {command})",
                           {"reason": "DEM engine failed", "engine": "liggghts", "message": message,
                            "command": command, "exit_code": code, "time": self.t, "particles": []})

    # ------------------------------------------------------------------ contract
    def initialize(self, section, comm=None):
        script.refuse_unsupported(section)
        self.section = section
        self.dim = int(section["dim"])
        self.ids = np.arange(sum(np.asarray(b["x"]).shape[0] for b in section["particles"]))
        self.kind = np.full(self.ids.size, FREE, dtype=np.int8)
        self.h = 0.5 * self.critical_dt()      # until the first advance() says the step
        self.ranks = check_ranks(section, self.ids.size)
        try:
            self._spawn(self.ranks)
            self._start(None)
        except BaseException:
            self.finalize()                    # no engine job or folder left behind
            raise

    def _start(self, restart, t=0.0, forces=None):
        self._set_state(self._call("start", self.section, self.workdir, self.h, t, restart, forces,
                                   what="setting up"))
        if restart is None:
            for c in user_commands(self.section):
                self.command(c)

    def command(self, cmd):
        """Run one LIGGGHTS input command in the engine (EngineError with LIGGGHTS' message)."""
        self._call("command", cmd, what=cmd)
        self._set_state(self._call("state"))

    def _set_state(self, st):
        d = self.dim
        self.t = st["t"]
        self.atoms_per_rank = list(st["atoms_per_rank"])   # LIGGGHTS' atoms on each of its ranks
        lo, hi = np.asarray(self.section["domain"]["min"], float), np.asarray(self.section["domain"]["max"], float)
        out = np.flatnonzero(((st["x"][:, :d] < lo) | (st["x"][:, :d] > hi)).any(axis=1))
        if out.size:
            raise EngineError(f"liggghts engine: {out.size} particle(s) left the DEM domain {lo.tolist()} .. "
                              f"{hi.tolist()} (scene key 'domain') by t = {self.t:.6g} s; first: id {int(out[0])} at "
                              f"x = {np.round(st['x'][out[0], :d], 6).tolist()}",
                              {"reason": "particle left the DEM domain", "engine": "liggghts", "time": self.t,
                               "limit": "scene key 'domain'", "particles": out[:10].tolist()})
        rot = st["omega"][:, 2:3] if d == 2 else st["omega"]
        self._state = DEMState(self.ids.copy(), st["x"][:, :d].copy(), st["v"][:, :d].copy(), rot.copy(),
                               st["radius"], st["mass"], self.kind.copy(), force=st["force"][:, :d].copy(),
                               inertia=SPHERE_INERTIA * st["mass"] * st["radius"] ** 2)

    def critical_dt(self):
        """2/ω_max with ω² bounded per particle by Gershgorin as for a close-packed particle
        (6 contacts in 2D, 12 in 3D) at its own (wall) stiffness, k_n and k_s through the
        contact lever (1/m + r²/I).  LIGGGHTS does not say which contacts exist, so this is the
        bound of the densest packing (the reference engine bounds the contacts it has)."""
        return close_packed_dt(self.dim, self.section["particles"], SPHERE_INERTIA)

    def state(self):
        s = self._state
        return DEMState(s.id.copy(), s.x.copy(), s.v.copy(), s.omega.copy(), s.radius.copy(), s.mass.copy(),
                        s.kind.copy(), force=s.force.copy(), inertia=s.inertia.copy())

    def apply_fluid_coupling(self, c):
        n, d = self.ids.size, self.dim
        force, u = np.zeros((n, 3)), np.zeros((n, 3))
        force[c.id, :d] = c.force
        u[c.id, :d] = c.u_fluid
        beta = np.zeros(n)
        beta[c.id] = c.beta
        torque = None
        if c.torque is not None and np.any(c.torque):
            torque = np.zeros((n, 3))
            if d == 2:
                torque[c.id, 2] = c.torque[:, 0]
            else:
                torque[c.id] = c.torque
        self.coupling = (force, torque, beta, u)

    def advance(self, dt, n_sub):
        h = dt / n_sub
        n = self.ids.size
        force, torque, beta, u = self.coupling if self.coupling is not None else \
            (np.zeros((n, 3)), None, np.zeros(n), np.zeros((n, 3)))
        impulse, st = self._call("advance", h, n_sub, self.t, force, torque, beta, u,
                                 what=f"advance {n_sub} x run 1 (timestep {h:.6g})")
        self.h = h
        self._set_state(st)
        return self.ids.copy(), impulse[:, :self.dim]

    def advance_steps(self, h, n):
        """n steps of h with no fluid in one request (LIGGGHTS runs them natively)."""
        self.steps_done = 0
        self._set_state(self._call("run_steps", h, n, self.t, what=f"run {n} (timestep {h:.6g})"))
        self.h = h
        self.steps_done = n

    def checkpoint(self):
        """LIGGGHTS' restart file (atoms, contact histories, as bytes) and the last step's forces
        and torques, which velocity Verlet's next half kick needs and a restart file lacks."""
        data, force, torque = self._call("checkpoint", what="write_restart")
        return {"restart": np.frombuffer(data, dtype=np.uint8).copy(), "t": self.t, "timestep": self.h,
                "force": force, "torque": torque}

    def restore(self, data):
        self.h = float(data["timestep"])
        self._start(np.asarray(data["restart"], dtype=np.uint8).tobytes(), float(data["t"]),
                    (np.asarray(data["force"], float), np.asarray(data["torque"], float)))

    def finalize(self):
        if self.conn is not None:
            try:
                self._call("stop")
            except EngineError:
                pass
        if self.proc is not None:
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._end_job()
        if getattr(self, "workdir", None):
            self._remove_workdir()
            self.workdir = None

    def __del__(self):
        try:
            self.finalize()
        except Exception:
            pass
