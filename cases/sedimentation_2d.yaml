# Single particle sedimentation (PAPER.md §7, fluid-particle): a disc (R = 1.25 mm, 1250 kg/m^3)
# released at rest in a 0.02 m x 0.06 m box of the Glowinski / Wan & Turek benchmark fluid
# (rho 1000, mu = 0.01 Pa s), fluid spacing 1.5 mm, Wendland kernel, 1 s.  Unresolved coupling:
# the disc (d = 2.5 mm) is larger than the fluid spacing, so the voidage and interpolation use a
# coupling smoothing length h_c = 5 mm = 2 d (with the paper's default h_c = h the voidage at the
# particle drops to ~0.3 and the drag law switches to its dense (Ergun) branch).
# Buoyancy: archimedes (rho_f V_p g times the wet fraction), not the default pressure_gradient.
# With pressure_gradient (-V_p grad p from the SPH pressure) the disc feels the pressure field of
# its own drag reaction: measured 1.065 rho_f V g in the steady phase (self-induced gradient ~
# (1 - eps_p) of the reaction), 26% of the net weight at drho/rho = 0.25, so the drag carried only
# 73% of it and the disc settled at 0.033 m/s; also, at h/dx = 1.3 the fluid's SPH equilibrium has
# a true pressure gradient rho_f g / 0.974 (tests/test_single_particle.py), which lifts a neutrally
# buoyant particle.  Archimedes gives the drag law's force balance.  The packed bed keeps
# pressure_gradient (it needs the dynamic pressure drop for Ergun).
# Reported: settling position and velocity vs time, the terminal velocity (median over the plateau
# window, coupler/coupled_report.settling_window) against the drag law at the local voidage and
# against the single-sphere value (reference-data/case5_...).
# Measured (1 s, 31501 steps, 173 s wall on a loaded 2-core machine): window 0.11..0.76 s, disc
# velocity 0.04185 m/s, slip |u_f - v_p| 0.04306 m/s, at eps_p = 0.946 the drag law predicts
# 0.04245 m/s (velocity 0.986, slip 1.014 of it; the slip is the drag law's statement, the disc
# velocity also holds the fluid's motion at the disc); 0.04694 m/s at eps = 1.  Before, with
# pressure_gradient: 0.033 m/s.  The disc keeps that speed down to the floor and rests on it at 0.945 s
# (15 s wall on one quiet thread).  It used to speed up to ~0.07 m/s in the last 2 d: the floor cut its kernel,
# S_p fell and the forces with it; they now use the fluid's share of the support the wall leaves open.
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
coupling: {drag: ergun_wen_yu, buoyancy: archimedes, smoothing_length: 0.005}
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
