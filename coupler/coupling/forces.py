"""Fluid–particle force laws of the SPH–DEM coupling (PAPER.md §3 eq. 24, §5 eqs. 19–25).

Three layers, as in sph/: one small `@kernel` per law (a registry per role, every law of a role
with the same signature and a null model), the loop drivers `particle_forces` and
`lubrication_forces`, and Python helpers (law choice by name, candidate pairs, terminal velocity,
Ergun's pressure drop) that never loop over particles.

Notation: ε the fluid voidage at the solid (in [ε_min, 1]), u = ū_f − v_p the slip [m/s] and
|u| its norm, d the particle diameter [m], V_p its volume [m³] (2D: the disc area πd²/4 per unit
thickness [m²]), ρ_f the fluid density [kg/m³], μ its dynamic viscosity [Pa s].

Drag laws return γ/V_p [kg/(m³ s)] with the drag force F_d = (γ/V_p) V_p (ū_f − v_p) [N]; in the
paper's notation (eq. 19) γ/V_p = β/(1 − ε), written so it stays finite at ε = 1.  The same γ/V_p
serves a sphere (3D) and a disc (2D): a disc then settles at the sphere's terminal velocity, as
PAPER.md §5 states for Ergun / Wen–Yu.

Buoyancy laws return the force (b0, b1, b2) [N], 0 in missing components.
"""
import math

import numba
import numpy as np

from sph.jit import driver, kernel, serial
from sph.pair_loops import position, separation_from


# ----------------------------------------------------------------------------- drag (eqs. 19–23)
# signature: (eps, slip_norm, d, rho_f, mu) -> γ/V_p [kg/(m³ s)]
@kernel
def drag_ergun_wen_yu(eps, slip_norm, d, rho_f, mu):
    """Ergun / Wen–Yu (Gidaspow), eqs. 19–23, as γ/V_p = β/(1 − ε) [kg/(m³ s)]:

    ε < 0.8 (Ergun, eq. 20):   β = 150 (1−ε)² μ / (ε d²) + 1.75 (1−ε) ρ_f |u| / d,
        so γ/V_p = 150 (1−ε) μ / (ε d²) + 1.75 ρ_f |u| / d;
    ε ≥ 0.8 (Wen–Yu, eq. 20):  β = 0.75 C_d ε (1−ε) ρ_f |u| ε^−2.65 / d,
        so γ/V_p = 0.75 (C_d |u|) ρ_f ε^−1.65 / d,
    C_d = 24/Re (1 + 0.15 Re^0.687) for Re < 1000, else 0.44 (eq. 22), Re = |u| ε ρ_f d / μ (eq. 23).
    C_d |u| = 24 μ/(ε ρ_f d) (1 + 0.15 Re^0.687) is evaluated without dividing by Re, so the Stokes
    limit Re → 0 is finite: γ/V_p → 18 μ ε^−2.65 / d², i.e. γ = 3π μ d for a sphere at ε = 1."""
    if eps < 0.8:
        return 150.0 * (1.0 - eps) * mu / (eps * d * d) + 1.75 * rho_f * slip_norm / d
    re = slip_norm * eps * rho_f * d / mu
    if re < 1000.0:
        cd_u = 24.0 * mu / (eps * rho_f * d) * (1.0 + 0.15 * re**0.687)
    else:
        cd_u = 0.44 * slip_norm
    return 0.75 * cd_u * rho_f * eps**-1.65 / d


