# Two-phase dam break in 3D (cases/two_phase_dam_break_2d.yaml in a slice 20 mm deep between walls): water
# 0.05 m x 0.02 m x 0.1 m with glass spheres (d = 2.4 mm, 2500 kg/m^3, E = 5 MPa) packed at the bottom left
# (0.03 x 0.02 x 0.02 m, set back 20 mm from the gate), a gate lifted at 0.68 m/s, fluid spacing 2.5 mm,
# h_c = 3.25 mm (the SPH h); 0.2 s.  3D voidage: the spheres' own volume (no 2D correction).  A validation
# run (make validate): ~10k fluid and ~5k boundary particles.
name: two_phase_dam_break_3d
dim: 3
domain: {min: [-0.01, -0.01, -0.01], max: [0.26, 0.03, 0.16]}
time: {end: 0.2}
fluid: {density: 1000.0, viscosity: 8.9e-4}
sph:
  dx: 0.0025
  h_over_dx: 1.3
  density_diffusion: molteni
  artificial_viscosity: 0.1
  delta: 0.2
fluid_blocks:
  - {name: column, min: [0.0, 0.0, 0.0], max: [0.05, 0.02, 0.1]}
walls:
  - {name: tank, type: tank, min: [0.0, 0.0, 0.0], max: [0.25, 0.02, 0.15], open: [z+]}
  - name: gate
    type: slab
    min: [0.05, 0.0, 0.0]
    max: [0.0575, 0.02, 0.15]
    motion: {type: linear, velocity: [0.0, 0.0, 0.68], start: 0.0}
coupling: {drag: ergun_wen_yu, buoyancy: pressure_gradient}
dem: {dt: auto, dt_factor: 0.5}
dem_particles:
  - name: beads
    arrangement: hex
    min: [0.0, 0.0, 0.0]
    max: [0.03, 0.02, 0.02]
    radius: 0.0012
    density: 2500.0
    youngs_modulus: 5.0e6
    poisson: 0.25
    friction: 0.3
    damping_normal: 0.3
    damping_shear: 0.3
output: {every: 0.01, checkpoint_every: 0.05, series_every: 0.002, snapshots: [0.0, 0.1, 0.2]}
report: {type: two_phase_dam_break, column_width: 0.05}
