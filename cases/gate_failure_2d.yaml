# Gate failure (PAPER.md §7, fluid-structure with fracture): a dam-break surge (water column 0.05 m wide,
# 0.1 m high, released at t = 0) runs 0.1 m along the floor and strikes a bottom-fixed elastic gate 4 mm
# thick and 40 mm high at x = 0.15 m, made of bonded discs (R = 0.5 mm, rho = 1100 kg/m^3, E = 5 MPa,
# nu = 0.3) that can fail (tensile strength 50 kPa, shear strength 100 kPa; a choice: the paper gives none;
# with 0.1 MPa nothing broke: the largest bond stress in the frames was 79 kPa, at t = 0.17 s).
# The bottom row is held.  Reported: broken bonds vs time, time and height of the first breaks (the base,
# where the bending moment is largest), snapshots.
# The domain reaches 0.6 m (the tank's open top is at 0.15 m): the jet thrown up by the gate runs
# up at up to ~3 m/s (v^2/2g = 0.46 m).  With 0.16 m it left the domain at t = 0.19-0.23 s in every
# member of an 8-member ensemble and three particles (0.14% of the fluid) passed the exclusion cap;
# with 0.3 m, 1-2 particles per member still left it at t = 0.25-0.29 s.
name: gate_failure_2d
dim: 2
domain: {min: [-0.006, -0.006], max: [0.306, 0.6]}
time: {end: 0.3}
fluid: {density: 1000.0, viscosity: 1.0e-3}
sph:
  dx: 0.0015
  h_over_dx: 1.3
  density_diffusion: molteni
  artificial_viscosity: 0.05
fluid_blocks:
  - {name: column, min: [0.0, 0.0], max: [0.0495, 0.1005]}
walls:
  - {name: tank, type: tank, min: [0.0, 0.0], max: [0.3, 0.15], open: [y+]}
dem: {dt: auto, dt_factor: 0.5, overlap_limit: 0.9}
dem_structures:
  - name: gate
    min: [0.15, 0.0]
    max: [0.154, 0.04]
    radius: 0.0005
    density: 1100.0
    youngs_modulus: 5.0e6
    poisson: 0.3
    tensile_strength: 5.0e4
    shear_strength: 1.0e5
    damping_normal: 0.1
    damping_shear: 0.1
dem_constraints:
  - {name: base, min: [0.149, -0.001], max: [0.155, 0.0008], fix: [x, y, spin]}
dem_probes:
  - {name: top, min: [0.149, 0.038], max: [0.155, 0.041]}
output: {every: 0.01, checkpoint_every: 0.1, series_every: 0.002, snapshots: [0.0, 0.1, 0.2, 0.3]}
report: {type: structure_failure, structure: 0}
