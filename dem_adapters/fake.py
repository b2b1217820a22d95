"""A scripted DEM backend for coupler tests: particles move with prescribed velocities (no
contacts), the fluid coupling is applied exactly, and every call is recorded.  It implements the
whole contract, so the coupler can be tested without any engine's numerics in the way.

It is not in the engine registry: a test registers it (`register()`) to show that a new engine is
one module plus one registry entry, and runs a scene with `dem: {engine: fake}`.  From a scene it
takes the dem_particles blocks (positions, radius, density, initial velocity) and gravity; it has
no contacts and no walls, so its particles must stay clear of both.
"""
import math

import numpy as np

from dem_adapters.base import FREE, Capabilities, DEMAdapter, DEMState


class FakeDEM(DEMAdapter):
    """Particles given as arrays; `velocity(t, x)` (optional) prescribes their motion, otherwise
    they respond to the fluid force and drag as free point masses (v += dt (F + β(u - v))/m)."""

    name = "fake"
    capabilities = Capabilities(supports_2d_discs=True, supports_3d_spheres=True, supports_implicit_drag=True,
                                supports_checkpoint=True)      # no contacts, no walls, no bonds

    def __init__(self, x=None, radius=None, mass=None, velocity=None, dt_crit=1e-3, gravity=None):
        self.gravity = None if gravity is None else np.asarray(gravity, float)
        self.calls = []
        self.coupling = None
        if x is not None:
            self._set_particles(x, radius, mass, velocity, dt_crit)

    def _set_particles(self, x, radius, mass, velocity=None, dt_crit=1e-3, v0=None):
        self.x = np.array(x, float)
        n, dim = self.x.shape
        self.dim = dim
        self.ids = np.arange(n, dtype=np.int32)
        self.v = np.zeros_like(self.x)
        self.omega = np.zeros((n, 1 if dim == 2 else 3))
        self.radius = np.broadcast_to(np.asarray(radius, float), (n,)).copy()
        self.mass = np.broadcast_to(np.asarray(mass, float), (n,)).copy()
        self.velocity = velocity
        self.dt_crit = dt_crit
        self.t = 0.0
        if v0 is not None:
            self.v[:] = v0

    def initialize(self, scene_dem, comm=None):
        """From a scene's DEM section (coupler/dem_scene.build_dem_section): its particle blocks
        and gravity; bonded blocks, walls with a motion, constraints and loads are refused (the
        registry's capabilities say so first)."""
        self.calls.append(("initialize",))
        if scene_dem is None:
            return
        dim = int(scene_dem["dim"])
        xs, rs, ms, vs = [], [], [], []
        for blk in scene_dem.get("particles", []):
            x = np.asarray(blk["x"], float)
            vol = math.pi * blk["radius"] ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * blk["radius"] ** 3
            xs.append(x)
            rs.append(np.full(x.shape[0], blk["radius"]))
            ms.append(np.full(x.shape[0], blk["density"] * vol))
            vs.append(np.zeros_like(x) if blk.get("v") is None else np.broadcast_to(blk["v"], x.shape))
        g = scene_dem.get("gravity")
        self.gravity = None if g is None else np.asarray(g, float)
        # a stable step of a point mass with no contacts is unbounded: one well below any SPH step
        self._set_particles(np.concatenate(xs), np.concatenate(rs), np.concatenate(ms), dt_crit=1e-3,
                            v0=np.concatenate(vs))

    def critical_dt(self):
        return self.dt_crit

    def state(self):
        return DEMState(self.ids.copy(), self.x.copy(), self.v.copy(), self.omega.copy(), self.radius.copy(),
                        self.mass.copy(), np.full(self.ids.size, FREE, dtype=np.int8))

    def apply_fluid_coupling(self, coupling):
        order = np.argsort(coupling.id)
        self.coupling = coupling
        self._f = coupling.force[order]
        self._beta = coupling.beta[order]
        self._u = coupling.u_fluid[order]
        self.calls.append(("apply_fluid_coupling", coupling.id.size))

    def advance(self, dt, n_sub):
        h = dt / n_sub
        impulse = np.zeros_like(self.x)
        for _ in range(n_sub):
            if self.velocity is not None:
                self.v = np.asarray(self.velocity(self.t, self.x), float)
            elif self.coupling is not None:
                # implicit drag, as the reference engine does
                m = self.mass[:, None]
                weight = m * self.gravity if self.gravity is not None else 0.0
                self.v = (self.v + h * (self._f + weight + self._beta[:, None] * self._u) / m) / \
                    (1 + h * self._beta[:, None] / m)
            elif self.gravity is not None:
                self.v = self.v + h * self.gravity
            if self.coupling is not None:
                impulse += h * (self._f + self._beta[:, None] * (self._u - self.v))
            self.x += h * self.v
            self.t += h
        self.calls.append(("advance", dt, n_sub))
        return self.ids.copy(), impulse

    def checkpoint(self):
        return {"x": self.x.copy(), "v": self.v.copy(), "t": self.t}

    def restore(self, data):
        self.x, self.v, self.t = np.array(data["x"]), np.array(data["v"]), float(data["t"])


def register():
    """Put the fake engine in the registry (tests; `dem: {engine: fake}` then loads and runs)."""
    from dem_adapters import registry
    return registry.register("fake", "dem_adapters.fake:FakeDEM",
                             "scripted test engine: point masses under gravity and the fluid forces, no contacts")
