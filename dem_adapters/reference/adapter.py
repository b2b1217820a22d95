"""The reference engine behind the adapter contract (dem_adapters/base.py).

`initialize(section)` takes a plain dict (the resolved scene's `dem` section):

    dim, domain: {min, max}, gravity (m/s², list), local_damping (0..1),
    particles: [{x: (N, dim), radius, density, kn, ks, mu, beta_n, beta_s, v?, fixed?}],
    bonded_blocks: [{min, max, radius, density, youngs_modulus, poisson, tensile_strength,
                     shear_strength, friction?}],
    walls: [{name, centre, axis, half_length, axis2?, half_length2?, friction?, motion?}]

Fluid coupling arrives keyed by particle id and is applied at every sub-step, the drag
implicitly (`supports_implicit_drag`).
"""
import math

import numpy as np

from dem_adapters.base import Capabilities, DEMAdapter, DEMInputError, DEMState
from dem_adapters.reference.engine import ReferenceDEM
from dem_adapters.reference.packing import build_bonded_block_2d


class ReferenceAdapter(DEMAdapter):
    name = "reference"
    capabilities = Capabilities(supports_2d_discs=True, supports_3d_spheres=True, supports_bonds=True,
                                supports_moving_walls=True, supports_implicit_drag=True,
                                supports_checkpoint=True)

    def initialize(self, section, comm=None):
        dim = int(section["dim"])
        dom = section["domain"]
        self.dem = ReferenceDEM(dim, dom["min"], dom["max"], section.get("gravity"),
                                local_damping=section.get("local_damping", 0.0))
        for blk in section.get("particles", []):
            self.dem.add_particles(blk["x"], blk["radius"], blk["density"], blk["kn"], blk["ks"], blk["mu"],
                                   blk.get("beta_n", 0.0), blk.get("beta_s", 0.0), v=blk.get("v"),
                                   fixed=blk.get("fixed"))
        for k, blk in enumerate(section.get("bonded_blocks", [])):
            if dim != 2:
                raise DEMInputError(f"scene key 'dem.bonded_blocks[{k}]': bonded blocks are 2D only so far "
                                    "(no 3D close-packed generator yet); allowed in scenes with dim: 2.")
            build_bonded_block_2d(self.dem, blk["min"], blk["max"], blk["radius"], blk["density"],
                                  blk["youngs_modulus"], blk["poisson"], blk["tensile_strength"],
                                  blk["shear_strength"], blk.get("friction", 0.5), key=f"dem.bonded_blocks[{k}]")
        for w in section.get("walls", []):
            self.dem.walls.add(w["name"], w["centre"], w["axis"], w.get("half_length", math.inf), w.get("axis2"),
                               w.get("half_length2", 0.0), w.get("friction", math.inf), w.get("motion"))

    def critical_dt(self):
        return self.dem.critical_dt()

    def state(self):
        p = self.dem.p
        rot = p.w[:, 2:3] if self.dem.dim == 2 else p.w
        bonds = (p.b_partner >= 0).sum(axis=1).astype(np.int32)
        return DEMState(p.id.copy(), p.x.copy(), p.v.copy(), rot.copy(), p.radius.copy(), p.mass.copy(),
                        p.kind.copy(), bonds, self.dem.take_breaks())

    def apply_fluid_coupling(self, c):
        p = self.dem.p
        rows = self.dem.index(c.id)
        p.f_fluid[:] = 0.0
        p.beta[:] = 0.0
        p.u_fluid[:] = 0.0
        p.f_fluid[rows] = c.force
        p.beta[rows] = c.beta
        p.u_fluid[rows] = c.u_fluid
        # c.torque is not applied: the paper's fluid forces act at the particle centre

    def advance(self, dt, n_sub):
        p = self.dem.p
        p.impulse[:] = 0.0
        h = dt / n_sub
        for _ in range(n_sub):
            self.dem.step(h)
        return p.id.copy(), p.impulse.copy()

    def move_walls(self, t):
        self.dem.walls.place(t)

    def checkpoint(self):
        data = {f"dem/{k}": v.copy() for k, v in self.dem.p.arrays().items()}
        data.update({"dem/t": self.dem.t, "dem/step_count": self.dem.step_count,
                     "dem/wall_o": self.dem.walls.o.copy(), "dem/wall_v": self.dem.walls.v.copy()})
        return data

    def restore(self, data):
        d = self.dem
        for name in d.p.specs:
            setattr(d.p, name, np.array(data[f"dem/{name}"]))
        d.t, d.step_count = float(data["dem/t"]), int(data["dem/step_count"])
        d._prepare_after_restore()
