"""A scripted DEM backend for coupler tests: particles move with prescribed velocities (no
contacts), the fluid coupling is applied exactly, and every call is recorded.  It implements the
whole contract, so the coupler can be tested without any engine's numerics in the way."""
import numpy as np

from dem_adapters.base import FREE, Capabilities, DEMAdapter, DEMState


class FakeDEM(DEMAdapter):
    """Particles given as arrays; `velocity(t, x)` (optional) prescribes their motion, otherwise
    they respond to the fluid force and drag as free point masses (v += dt (F + β(u - v))/m)."""

    name = "fake"
    capabilities = Capabilities(supports_2d_discs=True, supports_3d_spheres=True, supports_moving_walls=True,
                                supports_implicit_drag=True, supports_checkpoint=True)

    def __init__(self, x, radius, mass, velocity=None, dt_crit=1e-3):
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
        self.calls = []
        self.coupling = None

    def initialize(self, scene_dem, comm=None):
        self.calls.append(("initialize",))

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
                self.v = (self.v + h * (self._f + self._beta[:, None] * self._u) / m) / (1 + h * self._beta[:, None] / m)
            if self.coupling is not None:
                impulse += h * (self._f + self._beta[:, None] * (self._u - self.v))
            self.x += h * self.v
            self.t += h
        self.calls.append(("advance", dt, n_sub))
        return self.ids.copy(), impulse

    def move_walls(self, t):
        self.calls.append(("move_walls", t))

    def checkpoint(self):
        return {"x": self.x.copy(), "v": self.v.copy(), "t": self.t}

    def restore(self, data):
        self.x, self.v, self.t = np.array(data["x"]), np.array(data["v"]), float(data["t"])