@kernel
def drag_di_felice(eps, slip_norm, d, rho_f, mu):
    """Di Felice (1994), the option beside eqs. 19–23, as γ/V_p [kg/(m³ s)]:

    per sphere F = ½ C_d ρ_f (π d²/4) ε² |u| u ε^−χ, C_d = (0.63 + 4.8/√Re)²,
    χ = 3.7 − 0.65 exp(−(1.5 − log10 Re)²/2), Re = ε ρ_f d |u| / μ;
    γ/V_p = F / (u V_p) with V_p = π d³/6:  γ/V_p = 0.75 (C_d |u|) ρ_f ε^(2−χ) / d.
    C_d |u| = (0.63 √|u| + 4.8 √(μ/(ε ρ_f d)))² has no 1/Re, so Re → 0 is finite
    (γ/V_p → 17.28 μ ε^−2.7 / d², χ → 3.7)."""
    sq = 0.63 * math.sqrt(slip_norm) + 4.8 * math.sqrt(mu / (eps * rho_f * d))
    re = eps * rho_f * d * slip_norm / mu
    chi = 3.7
    if re > 0.0:
        t = 1.5 - math.log10(re)
        chi = 3.7 - 0.65 * math.exp(-0.5 * t * t)
    return 0.75 * sq * sq * rho_f * eps ** (2.0 - chi) / d


@kernel
def drag_none(eps, slip_norm, d, rho_f, mu):
    """No drag: γ/V_p = 0 [kg/(m³ s)]."""
    return 0.0


DRAG = {"ergun_wen_yu": drag_ergun_wen_yu, "di_felice": drag_di_felice, "none": drag_none}


# ----------------------------------------------------------------------------- buoyancy (eq. 25)
# signature: (vol, eps, wet, gp0, gp1, gp2, rho_f, g0, g1, g2) -> (b0, b1, b2) [N]
# vol = V_p [m³], wet = S_p = Σ_f V_f W_fp (≈1 immersed, 0 dry), ∇p = (gp0, gp1, gp2) [Pa/m],
# g = (g0, g1, g2) [m/s²]; missing components are 0.
@kernel
def buoyancy_pressure_gradient(vol, eps, wet, gp0, gp1, gp2, rho_f, g0, g1, g2):
    """Pressure-gradient force (Anderson & Jackson 1967): F = −V_p ∇p · min(S_p, 1) [N] (S_p the
    wet fraction: 1 when immersed).

    The default.  In a hydrostatic fluid ∇p = ρ_f g, so this is Archimedes' −ρ_f V_p g; a dry
    particle (p = 0 around it) gets none, and near the free surface it fades with the pressure.
    Why this and not the paper's eq. 25 (F = ε_p ρ_f V_p |g| against gravity) as the default:
    - with eq. 25 a neutrally buoyant particle (ρ_p = ρ_f) sinks at (1 − ε_p) g (weight ρ_f V_p g
      against ε_p ρ_f V_p g);
    - the SPH momentum equation (eq. 43 with ρ̂ = ε ρ) puts the whole −∇p per unit mixture volume
      on the fluid; the reaction of −V_p ∇p (eqs. 47–48) gives (1 − ε) ∇p of it back, leaving the
      fluid −ε ∇p (Anderson & Jackson).  In a fixed bed the drag per unit mixture volume β u then
      balances ε ∇p, so |∇p| = β u / ε = Ergun's Δp/L (u = U/ε interstitial); without the
      −V_p ∇p part drag balances the whole ∇p and the bed's pressure drop comes out ε × Ergun."""
    # the wetted share: a particle leaving the fluid keeps few fluid neighbours, whose pressure
    # fit is unreliable, and its whole force would be handed back to those few (eqs. 47-48)
    c = -vol * min(max(wet, 0.0), 1.0)
    return c * gp0, c * gp1, c * gp2


@kernel
def buoyancy_archimedes(vol, eps, wet, gp0, gp1, gp2, rho_f, g0, g1, g2):
    """Archimedes' buoyancy of the wetted share: F = −ρ_f V_p g · min(max(S_p, 0), 1) [N]."""
    w = min(max(wet, 0.0), 1.0)
    c = -rho_f * vol * w
    return c * g0, c * g1, c * g2


@kernel
def buoyancy_paper_eq25(vol, eps, wet, gp0, gp1, gp2, rho_f, g0, g1, g2):
    """The paper's eq. 25: F = ε_p ρ_f V_p |g| against gravity, times min(max(S_p, 0), 1) [N];
    i.e. F = −ε_p ρ_f V_p g · min(S_p, 1).  Kept as an option (see buoyancy_pressure_gradient)."""
    w = min(max(wet, 0.0), 1.0)
    c = -eps * rho_f * vol * w
    return c * g0, c * g1, c * g2


