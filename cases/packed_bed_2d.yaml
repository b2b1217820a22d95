# Flow through a fixed packed bed (fluid-particle): a periodic 2D channel (no walls; periodic along
# x and y) driven by a body force g_x, with a bed of fixed discs (d = 0.4 mm, square lattice of
# pitch 0.5 mm: 24 rows fill the periodic height exactly; voidage 1 - pi/6.25 = 0.4973) across the
# whole section between x = 0.02 and 0.04 m.  In steady state the bed carries the whole body force:
# the piezometric pressure drop across it is rho g_x L_x, and Ergun's equation at the bed's
# voidage predicts it from the superficial velocity U.
# Two flow rates (tests/test_packed_bed.py; report averaged over t = 0.012-0.024 s, 7 frames):
#   g_x = 0.625 m/s^2: U = 0.98 mm/s, Re_p = 0.39 (viscous): drop / Ergun = 0.992, / balance 1.008;
#   g_x = 15 m/s^2 (--set gravity=[15.0,0.0]): U = 2.02 cm/s, Re_p = 8.1, Ergun's inertial term
#   16% of the drop: drop / Ergun = 0.983, / balance 1.008.
# The flow is steady from t ~ 0.008 s (drag relaxation time ~1.3 ms), but U then falls by ~2.5%
# per 12 ms at both rates, and after ~0.04 s a velocity noise (rms 0.02-0.04 m/s, at both rates)
# sets in; the test therefore stops at 0.024 s.  Cause: the background pressure.  At g_x = 0.625
# (the fluid moves 0.05 mm in 0.05 s) with delta 0.1: p_back = 1000 Pa -> U falls 20% by 0.05 s
# (drop / Ergun 1.06 -> 1.32) and turns noisy; p_back = 0 -> U constant to 0.5% over 0.08 s, no
# noise.  p_back enters the momentum sum as p_back sum_j V_j grad W_ij, the zeroth-order error of
# the pressure term, which is not small where the voidage (and so the masses and volumes) changes
# at the bed's ends.  Choices measured at g_x = 15 (0.04 s runs):
# - pitch 0.5 mm, not 0.50133 mm (voidage 0.500): a lattice that does not fill the periodic height
#   leaves a defect row at the seam, which drove a row-alternating shear mode in the fluid (not
#   seen by the Shepard-filtered drag): bed velocity rms 0.02-0.04 m/s, 0.0002 m/s without it.
#   The box and the interior voidage are then the same;
# - background_pressure 1000 Pa (> half the largest drop, 450 Pa: the pressure stays > 600 Pa):
#   with 0 the run (0.50133 mm pitch) blew up (tensile instability, p down to -26 kPa) at
#   t ~ 0.035 s; with 5000 Pa drop / Ergun was already 1.13 at 0.008 s (1000 Pa: 1.00);
# - delta 0.3 of the density diffusion, which holds back the p_back drift: with 0.1 U falls ~3.5%
#   per 4 ms (drop / Ergun 1.28 at 0.04 s), without diffusion the flow stops within 0.02 s; 0.5
#   holds U steady but at drop / Ergun = 0.93 and goes noisy after 0.03 s;
# - dx 1 mm (h_c = 1.3 mm = 2.6 pitches): dx = 0.5 mm puts h_c near the pitch, the voidage field
#   turns grainy and U fluctuates by +-15%; h = 2 dx gives drop / Ergun 0.90-0.97.
name: packed_bed_2d
dim: 2
gravity: [0.625, 0.0]
domain: {min: [0.0, 0.0], max: [0.06, 0.012], periodic: [true, true]}
time: {end: 0.024}
fluid: {density: 1000.0, viscosity: 1.0e-3, sound_speed: 20.0, background_pressure: 1000.0}
sph:
  dx: 0.001
  h_over_dx: 1.3
  density_diffusion: molteni
  delta: 0.3
fluid_blocks:
  - {name: water, min: [0.0, 0.0], max: [0.06, 0.012], initial_pressure: zero}
coupling: {drag: ergun_wen_yu, buoyancy: pressure_gradient, lubrication: none}
dem: {dt: auto}
dem_particles:
  - name: bed
    arrangement: square
    min: [0.02, 0.0]
    max: [0.04, 0.012]
    spacing: 0.0005
    radius: 0.0002
    density: 2500.0
    kn: 1000.0
    ks: 1000.0
dem_constraints:
  - {name: bed_support, min: [0.019, -0.001], max: [0.041, 0.013], fix: [x, y, spin]}
output: {every: 0.002, checkpoint_every: 0.05, series_every: 0.001}
report: {type: packed_bed, bed: 0}
