"""The reference engine behind the adapter contract (dem_adapters/base.py).

`initialize(section)` takes a plain dict (coupler/dem_scene.build_dem_section):

    dim, domain: {min, max}, gravity (m/s², list), local_damping (0..1), resort_every,
    attractive_normal_force (bool, default True),
    particles: [{x: (N, dim), radius, density, kn, ks, mu, beta_n, beta_s, v?, fixed?}],
    bonded_blocks: [{min, max, radius, density, youngs_modulus, poisson, tensile_strength,
                     shear_strength, friction?, beta_n?, beta_s?, key?}],
    walls: [{name, centre, axis, half_length, axis2?, half_length2?, friction?, motion?}],
    constraints: [{name, min, max, fix: subset of x y z spin, velocity?}]   (box of centres),
    loads: [{name, min, max, force (total), start, ramp}]                   (shared equally)
    time_end: the run's end time [s] (engines that must size their box for moving walls)

Fluid coupling arrives keyed by particle id and is applied at every sub-step, the drag
implicitly (`supports_implicit_drag`).
"""
import contextlib
import math

import numba
import numpy as np

from dem_adapters import lattice
from dem_adapters.base import Capabilities, DEMAdapter, DEMInputError, DEMState
from dem_adapters.blocks import constraint_holds
from dem_adapters.reference import packing
from dem_adapters.reference.engine import FIX_SPIN, ReferenceDEM

PARTICLES_PER_THREAD = 2000     # advance(): fewer particles per thread than this, fewer threads


