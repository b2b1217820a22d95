# Bonded block in uniaxial tension (PAPER.md §4): a hexagonal block of 40 x 10 discs (R = 1 mm)
# built from E = 10 MPa, nu = 0.2, bond strengths sigma_c = 0.1 MPa, tau_c = 10 MPa (shear strong,
# so it must fail in tension), pulled along its rows by a grip moving at 0.04 m/s (strain rate
# 0.5 /s; the wave crosses the block in 0.8 ms, so loading is quasi-static) with the other end held
# in x.  The report gives E from the stress-strain slope and the peak stress against the
# hexagonal-lattice prediction sigma* = sigma_c 2 sqrt(3) (1 + r)/(3 + r), r = (1 - 3 nu)/(1 + nu)
# (docs/theory.md).
name: tension_block_2d
dim: 2
gravity: [0.0, 0.0]
domain: {min: [-0.02, -0.02], max: [0.12, 0.04]}
time: {end: 0.04}
dem: {dt: auto, dt_factor: 0.3, local_damping: 0.7}
dem_structures:
  - name: block
    min: [0.0, 0.0]
    max: [0.08, 0.017589]        # 2R + 9 sqrt(3) R: 10 rows
    radius: 0.001
    density: 1000.0
    youngs_modulus: 1.0e7
    poisson: 0.2
    tensile_strength: 1.0e5
    shear_strength: 1.0e7
dem_constraints:
  - {name: fixed_grip, min: [0.0, 0.0], max: [0.0025, 0.02], fix: [x]}
  - {name: moving_grip, min: [0.0775, 0.0], max: [0.08, 0.02], fix: [x], velocity: [0.04, 0.0]}
output: {every: 0.002, checkpoint_every: 0.01, series_every: 0.0002, snapshots: [0.0, 0.04]}
report: {type: tension_test, structure: 0, grip: 1}
