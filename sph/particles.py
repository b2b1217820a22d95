"""Struct-of-arrays particle sets, one per kind (fluid, boundary, structure).

Every per-particle array is registered by name with its units and a short description; the set
permutes all of them together (re-sort by cell) and hands them to output and checkpoints by name.
Vectors are (N, dim) float64, scalars (N,) float64, ids and block indices int32.
"""
import numpy as np

from sph.jit import serial


@serial
def permute_rows(a, order, done):
    """a[k] <- a[order[k]] for every row k, in place, by following the cycles of the
    permutation (`done`: scratch flags, one byte per row)."""
    n, width = a.shape
    saved = np.empty(width, dtype=a.dtype)
    done[:] = False
    for k0 in range(n):
        if done[k0] or order[k0] == k0:
            done[k0] = True
            continue
        for d in range(width):
            saved[d] = a[k0, d]
        k = k0
        while True:
            done[k] = True
            src = order[k]
            if src == k0:
                for d in range(width):
                    a[k, d] = saved[d]
                break
            for d in range(width):
                a[k, d] = a[src, d]
            k = src


class ArraySpec:
    def __init__(self, name, units, doc, vector=False, dtype=np.float64, trailing=()):
        self.name, self.units, self.doc = name, units, doc
        self.vector, self.dtype = vector, dtype
        self.trailing = tuple(trailing)      # extra per-particle shape, e.g. (slots, 3)


class ParticleSet:
    """A set of particles of one kind.  Arrays are attributes (`ps.x`, `ps.rho`, ...)."""

    def __init__(self, kind, dim, n, specs):
        self.kind, self.dim = kind, dim
        self.specs = {}
        for spec in specs:
            self.add(spec, n)

    def add(self, spec, n=None):
        n = self.n if n is None else n
        shape = (n, self.dim) if spec.vector else (n,) + spec.trailing
        self.specs[spec.name] = spec
        setattr(self, spec.name, np.zeros(shape, dtype=spec.dtype))

    @property
    def n(self):
        return getattr(self, "id").shape[0]

    def arrays(self):
        return {name: getattr(self, name) for name in self.specs}

    def permute(self, order):
        """Reorder every registered array in place by `order` (new[k] = old[order[k]]); no
        copy of any array is made, so re-sorting does not raise the peak memory."""
        done = np.empty(self.n, dtype=np.bool_)
        for name in self.specs:
            a = getattr(self, name)
            permute_rows(a.reshape(a.shape[0], int(np.prod(a.shape[1:]))), order, done)

    def take(self, keep):
        """Keep the rows where the boolean mask `keep` is true, in order, in every array."""
        for name in self.specs:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[keep]))

    def nbytes(self):
        return sum(a.nbytes for a in self.arrays().values())


def _s(name, units, doc, **kw):
    return ArraySpec(name, units, doc, **kw)


FLUID_ARRAYS = [
    _s("id", "-", "particle id, unique over all sets, stable under re-sorting", dtype=np.int32),
    _s("x", "m", "position", vector=True),
    _s("v", "m/s", "velocity", vector=True),
    _s("acc", "m/s^2", "acceleration dv/dt at the current time level", vector=True),
    _s("rhat", "kg/m^d", "SPH density variable ε ρ (eq. 4); d = dimension"),
    _s("drho", "kg/(m^d s)", "rate of change of rhat (eq. 42)"),
    _s("eps", "-", "fluid voidage ε (1 in a fluid-only scene; filled by the coupler)"),
    _s("m", "kg (per unit thickness in 2D)", "mass"),
    _s("p", "Pa", "pressure from the Tait EOS (eq. 46)"),
    _s("rho", "kg/m^d", "fluid density ρ̂/ε"),
    _s("pr", "Pa m^(2d)/kg^2", "p/ρ̂², per step (eq. 43)"),
    _s("vol", "m^d", "particle volume m/ρ̂, per step"),
    _s("ext_acc", "m/s^2", "external acceleration F_ext/m (coupling reactions, eq. 47)", vector=True),
    _s("n_pairs", "-", "neighbours inside the kernel support", dtype=np.int32),
]

BOUNDARY_ARRAYS = [
    _s("id", "-", "particle id", dtype=np.int32),
    _s("x", "m", "position", vector=True),
    _s("v", "m/s", "prescribed wall velocity", vector=True),
    _s("a", "m/s^2", "prescribed wall acceleration", vector=True),
    _s("x0", "m", "position at t = 0 (moving walls follow x0 + displacement(t))", vector=True),
    _s("block", "-", "index of the wall block the particle belongs to", dtype=np.int32),
    _s("m", "kg (per unit thickness in 2D)", "mass ρ0 V (V = Δx^d unless the block gives volumes)"),
    _s("p", "Pa", "extrapolated wall pressure (Adami et al. 2012)"),
    _s("rho", "kg/m^d", "density from p by the inverse EOS"),
    _s("pr", "Pa m^(2d)/kg^2", "p/ρ², per step"),
    _s("vfluid", "m/s", "Shepard-smoothed fluid velocity at the wall particle", vector=True),
    _s("vslip", "m/s", "no-slip velocity 2 v - vfluid used by the viscous term", vector=True),
    _s("wsum", "1/m^d", "Σ_f W_wf, zero for a wall particle out of reach of fluid"),
]


# the particles of external ("structure") wall blocks, whose x, v, a the DEM sets each step
# (PAPER.md §4 structure–fluid); one row per external wall particle, in block order.  They are
# never re-sorted (wall particles are not), so `wall` stays valid for the whole run.
STRUCTURE_ARRAYS = [
    _s("id", "-", "particle id of the wall particle", dtype=np.int32),
    _s("wall", "-", "index of the particle in the boundary set", dtype=np.int64),
    _s("radius", "m", "radius of the 'fluid inside the structure' test (0: no test)"),
    _s("force", "N (per unit thickness in 2D)", "force of the fluid on the particle, -Σ_i m_i a_(i<-w)",
       vector=True),
    _s("n_inside", "-", "fluid particles closer than `radius`", dtype=np.int32),
]


def fluid_set(dim, n):
    ps = ParticleSet("fluid", dim, n, FLUID_ARRAYS)
    ps.eps[:] = 1.0
    return ps


def boundary_set(dim, n):
    return ParticleSet("boundary", dim, n, BOUNDARY_ARRAYS)


def structure_set(dim, n):
    return ParticleSet("structure", dim, n, STRUCTURE_ARRAYS)
