"""The DEM adapter contract: what the coupler may ask of any DEM engine (reference, LIGGGHTS,
YADE, the scripted fake).  Plain numpy arrays keyed by particle id — engines reorder their own
arrays, so every array handed across carries or follows `ids`.

Units are SI throughout; in 2D a particle is a disc of unit thickness (PFC2D), so masses are
per metre of thickness [kg/m], forces [N/m], moments of inertia [kg m²/m].  Angular quantities
have one component in 2D (about z) and three in 3D.

Time levels (leapfrog, as PFC): `state()` gives positions at t^n and velocities at t^{n-1/2}
(the last half step), which is what the coupler reads before it computes fluid forces for the
step t^n -> t^{n+1}.

Prescribed walls (a lifted gate, a moving plate) are part of what `initialize` builds, motion
included, and every engine moves them to each sub-step's time inside `advance`: a wall placed
by the coupler once per coupling step would be at the wrong place on every sub-step but the last.
So the contract has no `move_walls(t)` (DESIGN.md lists one; nothing could call it correctly).
"""
import abc
from dataclasses import dataclass, field

import numpy as np

# particle kinds
FREE = 0          # a free solid particle (sediment, debris)
STRUCTURE = 1     # a particle of a bonded structure

# bond failure modes (break log)
TENSION = 1
SHEAR = 2
MODE_NAMES = {TENSION: "tension", SHEAR: "shear"}

# contact stiffness of two unbonded structure particles (dem_structures[].unbonded_contact):
# 'material' = the material's whole pair stiffness, 'bond_share' = the paper's 1% contact share
UNBONDED_CONTACTS = ("material", "bond_share")


class DEMInputError(ValueError):
    """Bad DEM input: the message names the scene key (or argument), the value and what is
    allowed."""


class EngineError(RuntimeError):
    """A DEM engine failed (bad command, lost particles, crash): `diagnosis` holds the engine,
    its own message and the command it was running; the run stops like an unstable one, keeping
    what it has written."""

    def __init__(self, message, diagnosis):
        super().__init__(message)
        self.diagnosis = diagnosis


class CapabilityError(ValueError):
    """A scene needs something the chosen engine cannot do (named, with the engines that can)."""


@dataclass
class Capabilities:
    """What an engine can do; a scene that needs more fails at load time."""
    supports_2d_discs: bool = False        # true discs of unit thickness (not plane-constrained spheres)
    supports_3d_spheres: bool = False
    supports_bonds: bool = False           # breakable parallel bonds
    supports_moving_walls: bool = False
    supports_implicit_drag: bool = False   # re-evaluates β (u_f - v) at every sub-step
    supports_checkpoint: bool = False
    supports_mpi: bool = False
    clips_normal_force: bool = False       # the normal force is never attractive, whatever dem.attractive_normal_force says


@dataclass
class DEMState:
    """Snapshot of the particles (arrays aligned with `id`)."""
    id: np.ndarray           # (N,) int32
    x: np.ndarray            # (N, dim) m
    v: np.ndarray            # (N, dim) m/s
    omega: np.ndarray        # (N, 1 | 3) rad/s
    radius: np.ndarray       # (N,) m
    mass: np.ndarray         # (N,) kg (per m in 2D)
    kind: np.ndarray         # (N,) int8: FREE or STRUCTURE
    bonds: np.ndarray = None     # (N,) int32 intact bonds per particle (None without bonds)
    breaks: list = field(default_factory=list)   # bond breaks since the last state() call
    force: np.ndarray = None     # (N, dim) N: contact + bond force of the last evaluation (optional)
    bond_pairs: np.ndarray = None    # (M, 2) int32 ids of the intact bonds, each once (optional)
    bond_sigma: np.ndarray = None    # (M,) Pa normal stress of each intact bond, tension positive
    bond_tau: np.ndarray = None      # (M,) Pa shear stress of each intact bond
    inertia: np.ndarray = None       # (N,) kg m² moment of inertia (per m in 2D; optional)


@dataclass
class FluidCoupling:
    """What the fluid hands to the DEM for one coupling step, per particle (aligned with `id`).
    force [N] is applied as is (buoyancy, pressure/structure forces, lubrication); the drag is
    β (u_fluid - v) [N] with β [N s/m] so an engine can re-evaluate it at each sub-step."""
    id: np.ndarray
    force: np.ndarray        # (N, dim)
    torque: np.ndarray       # (N, 1 | 3)
    beta: np.ndarray         # (N,) drag coefficient
    u_fluid: np.ndarray      # (N, dim)


@dataclass
class BondBreak:
    """One broken bond: when, which pair (ids), how, and the stresses at failure [Pa]."""
    time: float
    id_a: int
    id_b: int
    mode: int                # TENSION or SHEAR
    sigma: float             # normal stress, tension positive
    tau: float               # shear stress


class DEMAdapter(abc.ABC):
    """Protocol of a DEM engine (DESIGN.md, 'The DEM adapter contract')."""

    name = "abstract"
    capabilities = Capabilities()

    @abc.abstractmethod
    def initialize(self, scene_dem, comm=None):
        """Build particles, walls (with their prescribed motion) and bonds from the scene's `dem`
        section."""

    @abc.abstractmethod
    def critical_dt(self):
        """The engine's stable step [s] from stiffness and mass."""

    @abc.abstractmethod
    def state(self):
        """DEMState at the current time (breaks since the last call)."""

    def kinematics(self):
        """A DEMState with at least id, x, v and mass now: what the coupling reads at every step.
        Default: state().  An engine may return a lighter one (the other fields None) that leaves
        its bond breaks for the next state() call (each break carries its time)."""
        return self.state()

    @abc.abstractmethod
    def apply_fluid_coupling(self, coupling):
        """Set the fluid forces for the next advance() (FluidCoupling)."""

    @abc.abstractmethod
    def advance(self, dt, n_sub):
        """Run n_sub sub-steps of dt / n_sub; return (ids, impulse [N s]) the particles actually
        received from the fluid over dt (what the fluid must lose)."""

    def advance_steps(self, h, n):
        """n steps of h [s] with no fluid (a DEM-only run's batch between outputs).  An engine
        behind a process or library boundary runs them in one call; this default makes n calls
        of advance(h, 1) and counts them in `steps_done`, so a failure says which step it hit."""
        self.steps_done = 0
        for _ in range(n):
            self.advance(h, 1)
            self.steps_done += 1

    @abc.abstractmethod
    def checkpoint(self):
        """Full engine state as a dict of arrays and scalars (contact histories, bonds), keyed by
        the engine's own names (the run stores them under 'dem/')."""

    @abc.abstractmethod
    def restore(self, data):
        """Continue from a checkpoint() dict exactly as the checkpointed run would have."""

    def worst_overlap(self):
        """(largest overlap / smaller radius, id_a, id_b) over the touching pairs now, or None if
        the engine cannot say (the run's overlap check, dem.overlap_limit, is then skipped)."""
        return None

    def finalize(self):
        """Release the engine (nothing to do for in-process engines); called once when a run ends,
        however it ends."""


def require(capabilities, needed, engine, known_engines):
    """Raise CapabilityError naming each capability in `needed` the engine lacks and the engines
    (name -> Capabilities) that have it."""
    missing = [c for c in needed if not getattr(capabilities, c)]
    if missing:
        have = {c: sorted(n for n, caps in known_engines.items() if getattr(caps, c)) for c in missing}
        detail = "; ".join(f"{c} (available in: {', '.join(have[c]) or 'none'})" for c in missing)
        raise CapabilityError(f"scene key 'dem.engine': engine '{engine}' lacks {detail}.")
