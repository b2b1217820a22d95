"""SPH smoothing kernels W(r, h) with support radius 2h.

Each kernel is a pair of shape functions of q = r/h: f(q) and f'(q) = df/dq, so that

    W(r, h)   = alpha_d / h^d       f(q)
    ∇_i W_ij  = alpha_d / h^(d+1)   f'(q) (x_i - x_j) / r  =  alpha_d / h^(d+2) [f'(q)/q] (x_i - x_j)

`alpha_d` (the normalisation, depends on the dimension d) is computed once at setup by
`normalisation(name, dim)`; the shape functions carry no branches on options.

Wendland C2 (PAPER.md eq. 41; Wendland 1995, Dehnen & Aly 2012):
    f(q) = (1 - q/2)^4 (2q + 1),  0 <= q <= 2;   alpha_2 = 7/(4π),  alpha_3 = 21/(16π)
Cubic spline (Monaghan & Lattanzio 1985), support 2h:
    f(q) = 1 - 3/2 q² + 3/4 q³ (q<1);  1/4 (2-q)³ (1<=q<2);  alpha_2 = 10/(7π), alpha_3 = 1/π
"""
import math

from sph.jit import kernel

SUPPORT = 2.0  # support radius in units of h, for every kernel here


@kernel
def wendland_c2_f(q):
    """Wendland C2 shape (1 - q/2)^4 (2q + 1) for 0 <= q <= 2, else 0 (dimensionless)."""
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return t * t * t * t * (2.0 * q + 1.0)


@kernel
def wendland_c2_df(q):
    """d/dq of the Wendland C2 shape: -5 q (1 - q/2)^3 (dimensionless)."""
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return -5.0 * q * t * t * t


@kernel
def wendland_c2_dfq(q):
    """f'(q)/q = -5 (1 - q/2)^3 for the Wendland C2 shape: (dW/dr)/r without a division."""
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return -5.0 * t * t * t


@kernel
def cubic_spline_f(q):
    """Cubic B-spline shape (dimensionless), support q < 2."""
    if q >= 2.0:
        return 0.0
    if q < 1.0:
        return 1.0 - 1.5 * q * q + 0.75 * q * q * q
    t = 2.0 - q
    return 0.25 * t * t * t


@kernel
def cubic_spline_df(q):
    """d/dq of the cubic B-spline shape (dimensionless)."""
    if q >= 2.0:
        return 0.0
    if q < 1.0:
        return -3.0 * q + 2.25 * q * q
    t = 2.0 - q
    return -0.75 * t * t


@kernel
def cubic_spline_dfq(q):
    """f'(q)/q for the cubic B-spline shape."""
    if q >= 2.0:
        return 0.0
    if q < 1.0:
        return -3.0 + 2.25 * q
    t = 2.0 - q
    return -0.75 * t * t / q


_NORMALISATION = {
    "wendland_c2": {2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)},
    "cubic_spline": {2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi},
}

KERNELS = {
    "wendland_c2": (wendland_c2_f, wendland_c2_df, wendland_c2_dfq),
    "cubic_spline": (cubic_spline_f, cubic_spline_df, cubic_spline_dfq),
}


class Kernel:
    """A kernel chosen by name, with its normalisation for one dimension and smoothing length.

    Attributes used by drivers: `f`, `df`, `dfq` = f'(q)/q (compiled shape functions),
    `w_scale` = alpha_d/h^d [1/m^d], `dw_scale` = alpha_d/h^(d+1) [1/m^(d+1)],
    `f_scale` = alpha_d/h^(d+2) so that (dW/dr)/r = f_scale · dfq(q) [1/m^(d+2)],
    `h` [m], `support` = 2h [m].
    """

    def __init__(self, name, dim, h):
        if name not in KERNELS:
            raise ValueError(f"unknown kernel {name!r}; valid: {sorted(KERNELS)}")
        self.name, self.dim, self.h = name, dim, float(h)
        self.f, self.df, self.dfq = KERNELS[name]
        alpha = _NORMALISATION[name][dim]
        self.w_scale = alpha / self.h**dim
        self.dw_scale = alpha / self.h ** (dim + 1)
        self.f_scale = alpha / self.h ** (dim + 2)
        self.support = SUPPORT * self.h

    def w(self, r):
        """W(r) [1/m^d] (Python, for setup and tests)."""
        return self.w_scale * self.f.py_func(r / self.h)

    def dwdr(self, r):
        """dW/dr [1/m^(d+1)] (Python, for setup and tests)."""
        return self.dw_scale * self.df.py_func(r / self.h)
