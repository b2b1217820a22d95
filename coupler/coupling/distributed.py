"""The coupling step of a distributed run (sph/distributed.py): the DEM replicated on every rank.

Every rank holds the whole DEM (the same engine state, advanced with the same inputs, so the same
numbers) and its slab of the fluid with a halo at least as wide as the coupling's kernel support.
Per step (coupler/coupling/step.py, points 1-7), on every rank:

- the halo is built anew from the owned fluid (velocities were kicked and particles excluded
  since the SPH step built it);
- the solid–fluid pairs (on a coupling grid of its own, h_c != h, ordered by key within each
  cell: _fluid_cells), the voidage at the fluid (a sum over solids, every rank has them all)
  and the impulse spread back onto the fluid (the same) are the serial ones for every owned
  particle;
- the sums at a solid (its wet fraction, voidage, fluid velocity, pressure gradient) and the
  fluid's force on a structure particle (DistributedSolver.external_force) need all the fluid
  around it: the rank owning the solid's cell layer has it (its slab and halo), and every rank
  takes that rank's numbers (DistributedSolver.from_owners);
- so every rank hands its DEM the serial run's forces, and the DEM steps as in the serial run:
  the same breaks at the same steps.
The momentum bookkeeping sums the fluid's share over the owned particles of every rank (the
fluid's side of the balance is then summed in another order than the serial run's: equal to
round-off, not to the bit).  Exact and simple while the solids are few next to the fluid; a DEM
distributed with its particles is the next step for DEM parts too large for one rank.
"""
import numpy as np

from coupler.coupling.interpolation import apply_velocity_change
from coupler.coupling.step import CouplingStep
from dem_adapters.base import DEMInputError, EngineError
from sph.distributed import collective
from sph.stability import InstabilityError


class DistributedCouplingStep(CouplingStep):
    """CouplingStep on every rank of a distributed run; the solver is a DistributedSolver."""

    collective_target = "coupling"

    def __init__(self, scene, solver, adapter, dem_dt, structure_block=None, h_c=None):
        super().__init__(scene, solver, adapter, dem_dt, structure_block, h_c)
        self.comm = solver.comm
        # the replicated DEM fails alike on every rank
        self.comm.consistent_errors = (InstabilityError, EngineError, DEMInputError, RuntimeError)
        solver.targets["coupling"] = self

    def _fluid_cells(self):
        """The fluid on the coupling's own grid (h_c != h), ordered by key within each cell.  Its
        cells are not the slabs' layers: one cell can hold owned and halo particles, which the
        local arrays keep apart (owned rows first), so the serial order is restored by key."""
        if not self.own_fluid_cells:
            return self.solver.cell_f
        f, cells = self.solver.fluid, self.cell_fc
        cells.update(f.x)
        by_key = np.argsort(f.key, kind="stable")
        cells.order = by_key[np.argsort(cells.cell[by_key], kind="stable")].astype(np.int32)
        return cells

    def _solid_owner(self, xs):
        return self.solver.slabs.owner(self.solver._layers(xs))

    @collective
    def start(self):
        super().start()

    @collective
    def restore(self, arrays, scalars, dem_arrays=None, dem_dt=None):
        """The coupling's state, and on the ranks other than 0 the DEM engine's (rank 0's DEM part
        restored its own engine before)."""
        if self.comm.rank != 0 and dem_arrays is not None:
            self.dem.restore(dem_arrays)
        if dem_dt is not None:
            self.dem_dt = dem_dt
        super().restore(arrays, scalars)

    @collective
    def advance(self, dt):
        self.solver.rebuild_halo()
        super().advance(dt)

    # the hooks of CouplingStep.advance that need the fluid of other ranks
    def sampled_at_solids(self, xs):
        """Rank-owned rows of the sums at the solids, on every rank."""
        self.wet, self.eps_s, self.u_s, self.gradp = self.solver.from_owners(
            self._solid_owner(xs), [self.wet, self.eps_s, self.u_s, self.gradp])

    def velocity_change(self, f, dv, j_free):
        """v += dv on the owned fluid; the fluid's share of the balance summed over every rank."""
        n = self.solver.n_owned
        to_dem, from_fluid = np.zeros(self.dim), np.zeros(self.dim)
        apply_velocity_change(f.v[:n], dv[:n], f.m[:n], j_free, to_dem, from_fluid)
        from_fluid = np.asarray(self.comm.sum(from_fluid))
        self.momentum_to_dem += to_dem
        self.momentum_from_fluid += from_fluid
        scale = float(np.abs(j_free).sum())
        return float(np.abs(to_dem + from_fluid).max()) / scale if scale > 0.0 else 0.0