@kernel
def buoyancy_none(vol, eps, wet, gp0, gp1, gp2, rho_f, g0, g1, g2):
    """No buoyancy: F = 0 [N]."""
    return 0.0, 0.0, 0.0


BUOYANCY = {"pressure_gradient": buoyancy_pressure_gradient, "archimedes": buoyancy_archimedes,
            "paper_eq25": buoyancy_paper_eq25, "none": buoyancy_none}


# ----------------------------------------------------------------------------- lubrication (eq. 24)
# signature: (gap, d_i, d_j, mu, gap_cutoff, gap_min) -> c [N s/m]
@kernel
def lubrication_reynolds(gap, d_i, d_j, mu, gap_cutoff, gap_min):
    """Reynolds lubrication between two wet solids, eq. 24: F_i = −c (v_ij·n) n with
    c = 3π μ d̄² / (8 s) [N s/m], d̄ = (d_i + d_j)/2 [m], s = max(gap, gap_min) [m] (regularised
    at gap_min, also for overlapping particles); c = 0 for gap ≥ gap_cutoff."""
    if gap >= gap_cutoff:
        return 0.0
    s = max(gap, gap_min)
    dbar = 0.5 * (d_i + d_j)
    return 3.0 * math.pi * mu * dbar * dbar / (8.0 * s)


@kernel
def lubrication_none(gap, d_i, d_j, mu, gap_cutoff, gap_min):
    """No lubrication: c = 0 [N s/m]."""
    return 0.0


LUBRICATION = {"reynolds": lubrication_reynolds, "none": lubrication_none}
lubrication_coefficient = lubrication_reynolds


# ----------------------------------------------------------------------------- drivers
@driver
def particle_forces(drag, buoyancy, eps, u_f, v, grad_p, wet, d, vol, rho_f, mu, g3, gamma_out, force_out):
    """Per solid particle i (gather, each thread writes only i):
    gamma_out[i] = (γ/V_p)(ε_i, |ū_f − v_i|, d_i, ρ_f, μ) · V_i · min(S_i, 1) [N s/m] (the drag
    force is gamma_out[i] (ū_f − v_i); S_i = wet[i], the wet fraction, 1 when immersed),
    force_out[i] = buoyancy [N]; both 0 where wet[i] ≤ 0 (a dry particle feels no fluid).  eps, wet, d, vol: (N,); u_f, v, grad_p, force_out: (N, dim);
    g3: gravity, 3 entries [m/s²]; rho_f [kg/m³], mu [Pa s] scalars."""
    n = v.shape[0]
    dim = v.shape[1]
    g0, g1, g2 = g3[0], g3[1], g3[2]
    for i in numba.prange(n):
        if wet[i] > 0.0:
            u0, u1, u2 = position(u_f, i)
            v0, v1, v2 = position(v, i)
            s0, s1, s2 = u0 - v0, u1 - v1, u2 - v2
            slip = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
            # drag of the wetted share (min(S_p, 1) = 1 when immersed): it fades as the particle
            # leaves the fluid instead of loading its last few fluid neighbours with all of it
            gamma_out[i] = drag(eps[i], slip, d[i], rho_f, mu) * vol[i] * min(wet[i], 1.0)
            p0, p1, p2 = position(grad_p, i)
            b0, b1, b2 = buoyancy(vol[i], eps[i], wet[i], p0, p1, p2, rho_f, g0, g1, g2)
            force_out[i, 0] = b0
            force_out[i, 1] = b1
            if dim == 3:
                force_out[i, 2] = b2
        else:
            gamma_out[i] = 0.0
            for k in range(dim):
                force_out[i, k] = 0.0