class ReferenceAdapter(DEMAdapter):
    name = "reference"
    capabilities = Capabilities(supports_2d_discs=True, supports_3d_spheres=True, supports_bonds=True,
                                supports_moving_walls=True, supports_implicit_drag=True,
                                supports_checkpoint=True)
    loads, _loads_spec = (), ()          # prescribed loads (initialize fills them from the section)

    def initialize(self, section, comm=None):
        dim = int(section["dim"])
        dom = section["domain"]
        self.dem = ReferenceDEM(dim, dom["min"], dom["max"], section.get("gravity"),
                                local_damping=section.get("local_damping", 0.0),
                                resort_every=section.get("resort_every", 100),
                                attractive_normal_force=section.get("attractive_normal_force", True))
        for blk in section.get("particles", []):
            self.dem.add_particles(blk["x"], blk["radius"], blk["density"], blk["kn"], blk["ks"], blk["mu"],
                                   blk.get("beta_n", 0.0), blk.get("beta_s", 0.0), v=blk.get("v"),
                                   fixed=blk.get("fixed"))
        for k, blk in enumerate(section.get("bonded_blocks", [])):
            key = blk.get("key", f"dem.bonded_blocks[{k}]")
            build = packing.build_bonded_block_2d if dim == 2 else getattr(packing, "build_bonded_block_3d", None)
            if build is None:
                raise DEMInputError(f"scene key '{key}': bonded structures are 2D only in this version (no 3D "
                                    "close-packed generator yet); allowed in scenes with dim: 2.")
            build(self.dem, blk["min"], blk["max"], blk["radius"], blk["density"], blk["youngs_modulus"],
                  blk["poisson"], blk["tensile_strength"], blk["shear_strength"], blk.get("friction", 0.5),
                  blk.get("beta_n", 0.0), blk.get("beta_s", 0.0), key=key,
                  unbonded_contact=blk.get("unbonded_contact", "material"))
        for w in section.get("walls", []):
            self.dem.walls.add(w["name"], w["centre"], w["axis"], w.get("half_length", math.inf), w.get("axis2"),
                               w.get("half_length2", 0.0), w.get("friction", math.inf), w.get("motion"))
        self._apply_constraints(section.get("constraints", []))
        self.loads = [self._members(ld) for ld in section.get("loads", [])]
        self._loads_spec = section.get("loads", [])

    def _members(self, block):
        p = self.dem.p
        return p.id[lattice.in_box(p.x, block["min"], block["max"])].copy()

    def _apply_constraints(self, constraints):
        """Hold the listed velocity components (at the prescribed value) and/or the spin of the
        particles whose centre lies in each constraint box (dem_adapters/blocks.constraint_holds)."""
        p = self.dem.p
        bits, vel = constraint_holds(constraints, p.x)
        p.fixed[:] |= bits
        given = ~np.isnan(vel)
        p.v[given] = vel[given]
        p.w[(bits & FIX_SPIN) != 0] = 0.0

    def _place_loads(self, t):
        """Prescribed loads at time t: the total force shared equally, ramped linearly from 0."""
        if not self.loads:
            return
        p = self.dem.p
        p.f_applied[:] = 0.0
        for ids, spec in zip(self.loads, self._loads_spec):
            if t < spec["start"]:
                continue
            ramp = spec.get("ramp", 0.0)
            scale = 1.0 if ramp <= 0.0 else min(1.0, (t - spec["start"]) / ramp)
            p.f_applied[self.dem.index(ids)] += scale * np.asarray(spec["force"], float) / ids.size
    def critical_dt(self):
        return self.dem.critical_dt()

    def state(self):
        p = self.dem.p
        rot = p.w[:, 2:3] if self.dem.dim == 2 else p.w
        if p.n and getattr(self.dem, "_bonded", True) and (p.b_partner >= 0).any():
            bonded = p.b_partner >= 0
            bonds = bonded.sum(axis=1).astype(np.int32)
            i, b = np.nonzero(bonded & (p.id[:, None] < p.b_partner))
            pairs = np.stack([p.id[i], p.b_partner[i, b]], axis=1).astype(np.int32)
            sigma, tau = p.b_sigma[i, b], p.b_tau[i, b]     # fancy indexing: already copies
        else:                                   # no intact bond: the same (empty) answer, cheaper
            bonds = np.zeros(p.n, dtype=np.int32)
            pairs = np.zeros((0, 2), dtype=np.int32)
            sigma, tau = np.zeros(0), np.zeros(0)
        return DEMState(p.id.copy(), p.x.copy(), p.v.copy(), rot.copy(), p.radius.copy(), p.mass.copy(),
                        p.kind.copy(), bonds, self.dem.take_breaks(), force=p.force.copy(), bond_pairs=pairs,
                        bond_sigma=sigma, bond_tau=tau, inertia=p.inertia.copy())

    def kinematics(self):
        """id, x, v, mass now (the rest None; bond breaks stay for state()): the coupling's
        per-step read without state()'s bond listing (0.14 ms per call on the FPSI case)."""
        p = self.dem.p
        return DEMState(p.id.copy(), p.x.copy(), p.v.copy(), None, None, p.mass.copy(), None)

    def worst_overlap(self):
        """(largest overlap / smaller radius, id_a, id_b) over the particle pairs now."""
        if not self.dem._ready:
            self.dem._prepare()
        ratio, i, j = self.dem.worst_overlap()
        p = self.dem.p
        return ratio, int(p.id[i]) if i >= 0 else -1, int(p.id[j]) if j >= 0 else -1

    def apply_fluid_coupling(self, c):
        p = self.dem.p
        rows = self.dem.index(c.id)
        if rows.size != p.n:                    # ids are unique: with all n of them every row is written
            p.f_fluid[:] = 0.0
            p.beta[:] = 0.0
            p.u_fluid[:] = 0.0
        p.f_fluid[rows] = c.force
        p.beta[rows] = c.beta
        p.u_fluid[rows] = c.u_fluid
        # c.torque is not applied: the paper's fluid forces act at the particle centre

    @contextlib.contextmanager
    def _threads_for_size(self):
        """Within the block the engine runs on fewer threads for small particle counts (one per
        PARTICLES_PER_THREAD): a parallel region over a few hundred particles costs more than it
        saves, and on a busy host each launch waits for a core (measured on the two-phase dam
        break, 180 discs, 2 threads on a loaded 2-core machine: 450 us per sub-step vs 70 us on
        one).  The loops' sums are taken in a fixed order, so results do not depend on it."""
        threads = numba.get_num_threads()
        use = max(1, min(threads, self.dem.p.n // PARTICLES_PER_THREAD))
        if use != threads:
            numba.set_num_threads(use)
        self.dem.threads = use                  # the steps need not ask numba again
        try:
            yield
        finally:
            self.dem.threads = None
            if use != threads:
                numba.set_num_threads(threads)

    def advance(self, dt, n_sub):
        """n_sub leapfrog sub-steps of dt / n_sub; returns (ids, impulse from the fluid)
        (_threads_for_size)."""
        p = self.dem.p
        p.impulse[:] = 0.0
        h = dt / n_sub
        with self._threads_for_size():
            if self.loads:
                for _ in range(n_sub):
                    self._place_loads(self.dem.t)
                    self.dem.step(h)
            else:
                self.dem.advance(h, n_sub)
        return p.id.copy(), p.impulse.copy()

    def advance_steps(self, h, n):
        """n steps of h [s] with no fluid (a DEM-only run's batch) in one call of the engine's
        compiled step loop (engine.advance), not n calls of advance(h, 1): the same steps to the
        last bit (no fluid force, so no impulse to collect), without ~30 µs of Python and thread
        selection per step (measured on the 33-disc dry collapse: 51 µs per step against 21 µs in
        the compiled loop).  Prescribed loads are placed at the start of every step while one of
        them is still ramping or yet to start, and once after that (they are constant from then on).
        `steps_done` counts the completed steps, also when one fails: a critical-step refusal
        (DEMInputError) comes before its step begins, any other failure inside its step."""
        d = self.dem
        first = d.step_count
        self.steps_done = 0
        d.p.impulse[:] = 0.0
        try:
            with self._threads_for_size():
                done = 0
                if self.loads:
                    constant_from = max(spec["start"] + max(spec.get("ramp", 0.0), 0.0) for spec in self._loads_spec)
                    while done < n and d.t < constant_from:
                        self._place_loads(d.t)
                        d.step(h)
                        done += 1
                    if done < n:
                        self._place_loads(d.t)
                if done < n:
                    d.advance(h, n - done)
        except DEMInputError:
            self.steps_done = d.step_count - first
            raise
        except Exception:
            self.steps_done = max(0, d.step_count - first - 1)
            raise
        self.steps_done = n

    def checkpoint(self):
        data = {k: v.copy() for k, v in self.dem.p.arrays().items()}
        data.update({"t": self.dem.t, "step_count": self.dem.step_count,
                     "wall_o": self.dem.walls.o.copy(), "wall_v": self.dem.walls.v.copy()})
        return data

    def restore(self, data):
        d = self.dem
        for name in d.p.specs:
            setattr(d.p, name, np.array(data[name]))
        d.t, d.step_count = float(data["t"]), int(data["step_count"])
        d._prepare_after_restore()
