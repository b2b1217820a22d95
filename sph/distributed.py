"""The SPH solver on one MPI rank of a distributed run: its slab's particles plus a halo.

Each rank owns the fluid particles in its slab of cell layers (sph/decomposition.py, Slabs) and
holds, after them, halo copies of the particles within two kernel supports of the slab.  The
walls are held whole on every rank (their positions are prescribed); each rank's wall state is
right where its fluid reaches.  One step (sph/integrator.py, KDK) on every rank:

  kick + drift of the owned rows (the halo rows are dropped)
  every resort_every steps: new cuts balanced by particle count (rebalance)
  migration: particles that left the slab go to their new owner, merged in key order
  every resort_every steps: the owned rows sorted by cell and re-keyed (the serial re-sort)
  halo build: every field of the owned particles in the other ranks' halos (alltoall)
  continuity, EOS; halo refresh of the EOS outputs (ρ̂, p, ρ, p/ρ̂², V); wall extrapolation;
  momentum; the last kick and the checks on the owned rows

Global reductions: dt limits (max |v|, max |a|, exact), the checks (flag counts; the diagnosis
and the exclusion records gathered in serial order), the run's extremes, the surge front.
Frames and checkpoints gather the owned particles to rank 0 in key order and the wall state
from each wall's owning rank: they hold the serial run's arrays, so a checkpoint resumes on any
number of ranks (restore_arrays deals the particles out again).

Rank 0 drives (the run loop, the outputs): a method marked `collective` called on rank 0 first
sends its name and arguments to the other ranks, which run the same method (`serve`); so the
run loop and its parts run unchanged on rank 0 while every rank takes part in each collective
call in the same order.  No mpi4py here: the communicator is sph.decomposition.Comm.
"""
import functools
import os
import sys
import time
import traceback

import numpy as np

from sph import integrator, stability
from sph.cell_list import CellList, Grid, assign_cells
from sph.decomposition import Slabs
from sph.kernels import Kernel
from sph.particles import ArraySpec, boundary_set, fluid_set, structure_set
from sph.solver import FluidSolver

# tests only: the rank named here fails at its first step, as a rank may (out of memory, a bug);
# every rank must then stop with its error (tests/test_mpi.py)
FAIL_RANK = "SPHDEM_TEST_FAIL_RANK"


class RankFailure(Exception):
    """The failure FAIL_RANK asks for."""


KEY = ArraySpec("key", "-", "position of the particle in the serial run's fluid arrays (ordering only)",
                dtype=np.int64)
# written by the EOS (pair_loops.particle_state) and read by the wall extrapolation and momentum
REFRESHED = ("rhat", "p", "rho", "pr", "vol")
# the wall state the wall extrapolation computes (gathered from each wall's owning rank)
WALL_STATE = ("p", "rho", "pr", "vfluid", "vslip", "wsum")


def collective(method):
    """Run `method` on every rank: called on rank 0 outside another collective call, it first
    sends (target, name, args) to the other ranks (DistributedSolver.serve), where `target` is
    the object's `collective_target` ('solver', or the coupling step that registered itself in
    DistributedSolver.targets).  An error that is not one every rank raises alike
    (comm.consistent_errors: InstabilityError, and the DEM's errors in a coupled run) stops all
    ranks."""
    name = method.__name__

    @functools.wraps(method)
    def call(self, *args, **kwargs):
        comm = self.comm
        if comm.rank != 0 or comm.inside:
            return method(self, *args, **kwargs)
        comm.bcast(("call", self.collective_target, name, args, kwargs))
        comm.inside = True
        try:
            return method(self, *args, **kwargs)
        except comm.consistent_errors:
            raise
        except BaseException:
            fail_all(comm, name)
        finally:
            comm.inside = False
    return call


def fail_all(comm, what):
    """Print this rank's error and stop every rank."""
    print(f"sphdem: rank {comm.rank} of {comm.size} failed in {what}; stopping all ranks:", file=sys.stderr)
    traceback.print_exc()
    sys.stderr.flush()
    comm.abort(1)


def _resize(ps, rows):
    """Keep the first `rows` rows of every array of the particle set."""
    for name in ps.specs:
        setattr(ps, name, getattr(ps, name)[:rows])