@driver
def lubrication_forces(pairs, x, v, d, wet, mu, gap_cutoff, gap_min, lub, out_force, period=None):
    """Adds the lubrication force of every candidate pair (i, j) = pairs[k] (M, 2) with both
    wet > 0 to out_force (N, dim) [N]: F_i = −c (v_ij·n) n, F_j = −F_i (Newton's third law exactly:
    one value added to i and subtracted from j), c = lub(gap, d_i, d_j, μ, gap_cutoff, gap_min)
    [N s/m], gap = |x_ij| − (d_i + d_j)/2, n = x_ij/|x_ij|, x_ij = x_i − x_j (minimum image on axes
    with period[k] > 0; period: None or ≥ dim entries [m], 0 = not periodic).
    The pair forces are computed in parallel into a per-pair buffer (each pair writes its own row),
    then added to the particles serially (race-free; pairs are few)."""
    m = pairs.shape[0]
    dim = x.shape[1]
    p0 = 0.0
    p1 = 0.0
    p2 = 0.0
    if period is not None:
        p0 = period[0]
        p1 = period[1]
        if dim == 3:
            p2 = period[2]
    fp = np.zeros((m, 3))
    for k in numba.prange(m):
        i = pairs[k, 0]
        j = pairs[k, 1]
        if wet[i] > 0.0 and wet[j] > 0.0:
            a0, a1, a2 = position(x, i)
            r0, r1, r2, r2sum = separation_from(a0, a1, a2, x, j, p0, p1, p2)
            r = math.sqrt(r2sum)
            if r > 0.0:
                c = lub(r - 0.5 * (d[i] + d[j]), d[i], d[j], mu, gap_cutoff, gap_min)
                if c != 0.0:
                    n0, n1, n2 = r0 / r, r1 / r, r2 / r
                    vi0, vi1, vi2 = position(v, i)
                    vj0, vj1, vj2 = position(v, j)
                    vn = (vi0 - vj0) * n0 + (vi1 - vj1) * n1 + (vi2 - vj2) * n2
                    fp[k, 0] = -c * vn * n0
                    fp[k, 1] = -c * vn * n1
                    fp[k, 2] = -c * vn * n2
    for k in range(m):
        i = pairs[k, 0]
        j = pairs[k, 1]
        for a in range(dim):
            out_force[i, a] += fp[k, a]
            out_force[j, a] -= fp[k, a]


# ----------------------------------------------------------------------------- Python helpers
@serial
def same_ids(a, b):
    """a and b hold the same ids in the same order (np.array_equal without its Python overhead:
    the coupling asks twice per step)."""
    if a.size != b.size:
        return False
    for i in range(a.size):
        if a[i] != b[i]:
            return False
    return True


@serial
def max_displacement(x, x0):
    """max_i |x_i − x0_i| [m] (the lubrication pair list's rebuild test)."""
    worst = 0.0
    for i in range(x.shape[0]):
        r2 = 0.0
        for k in range(x.shape[1]):
            r2 += (x[i, k] - x0[i, k]) ** 2
        worst = max(worst, r2)
    return math.sqrt(worst)


def _choose(registry, name, role):
    if name not in registry:
        raise ValueError(f"unknown {role} law {name!r}; valid: {', '.join(sorted(registry))}")
    return registry[name]


def make_particle_forces(drag_name, buoyancy_name):
    """`particle_forces` with the drag and buoyancy laws chosen by name (DRAG, BUOYANCY).

    Returns a callable with particle_forces' signature; its first two arguments (drag,
    buoyancy) are ignored and replaced by the chosen laws, so callers may pass None.  Compiled
    once per machine and law pair (sph.jit.specialise; its cache key includes this module's
    source).  Raises ValueError naming the valid options for an unknown name."""
    from sph.jit import specialise
    drag = _choose(DRAG, drag_name, "drag")
    buoyancy = _choose(BUOYANCY, buoyancy_name, "buoyancy")
    compiled = specialise(particle_forces, drag=drag, buoyancy=buoyancy)

    def call(_drag, _buoyancy, *args):
        return compiled(drag, buoyancy, *args)

    call.__name__ = f"particle_forces[{drag_name},{buoyancy_name}]"
    call.__doc__ = particle_forces.__doc__
    call.drag, call.buoyancy = drag, buoyancy
    return call


