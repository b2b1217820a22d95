"""Physics terms of the WCSPH model, one small function per pair or per particle.

Notation (PAPER.md §2): i is the particle being updated, j a neighbour; x_ij = x_i - x_j [m],
v_ij = v_i - v_j [m/s], r² = |x_ij|² [m²]; ∇_i W_ij = F_ij x_ij with F_ij = (dW/dr)/r [1/m^(d+2)],
so x_ij·∇_i W_ij = F_ij r².  ρ̂ = ε ρ is the SPH (averaged) density [kg/m^d], ε the fluid voidage.

Terms with the same role share one signature ("null" models return zeros).  The solver picks
one by name at setup; the pair drivers get the kernel shape as a compiled-in function and the
other terms as a small integer, their index in the tuples at the end of this file, which the
`*_choice` kernels branch on (one branch per pair, the same for every pair) before calling the
chosen term itself, so the arithmetic is that term's to the bit.  One compiled driver per kernel
shape therefore serves every choice of viscosity, anti-clump, pressure form and density
diffusion: compiling one per combination made 12 momentum drivers in the test suite, ~69 s of
its 208 s of cold compile (numba's compile events, benchmarks/compile_events/).
"""
import math

from sph.jit import kernel


# ---------------------------------------------------------------- equation of state (eq. 46)
@kernel
def tait_pressure(rho, rho0, b, gamma):
    """Tait EOS, eq. 46: p = B [(ρ/ρ0)^γ - 1] [Pa]; B = c_s² ρ0 / γ [Pa]."""
    return b * ((rho / rho0) ** gamma - 1.0)


@kernel
def tait_density(p, rho0, b, inv_gamma):
    """Inverse of eq. 46: ρ = ρ0 (p/B + 1)^(1/γ) [kg/m^d]; clipped at p/B = -1 (vacuum)."""
    s = p / b + 1.0
    if s < 1e-12:
        s = 1e-12
    return rho0 * s**inv_gamma


def tension_floor(mode, rho0, b, gamma, p_back, limit=0.0):
    """The density floor of particle_state [kg/m^d] for `sph.tension`:
    clip: the density at which the total pressure Tait(ρ) + p_back is -limit B,
    ρ0 (1 - p_back/B - limit)^(1/γ) (0.9986 ρ0 at limit 0.01 without a background pressure), so no
    fluid particle carries more tension than limit B; keep: 0 (no floor).  The limit is 0.01, not
    0: the dam-break front's own tension lies within 0.01 B (with p >= 0 the front ran 3 points
    further from Martin & Moyce, docs/validation.md), the clumping droplet's reached -0.82 B.
    Why clip is the default: at a free surface the gauge pressure of real water is >= 0, but a
    splash fragment's continuity density falls as its few neighbours separate, and the Tait law
    then pulls them together (the tensile instability): measured in the FPSI case, three
    particles of a 10-particle droplet clumped to 0.55 Δx and one reached 3 m/s and 0.78 ρ0
    within 20 steps.  The Adami wall pressure is clipped at 0 for the same reason."""
    if mode == "keep":
        return 0.0
    s = 1.0 - p_back / b - limit
    return rho0 * max(s, 0.0) ** (1.0 / gamma)


# ---------------------------------------------------------------- continuity (eq. 42)
@kernel
def continuity_pair(m_j, vij_dot_dw):
    """Eq. 42 pair term: d(ε_i ρ_i)/dt += m_j v_ij·∇_i W_ij [kg/(m^d s)]."""
    return m_j * vij_dot_dw


# ------------------------------------------------- density diffusion (δ-SPH), continuity extra
# signature: (rho_i, rho_j, vol_j, xij_dot_dw, r2, g_dot_xij, coef, rho0, b, inv_gamma, eta2)
# coef = δ h c_s [m²/s]; returns the pair contribution to dρ̂_i/dt [kg/(m^d s)].
@kernel
def diffusion_none(rho_i, rho_j, vol_j, xij_dot_dw, r2, g_dot_xij, coef, rho0, b, inv_gamma, eta2):
    """No density diffusion."""
    return 0.0


