# Flow through a fixed packed bed (fluid-particle): a periodic 2D channel (no walls; periodic along
# x and y) driven by a body force g_x, with a bed of fixed discs (d = 0.4 mm, square lattice of
# spacing 0.5013 mm: voidage 0.50) across the whole section between x = 0.02 and 0.04 m.  In
# steady state the bed carries the whole body force: the piezometric pressure drop across it is
# rho g_x L_x, and Ergun's equation at the bed's voidage predicts it from the superficial velocity.
# Two flow rates: g_x = 0.625 m/s^2 (U ~ 1 mm/s, viscous) and g_x = 15 m/s^2 (--set gravity=[15.0,0.0];
# U ~ 2 cm/s, with the inertial term ~15% of the drop).
name: packed_bed_2d
dim: 2
gravity: [0.625, 0.0]
domain: {min: [0.0, 0.0], max: [0.06, 0.012], periodic: [true, true]}
time: {end: 0.1}
fluid: {density: 1000.0, viscosity: 1.0e-3, sound_speed: 20.0, background_pressure: 5000.0}
sph:
  dx: 0.001
  h_over_dx: 1.3
  density_diffusion: molteni
fluid_blocks:
  - {name: water, min: [0.0, 0.0], max: [0.06, 0.012], initial_pressure: zero}
coupling: {drag: ergun_wen_yu, buoyancy: pressure_gradient, lubrication: none}
dem: {dt: auto}
dem_particles:
  - name: bed
    arrangement: square
    min: [0.02, 0.0]
    max: [0.04, 0.012]
    spacing: 0.00050133
    radius: 0.0002
    density: 2500.0
    kn: 1000.0
    ks: 1000.0
dem_constraints:
  - {name: bed_support, min: [0.019, -0.001], max: [0.041, 0.013], fix: [x, y, spin]}
output: {every: 0.01, checkpoint_every: 0.05, series_every: 0.001}
report: {type: packed_bed, bed: 0}
