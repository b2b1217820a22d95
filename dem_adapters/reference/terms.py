"""Physics of the reference DEM, one small function per contact or bond (PAPER.md §3–4).

Vectors are passed as components (a0, a1, a2); 2D uses a2 = 0 and rotations about z only, so the
same code serves discs and spheres.  For a pair seen from particle i: n points from i to its
partner, v_rel is the velocity of i's contact point relative to the partner's, and every result
is the force or moment *on i*.  A contact is evaluated once, by the pair's owner, and the
partner receives the exact negative of the force (loops.contact_forces), so Newton's third law
holds to the last bit (tests check momentum).  Bonds are evaluated from both sides, where n and
v_rel change sign exactly, so their results are exact negatives too.
Units: N and N m (per metre of thickness in 2D), m, m/s, s.
"""
import math

from sph.jit import kernel


@kernel
def cross(a0, a1, a2, b0, b1, b2):
    """a × b."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@kernel
def effective_mass(m_i, m_j):
    """m_i m_j / (m_i + m_j) [kg]; a wall (m_j = inf, passed as 0) gives m_i."""
    if m_j <= 0.0:
        return m_i
    return m_i * m_j / (m_i + m_j)


@kernel
def series(a, b):
    """Springs in series, a b / (a + b); 0 if both are 0 (e.g. no shear stiffness)."""
    if a + b <= 0.0:
        return 0.0
    return a * b / (a + b)


@kernel
def bonded_to(bond_partner, i, id_j):
    """True if row i holds an intact bond to particle id_j."""
    for b in range(bond_partner.shape[1]):
        if bond_partner[i, b] == id_j:
            return True
    return False


@kernel
def pair_parameters(kn_i, kn_j, ks_i, ks_j, m_i, m_j, bn_i, bn_j, bs_i, bs_j, mu_i, mu_j):
    """Contact parameters of a particle pair (PAPER.md §3): normal and shear stiffness in series
    [N/m], dashpot coefficients c = 2 β √(m_eff k) (eqs. 10, 14) with the mean damping ratios and
    the effective mass m_eff [kg] [N s/m], friction min(μ_i, μ_j).  Symmetric in i and j."""
    kn = series(kn_i, kn_j)
    ks = series(ks_i, ks_j)
    m_eff = effective_mass(m_i, m_j)
    return kn, ks, (bn_i + bn_j) * math.sqrt(m_eff * kn), (bs_i + bs_j) * math.sqrt(m_eff * ks), min(mu_i, mu_j)


@kernel
def rotate_into_plane(f0, f1, f2, d0, d1, d2, dd):
    """Shear force carried from the last step [N], rotated into the current contact plane, whose
    normal is along d (any length, dd = |d|²): the normal part is removed and the magnitude kept
    (PFC's incremental shear update, before eq. 12).  Works with the unnormalised d, so that
    the rotation does not wait for the contact normal's square root and division:
    g = f |d|² - (f·d) d is the in-plane part scaled by |d|², and f_new = g |f| / |g|."""
    old2 = f0 * f0 + f1 * f1 + f2 * f2
    fd = f0 * d0 + f1 * d1 + f2 * d2
    g0 = f0 * dd - fd * d0
    g1 = f1 * dd - fd * d1
    g2 = f2 * dd - fd * d2
    new2 = g0 * g0 + g1 * g1 + g2 * g2
    if new2 > 0.0:
        s = math.sqrt(old2 / new2)
        return g0 * s, g1 * s, g2 * s
    return 0.0, 0.0, 0.0


@kernel
def linear_contact(overlap, vn, t0, t1, t2, fs0, fs1, fs2, kn, ks, cn, cs, mu, dt, no_pull):
    """Linear contact, eqs. 9–17, on i.  overlap [m] > 0; vn = v_rel·n [m/s] (> 0 approaching);
    (t0, t1, t2) the tangential relative velocity; fs the shear spring force on i carried from
    the last step (already rotated into the plane).  cn = 2 β_n √(m kn), cs = 2 β_s √(m ks) are
    the dashpot coefficients [N s/m].
    Returns (normal force magnitude along -n [N], new shear spring force (3), total shear force
    incl. dashpot (3)).  With no_pull False (dem.attractive_normal_force: true, the default) the
    normal force is not clipped at zero: the linear spring–dashpot then gives the restitution
    coefficient exp(-πβ/√(1-β²)) exactly (the test checks it).  With no_pull True it is clipped at
    zero (never attractive: the dashpot's pull at the end of a contact is dropped), as YADE's
    viscoelastic law and LIGGGHTS' `limitForce on` do; the restitution is then Schwager & Pöschel's
    (2007), coupler.studies.crossverify.clipped_impact_expected."""
    fn = kn * overlap + cn * vn
    if no_pull and fn < 0.0:
        fn = 0.0
    # incremental shear spring: ΔF^s = -k^s V^s Δt (eq. 12)
    fs0 -= ks * t0 * dt
    fs1 -= ks * t1 * dt
    fs2 -= ks * t2 * dt
    # Coulomb limit on the spring, against the elastic normal force (eq. 13)
    # (compared squared: the square root is taken only when the contact slides)
    limit = mu * abs(kn * overlap)
    mag2 = fs0 * fs0 + fs1 * fs1 + fs2 * fs2
    if mag2 > limit * limit:
        s = limit / math.sqrt(mag2)
        fs0 *= s
        fs1 *= s
        fs2 *= s
        return fn, fs0, fs1, fs2, fs0, fs1, fs2
    # shear dashpot only while sticking (a sliding contact dissipates by friction).  With dt = 0
    # (the start-state evaluation, ReferenceDEM._prepare) the spring has had no increment, so a
    # contact that slides from the first step on would count as sticking: its dashpot (c_s v_t,
    # hundreds of N against a wall that starts moving) would act without any normal force.
    # Whether it sticks is decided by the first step, so the start carries the spring only.
    if dt == 0.0:
        return fn, fs0, fs1, fs2, fs0, fs1, fs2
    return fn, fs0, fs1, fs2, fs0 - cs * t0, fs1 - cs * t1, fs2 - cs * t2


@kernel
def bond_update(fnb, fs0, fs1, fs2, m0, m1, m2, vn, t0, t1, t2, w0, w1, w2, n0, n1, n2,
                kbn, kbs, area, inertia, polar, dt):
    """Linear parallel bond increments, eqs. 35–38, on i.  fnb: normal bond force [N], tension
    positive (pulls i towards its partner); fs: bond shear force on i (rotated into the plane);
    m: bond moment on i [N m]; vn, t: normal / tangential relative velocity (as for a contact);
    w = ω_i - ω_j the relative angular velocity [rad/s].  k̄n, k̄s: bond stiffness per area
    [Pa/m]; area A, inertia I (bending), polar J (twist) of the bond cross-section.
    Returns the updated (fnb, fs, m)."""
    fnb -= kbn * area * vn * dt                  # approaching (vn > 0) compresses the bond
    fs0 -= kbs * area * t0 * dt
    fs1 -= kbs * area * t1 * dt
    fs2 -= kbs * area * t2 * dt
    # relative rotation split into twist (along n, 3D only) and bending
    wt = w0 * n0 + w1 * n1 + w2 * n2
    b0 = w0 - wt * n0
    b1 = w1 - wt * n1
    b2 = w2 - wt * n2
    m0 -= (kbn * inertia * b0 + kbs * polar * wt * n0) * dt
    m1 -= (kbn * inertia * b1 + kbs * polar * wt * n1) * dt
    m2 -= (kbn * inertia * b2 + kbs * polar * wt * n2) * dt
    return fnb, fs0, fs1, fs2, m0, m1, m2


@kernel
def bond_stresses(fnb, fs0, fs1, fs2, m0, m1, m2, n0, n1, n2, area, inertia, polar, radius, moment_factor):
    """Bond stresses [Pa] (PAPER.md §4): σ = f^n/A + β̄ |M_bend| R / I (tension positive),
    τ = |f^s|/A + β̄ |M_twist| R / J; the paper uses β̄ = 0 (then the moment terms are skipped)."""
    inv_area = 1.0 / area
    sigma = fnb * inv_area
    tau = math.sqrt(fs0 * fs0 + fs1 * fs1 + fs2 * fs2) * inv_area
    if moment_factor > 0.0:
        mt = m0 * n0 + m1 * n1 + m2 * n2
        mb0 = m0 - mt * n0
        mb1 = m1 - mt * n1
        mb2 = m2 - mt * n2
        sigma += moment_factor * math.sqrt(mb0 * mb0 + mb1 * mb1 + mb2 * mb2) * radius / inertia
        if polar > 0.0:
            tau += moment_factor * abs(mt) * radius / polar
    return sigma, tau
