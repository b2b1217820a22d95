# Cantilever (PAPER.md §7): a bonded hexagonal beam of 3 rows of discs (R = 1 mm, H = 2R + 2 sqrt(3) R
# = 5.46 mm) and L/H ~ 20, clamped over its first 5 mm (every degree of freedom held), loaded at
# its free end by F = 0.3 N/m (ramped over 0.05 s) and brought to rest by local damping.  The
# report compares the tip deflection with Euler-Bernoulli F L^3 / (3 E I), I = H^3/12 per m;
# docs/theory.md and docs/validation.md discuss the lattice beam and its convergence with rows.
name: cantilever_2d
dim: 2
gravity: [0.0, 0.0]
domain: {min: [-0.01, -0.03], max: [0.13, 0.03]}
time: {end: 0.4}
dem: {dt: auto, dt_factor: 0.5, local_damping: 0.7}
dem_structures:
  - name: beam
    min: [0.0, 0.0]
    max: [0.116, 0.005465]
    radius: 0.001
    density: 1000.0
    youngs_modulus: 1.0e7
    poisson: 0.2
    tensile_strength: 1.0e9          # unbreakable at this load: the test is elastic
    shear_strength: 1.0e9
dem_constraints:
  - {name: clamp, min: [0.0, -0.001], max: [0.005, 0.007]}
dem_loads:
  - {name: tip, min: [0.1135, -0.001], max: [0.116, 0.007], force: [0.0, -0.3], ramp: 0.05}
output: {every: 0.02, checkpoint_every: 0.1, series_every: 0.002, snapshots: [0.0, 0.4]}
report: {type: cantilever, structure: 0, load: 0}
