"""Plain-Python (numpy, brute-force neighbours) versions of the SPH pair sums, written directly
from PAPER.md §2 without the numba drivers or the cell list — the reference for equivalence tests."""
import math

import numpy as np


def pairs(x, y, radius, period):
    d = x[:, None, :] - y[None, :, :]
    for k in range(x.shape[1]):
        if period[k] > 0:
            d[..., k] -= period[k] * np.floor(d[..., k] / period[k] + 0.5)
    r = np.sqrt((d**2).sum(-1))
    return d, r, (r < radius)


def on_support(fn, r, support, at_zero=True):
    """fn (a scalar Python function of r) at each r inside the kernel support (r < support; r = 0
    too unless at_zero is False), 0 elsewhere, where every kernel here is 0: evaluating only
    there keeps the brute force's N x M Python calls to the pairs that count."""
    out = np.zeros_like(r)
    inside = (r < support) & ((r > 0) | at_zero)
    if inside.any():
        out[inside] = np.vectorize(fn)(r[inside])
    return out


def grad_factor(kern, r):
    """F(r) = (dW/dr)/r, 0 at r = 0."""
    safe = np.where(r > 0, r, 1.0)
    return on_support(kern.dwdr, r, kern.support, at_zero=False) / safe


def continuity(s):
    cfg, f, w, k = s.cfg, s.fluid, s.walls, s.kernel
    per = s.grid.period
    d, r, m = pairs(f.x, f.x, 2 * cfg.h, per)
    np.fill_diagonal(m, False)
    F = grad_factor(k, r) * m
    vij = f.v[:, None, :] - f.v[None, :, :]
    drho = (f.m[None, :] * F * (vij * d).sum(-1)).sum(1)
    if cfg.diffusion in ("molteni", "fourtakas"):
        r2 = r**2
        rho = f.rhat / f.eps       # the fluid density is diffused; it enters dρ̂_i/dt as ε_i D_i
        diff = rho[:, None] - rho[None, :]
        if cfg.diffusion == "fourtakas":
            # hydrostatic density difference rho_j^H - rho_i^H from p_j^H - p_i^H = rho0 g.(x_j - x_i)
            dp_h = cfg.rho0 * (s.g3[None, None, :cfg.dim] * (-d)).sum(-1)
            diff = diff + cfg.rho0 * ((1 + dp_h / cfg.b) ** (1 / cfg.gamma) - 1)
        drho += f.eps * (cfg.diffusion_delta * cfg.h * cfg.sound_speed * 2 * diff * F * r2
                         / (r2 + 0.01 * cfg.h**2) * (f.m / f.rhat)[None, :] * m).sum(1)
    dw, rw, mw = pairs(f.x, w.x, 2 * cfg.h, per)
    Fw = grad_factor(k, rw) * mw
    vw = f.v[:, None, :] - w.v[None, :, :]
    drho += (w.m[None, :] * Fw * (vw * dw).sum(-1)).sum(1)
    return drho


def wall_pressure(s):
    cfg, f, w, k = s.cfg, s.fluid, s.walls, s.kernel
    d, r, m = pairs(w.x, f.x, 2 * cfg.h, s.grid.period)
    W = on_support(k.w, r, k.support) * m
    g = s.g3[:cfg.dim]
    rho_f = f.rhat / f.eps
    ws = W.sum(1)
    num = (W * (f.p[None, :] + rho_f[None, :] * ((g[None, None, :] - w.a[:, None, :]) * d).sum(-1))).sum(1)
    p = np.where(ws > 0, num / np.where(ws > 0, ws, 1), 0.0)
    vf = np.where(ws[:, None] > 0, (W[..., None] * f.v[None]).sum(1) / np.where(ws > 0, ws, 1)[:, None], 0.0)
    return np.maximum(p, 0.0), vf


def momentum(s):
    cfg, f, w, k = s.cfg, s.fluid, s.walls, s.kernel
    per = s.grid.period
    b = cfg.b
    p_f = b * ((f.rhat / f.eps / cfg.rho0) ** cfg.gamma - 1)
    p_w, vf = wall_pressure(s)
    rho_w = cfg.rho0 * np.maximum(p_w / b + 1, 1e-12) ** (1 / cfg.gamma)
    vslip = 2 * w.v - vf

    def R(p, rho):
        return np.where(p < 0, -cfg.clump_eps_neg * p, cfg.clump_eps_pos * p) / rho**2

    f_dp = k.f.py_func(cfg.dx / cfg.h)
    acc = np.tile(s.g3[:cfg.dim], (f.n, 1)).astype(float) + f.ext_acc
    for (y, vy, my, py, rhoy, rhat_y, viscous_v) in [
            (f.x, f.v, f.m, p_f, f.rhat / f.eps, f.rhat, f.v),
            (w.x, w.v, w.m, p_w, rho_w, rho_w, vslip)]:
        d, r, m = pairs(f.x, y, 2 * cfg.h, per)
        if y is f.x:
            np.fill_diagonal(m, False)
        F = grad_factor(k, r) * m
        fq = on_support(lambda rr: k.f.py_func(rr / cfg.h), r, k.support)
        Rij = (R(p_f, f.rhat)[:, None] + R(py, rhat_y)[None, :]) * (fq / f_dp) ** cfg.clump_n
        if cfg.clump == "none":
            Rij[:] = 0
        if cfg.pressure_form == "volume":     # (p_i + p_j) / (ρ̂_i ρ̂_j)
            psum = (p_f[:, None] + py[None, :]) / (f.rhat[:, None] * rhat_y[None, :])
        else:                                  # p_i/ρ̂_i² + p_j/ρ̂_j² (eq. 43)
            psum = p_f[:, None] / f.rhat[:, None] ** 2 + py[None, :] / rhat_y[None, :] ** 2
        coef = -my[None, :] * (psum + Rij)
        acc += ((coef * F)[..., None] * d).sum(1)
        vij = f.v[:, None, :] - viscous_v[None, :, :]
        rho_i = (f.rhat / f.eps)[:, None]
        r2 = r**2
        eta2 = 0.01 * cfg.h**2
        if cfg.viscosity == "morris":
            cv = my[None, :] * 2 * cfg.mu * F * r2 / (rho_i * rhoy[None, :] * (r2 + eta2))
            acc += (cv[..., None] * vij).sum(1)
        if cfg.artificial_alpha > 0:
            vx = (vij * d).sum(-1)
            pi = np.where(vx < 0, my[None, :] * cfg.artificial_alpha * cfg.sound_speed * cfg.h * vx
                          / (0.5 * (rho_i + rhoy[None, :]) * (r2 + eta2)), 0.0)
            acc += ((pi * F)[..., None] * d).sum(1)
    return acc, m


del math
