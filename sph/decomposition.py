"""Domain decomposition of the SPH particles across MPI ranks: slabs of cell layers along axis 0.

The only module of `sph` that imports mpi4py (DESIGN.md §9), and only when the process was
started on more than one rank (`launched_ranks`), so a serial run never loads MPI.

Why slabs of whole cell layers, cut along axis 0 (sph/cell_list.py):
- Cell numbering is row-major with axis 0 leading, so the cells of a slab are one contiguous run
  of cell indices and the ranks' slabs follow each other in cell order.  A serial run re-sorts its
  fluid by cell every `resort_every` steps; the same re-sort on each rank, keyed by
  rank offset + local row (`DistributedRun.rekey`), gives every particle the position it has in
  the serial arrays.  A rank keeps its owned particles in that key order and receives halo
  particles in their owner's key order, so within every cell the particles stand in the serial
  order, and every pair sum (sph/pair_loops.py: fixed cell and slab order, independent of the
  thread count) adds the same terms in the same order: a run on N ranks gives the serial run's
  numbers to the bit.
- A cell belongs to one rank, so "who owns this particle" is one search in the cut list.
- The halo is `halo_layers` layers on each side (wrapped on a periodic axis 0): two kernel
  supports.  One support holds every neighbour of an owned particle; the second holds the fluid
  neighbours of every wall particle within reach of an owned particle (the wall extrapolation,
  Adami et al. 2012, gathers over them).
Slabs scale to a few ranks per axis-0 extent (each rank needs at least one layer); recursive
bisection over more axes is the next step for many ranks (docs/architecture.md, "MPI").
"""
import os

import numpy as np

# what mpiexec sets on every rank it starts: OpenMPI, then MPICH/Hydra and Intel MPI, MVAPICH
MPI_SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "MV2_COMM_WORLD_SIZE")
LOCAL_SIZE_VARIABLES = ("OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS", "MV2_COMM_WORLD_LOCAL_SIZE")


def launched_ranks(environ=None):
    """(ranks, variable) this process was started on by mpiexec, read from the launcher's
    environment (no MPI import); (1, None) outside mpiexec."""
    environ = os.environ if environ is None else environ
    for var in MPI_SIZE_VARIABLES:
        try:
            n = int(environ.get(var, "1"))
        except ValueError:
            continue
        if n > 1:
            return n, var
    return 1, None


def ranks_on_this_machine(environ=None):
    """Ranks mpiexec started on this machine (1 if it does not say)."""
    environ = os.environ if environ is None else environ
    for var in LOCAL_SIZE_VARIABLES:
        try:
            return max(1, int(environ[var]))
        except (KeyError, ValueError):
            continue
    return 1


class Comm:
    """The MPI world as the solver uses it: collectives over Python objects and numpy arrays
    (mpi4py's pickle-based lower-case calls; a halo message is a dict of arrays)."""

    def __init__(self, mpi_comm):
        from mpi4py import MPI
        self._mpi, self._comm = MPI, mpi_comm
        self.rank, self.size = mpi_comm.Get_rank(), mpi_comm.Get_size()
        self.inside = False                  # rank 0 is inside a collective call (sph/distributed.py)
        self.consistent_errors = ()          # errors every rank raises alike at the same call

    def alltoall(self, send):
        """send[q]: the object for rank q; returns the objects from every rank, by rank."""
        return self._comm.alltoall(send)

    def allgather(self, obj):
        return self._comm.allgather(obj)

    def gather(self, obj):
        """The objects of every rank, by rank, on rank 0 (None elsewhere)."""
        return self._comm.gather(obj, root=0)

    def bcast(self, obj):
        return self._comm.bcast(obj, root=0)

    # reductions over every rank's value (a number or an array), combined in rank order with
    # numpy, so a floating-point sum is the same on every rank and in every run
    def sum(self, value):
        return _combine(self.allgather(value), np.sum)

    def max(self, value):
        return _combine(self.allgather(value), np.max)

    def offset(self, count):
        """Sum of `count` over the lower ranks (an exclusive prefix sum)."""
        out = self._comm.exscan(count, op=self._mpi.SUM)
        return 0 if out is None else out

    def abort(self, code=1):
        """Stop every rank (a rank that fails stops all ranks; mpiexec reports the code)."""
        self._comm.Abort(code)


def _combine(values, reduce):
    out = reduce(np.stack([np.asarray(v) for v in values]), axis=0)
    return out.item() if out.ndim == 0 else out


_WORLD = []


def world(environ=None):
    """The world Comm when this process runs on more than one MPI rank (MPI is started at the
    first call), else None."""
    if launched_ranks(environ)[0] == 1:
        return None
    if not _WORLD:
        from mpi4py import MPI
        _WORLD.append(Comm(MPI.COMM_WORLD))
    return _WORLD[0]


def started():
    """The world Comm if world() has started MPI in this process, else None."""
    return _WORLD[0] if _WORLD else None


class Slabs:
    """Rank r owns the axis-0 cell layers cuts[r] <= layer < cuts[r + 1] of a grid with
    `n_layers` layers; `halo_layers` layers on each side of a slab are its halo (wrapped on a
    periodic axis 0)."""

    def __init__(self, n_layers, ranks, halo_layers, periodic):
        if ranks > n_layers:
            raise ValueError(f"{ranks} MPI ranks but the domain holds only {n_layers} cell layers along x "
                             f"(axis 0, cells of h); each rank needs at least one: run on at most {n_layers} ranks")
        self.n_layers, self.ranks = int(n_layers), int(ranks)
        self.halo_layers, self.periodic = int(halo_layers), bool(periodic)
        self.set_cuts(np.linspace(0, n_layers, ranks + 1).round().astype(np.int64))

    def set_cuts(self, cuts):
        cuts = np.asarray(cuts, dtype=np.int64)
        assert cuts[0] == 0 and cuts[-1] == self.n_layers and np.all(np.diff(cuts) >= 1), cuts
        self.cuts = cuts
        self.layer_owner = np.repeat(np.arange(self.ranks), np.diff(cuts))
        # needs[q, layer]: rank q holds that layer as halo
        needs = np.zeros((self.ranks, self.n_layers), dtype=np.bool_)
        for q in range(self.ranks):
            lo, hi = int(cuts[q]), int(cuts[q + 1])
            reach = np.arange(lo - self.halo_layers, hi + self.halo_layers)
            if self.periodic:
                reach = reach % self.n_layers
            else:
                reach = reach[(reach >= 0) & (reach < self.n_layers)]
            needs[q, reach] = True
            needs[q, lo:hi] = False
        self.needs = needs

    def balance(self, counts):
        """Cuts that give each rank about the same number of particles, from the particles per
        layer `counts` (every rank keeps at least one layer); returns whether they changed."""
        counts = np.asarray(counts, dtype=np.float64)
        cum = np.concatenate([[0.0], np.cumsum(counts)])
        total, r = cum[-1], self.ranks
        cuts = np.zeros(r + 1, dtype=np.int64)
        cuts[-1] = self.n_layers
        for k in range(1, r):
            # the first layer boundary with at least k/r of the particles below it, leaving one
            # layer for each rank before and after
            c = int(np.searchsorted(cum, total * k / r, side="left")) if total > 0 else \
                round(k * self.n_layers / r)
            cuts[k] = min(max(c, cuts[k - 1] + 1), self.n_layers - (r - k))
        changed = not np.array_equal(cuts, self.cuts)
        if changed:
            self.set_cuts(cuts)
        return changed

    def owner(self, layers):
        return self.layer_owner[layers]
