# Cantilever (PAPER.md §7): a bonded hexagonal beam of 6 rows of discs (R = 1 mm; equivalent depth
# H_n = sqrt(3) R (n - c/(1 + c)) = 10.10 mm, c = (1 - 3 nu)/2) and L/H_n = 20, clamped over its
# first three particles of every row (all degrees of freedom held), loaded at its free end (the
# last particle of every row) by F = 0.06 N/m ramped over 0.1 s, brought to rest by local damping.
# The report gives the tip deflection over Euler-Bernoulli F L^3 / (3 E H_n^3 / 12) and over the
# lattice beam theory (docs/theory.md, 'Cantilever'): 0.975 and 0.997 expected at 6 rows
# (tests/test_dem_cantilever.py).
name: cantilever_2d
dim: 2
gravity: [0.0, 0.0]
domain: {min: [-0.01, -0.02], max: [0.22, 0.03]}
time: {end: 1.5}
dem: {dt: auto, dt_factor: 0.9, local_damping: 0.3}   # 0.7 creeps: 0.2% short of static at 1.5 s
dem_structures:
  - name: beam
    min: [0.0, 0.0]
    max: [0.20907, 0.01067]         # x_root 5.5 R + 20 H_n + 1.5 R; 6 rows
    radius: 0.001
    density: 1000.0
    youngs_modulus: 1.0e7
    poisson: 0.2
    tensile_strength: 1.0e12         # unbreakable: the test is elastic
    shear_strength: 1.0e12
dem_constraints:
  - {name: clamp, min: [0.0, -0.001], max: [0.0065, 0.012]}
dem_loads:
  - {name: tip, min: [0.20608, -0.001], max: [0.20907, 0.012], force: [0.0, -0.06], ramp: 0.1}
output: {every: 0.05, checkpoint_every: 0.5, series_every: 0.005, snapshots: [0.0, 1.5]}
report: {type: cantilever, structure: 0, load: 0}
