"""Closed forms of the linear spring-dashpot contact (PAPER.md eqs. 9, 15): the damped oscillator
of the overlap δ'' = −ω0² δ − 2βω0 δ', with ω0 = √(k/m), k the pair's stiffness in series and m
its reduced mass, β the critical damping ratio.  Times are given as ω0 t (dimensionless).

Used by the restitution report (coupler/reports/dem.py) and the engines' cross-verification
(coupler/studies/crossverify.py)."""
import math


def linear_restitution(beta):
    """(e, ω0 t_c) of the linear law as it is (the dashpot may pull at the end): the overlap
    δ = (v0/ω) e^{−βω0 t} sin ωt returns to zero at ω t_c = π, ω = ω0 √(1 − β²), with e =
    exp(−πβ/√(1 − β²))."""
    w = math.sqrt(1.0 - beta * beta)
    return math.exp(-math.pi * beta / w), math.pi / w


def clipped_restitution(beta):
    """(e, ω0 t_c) of a linear spring-dashpot contact whose force is clipped at zero, damping
    ratio β < 1/√2 (Schwager & Pöschel 2007, "Coefficient of restitution and linear-dashpot model
    revisited", Granular Matter 9).  With γ = β ω0, ω = ω0 √(1-β²): the overlap is
    δ = (v0/ω) e^{-γt} sin ωt and the force ∝ ω0² δ + 2γ δ' = v0 e^{-γt} [((ω0² - 2γ²)/ω) sin ωt
    + 2γ cos ωt], zero first at ω t_c = π - arctan(2γω / (ω0² - 2γ²)), before the overlap is;
    then e = -δ'(t_c)/v0 = -e^{-γ t_c} (cos ω t_c - (γ/ω) sin ω t_c)."""
    w = math.sqrt(1.0 - beta * beta)                 # ω / ω0
    wt = math.pi - math.atan(2.0 * beta * w / (1.0 - 2.0 * beta * beta))
    tc = wt / w                                       # ω0 t_c
    return -math.exp(-beta * tc) * (math.cos(wt) - beta / w * math.sin(wt)), tc


def clipped_overlap_time(beta):
    """ω0 times the overlap's duration under the clipped law: its force vanishes at t_f
    (clipped_restitution) with the overlap still δ_f = v0 e^{−βω0 t_f} sin(ω t_f)/ω > 0, which then
    opens force-free at e v0, so the overlap lasts t_f + δ_f / (e v0)."""
    e, w0_tf = clipped_restitution(beta)
    w = math.sqrt(1.0 - beta * beta)
    return w0_tf + math.exp(-beta * w0_tf) * math.sin(w * w0_tf) / (w * e)
