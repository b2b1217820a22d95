"""Prescribed motion of boundary-particle blocks, chosen by name.

Each motion gives the displacement d(t) [m], velocity v(t) [m/s] and acceleration a(t) [m/s²] of
a rigid wall block; the block's particles sit at x0 + d(t).  Registry: `fixed`, `linear` (constant
velocity between `start` and `stop`: a gate lifted at 0.68 m/s), `sinusoidal` (a wave paddle).
"""
import math

import numpy as np


class Fixed:
    def __init__(self, dim):
        self.dim = dim

    def displacement(self, t):
        return np.zeros(self.dim)

    def velocity(self, t):
        return np.zeros(self.dim)

    def acceleration(self, t):
        return np.zeros(self.dim)


class Linear(Fixed):
    """Constant velocity `velocity` [m/s] for start <= t < stop [s]; at rest otherwise."""

    def __init__(self, dim, velocity, start=0.0, stop=math.inf):
        super().__init__(dim)
        self.u = np.asarray(velocity, float)
        self.start, self.stop = float(start), float(stop)

    def displacement(self, t):
        return self.u * (min(max(t, self.start), self.stop) - self.start)

    def velocity(self, t):
        return self.u.copy() if self.start <= t < self.stop else np.zeros(self.dim)


class Sinusoidal(Fixed):
    """d(t) = amplitude sin(2π f (t - start)) for t >= start [m]."""

    def __init__(self, dim, amplitude, frequency, start=0.0):
        super().__init__(dim)
        self.amp = np.asarray(amplitude, float)
        self.omega = 2.0 * math.pi * float(frequency)
        self.start = float(start)

    def displacement(self, t):
        s = max(t - self.start, 0.0)
        return self.amp * math.sin(self.omega * s)

    def velocity(self, t):
        if t < self.start:
            return np.zeros(self.dim)
        return self.amp * self.omega * math.cos(self.omega * (t - self.start))

    def acceleration(self, t):
        if t < self.start:
            return np.zeros(self.dim)
        return -self.amp * self.omega**2 * math.sin(self.omega * (t - self.start))


MOTIONS = {"fixed": Fixed, "linear": Linear, "sinusoidal": Sinusoidal}


def make_motion(dim, spec):
    """Build a motion from {'type': name, ...params}; unknown names list the valid ones."""
    spec = dict(spec or {"type": "fixed"})
    name = spec.pop("type", "fixed")
    if name not in MOTIONS:
        raise ValueError(f"unknown motion type {name!r}; valid: {sorted(MOTIONS)}")
    return MOTIONS[name](dim, **spec)