@kernel
def diffusion_molteni(rho_i, rho_j, vol_j, xij_dot_dw, r2, g_dot_xij, coef, rho0, b, inv_gamma, eta2):
    """δ-SPH, Molteni & Colagrossi 2009: δ h c Σ ψ_ij·∇_iW_ij V_j, ψ_ij = 2(ρ_j-ρ_i) x_ji/r²."""
    return coef * 2.0 * (rho_i - rho_j) * xij_dot_dw / (r2 + eta2) * vol_j


@kernel
def diffusion_fourtakas(rho_i, rho_j, vol_j, xij_dot_dw, r2, g_dot_xij, coef, rho0, b, inv_gamma, eta2):
    """δ-SPH with the hydrostatic part removed (Fourtakas et al. 2019):
    ψ_ij uses (ρ_j - ρ_i) - (ρ_j^H - ρ_i^H), with p_j^H - p_i^H = ρ0 g·(x_j - x_i) = -ρ0 g·x_ij,
    so ρ_j^H - ρ_i^H = ρ0[(1 - ρ0 g·x_ij / B)^(1/γ) - 1]; zero on a hydrostatic column."""
    s = 1.0 - rho0 * g_dot_xij / b
    if s < 1e-12:
        s = 1e-12
    drho_h = rho0 * (s**inv_gamma - 1.0)
    return coef * 2.0 * (rho_i - rho_j + drho_h) * xij_dot_dw / (r2 + eta2) * vol_j


# ---------------------------------------------------------------- momentum, pressure (eq. 43)
@kernel
def pressure_over_rho2(p, rhat):
    """p_i / ρ̂_i² [Pa m^(2d)/kg²], precomputed once per particle and step for eq. 43."""
    return p / (rhat * rhat)


@kernel
def pressure_pair(m_j, p_sum, r_ij):
    """Eq. 43 pressure + anti-clump factor: -m_j [P_ij + R_ij], P_ij the chosen pressure form
    below; multiplies ∇_iW_ij to give an acceleration [m/s²]."""
    return -m_j * (p_sum + r_ij)


@kernel
def momentum_pair(q, r2, u_dot_x, m_j, pr_i, pr_j, rhat_i, rhat_j, rho_i, rho_j, rc, mu, f_scale, kf, kdfq,
                  pressure, viscosity, clump, inv_f_dp, clump_n, eta2, alpha_c_h):
    """The momentum pair term of eqs. 43–45, one place for every pair the solver sums (fluid–
    fluid, fluid–wall, and the wall's reaction): returns (c_x, c_v) with

        a_i += c_x x_ij + c_v v_ij   [m/s²]

    c_x = [-m_j (P_ij + R_ij) + viscous x-part] F_ij and c_v the viscous v-part, where
    F_ij = f_scale kdfq(q) is ∇W_ij / x_ij (q = r/h), P_ij the chosen pressure form (`pressure`,
    an index into PRESSURE_TERMS), R_ij = rc (W_ij/W(Δp))^n the anti-clump term (eq. 45; `clump`
    into CLUMP_TERMS; rc = R_i + R_j, none when rc <= 0) and the chosen viscosity (eq. 44 or an
    option, `viscosity` into VISCOSITY_TERMS) of the pair with x_ij·v_ij = u_dot_x; kf, kdfq
    are the kernel shape's functions.
    m_j = 1 gives the term per unit neighbour mass (fluid pairs, added to both particles);
    a wall enters with its mass m_w, its extrapolated pressure (pr_j = p_w/ρ_w²), ρ̂_j = ρ_j = ρ_w
    and its no-slip velocity in v_ij."""
    fij = f_scale * kdfq(q)
    rij = 0.0
    if rc > 0.0:
        rij = rc * clump_choice(clump, kf(q), inv_f_dp, clump_n)
    cw = pressure_pair(m_j, pressure_choice(pressure, pr_i, pr_j, rhat_i, rhat_j), rij)
    cv, cw2 = viscosity_choice(viscosity, m_j, mu, mu, rho_i, rho_j, fij * r2, r2, u_dot_x, eta2, alpha_c_h)
    return (cw + cw2) * fij, cv


@kernel
def adami_pair(p_j, rho_j, ga0, ga1, ga2, d0, d1, d2):
    """A fluid particle j's contribution to a wall particle's pressure (Adami et al. 2012), before
    the kernel weight: p_j + ρ_j (g − a_w)·x_wj [Pa] (ga = g − a_w, d = x_w − x_j)."""
    return p_j + rho_j * (ga0 * d0 + ga1 * d1 + ga2 * d2)


