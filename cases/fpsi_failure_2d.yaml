# Fluid-particle-structure interaction with failure (PAPER.md §7): the two-phase dam break with its gate
# replaced by a bottom-fixed bonded structure.  Water 0.05 m x 0.1 m with glass beads (d = 2.4 mm) packed at
# its bottom left; the structure, a wall 12 mm thick and 0.11 m high of bonded discs (R = 1 mm, hexagonal
# packing, rho = 2000 kg/m^3, E = 10 MPa, nu = 0.2: a weak masonry-like block; the OCR lost the paper's
# values), stands on the floor at x = 0.05 m with its two bottom rows held.  The water loads it from t = 0.
# Two cases: bond tensile strength 4.0e4 Pa (this file) and 2.0e4 Pa (--set
# dem_structures[0].tensile_strength=2.0e4 --set dem_structures[0].shear_strength=4.0e4); shear strength = 2 x
# tensile (masonry is stronger in shear than in tension).  After a bond breaks the pair meets through the linear
# contact, whose stiffness is the paper's 1% share of the bond's (PAPER.md §4): loose pieces overlap deeply on
# impact, so dem.overlap_limit is raised to 0.9 of the radius.
# Artificial viscosity 0.1 (as two_phase_dam_break_2d): at 0.05 the water jetting through the moving bead bed
# after the wall toppled (about 3 m/s at 0.158 s) took a fluid particle in the bed to rho = 0.68 rho0 within a
# few steps; at 0.1 both strengths run to 0.2 s, also with dem.dt_factor 0.45.  Measured at 0.2 s with the tension
# floor (sph.tension clip, docs/validation.md "Robustness"), 8-member ensembles: 2.0e4 Pa first break 0.0178 s,
# 149-367 breaks; 4.0e4 Pa first break 0.0410 s, 11-24 breaks (8 of 8 completed each); first breaks in the
# bottom rows.  These first-break times belong to this dx: refining it moves them later, because the fluid meets
# the wall where its kernel support reaches the discs' centres (docs/validation.md, the FPSI sweeps).
# Sound speed from the measured flow, not from the column: fluid.max_velocity 3 m/s (c_s = 30 m/s) instead of
# the default 2 sqrt(g H) = 2.0 m/s.  When the weak wall's pieces land (after 0.16 s) they squeeze the water
# under them out at up to 7 m/s; at c_s = 19.9 m/s that jet was 0.36 c_s and one member's particle reached
# rho/rho0 1.194 against the right wall (band 1.2).  With c_s = 30 m/s the jets stay below 0.11 c_s (3.1 m/s)
# and rho/rho0 <= 1.051 in all 16 ensemble members of both strengths (docs/validation.md, Robustness).
# Reported: broken bonds vs time, time and height of the first breaks (crack initiation near the base), the
# debris and bead motion (snapshots), fluid particles entering the structure.
name: fpsi_failure_2d
dim: 2
domain: {min: [-0.006, -0.006], max: [0.256, 0.16]}
time: {end: 0.2}
fluid: {density: 1000.0, viscosity: 8.9e-4, max_velocity: 3.0}
sph:
  dx: 0.0015
  h_over_dx: 1.3
  density_diffusion: molteni
  artificial_viscosity: 0.1
fluid_blocks:
  - {name: column, min: [0.0, 0.0], max: [0.0495, 0.1005]}
walls:
  - {name: tank, type: tank, min: [0.0, 0.0], max: [0.25, 0.15], open: [y+]}
coupling: {drag: ergun_wen_yu, buoyancy: pressure_gradient, smoothing_length: 0.003, solid_volume_2d: sphere_layer}
dem: {dt: auto, dt_factor: 0.5, overlap_limit: 0.9}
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
dem_structures:
  - name: wall
    min: [0.0500, 0.0]
    max: [0.0620, 0.11]
    radius: 0.001
    density: 2000.0
    youngs_modulus: 1.0e7
    poisson: 0.2
    tensile_strength: 4.0e4
    shear_strength: 8.0e4
    friction: 0.5
    damping_normal: 0.2
    damping_shear: 0.2
dem_constraints:
  - {name: base, min: [0.049, -0.001], max: [0.063, 0.0028], fix: [x, y, spin]}
output: {every: 0.01, checkpoint_every: 0.05, series_every: 0.002, snapshots: [0.0, 0.05, 0.1, 0.2]}
report: {type: structure_failure, structure: 0}
