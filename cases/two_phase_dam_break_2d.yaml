# Two-phase dam break (Sun, Sakai & Yamada 2013; PAPER.md §7, fluid-particle): a water column a = 0.05 m wide and
# 0.1 m high (rho 1000, mu 8.9e-4 Pa s) with glass beads (d = 2.4 mm, 2500 kg/m^3, a choice: the OCR lost the
# density) packed at the bottom left (a bed 0.03 m x 0.02 m, 108 discs = 0.12 kg per 0.1 m of depth, set back
# 20 mm from the gate); a gate at x = 0.05 m is lifted at 0.68 m/s.
# Why set back: with the bed packed against the gate the fluid jets through it at > 1 m/s relative to the beads,
# and the weakly compressible fluid answers the moving voidage with pressure waves of ~rho c |slip| (1 - eps)
# (~10 kPa here) that pushed fluid particles through the floor at the gate's corner (measured; the run stopped
# at t = 0.047 s).  Artificial viscosity 0.1 and delta 0.2 damp that noise.  Fluid spacing 1.5 mm (the paper: boundary 1.5 mm, fluid 2.4 mm), h = 1.3 dx;
# coupling smoothing length 3 mm (the paper's h); 0.2 s.  2D voidage: each disc counts as a sphere in a layer one
# diameter thick (coupling.solid_volume_2d: sphere_layer), so the packed bed's voidage is ~0.4 as in the 3D
# experiment (hexagonally packed discs alone would leave 0.09).
# Contacts: E = 5 MPa (softened from glass so the DEM sub-step stays near the SPH step; overlaps stay < 1% of R).
# Reported: the front Z* = z/a vs T* = t sqrt(2g/a) against Martin & Moyce and the fluid-only dam break
# (report.reference_run), and the solids' motion.
name: two_phase_dam_break_2d
dim: 2
domain: {min: [-0.006, -0.006], max: [0.256, 0.16]}
time: {end: 0.2}
fluid: {density: 1000.0, viscosity: 8.9e-4}
sph:
  dx: 0.0015
  h_over_dx: 1.3
  density_diffusion: molteni
  artificial_viscosity: 0.1
  delta: 0.2
fluid_blocks:
  - {name: column, min: [0.0, 0.0], max: [0.0495, 0.1005]}
walls:
  - {name: tank, type: tank, min: [0.0, 0.0], max: [0.25, 0.15], open: [y+]}
  - name: gate
    type: slab
    min: [0.0495, 0.0]
    max: [0.0555, 0.15]
    motion: {type: linear, velocity: [0.0, 0.68], start: 0.0}
coupling: {drag: ergun_wen_yu, buoyancy: pressure_gradient, smoothing_length: 0.003, solid_volume_2d: sphere_layer}
dem: {dt: auto, dt_factor: 0.5}
dem_particles:
  - name: beads
    arrangement: hex
    min: [0.0, 0.0]
    max: [0.03, 0.02]
    radius: 0.0012
    density: 2500.0
    youngs_modulus: 5.0e6
    poisson: 0.25
    friction: 0.3
    damping_normal: 0.3
    damping_shear: 0.3
output: {every: 0.01, checkpoint_every: 0.05, series_every: 0.002, snapshots: [0.0, 0.05, 0.1, 0.2]}
report: {type: two_phase_dam_break, column_width: 0.0495}