@kernel
def adami_wall_pressure(p_weighted_sum, w_sum):
    """The wall particle's pressure p_w = Σ_f [p_f + ρ_f (g − a_w)·x_wf] W_wf / Σ_f W_wf [Pa],
    clipped at 0 (a wall pushes, it never pulls: negative extrapolated pressures at free-surface
    particles next to a wall would glue splashing fluid to the wall); 0 out of the fluid's reach."""
    if w_sum > 0.0:
        return max(p_weighted_sum / w_sum, 0.0)
    return 0.0


@kernel
def no_slip_velocity(v_wall, v_fluid_smoothed, w_sum):
    """The wall's velocity in the viscous term (Adami et al. 2012): 2 v_w − ṽ_f, ṽ_f the
    Shepard-smoothed fluid velocity at the wall particle; v_w out of the fluid's reach [m/s]."""
    return 2.0 * v_wall - v_fluid_smoothed if w_sum > 0.0 else v_wall


# signature: (pr_i, pr_j, rhat_i, rhat_j) -> P_ij [Pa m^(2d)/kg²], pr = p/ρ̂² (ρ̂ = ε ρ)
@kernel
def pressure_density(pr_i, pr_j, rhat_i, rhat_j):
    """The paper's eq. 43: P_ij = p_i/ρ̂_i² + p_j/ρ̂_j²."""
    return pr_i + pr_j


@kernel
def pressure_volume(pr_i, pr_j, rhat_i, rhat_j):
    """Volume form (Hu & Adams 2006): P_ij = (p_i + p_j)/(ρ̂_i ρ̂_j) = pr_i ρ̂_i/ρ̂_j + pr_j ρ̂_j/ρ̂_i,
    i.e. a_i = -(1/ρ̂_i) Σ_j V_j (p_i + p_j) ∇W with V_j = m_j/ρ̂_j.  Both forms approximate
    -∇p/ρ̂ and conserve momentum pair by pair; this one has no error from the curvature of
    1/ρ̂, which matters where the voidage ε (and so ρ̂) varies on the kernel scale next to
    solids: with the density form the fluid's hydrostatic lift g(1-ε)/ε there (which the
    buoyancy reaction cancels, eqs. 25/47) came out half its value (measured next to a settling
    disc, h_c/h = 2.6), driving fluid away from the particle."""
    return pr_i * rhat_i / rhat_j + pr_j * rhat_j / rhat_i


# ---------------------------------------------------------------- anti-clump term (eq. 45)
@kernel
def anticlump_coefficient(pr, eps_neg, eps_pos):
    """R_i of eq. 45 (Monaghan 2000) from pr = p_i/ρ̂_i² [Pa m^(2d)/kg²]:
    ε_R |p_i|/ρ̂_i² where p_i < 0, else eps_pos · p_i/ρ̂_i²  (branch-free)."""
    return eps_neg * max(-pr, 0.0) + eps_pos * max(pr, 0.0)


# signature: (f_q, inv_f_dp, n) -> f_ij^n with f_ij = W(r_ij)/W(Δp) = f(q)/f(Δp/h)
@kernel
def clump_none(f_q, inv_f_dp, n):
    """No anti-clump term."""
    return 0.0


@kernel
def clump_monaghan(f_q, inv_f_dp, n):
    """Eq. 45 pair factor f_ij^n, f_ij = W(r_ij)/W(Δp)."""
    return (f_q * inv_f_dp) ** n


# ---------------------------------------------------------------- viscosity (eq. 44 and options)
# signature: (m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2, alpha_c_h)
# returns (coef_v, coef_w): acceleration += coef_v v_ij + coef_w ∇_iW_ij.
@kernel
def viscosity_none(m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2, alpha_c_h):
    """Inviscid."""
    return 0.0, 0.0


@kernel
def viscosity_morris(m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2, alpha_c_h):
    """Laminar viscosity, Morris et al. 1997, eq. 44:
    m_j (μ_i+μ_j) x_ij·∇_iW_ij / (ρ_i ρ_j (r² + 0.01 h²)) v_ij  [m/s²]."""
    return m_j * (mu_i + mu_j) * xij_dot_dw / (rho_i * rho_j * (r2 + eta2)), 0.0