def make_lubrication(name):
    """The lubrication law chosen by name (LUBRICATION); ValueError listing the valid ones."""
    return _choose(LUBRICATION, name, "lubrication")


def candidate_pairs(x, radius, cutoff, period=None):
    """Pairs (i, j), i < j, of particles whose gap |x_ij| − (r_i + r_j) is below cutoff [m], as an
    (M, 2) int64 array sorted by (i, j).  x: (N, dim) [m]; radius: (N,) or a scalar [m];
    period: None or dim (or 3) entries [m], 0 = not periodic (minimum image on periodic axes).
    Found with scipy's cKDTree (query radius 2 max(r) + cutoff; `boxsize` on periodic axes),
    then filtered on the exact gap."""
    from scipy.spatial import cKDTree

    x = np.asarray(x, dtype=np.float64)
    n, dim = x.shape
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    box = None
    if period is not None:
        box = np.asarray(period, dtype=np.float64)[:dim].copy()
        if np.any(box > 0.0):
            per = box > 0.0
            y = x.copy()
            y[:, per] = np.mod(y[:, per], box[per])
            y[:, per] = np.where(y[:, per] >= box[per], 0.0, y[:, per])   # mod can round up to L
            x = y
        else:
            box = None
    tree = cKDTree(x, boxsize=box)
    pairs = tree.query_pairs(2.0 * float(r.max()) + cutoff, output_type="ndarray").astype(np.int64)
    if len(pairs) == 0:
        return np.empty((0, 2), dtype=np.int64)
    pairs.sort(axis=1)
    dx = x[pairs[:, 0]] - x[pairs[:, 1]]
    if box is not None:
        per = box > 0.0
        dx[:, per] -= box[per] * np.floor(dx[:, per] / box[per] + 0.5)
    gap = np.sqrt(np.einsum("ij,ij->i", dx, dx)) - r[pairs[:, 0]] - r[pairs[:, 1]]
    pairs = pairs[gap < cutoff]
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _drag_law(law):
    return _choose(DRAG, law, "drag") if isinstance(law, str) else law


def terminal_velocity(law, rho_p, rho_f, d, mu, g=9.81, eps=1.0):
    """Terminal slip U [m/s] of one particle under drag law `law` (a DRAG name or kernel):
    the root of (ρ_p − ρ_f) g V_p = (γ/V_p)(ε, U, d, ρ_f, μ) V_p U (V_p cancels, so a sphere and a
    disc settle alike), by scipy.optimize.brentq.  Positive = moving along g (ρ_p > ρ_f),
    negative = rising."""
    from scipy.optimize import brentq

    gamma = _drag_law(law)
    weight = abs(rho_p - rho_f) * g                       # net weight per volume [N/m³]
    if weight == 0.0:
        return 0.0

    def residual(u):
        return weight - gamma(eps, u, d, rho_f, mu) * u

    hi = max(weight * d * d / (18.0 * mu), 1e-12)        # Stokes speed; expand until drag wins
    for _ in range(200):
        if residual(hi) < 0.0:
            break
        hi *= 2.0
    else:
        raise ValueError(f"drag law {getattr(gamma, '__name__', law)} never balances the net weight")
    u = brentq(residual, 0.0, hi, xtol=1e-300, rtol=1e-15, maxiter=500)
    return math.copysign(u, rho_p - rho_f)


def ergun_pressure_gradient(U_superficial, eps, d, mu, rho_f):
    """Ergun's pressure drop per length of a fixed bed [Pa/m]:
    Δp/L = 150 μ (1−ε)² U / (ε³ d²) + 1.75 (1−ε) ρ_f U² / (ε³ d), U the superficial velocity [m/s]."""
    e3 = eps**3
    return (150.0 * mu * (1.0 - eps) ** 2 * U_superficial / (e3 * d * d)
            + 1.75 * (1.0 - eps) * rho_f * U_superficial**2 / (e3 * d))
