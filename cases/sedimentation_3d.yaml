# Single particle sedimentation in 3D (PAPER.md §7, fluid-particle): a sphere (R = 1.25 mm,
# 1250 kg/m^3) released at rest in a 0.02 x 0.02 x 0.06 m box of the Glowinski / Wan & Turek
# benchmark fluid (rho 1000, mu = 0.01 Pa s), fluid spacing 2 mm, Wendland kernel, 0.3 s.
# Unresolved coupling with h_c = 4 mm = 1.6 d (local voidage at the sphere eps_p = 0.981).
# Buoyancy: archimedes (rho_f V_p g times the wet fraction), not the default pressure_gradient:
# with pressure_gradient the particle feels the pressure field of its own drag reaction (in 2D
# measured: 1.065 rho_f V g in the steady phase, 26% of the net weight at drho/rho = 0.25, and a
# terminal velocity 22% low), and at h/dx = 1.3 the SPH equilibrium gradient is rho_f g / 0.979
# in 3D (tests/test_single_particle.py).  pressure_gradient stays the default for beds (Ergun).
# fluid.max_velocity 0.5 m/s: c_s = 5 m/s, > 40 x the settling speed; soft contacts (no contact
# happens before the floor): one DEM sub-step per SPH step.
# Measured (tests/test_single_particle.py::test_terminal_velocity_3d, make validate: this case with
# c_s = 10 m/s, 0.25 s, steady phase from 5 m/gamma = 0.116 s): slip |u_f - v_p| 0.04580 m/s vs
# the drag law at eps_p = 0.981: 0.04534 m/s (1.010); sphere velocity 0.04344 m/s (0.958: the
# displaced fluid flows back up past it); 0.04694 m/s at eps = 1 (case5 table).
name: sedimentation_3d
dim: 3
domain: {min: [-0.008, -0.008, -0.008], max: [0.028, 0.028, 0.07]}
time: {end: 0.3}
fluid: {density: 1000.0, viscosity: 0.01, max_velocity: 0.5}
sph:
  dx: 0.002
  h_over_dx: 1.3
  density_diffusion: molteni
fluid_blocks:
  - {name: water, min: [0.0, 0.0, 0.0], max: [0.02, 0.02, 0.06]}
walls:
  - {name: box, type: tank, min: [0.0, 0.0, 0.0], max: [0.02, 0.02, 0.064], open: [z+]}
coupling: {drag: ergun_wen_yu, buoyancy: archimedes, smoothing_length: 0.004}
# DEM walls given as planes on the tank's inner faces (dem.walls_from_sph would generate the same
# as rectangles, but its 3D rectangles hold numpy floats that the run's YAML dump rejects).
dem: {dt: auto, dt_factor: 0.5, walls_from_sph: false}
dem_walls:
  - {name: floor, type: plane, point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0]}
  - {name: x-, type: plane, point: [0.0, 0.0, 0.0], normal: [1.0, 0.0, 0.0]}
  - {name: x+, type: plane, point: [0.02, 0.0, 0.0], normal: [1.0, 0.0, 0.0]}
  - {name: y-, type: plane, point: [0.0, 0.0, 0.0], normal: [0.0, 1.0, 0.0]}
  - {name: y+, type: plane, point: [0.0, 0.02, 0.0], normal: [0.0, 1.0, 0.0]}
dem_particles:
  - name: particle
    arrangement: list
    positions: [[0.01, 0.01, 0.045]]
    radius: 0.00125
    density: 1250.0
    youngs_modulus: 1.0e5
    poisson: 0.3
    friction: 0.3
    damping_normal: 0.3
output: {every: 0.05, checkpoint_every: 0.25, series_every: 0.002, snapshots: [0.0, 0.3]}
report: {type: sedimentation}
