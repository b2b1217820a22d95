# Single particle sedimentation (PAPER.md §7, fluid-particle): a disc (R = 1.25 mm, 1250 kg/m^3)
# released at rest in a 0.02 m x 0.06 m box of the Glowinski / Wan & Turek benchmark fluid
# (rho 1000, mu = 0.01 Pa s), fluid spacing 1.5 mm, Wendland kernel, 1 s.  Unresolved coupling:
# the disc (d = 2.5 mm) is larger than the fluid spacing, so the voidage and interpolation use a
# coupling smoothing length h_c = 5 mm = 2 d (with the paper's default h_c = h the voidage at the
# particle drops to ~0.3 and the drag law switches to its dense (Ergun) branch).
# Reported: settling position and velocity vs time, the terminal velocity against the drag law
# at the local voidage and against the single-sphere value (reference-data/case5_...).
name: sedimentation_2d
dim: 2
domain: {min: [-0.006, -0.006], max: [0.026, 0.07]}
time: {end: 1.0}
fluid: {density: 1000.0, viscosity: 0.01}
sph:
  dx: 0.0015
  h_over_dx: 1.3
  density_diffusion: molteni
fluid_blocks:
  - {name: water, min: [0.0, 0.0], max: [0.0195, 0.06]}
walls:
  - {name: box, type: tank, min: [0.0, 0.0], max: [0.0195, 0.064], open: [y+]}
coupling: {drag: ergun_wen_yu, buoyancy: pressure_gradient, smoothing_length: 0.005}
dem: {dt: auto, dt_factor: 0.5}
dem_particles:
  - name: particle
    arrangement: list
    positions: [[0.00975, 0.04]]
    radius: 0.00125
    density: 1250.0
    youngs_modulus: 1.0e7
    poisson: 0.3
    friction: 0.3
    damping_normal: 0.3
output: {every: 0.05, checkpoint_every: 0.25, series_every: 0.002, snapshots: [0.0, 0.5, 1.0]}
report: {type: sedimentation}