def _append(ps, parts, buffers):
    """Append the rows of `parts` (dicts of arrays, one per registered array) to the set.  Each
    array becomes a view of the first rows of a buffer with room to spare (`buffers`, by name),
    so a step's halo costs a copy of the halo rows only, not of the whole set."""
    n = ps.n
    k = sum(p["id"].shape[0] for p in parts)
    for name in ps.specs:
        a = getattr(ps, name)
        buf = buffers.get(name)
        if buf is None or buf.shape[0] < n + k or a.base is not buf:
            buf = np.empty((int(1.25 * (n + k)) + 64,) + a.shape[1:], dtype=a.dtype)
            buf[:n] = a
            buffers[name] = buf
        row = n
        for p in parts:
            m = p[name].shape[0]
            buf[row:row + m] = p[name]
            row += m
        setattr(ps, name, buf[:n + k])


class DistributedSolver(FluidSolver):
    """One rank's part of the fluid (see the module docstring).  Built on every rank from the
    whole initial fluid (x, rho, v: every particle) and walls; `comm`: sph.decomposition.Comm."""

    collective_target = "solver"

    def __init__(self, cfg, fluid_x, fluid_rho, fluid_v, walls, comm, halo_width=0.0):
        self.comm = comm
        comm.consistent_errors = (stability.InstabilityError,)
        self.targets = {"solver": self}
        grid = Grid(cfg.domain_lo, cfg.domain_hi, Kernel(cfg.kernel, cfg.dim, cfg.h).support, cfg.periodic,
                    cfg.cell_split)
        self.n_layers = int(grid.ncell[0])
        self.cells_per_layer = grid.ncells // self.n_layers
        # two kernel supports (cells are at least support / split wide), or halo_width [m] if wider
        # (the coupling's support, coupler/coupling/distributed.py)
        layers = max(2 * grid.split, int(np.ceil(halo_width / grid.cell_size[0] * (1.0 + 1e-12))))
        self.slabs = Slabs(self.n_layers, comm.size, layers, bool(grid.periodic[0]))
        fluid_x = np.ascontiguousarray(fluid_x, dtype=np.float64).reshape(-1, cfg.dim)
        mine = self._deal(grid, fluid_x)
        self._n_all = fluid_x.shape[0]
        self._n_owned = mine.size
        self._keys0 = mine
        self._halo_rows = [np.zeros(0, dtype=np.int64)] * comm.size
        self._halo_from = []
        self.bytes_sent = 0          # particle data this rank sent in migrations and halos [bytes]
        self._buffers = {}           # the fluid arrays' room for halo rows (_append)
        super().__init__(cfg, fluid_x[mine], np.asarray(fluid_rho).reshape(-1)[mine],
                         np.asarray(fluid_v, dtype=np.float64).reshape(-1, cfg.dim)[mine], walls)

    # ------------------------------------------------------------------ dealing out
    def _layers(self, x, grid=None):
        g = self.grid if grid is None else grid
        cell = np.empty(x.shape[0], dtype=np.int32)
        if x.shape[0]:
            assign_cells(x, g.lo, g.cell_size, g.ncell, cell)
        return cell // self.cells_per_layer

    def _deal(self, grid, x):
        """Balance the cuts on all of x (every rank holds it) and return the rows this rank owns;
        a ValueError (every rank alike) when a rank would start empty."""
        layers = self._layers(x, grid)
        self.slabs.balance(np.bincount(layers, minlength=self.n_layers))
        owner = self.slabs.owner(layers)
        counts = np.bincount(owner, minlength=self.comm.size)
        if x.shape[0] and counts.min() == 0:
            empty = int(np.argmin(counts))
            raise ValueError(f"{self.comm.size} MPI ranks: the fluid ({x.shape[0]} particles) spans too few cell layers "
                             f"along x to give every rank a share (rank {empty} would start empty; particles per rank "
                             f"{counts.tolist()}); run on fewer ranks")
        return np.flatnonzero(owner == self.comm.rank)

    def _build_fluid(self, x, rho, v):
        super()._build_fluid(x, rho, v)
        f = self.fluid
        f.id[:] = self._keys0
        f.add(KEY)
        f.key[:] = self._keys0
        self.n_fluid_ids = self._n_all

    @property
    def n_owned(self):
        return self._n_owned

    @property
    def n_fluid(self):
        return self._n_all

    # ------------------------------------------------------------------ exchanges
    def _drop_halo(self):
        if self.fluid.n > self._n_owned:
            _resize(self.fluid, self._n_owned)

    def _migrate(self):
        """Send the owned particles whose layer another rank owns; merge the arrivals in key order."""
        f, comm = self.fluid, self.comm
        owner = self.slabs.owner(self._layers(f.x))
        send = [None] * comm.size
        leaving = owner != comm.rank
        if leaving.any():
            for q in np.unique(owner[leaving]):
                sel = np.flatnonzero(owner == q)
                send[int(q)] = {name: a[sel] for name, a in f.arrays().items()}
                self.bytes_sent += sum(a.nbytes for a in send[int(q)].values())
        arrived = [m for m in comm.alltoall(send) if m is not None]
        if arrived:
            # merged in key order: the owned rows are sorted by key, the arrivals are put in order
            # and inserted where their keys fall (one copy per array, no sort of the whole set)
            keep = ~leaving
            incoming = {name: np.concatenate([m[name] for m in arrived]) for name in f.specs}
            order = np.argsort(incoming["key"], kind="stable")
            kept_keys = f.key[keep] if leaving.any() else f.key
            at = np.searchsorted(kept_keys, incoming["key"][order])
            for name in f.specs:
                a = getattr(f, name)
                setattr(f, name, np.insert(a[keep] if leaving.any() else a, at, incoming[name][order], axis=0))
        elif leaving.any():
            f.take(~leaving)
        self._n_owned = f.n

    def _rebalance(self):
        counts = self.comm.sum(np.bincount(self._layers(self.fluid.x), minlength=self.n_layers))
        self.slabs.balance(counts)

    def _resort(self):
        """The serial re-sort on the owned rows: by cell, ties in key order; then the keys are the
        rows' positions in the serial arrays (this rank's cells follow the lower ranks')."""
        f = self.fluid
        cells = CellList(self.grid, f.n)
        cells.update(f.x)
        f.permute(cells.order)
        f.key[:] = self.comm.offset(f.n) + np.arange(f.n)

    def _build_halo(self):
        """Every field of the owned particles in the other ranks' halos, appended after the owned
        rows by source rank (each in its key order)."""
        f, comm = self.fluid, self.comm
        layers = self._layers(f.x)
        send = [None] * comm.size
        for q in range(comm.size):
            if q == comm.rank:
                self._halo_rows[q] = np.zeros(0, dtype=np.int64)
                continue
            sel = np.flatnonzero(self.slabs.needs[q][layers])
            self._halo_rows[q] = sel
            if sel.size:
                send[q] = {name: a[sel] for name, a in f.arrays().items()}
                self.bytes_sent += sum(a.nbytes for a in send[q].values())
        got = comm.alltoall(send)
        self._halo_from, row = [], f.n
        parts = []
        for q, m in enumerate(got):
            if m is not None:
                k = m["id"].shape[0]
                self._halo_from.append((q, row, k))
                row += k
                parts.append(m)
        _append(f, parts, self._buffers)

    def _refresh_halo(self, names=REFRESHED):
        f, comm = self.fluid, self.comm
        send = [None] * comm.size
        for q, sel in enumerate(self._halo_rows):
            if sel.size:
                send[q] = {name: getattr(f, name)[sel] for name in names}
                self.bytes_sent += sum(a.nbytes for a in send[q].values())
        got = comm.alltoall(send)
        for q, row, k in self._halo_from:
            for name in names:
                getattr(f, name)[row:row + k] = got[q][name]

    def rebuild_halo(self):
        """The halo anew from the owned rows as they are now (the coupling step, before the SPH
        step: velocities were kicked and particles excluded since the step built it)."""
        self._drop_halo()
        self._build_halo()
        self.cell_f.update(self.fluid.x)

    def wall_owner(self, rows=None):
        """The rank owning each wall particle (of `rows`): the owner of its cell layer, whose
        fluid and halo hold every fluid particle within its reach."""
        cell = self.cell_w.cell if rows is None else self.cell_w.cell[rows]
        return self.slabs.owner(cell // self.cells_per_layer)

    def from_owners(self, owner, arrays):
        """Each row of `arrays` (aligned with `owner`) as its owning rank computed it, on every rank."""
        mine = np.flatnonzero(owner == self.comm.rank)
        out = [np.array(a, copy=True) for a in arrays]
        for rows, parts in self.comm.allgather((mine, [a[mine] for a in arrays])):
            for o, part in zip(out, parts):
                o[rows] = part
        return out

    def structure_everywhere(self):
        """The structure set's force and fluid-inside counts as the ranks owning its particles
        computed them (every rank)."""
        st = self.structure
        return self.from_owners(self.wall_owner(st.wall), [st.force, st.n_inside])

    def _grid_args(self):
        """The pair loops visit only the slabs (Grid.slabs) from one support below this rank's
        layers to its last layer: every pair with an owned particle is visited from the lower of
        its two cells (the half stencil looks ahead along axis 0), so the halo above the slab and
        the halo's second support below add nothing an owned particle needs.  The first slab is
        taken at an even index so that each slab keeps its colour (sph/pair_loops.py); the sums of
        every owned particle are the same terms in the same order.  A periodic axis 0 (whose
        halo wraps round) visits every slab."""
        g = self.grid
        args = list(super()._grid_args())
        if not g.periodic[0]:
            cuts = (int(self.slabs.cuts[self.comm.rank]), int(self.slabs.cuts[self.comm.rank + 1]))
            if cuts != getattr(self, "_slab_cuts", None):
                layers = g.slabs // self.cells_per_layer
                first = max(0, int(np.searchsorted(layers, cuts[0] - g.split, side="right")) - 1)
                first -= first % 2
                last = int(np.searchsorted(layers, cuts[1], side="left"))
                self._slab_cuts, self._my_slabs = cuts, np.ascontiguousarray(g.slabs[first:last + 1])
            args[6] = self._my_slabs
        return tuple(args)

    def _wall_rows(self):
        """The wall particles within one support of this rank's layers: the walls its owned
        fluid reaches and the walls it owns (frame_sets); the others' state is not computed here."""
        lo, hi = int(self.slabs.cuts[self.comm.rank]), int(self.slabs.cuts[self.comm.rank + 1])
        if not (self.moving or self.external) and getattr(self, "_wall_rows_for", None) == (lo, hi):
            return self._near_walls                  # fixed walls: until the cuts change
        layer = self.cell_w.cell // self.cells_per_layer
        reach = self.grid.split + 1
        if self.grid.periodic[0]:
            near = ((layer - (lo - reach)) % self.n_layers) < (hi - lo + 2 * reach)
        else:
            near = (layer >= lo - reach) & (layer < hi + reach)
        self._wall_rows_for, self._near_walls = (lo, hi), np.flatnonzero(near)
        return self._near_walls

    def halo_size(self):
        return self.fluid.n - self._n_owned

    # ------------------------------------------------------------------ evaluation and step
    def evaluate(self):
        """a^n at the current state (construction and restore; every rank at once)."""
        self._drop_halo()
        self._build_halo()
        self.cell_f.update(self.fluid.x)
        if self.external:
            self.cell_w.update(self.walls.x)
        self._continuity()
        self._pressure_and_walls()
        self._momentum()
        if self.external:
            self._structure_forces()

    def _neighbours(self, moved):
        """The exchanges of the step (timed as 'halo', apart from the cell lists: 'neighbours')."""
        tic = time.perf_counter()
        self._drop_halo()
        resort = self.step_count % self.cfg.resort_every == 0
        if resort:
            self._rebalance()
        self._migrate()
        if resort:
            self._resort()
        self._build_halo()
        spent = time.perf_counter() - tic
        self.timers.add("halo", spent)
        self.timers.add("neighbours", -spent)      # step() times the whole of _neighbours as 'neighbours'
        self.cell_f.update(self.fluid.x)
        if moved or self.external:
            self.cell_w.update(self.walls.x)

    def _pressure_and_walls(self, dt=0.0):
        self._particle_state(dt)
        tic = time.perf_counter()
        self._refresh_halo()
        self.timers.add("halo", time.perf_counter() - tic)
        self._walls_state()

    @collective
    def step(self, dt):
        super().step(dt)

    @collective
    def dt_limits(self):
        return super().dt_limits()

    def _max_speed_and_acceleration(self):
        """Over the owned particles of every rank (a max: exact, the serial run's value)."""
        f, n = self.fluid, self._n_owned
        return self.comm.max(np.array([integrator.max_norm(f.v[:n]), integrator.max_norm(f.acc[:n])]))

    # ------------------------------------------------------------------ checks
    @collective
    def check(self, after_step=False):
        if not (after_step and self._checked_step == self.step_count):
            self._kick_and_check(0.0)
        self._checked_step = -1
        self._track_extremes_everywhere()
        comm, cfg, f = self.comm, self.cfg, self.fluid
        if comm.sum(self._n_bad) == 0:
            return
        bad = np.flatnonzero(self._flags)
        nonfinite = comm.max(int(np.any(self._flags[bad] == stability.NONFINITE)))
        if cfg.on_violation == "exclude" and not nonfinite:
            self._exclude_everywhere(bad)
            return
        parts = comm.allgather([(int(f.key[i]), int(self._flags[i]), self._flagged(i)) for i in bad])
        flagged = sorted((row for part in parts for row in part), key=lambda r: r[0])
        code = flagged[0][1]
        same = [r[2] for r in flagged if r[1] == code]
        self._raise_unstable(code, len(same), same[:10])

    def _track_extremes_everywhere(self):
        """The run's extremes from every rank's (min ρ, max ρ, max |v|²) of the step: the serial
        pass keeps the first row reaching each, here the smallest key."""
        f, n, ext, at = self.fluid, self._n_owned, self._ext, self._ext_at
        mine = None
        if n:
            mine = [(float(ext[k]), int(f.key[int(at[k])]), self._where(int(at[k]))) for k in range(3)]
        every = [m for m in self.comm.allgather(mine) if m is not None]
        if not every:
            return
        lo = min((m[0] for m in every), key=lambda c: (c[0], c[1]))
        hi = min((m[1] for m in every), key=lambda c: (-c[0], c[1]))
        fast = min((m[2] for m in every), key=lambda c: (-c[0], c[1]))
        picked = (lo, hi, fast)
        self._fold_extremes([c[0] for c in picked], lambda k: picked[k][2])

    def _exclude_everywhere(self, bad):
        """Every rank takes out its flagged particles; rank 0 counts them (records and masses in
        key order, so the totals are the serial run's) and applies the cap."""
        comm, f = self.comm, self.fluid
        first = self.excluded["mass_start"] == 0.0 if comm.rank == 0 else False
        first = comm.bcast(first)
        masses = None
        if first:
            n = self._n_owned
            masses = comm.gather((f.key[:n].copy(), f.m[:n].copy()))
        mine = [(int(f.key[i]), self._exclusion_record(i), float(f.m[i])) for i in bad]
        self._remove_rows(bad)
        self._n_owned -= bad.size
        self._flags = np.zeros(self._n_owned, dtype=np.int8)
        self._n_all -= comm.sum(int(bad.size))
        every = comm.gather(mine)
        if comm.rank != 0:
            return
        rows = sorted((r for part in every for r in part), key=lambda r: r[0])
        fluid_mass = 0.0
        if first:
            keys = np.concatenate([k for k, _ in masses])
            fluid_mass = float(np.concatenate([m for _, m in masses])[np.argsort(keys, kind="stable")].sum())
        removed = float(np.array([r[2] for r in rows]).sum())
        self._count_exclusions([r[1] for r in rows], removed, fluid_mass)

    @collective
    def external_force(self, k):
        force, _ = self.structure_everywhere()
        return force[self.external[k]]

    @collective
    def fluid_inside(self, k):
        _, inside = self.structure_everywhere()
        return int(inside[self.external[k]].sum())

    @collective
    def front(self, axis=0):
        n = self._n_owned
        far = self.comm.max(float(self.fluid.x[:n, axis].max()) if n else -np.inf)
        return float(far) if self._n_all else float("nan")

    # ------------------------------------------------------------------ gathered state
    @collective
    def frame_sets(self):
        """Rank 0: the fluid in the serial run's order and the walls with each wall's state from
        the rank that owns its layer; None on the other ranks."""
        comm, f, w, n = self.comm, self.fluid, self.walls, self._n_owned
        fluid = comm.gather({name: a[:n] for name, a in f.arrays().items()})
        wall_owner = self.slabs.owner(self.cell_w.cell // self.cells_per_layer) if w.n else np.zeros(0, int)
        rows = np.flatnonzero(wall_owner == comm.rank)
        walls = comm.gather((rows, {name: getattr(w, name)[rows] for name in WALL_STATE}))
        structure = self.structure_everywhere() if self.external else None
        if comm.rank != 0:
            return None
        key = np.concatenate([p["key"] for p in fluid])
        order = np.argsort(key, kind="stable")
        fs = fluid_set(self.cfg.dim, key.size)
        for name in fs.specs:
            setattr(fs, name, np.concatenate([p[name] for p in fluid])[order])
        ws = boundary_set(self.cfg.dim, w.n)
        for name in ws.specs:
            setattr(ws, name, getattr(w, name).copy())
        for r, state in walls:
            for name, a in state.items():
                getattr(ws, name)[r] = a
        sets = {"fluid": fs, "boundary": ws}
        if structure is not None:
            ss = structure_set(self.cfg.dim, self.structure.n)
            for name in ss.specs:
                setattr(ss, name, getattr(self.structure, name).copy())
            ss.force, ss.n_inside = structure
            sets["structure"] = ss
        return sets

    @collective
    def state_arrays(self):
        sets = self.frame_sets()
        if sets is None:
            return None
        out = {f"fluid/{k}": v for k, v in sets["fluid"].arrays().items()}
        out.update({f"boundary/{k}": v for k, v in sets["boundary"].arrays().items()})
        if self.external:
            out.update({f"structure/{k}": v for k, v in sets["structure"].arrays().items()})
        return out

    @collective
    def restore_arrays(self, arrays, t, step_count, dt):
        """Continue from a checkpoint's arrays (written on any number of ranks, or serially)."""
        w = self.walls
        fluid = {}
        for key, val in arrays.items():
            kind, name = key.split("/", 1)
            if kind == "boundary":
                setattr(w, name, np.array(val))
            elif kind == "fluid":
                fluid[name] = np.asarray(val)
            elif kind == "structure":
                setattr(self.structure, name, np.array(val))
            else:
                raise ValueError(f"checkpoint array {key!r}: not a fluid, boundary or structure array")
        mine = self._deal(self.grid, np.ascontiguousarray(fluid["x"], dtype=np.float64))
        f = fluid_set(self.cfg.dim, mine.size)
        for name in f.specs:
            setattr(f, name, np.ascontiguousarray(fluid[name][mine]))
        f.add(KEY)
        f.key[:] = mine
        self.fluid = f
        self._n_owned, self._n_all = mine.size, fluid["x"].shape[0]
        self.t, self.step_count, self.dt = float(t), int(step_count), float(dt)
        self._checked_step = -1
        self._flags = np.zeros(self._n_owned, dtype=np.int8)
        self._wall_boxes_at(self.t)
        self.cell_f = CellList(self.grid, f.n)
        self.cell_w.update(w.x)
        self._wall_rows_for = None
        self._build_halo()
        self.cell_f.update(f.x)

    @collective
    def pair_total(self):
        return self.comm.sum(self.pair_count)

    @collective
    def memory_bytes(self):
        return self.comm.sum(super().memory_bytes())

    @collective
    def decomposition(self):
        """(rank 0) one row per rank: owned fluid particles, halo particles, cell layers."""
        rows = self.comm.gather((self._n_owned, self.halo_size(), int(self.slabs.cuts[self.comm.rank]),
                                 int(self.slabs.cuts[self.comm.rank + 1])))
        return rows

    @collective
    def rank_stats(self):
        """(rank 0) per rank: owned and halo particles, particle data sent so far [bytes], peak
        resident memory [bytes]."""
        import resource
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        return self.comm.gather({"owned": self._n_owned, "halo": self.halo_size(), "bytes_sent": self.bytes_sent,
                                 "max_rss_bytes": rss})

    def describe_decomposition(self):
        rows = self.decomposition()
        g = self.grid
        lines = [f"  MPI: {self.comm.size} ranks, slabs of whole cell layers along x ({self.n_layers} layers of "
                 f"{g.cell_size[0]:.4g} m), halo {self.slabs.halo_layers} layers (two kernel supports); "
                 "walls on every rank; rebalanced by particle count every "
                 f"{self.cfg.resort_every} steps"]
        for r, (own, halo, lo, hi) in enumerate(rows):
            lines.append(f"    rank {r}: layers {lo}..{hi - 1}, {own} fluid particles + {halo} halo")
        return lines

    # ------------------------------------------------------------------ the other ranks
    def serve(self):
        """Ranks other than 0: run rank 0's collective calls until it sends anything else
        (returned: ('end',) when the run is over, ('stop', code) when the command is)."""
        while True:
            msg = self.comm.bcast(None)
            if msg[0] != "call":
                return msg
            _, target, name, args, kwargs = msg
            try:
                if name == "step" and os.environ.get(FAIL_RANK) == str(self.comm.rank):
                    raise RankFailure(f"{FAIL_RANK}={self.comm.rank}: this rank fails at its first step")
                getattr(self.targets[target], name)(*args, **kwargs)
            except self.comm.consistent_errors:
                pass                  # rank 0 raised it too, and handles it
            except BaseException:
                fail_all(self.comm, name)

    def release(self):
        """Rank 0: the run is over; the other ranks leave serve()."""
        if self.comm.rank == 0:
            self.comm.bcast(("end",))