@kernel
def viscosity_artificial(m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2, alpha_c_h):
    """Monaghan 1992 artificial viscosity (option, not in the paper): for approaching pairs
    -m_j Π_ij ∇_iW_ij with Π_ij = -α c h (v_ij·x_ij) / (ρ̄_ij (r² + 0.01h²))."""
    if vij_dot_xij >= 0.0:
        return 0.0, 0.0
    rho_bar = 0.5 * (rho_i + rho_j)
    return 0.0, m_j * alpha_c_h * vij_dot_xij / (rho_bar * (r2 + eta2))


@kernel
def viscosity_morris_artificial(m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2,
                                alpha_c_h):
    """Laminar (eq. 44) plus artificial viscosity: both terms above, sharing 1/(r² + 0.01h²)."""
    m_inv = m_j / (r2 + eta2)
    cv = m_inv * (mu_i + mu_j) * xij_dot_dw / (rho_i * rho_j)
    if vij_dot_xij >= 0.0:
        return cv, 0.0
    return cv, 2.0 * m_inv * alpha_c_h * vij_dot_xij / (rho_i + rho_j)


# ---------------------------------------------------------------- the terms chosen at run time
# The drivers' `viscosity`, `clump`, `pressure` and `diffusion` arguments are indices into these.
VISCOSITY_TERMS = (viscosity_none, viscosity_morris, viscosity_artificial, viscosity_morris_artificial)
CLUMP_TERMS = (clump_none, clump_monaghan)
PRESSURE_TERMS = (pressure_density, pressure_volume)
DIFFUSION_TERMS = (diffusion_none, diffusion_molteni, diffusion_fourtakas)


def choice(terms, term):
    """The index of `term` in one of the tuples above (what a driver is given for it)."""
    return terms.index(term)


@kernel
def viscosity_choice(kind, m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2, alpha_c_h):
    """VISCOSITY_TERMS[kind] (a viscosity term's signature after `kind`)."""
    if kind == 3:
        return viscosity_morris_artificial(m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2,
                                           alpha_c_h)
    if kind == 1:
        return viscosity_morris(m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2, alpha_c_h)
    if kind == 2:
        return viscosity_artificial(m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2, alpha_c_h)
    return viscosity_none(m_j, mu_i, mu_j, rho_i, rho_j, xij_dot_dw, r2, vij_dot_xij, eta2, alpha_c_h)


@kernel
def clump_choice(kind, f_q, inv_f_dp, n):
    """CLUMP_TERMS[kind]."""
    if kind == 1:
        return clump_monaghan(f_q, inv_f_dp, n)
    return clump_none(f_q, inv_f_dp, n)


@kernel
def pressure_choice(kind, pr_i, pr_j, rhat_i, rhat_j):
    """PRESSURE_TERMS[kind]."""
    if kind == 1:
        return pressure_volume(pr_i, pr_j, rhat_i, rhat_j)
    return pressure_density(pr_i, pr_j, rhat_i, rhat_j)


@kernel
def diffusion_choice(kind, rho_i, rho_j, vol_j, xij_dot_dw, r2, g_dot_xij, coef, rho0, b, inv_gamma, eta2):
    """DIFFUSION_TERMS[kind]."""
    if kind == 1:
        return diffusion_molteni(rho_i, rho_j, vol_j, xij_dot_dw, r2, g_dot_xij, coef, rho0, b, inv_gamma, eta2)
    if kind == 2:
        return diffusion_fourtakas(rho_i, rho_j, vol_j, xij_dot_dw, r2, g_dot_xij, coef, rho0, b, inv_gamma, eta2)
    return diffusion_none(rho_i, rho_j, vol_j, xij_dot_dw, r2, g_dot_xij, coef, rho0, b, inv_gamma, eta2)


# ---------------------------------------------------------------- time-step limits
def dt_limits(h, sound_speed, v_max, nu_max, a_max, cfl, viscous_factor, force_factor):
    """Stable time steps [s]: CFL h/(c+|v|max), viscous h²/ν, force √(h/|a|max) (PAPER.md §2)."""
    limits = {"cfl": cfl * h / (sound_speed + v_max)}
    if nu_max > 0.0:
        limits["viscous"] = viscous_factor * h * h / nu_max
    if a_max > 0.0:
        limits["force"] = force_factor * math.sqrt(h / a_max)
    return limits
